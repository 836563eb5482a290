"""The capped cone in the catalogue: its closed-form profile against its symbolic Manifold,
its Gauss–Bonnet deficit, the profile ends and breaks, and the refusal of bad parameters.

Tolerances: the closed forms and the lambdified sympy pieces evaluate the same functions with
different rounding (a few ε on values of size ≤ 4), so 1e-13 leaves a factor ~30. The
deficit δ = 2π(1 − sin α) is integrated by Gauss–Legendre on the cap alone (where K ρ√g_tt
= sin u is analytic: 64 nodes are exact to rounding), so 1e-13 again; on the cone the
profile's ω_φ is constant, dω_φ/dt = 0 exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.revolution import RevolutionProfile
from curvedspin.classical.surfaces import (
    SURFACES,
    CappedCone,
    SurfaceError,
    capped_cone,
    capped_cone_profile,
    make_surface,
    resolve_params,
    surface_profile,
)
from curvedspin.cli import main

RTOL = 1e-13
ALPHA = math.asin(0.75)


@pytest.fixture(scope="module")
def whole():
    return capped_cone(), capped_cone_profile()


def test_catalogue_entry_and_formula_parameter():
    spec = SURFACES["capped_cone"]
    assert spec.profile is capped_cone_profile and spec.coords == ("t", "phi")
    values = resolve_params("capped_cone", {"alpha": "asin(1/2)", "r_outer": "4"})
    assert values["alpha"] == pytest.approx(math.pi / 6, rel=1e-15)
    prof = surface_profile("capped_cone", {"alpha": "asin(3/4)"})
    assert prof.ends == ("pole", "dirichlet")
    assert prof.breaks == (pytest.approx(math.pi / 2 - ALPHA, rel=1e-15),)


def test_profile_pieces_join_c1_and_match_the_manifold(whole):
    m, prof = whole
    c = CappedCone.checked(1.0, ALPHA, 4.0, 0.0)
    assert c.r0 == pytest.approx(1 / math.tan(ALPHA), rel=1e-15)
    assert m.domain[0] == pytest.approx(prof.domain[0], rel=1e-15)
    assert prof.domain[0][1] == pytest.approx(c.t_c + 4.0 - c.r0, rel=1e-15)
    # both sides of the joint: ρ and ω_φ = −ρ' continuous, ρ = r sin α on the cone
    eps = 1e-9
    rho, sg, om = prof.at(np.array([c.t_c - eps, c.t_c + eps]))
    assert np.allclose(rho, math.cos(ALPHA), rtol=0, atol=2 * eps)
    assert np.allclose(om, -0.75, rtol=0, atol=2 * eps) and np.all(sg == 1.0)
    t = np.linspace(*prof.domain[0], 401)[1:-1]
    r = c.r0 + (t - c.t_c)
    cone = t > c.t_c
    assert np.allclose(prof.at(t)[0][cone], 0.75 * r[cone], rtol=RTOL, atol=0)
    # the symbolic pieces agree with the closed forms, the embedding too
    phi = np.full_like(t, 0.3)
    g = m.metric_at(t, phi)
    assert np.allclose(np.sqrt(g[..., 1, 1]), prof.at(t)[0], rtol=RTOL, atol=0)
    assert np.allclose(g[..., 0, 0], 1.0, rtol=RTOL, atol=0)
    omega = m.connection_form_at(t, phi)[..., 0, 1, 1]
    assert np.allclose(omega, prof.at(t)[2], rtol=0, atol=RTOL)
    assert np.allclose(m.embed(t, phi), prof.embed(t, phi), rtol=0, atol=4 * RTOL)
    assert m.revolution_ends == prof.ends and m.revolution_breaks == prof.breaks
    assert RevolutionProfile.from_manifold(m).ends == ("pole", "dirichlet")


def test_gauss_bonnet_deficit_is_in_the_cap():
    for sa in (0.75, 0.5):
        c = CappedCone.checked(1.3, math.asin(sa), 5.0, 0.0)
        prof = capped_cone_profile(1.3, math.asin(sa), 5.0)
        # ∬K dA = ∫ ω_φ' dt over the cap (dω = K θ¹∧θ²), ω_φ(0) = −1
        x, w = np.polynomial.legendre.leggauss(64)
        t = 0.5 * c.t_c * (x + 1)
        K_dA = 2 * math.pi * np.sum(0.5 * c.t_c * w * np.sin(t / c.a) / c.a)
        assert K_dA == pytest.approx(c.deficit, rel=RTOL)
        assert c.deficit == pytest.approx(2 * math.pi * (1 - sa), rel=1e-15)
        assert prof.at(np.array([c.t_c]))[2][0] - (-1.0) == pytest.approx(
            K_dA / (2 * math.pi), rel=RTOL)


def test_annulus_is_flat_with_two_walls():
    prof = capped_cone_profile(r_inner=2.0)
    c = CappedCone.checked(1.0, ALPHA, 4.0, 2.0)
    assert prof.ends == ("dirichlet", "dirichlet") and prof.breaks == ()
    assert prof.domain[0] == pytest.approx((c.t_c + 2 - c.r0, c.t_c + 4 - c.r0), rel=1e-15)
    t = np.linspace(*prof.domain[0], 9)
    assert np.allclose(prof.at(t)[2], -0.75, rtol=0, atol=1e-15)
    assert capped_cone_profile(r_inner=2.0, wall="neumann").ends == ("neumann", "neumann")
    m = make_surface("capped_cone", {"r_inner": "2"})
    assert np.allclose(np.sqrt(m.metric_at(t, 0 * t)[..., 1, 1]), prof.at(t)[0], rtol=RTOL)


@pytest.mark.parametrize("params, match", [
    ({"alpha": 0}, "0 < alpha < π/2"),
    ({"alpha": "pi/2"}, "0 < alpha < π/2"),
    ({"alpha": -0.3}, "0 < alpha < π/2"),
    ({"a": 0}, "a must be a positive number"),
    ({"r_outer": 0.5}, "r_outer must exceed"),
    ({"r_inner": 0.5}, "inner wall inside the cap"),
    ({"r_inner": -1}, "r_inner must be 0"),
    ({"r_inner": 5}, "r_outer must exceed r_inner"),
])
def test_inconsistent_parameters_are_refused(params, match):
    with pytest.raises(SurfaceError, match=match):
        surface_profile("capped_cone", params)
    with pytest.raises(SurfaceError, match=match):
        make_surface("capped_cone", params)


def test_wall_condition_and_profile_ends_are_checked():
    with pytest.raises(SurfaceError, match="dirichlet"):
        capped_cone_profile(wall="robin")
    geo = capped_cone_profile()._geometry
    with pytest.raises(InputError, match="ends must be"):
        RevolutionProfile(geo, t_range=(0, 1), periodic=False, ends=("pole", "wall"))
    with pytest.raises(InputError, match="no ends"):
        RevolutionProfile(geo, t_range=(0, 1), periodic=True, ends=("pole", "pole"))
    with pytest.raises(InputError, match="breaks"):
        RevolutionProfile(geo, t_range=(0, 1), periodic=False, breaks=(1.0,))


@pytest.mark.parametrize("param, match", [
    ("alpha=2", "0 < alpha < π/2"), ("r_inner=0.5", "inside the cap"),
    ("alpha=asin(3/4", "not a formula"), ("r_outer=0.8", "r_outer must exceed"),
])
def test_cli_refuses_in_one_line_and_writes_nothing(capsys, tmp_path, param, match):
    out = tmp_path / "spec.npz"
    status = main(["eigs", "--surface", "capped_cone", "--param", param, "--k", "2",
                   "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith("curvedspin: error:")
    assert match in err[0] and not out.exists()


def test_cli_eigs_axisym_runs(capsys):
    status = main(["eigs", "--surface", "capped_cone", "--method", "axisym", "--spin", "0",
                   "--k", "3", "--json"])
    assert status == 0
    import json

    data = json.loads(capsys.readouterr().out)
    # the acceptance level of issue 25, checked to 1e-9 in tests/physics/test_axisym_boundary
    assert data["eigenvalues"][0] == pytest.approx(0.185260, abs=5e-7)

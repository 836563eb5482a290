"""The axisymmetric solver and its exact propagator on surfaces with boundary (issue 25): the
flat annulus of a cone against its Bessel levels, the curvature Aharonov–Bohm periodicity,
the whole capped cone by convergence and by shooting, hemispheres with a Dirichlet or a
Neumann equator, spectral elements on a smooth profile, and AxisymExact with walls.

Tolerances (ħ = m = 1, levels of size 0.2 … 10):
* Bessel references: brentq on the cross product to 1e-15 relative in k; the spectral levels
  meet them to ≲ 2e-13 absolute (measured, 40 levels, both walls, five spins, two cones).
  ``LEVEL_TOL`` = 1e-9 is the issue's acceptance bound: four orders above what is measured,
  and still far below any discretisation error (one polynomial across the capped cone's joint
  is off by 1e-5 … 1e-9, checked below; a missed block shifts a level by O(0.1)).
* The issue quotes levels to six decimals: they are met to 5e-7, half a unit of the last digit.
* Convergence n → 2n on the capped cone: measured ≲ 1e-13 relative; asserted 1e-11 (the brief's
  bound, a factor 100).
* Shooting (solve_ivp, DOP853 at rtol 1e-12, matched to the cone's Bessel functions): measured
  ≲ 7e-13 relative against the spectral blocks; asserted 1e-9 (the accumulated integration error
  over ≲ 10³ steps stays ≲ 1e-9 with rtol 1e-12).
* The propagator: grid norms and re-projections are sums of products of block functions on
  Gauss grids that integrate them exactly up to rounding (≲ 1e-13 measured), asserted 1e-10;
  states compared at 1e-10 of their maximum (the coefficients carry ~1e-14 rounding).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from curvedspin.classical.revolution import RevolutionProfile
from curvedspin.classical.surfaces import CappedCone, capped_cone_profile
from curvedspin.quantum.axisym_exact import AxisymExact
from curvedspin.quantum.discretisations.axisym import AxisymError, axisym_spectrum
from curvedspin.quantum.exact import sphere_eigenvalues
from curvedspin.quantum.exact_boundary import (
    capped_cone_block_levels,
    cone_annulus_eigenvalues,
    cone_annulus_levels,
    hemisphere_eigenvalues,
)

K = 40
LEVEL_TOL = 1e-9
QUOTED = 5e-7
QUARTER = math.asin(0.75)      # δ = π/2
HALF = math.asin(0.5)          # δ = π
SPINS = (0, Fraction(1, 2), 1, Fraction(3, 2), 2)


def _sphere_piece(t_range, ends, breaks=()):
    return RevolutionProfile.from_closed_form(
        lambda t: (np.sin(t), np.ones_like(t), -np.cos(t)), np.cos, t_range=t_range,
        periodic=False, name="sphere piece", params={}, coords=("theta", "phi"), ends=ends,
        breaks=breaks)


# ------------------------------------------------------------------------- the annulus
@pytest.mark.parametrize("wall", ["dirichlet", "neumann"])
@pytest.mark.parametrize("alpha", [QUARTER, HALF], ids=["delta=pi/2", "delta=pi"])
def test_annulus_levels_match_bessel(alpha, wall):
    prof = capped_cone_profile(alpha=alpha, r_inner=2.0, wall=wall)
    for s in SPINS:
        exact = cone_annulus_levels(s, K, alpha=alpha, r_inner=2.0, r_outer=4.0, wall=wall)
        spec = axisym_spectrum(prof, s, K)
        assert np.max(np.abs(spec.eigenvalues - [lv.energy for lv in exact])) < LEVEL_TOL
        # and block by block: the same multiset of (m, E)
        by_m = sorted((float(lv.m), lv.energy) for lv in exact)
        got = sorted(zip(spec.m, spec.eigenvalues, strict=True))
        near_top = exact[-1].energy - 1e-6       # ties at the cut may swap blocks
        pairs = [(a, b) for a, b in zip(by_m, got, strict=True) if a[1] < near_top]
        assert all(a[0] == b[0] and abs(a[1] - b[1]) < LEVEL_TOL for a, b in pairs)


def test_annulus_acceptance_levels_of_issue_25():
    prof = capped_cone_profile(alpha=QUARTER, r_inner=2.0)
    quoted = {0: 1.219165, Fraction(1, 2): 1.220781, 1: 1.225626, 2: 1.245001}
    for s, e0 in quoted.items():
        spec = axisym_spectrum(prof, s, 4)
        assert spec.eigenvalues[0] == pytest.approx(e0, abs=QUOTED)
    two = axisym_spectrum(prof, 2, 2).eigenvalues
    assert abs(two[1] - two[0]) < LEVEL_TOL          # 2-fold: Φ = ½, ν_0 = ν_1
    pi_cone = capped_cone_profile(alpha=HALF, r_inner=2.0)
    assert np.max(np.abs(axisym_spectrum(pi_cone, 2, K).eigenvalues
                         - axisym_spectrum(pi_cone, 0, K).eigenvalues)) < LEVEL_TOL


@pytest.mark.parametrize("alpha", [QUARTER, HALF], ids=["delta=pi/2", "delta=pi"])
def test_annulus_levels_depend_only_on_the_flux_mod_one(alpha):
    """Φ = sδ/2π: s and s + 2π/δ (4 for δ = π/2, 2 for δ = π) give the same levels, and
    s → −s (Φ → −Φ) too; a different Φ does not."""
    prof = capped_cone_profile(alpha=alpha, r_inner=2.0)
    period = round(2 * math.pi / (2 * math.pi * (1 - math.sin(alpha))))
    for s in (0, Fraction(1, 2), 1):
        e = axisym_spectrum(prof, s, K).eigenvalues
        assert np.max(np.abs(axisym_spectrum(prof, s + period, K).eigenvalues - e)) < LEVEL_TOL
        assert np.max(np.abs(axisym_spectrum(prof, -s, K).eigenvalues - e)) < LEVEL_TOL
    e0, e1 = (axisym_spectrum(prof, s, K).eigenvalues for s in (0, Fraction(1, 2)))
    assert np.max(np.abs(e0 - e1)) > 1e-3


def test_whole_capped_cone_is_not_periodic_in_s():
    prof = capped_cone_profile(alpha=QUARTER)
    e0, e4 = (axisym_spectrum(prof, s, 10).eigenvalues for s in (0, 4))
    # s = 4 feels B = sK = 4 in the cap: its lowest Landau-like level is far above s = 0's
    assert e4[0] - e0[0] > 0.1


# ------------------------------------------------------------------------- the capped cone
def test_capped_cone_acceptance_levels_and_convergence():
    prof = capped_cone_profile(alpha=QUARTER)
    assert axisym_spectrum(prof, 0, 1).eigenvalues[0] == pytest.approx(0.185260, abs=QUOTED)
    assert axisym_spectrum(prof, 1, 1).eigenvalues[0] == pytest.approx(0.208151, abs=QUOTED)
    for s in SPINS:
        for n in (24, 48):
            e1 = axisym_spectrum(prof, s, K, resolution=n).eigenvalues
            e2 = axisym_spectrum(prof, s, K, resolution=2 * n).eigenvalues
            assert np.max(np.abs(e2 - e1) / e2) < 1e-11


def test_one_polynomial_across_the_joint_converges_only_algebraically():
    """Without the break the joint (ρ'' jumps) spoils the spectral convergence: the reason
    for the elements. Errors of the 10 lowest s = 0 levels measured 1.2e-7 (n = 48), 4.5e-9
    (n = 96), 5e-10 (n = 384): algebraic, 45× above the bound asserted at n = 96."""
    prof = capped_cone_profile(alpha=QUARTER)
    smooth_less = RevolutionProfile(prof._geometry, t_range=prof.domain[0], periodic=False,
                                    ends=prof.ends)
    ref = axisym_spectrum(prof, 0, 10, resolution=48).eigenvalues
    err = np.max(np.abs(axisym_spectrum(smooth_less, 0, 10, resolution=96).eigenvalues - ref))
    assert err > 1e-10


@pytest.mark.parametrize("wall", ["dirichlet", "neumann"])
def test_capped_cone_blocks_match_shooting(wall):
    prof = capped_cone_profile(alpha=QUARTER, wall=wall)
    spec = axisym_spectrum(prof, 1, 1, m_max=2, resolution=48)
    for s, m in ((0, 0), (1, -1), (1, 0), (Fraction(1, 2), Fraction(-1, 2))):
        blocks = spec.blocks if s == 1 else axisym_spectrum(prof, s, 1, m_max=2).blocks
        ref = capped_cone_block_levels(s, float(m), 3, alpha=QUARTER, wall=wall)
        got = blocks[Fraction(m)][0][:3]
        assert np.max(np.abs(got - ref) / np.maximum(ref, 1e-2)) < LEVEL_TOL


def test_m_range_guarantee_holds_with_walls():
    """The automatic blocks give the same k levels as a generous fixed range."""
    for prof in (capped_cone_profile(alpha=QUARTER), capped_cone_profile(r_inner=2.0),
                 capped_cone_profile(r_inner=2.0, wall="neumann")):
        for s in (0, Fraction(1, 2), 2):
            auto = axisym_spectrum(prof, s, 60)
            wide = axisym_spectrum(prof, s, 60, m_max=auto.m_max + 8)
            assert np.max(np.abs(auto.eigenvalues - wide.eigenvalues)) < LEVEL_TOL


# ------------------------------------------------------------------------- curved pieces
@pytest.mark.parametrize("wall", ["dirichlet", "neumann"])
def test_hemisphere_with_a_wall_at_the_equator(wall):
    exact = hemisphere_eigenvalues(K, wall=wall)
    for t_range, ends in (((0.0, math.pi / 2), ("pole", wall)),
                          ((math.pi / 2, math.pi), (wall, "pole"))):
        spec = axisym_spectrum(_sphere_piece(t_range, ends), 0, K)
        assert np.max(np.abs(spec.eigenvalues - exact)) < LEVEL_TOL
    # the same with two elements on a smooth piece: the vertex functions are exact too
    spec = axisym_spectrum(_sphere_piece((0.0, math.pi / 2), ("pole", wall), (0.7,)), 0, K)
    assert np.max(np.abs(spec.eigenvalues - exact)) < LEVEL_TOL


@pytest.mark.parametrize("s", [Fraction(1, 2), 1, 3])
def test_elements_on_the_whole_sphere_keep_the_exact_levels(s):
    """Breaks where nothing breaks: the pole factors with the vertex functions (b = |m + s|
    up to m_max) still give l(l + 1) − s²."""
    spec = axisym_spectrum(_sphere_piece((0.0, math.pi), ("pole", "pole"), (1.0, 2.2)), s, K)
    assert np.max(np.abs(spec.eigenvalues - sphere_eigenvalues(s, K)[0])) < LEVEL_TOL


def test_bad_ends_are_refused():
    geo = capped_cone_profile()._geometry
    with pytest.raises(AxisymError, match="wall needs ρ > 0"):
        axisym_spectrum(_sphere_piece((0.0, math.pi / 2), ("dirichlet", "dirichlet")), 0, 2)
    with pytest.raises(AxisymError, match="declared a pole"):
        axisym_spectrum(RevolutionProfile(geo, t_range=(0.5, 3.0), periodic=False,
                                          ends=("pole", "dirichlet")), 0, 2)
    with pytest.raises(AxisymError, match="extends over a cap"):
        axisym_spectrum(capped_cone_profile(r_inner=2.0), Fraction(1, 2), 2,
                        spin_structure="aa")
    assert cone_annulus_eigenvalues(0, 3, alpha=QUARTER, r_inner=2.0, r_outer=4.0)[0] \
        == pytest.approx(1.219165, abs=QUOTED)


# ------------------------------------------------------------------------- the propagator
def _unfolded(c: CappedCone, T, P):
    """Unfolded plane coordinates of cone points (r, φ): polar angle φ sin α."""
    r = c.r0 + (T - c.t_c)
    psi = P * math.sin(c.alpha)
    return r * np.cos(psi), r * np.sin(psi)


@pytest.mark.parametrize("s", [0, Fraction(1, 2), 1])
def test_exact_propagator_on_the_capped_cone(s):
    """A superposition of eigenfunctions evolves as the eigenbasis says; a packet keeps its
    norm and energy when re-projected from the evolved grid state."""
    prof = capped_cone_profile(alpha=QUARTER, r_outer=6.0)
    spec = axisym_spectrum(prof, s, 12, resolution=48)
    rng = np.random.default_rng(7)
    c = rng.normal(size=12) + 1j * rng.normal(size=12)

    def superposition(T, P):
        return (spec.evaluate(T, P) @ c).reshape(T.shape)

    ex = AxisymExact(prof, s, superposition, m_max=spec.m_max + 1, resolution=48)
    assert ex.projection_loss < 1e-10
    T, P = np.meshgrid(ex.t, ex.phi, indexing="ij")
    psi_n = spec.evaluate(T, P)
    for t in (0.0, 0.7, 3.1):
        want = (psi_n @ (c * np.exp(-1j * spec.eigenvalues * t))).reshape(T.shape)
        got = ex.evaluate(t) / ex._scale
        assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))

    geo = CappedCone.checked(1.0, QUARTER, 6.0, 0.0)

    def packet(T, P):
        x, y = _unfolded(geo, T, P)
        g = np.exp(-((x + 1.5) ** 2 + (y - 2.5) ** 2) / (2 * 0.4**2) + 4j * x)
        return np.where(T > geo.t_c, g, 0.0)

    ex = AxisymExact(prof, s, packet, m_max=24, resolution=64, phi_center=2.2)
    norm0, e0 = ex.norm(ex.a), ex.energy()
    for t in (0.25, 0.8):
        psi = ex.evaluate(t)
        assert abs(float(np.sum(ex.weights * np.abs(psi) ** 2)) - norm0) < 1e-10
        again = ex._project(psi)
        back = {m: again[m] * np.exp(1j * ex.E[m] * t) for m in ex.ms}
        assert abs(ex.norm(again) - norm0) < 1e-10
        assert max(float(np.max(np.abs(back[m] - ex.a[m]))) for m in ex.ms) < 1e-10
        e_t = sum(float(np.sum(ex.E[m] * np.abs(again[m]) ** 2)) for m in ex.ms)
        assert abs(e_t / ex.norm(again) - e0) < 1e-10 * e0


def test_exact_propagator_with_neumann_walls_on_the_annulus():
    prof = capped_cone_profile(alpha=QUARTER, r_inner=2.0, wall="neumann")
    spec = axisym_spectrum(prof, Fraction(1, 2), 6)
    c = np.arange(1, 7) * (1 + 0.5j)

    def state(T, P):
        return (spec.evaluate(T, P) @ c).reshape(T.shape)

    ex = AxisymExact(prof, Fraction(1, 2), state, m_max=spec.m_max, resolution=48)
    T, P = np.meshgrid(ex.t, ex.phi, indexing="ij")
    want = (spec.evaluate(T, P) @ (c * np.exp(-1j * spec.eigenvalues * 1.3))).reshape(T.shape)
    got = ex.evaluate(1.3) / ex._scale
    assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))

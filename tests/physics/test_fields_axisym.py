"""External fields and orderings in the axisymmetric solver (issue 22), against exact spectra.

Tolerances. The solver works to rounding: Haldane's, the ξR-shifted and the da Costa sphere
levels come out within ≲ 5e-14 absolute (E ≲ 60, measured), so the exact checks use 1e-10
relative — four orders of margin for other BLAS/LAPACK builds, and still failing on any
discretisation or sign error (the next possible levels differ by O(1)). Differences between
two solves of the same operator in two gauges are rounding too (measured ≲ 4e-14): 1e-10.
The curvature closed forms are evaluated to rounding: 1e-12. Convergence and the flat-limit
checks state their own bounds where they are made.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import sphere, sphere_profile, spheroid_profile, torus_profile
from curvedspin.quantum.discretisations.axisym import axisym_spectrum
from curvedspin.quantum.discretisations.axisym_fields import principal_curvatures
from curvedspin.quantum.eigensolver.multiplets import group_multiplets
from curvedspin.quantum.exact import (
    haldane_sphere_eigenvalues,
    haldane_sphere_levels,
    landau_torus_eigenvalues,
    landau_torus_levels,
    sphere_eigenvalues,
)
from curvedspin.quantum.fields import Fields

K = 40
EXACT_RTOL = 1e-10
GAUGE_ATOL = 1e-10


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| / max(|b|, smallest nonzero |b|) (the zero modes measured on that scale)."""
    nz = np.abs(b[np.abs(b) > 1e-8])
    scale = float(np.min(nz)) if nz.size else 1.0
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), scale)))


# ---------------------------------------------------------------------------- Haldane
@pytest.mark.parametrize("s", ["0", "1", "1/2"])
@pytest.mark.parametrize("N", [1, 2, 5, -3])
def test_haldane_sphere_levels_and_degeneracies(s, N):
    """ħ²[l(l+1) − Q²]/(2mR²), Q = s + N/2, l = |Q|, |Q|+1, …, (2l+1)-fold; multiplet l holds
    m − N/2 = −l … l in the north gauge."""
    res = axisym_spectrum(sphere_profile(1.0), s, K, fields=Fields(flux=N))
    exact, ls = haldane_sphere_eigenvalues(Fraction(s), N, K)
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL
    Q = Fraction(s) + Fraction(N, 2)
    assert ls[0] == abs(Q)
    groups = group_multiplets(res.eigenvalues, rtol=1e-8)
    for g, lev in zip(groups[:-1], haldane_sphere_levels(Fraction(s), N, len(groups) - 1),
                      strict=True):          # the last multiplet may be cut by k
        assert g.multiplicity == 2 * lev.l + 1
        ms = np.sort(res.m[g.start:g.start + g.multiplicity]) - N / 2
        np.testing.assert_array_equal(ms, np.arange(-float(lev.l), float(lev.l) + 1))


def test_haldane_sign_convention_s_and_flux_add():
    """s > 0 and N > 0 add (Q = s + N/2): s = 1, N = 2 has Q = 2 (ground ħ²Q/2mR² = 1,
    5-fold), s = 1, N = −2 has Q = 0 (a zero mode); the opposite sign would swap them."""
    up = axisym_spectrum(sphere_profile(1.0), "1", 6, fields=Fields(flux=2)).eigenvalues
    down = axisym_spectrum(sphere_profile(1.0), "1", 6, fields=Fields(flux=-2)).eigenvalues
    np.testing.assert_allclose(up[:5], 1.0, rtol=EXACT_RTOL)
    assert abs(down[0]) < 1e-12 and abs(down[1] - 1.0) < 1e-10


def test_haldane_units_radius_and_charge():
    """R, ħ, m scale as ħ²/(2mR²); N counts q∮B dA/2πħ, so a charge q = 2 with N = 3 is
    Q = s + 3/2 as for q = 1."""
    R, hbar, mass = 1.7, 1.3, 0.6
    res = axisym_spectrum(sphere_profile(R), "1/2", K, hbar=hbar, mass=mass,
                          fields=Fields(flux=3, charge=2.0))
    exact, _ = haldane_sphere_eigenvalues(Fraction(1, 2), 3, K, radius=R, hbar=hbar,
                                          mass=mass, charge=2.0)
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL


def test_field_formula_uniform_equals_flux_and_charge_sign():
    """A field formula: the uniform B = N/(2R²) (ħ = q = 1) is the flux N; a negative charge
    reverses it (N = −1 for B = ½ on the unit sphere), x, y, z and θ forms alike."""
    surf = sphere_profile(1.0)
    for field, charge, N in (("0.5", 1.0, 1), ("0.25*(x**2 + y**2 + z**2) + 0.25", 1.0, 1),
                             ("0.5", -1.0, -1), ("1.0 + 0*theta", 1.0, 2)):
        res = axisym_spectrum(surf, "1/2", K, fields=Fields(field=field, charge=charge))
        exact, _ = haldane_sphere_eigenvalues(Fraction(1, 2), N, K)
        assert _rel(res.eigenvalues, exact) < EXACT_RTOL, field
        assert abs(res.info["flux_quanta"] - N) < 1e-12


# ---------------------------------------------------------------------------- gauges
GAUGE_CASES = {
    "sphere N=5": (sphere_profile(1.0), "flux", 5),
    "sphere nonuniform N=1": (sphere_profile(1.3), "field", "0.25*(1 + z/1.3)/1.3**2*2"),
    "oblate N=-2": (spheroid_profile(1.0, 0.5), "flux", -2),
    # 0.3(1 + cosθ) on the prolate spheroid, scaled to one quantum by its own flux
    "prolate nonuniform N=1": (spheroid_profile(1.0, 2.0), "scaled", "0.3*(1 + cos(theta))"),
}


@pytest.mark.parametrize("case", list(GAUGE_CASES))
@pytest.mark.parametrize("s", ["0", "1/2", "1"])
def test_gauge_independence(case, s):
    """North (A_φ(t_0) = 0) and south (A_φ(t_1) = 0) gauges differ by the integer N: the
    same spectrum to rounding, with every m shifted by −N."""
    surf, kind, value = GAUGE_CASES[case]
    if kind == "flux":
        fields = Fields(flux=value)
    elif kind == "field":
        fields = Fields(field=value)
    else:
        fields = Fields(field=f"({value})/{_flux_of(surf, value)!r}")
    north = axisym_spectrum(surf, s, K, fields=fields, gauge="north")
    south = axisym_spectrum(surf, s, K, fields=fields, gauge="south")
    np.testing.assert_allclose(south.eigenvalues, north.eigenvalues, rtol=0, atol=GAUGE_ATOL)
    N = round(north.info["flux_quanta"])
    assert N != 0
    assert north.info["gauge"] == "north" and south.info["gauge"] == "south"
    # level by level (within degenerate multiplets the order may differ): the m-multisets
    for g in group_multiplets(north.eigenvalues, rtol=1e-8)[:-1]:
        sl = slice(g.start, g.start + g.multiplicity)
        np.testing.assert_array_equal(np.sort(south.m[sl]), np.sort(north.m[sl]) - N)


def _flux_of(surf, field: str) -> float:
    """q∮B dA/2πħ of a field formula, read from its refusal (12 digits: within FLUX_TOL)."""
    try:
        axisym_spectrum(surf, "0", 1, fields=Fields(field=field))
    except InputError as exc:
        return float(str(exc).split("= ")[1].split(",")[0])
    raise AssertionError("expected an unquantised flux")


# ---------------------------------------------------------------------------- ξR
@pytest.mark.parametrize("s, xi, R", [("0", 0.3, 1.0), ("1", -0.5, 1.5), ("2", 1.0, 0.8)])
def test_xi_shifts_sphere_levels(s, xi, R):
    """ξR = 2ξ/R² on the sphere: every level shifts by ħ²ξ·2/(2mR²)."""
    hbar, mass = 1.1, 0.7
    res = axisym_spectrum(sphere_profile(R), s, K, hbar=hbar, mass=mass, fields=Fields(xi=xi))
    plain, _ = sphere_eigenvalues(Fraction(s), K, radius=R, hbar=hbar, mass=mass)
    exact, _ = sphere_eigenvalues(Fraction(s), K, radius=R, hbar=hbar, mass=mass, xi=xi)
    np.testing.assert_allclose(exact - plain, hbar**2 * xi * 2 / (2 * mass * R**2),
                               rtol=1e-13)
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL


def test_squared_dirac_spectrum():
    """s = ½, ξ = ¼ (Lichnerowicz, 𝒟² = ∇*∇ + R/4): (n + 1)²ħ²/(2mR²), each 2(n + 1)-fold."""
    R = 1.4
    res = axisym_spectrum(sphere_profile(R), "1/2", 56, fields=Fields(xi=0.25))
    n = np.arange(7)
    exact = np.repeat((n + 1.0) ** 2 / (2 * R**2), 2 * (n + 1))          # 56 states
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL
    mult = [g.multiplicity for g in group_multiplets(res.eigenvalues, rtol=1e-8)]
    assert mult == list(2 * (n + 1))
    ref, _ = sphere_eigenvalues(Fraction(1, 2), 56, radius=R, xi=0.25)
    np.testing.assert_allclose(ref, exact, rtol=1e-14)


# ---------------------------------------------------------------------------- da Costa
def test_principal_curvatures_closed_forms():
    """Sphere: κ_t = κ_φ, H² − K = 0 to 1e-12. Torus: κ = 1/r, cosθ/(R + r cosθ). Spheroid:
    ac/Δ³ and c/(aΔ), Δ = √(a²cos²θ + c²sin²θ) (signs follow the frame's normal)."""
    t = np.linspace(1e-3, math.pi - 1e-3, 201)
    for R in (1.0, 2.5):
        kt, kp = principal_curvatures(sphere_profile(R), t)
        H, Kg = (kt + kp) / 2, kt * kp
        assert np.max(np.abs(H**2 - Kg)) < 1e-12 / R**2
        np.testing.assert_allclose(Kg, 1 / R**2, rtol=1e-12)
    tt = np.linspace(0, 2 * math.pi, 201)
    kt, kp = principal_curvatures(torus_profile(2.0, 1.0), tt)
    np.testing.assert_allclose(np.abs(kt), 1.0, rtol=1e-12)
    np.testing.assert_allclose(kt * kp, np.cos(tt) / (2 + np.cos(tt)), atol=1e-12)
    H = (1 + np.cos(tt)) / (2 + np.cos(tt))            # (R + 2r cosθ)/(2r(R + r cosθ))
    np.testing.assert_allclose(np.abs(kt + kp) / 2, np.abs(H), atol=1e-12)
    for a, c in ((1.0, 0.5), (1.0, 2.0)):
        d = np.sqrt(a**2 * np.cos(t) ** 2 + c**2 * np.sin(t) ** 2)
        kt, kp = principal_curvatures(spheroid_profile(a, c), t)
        np.testing.assert_allclose(np.abs(kt), a * c / d**3, rtol=1e-12)
        np.testing.assert_allclose(np.abs(kp), c / (a * d), rtol=1e-12)
        assert np.all(kt * kp > 0)


@pytest.mark.parametrize("s", ["0", "1/2", "1"])
def test_dacosta_vanishes_on_the_sphere(s):
    res = axisym_spectrum(sphere_profile(1.5), s, K, fields=Fields(ordering="dacosta"))
    exact, _ = sphere_eigenvalues(Fraction(s), K, radius=1.5)
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL


# The da Costa levels (ħ = m = 1, 8 lowest) at n = 64, converged to ≲ 2e-14 (the
# resolution ladder below): recorded to 1e-9 (regressions in the term or its quadrature).
DACOSTA_LEVELS = {
    ("torus", "0"): [-0.175583656963, 0.0, 0.0, 0.314422564227, 0.314422564227,
                     0.319305393250, 0.336016723159, 0.488365656737],
    ("torus", "1/2"): [-0.155608460588, -0.003182873686, -0.003182873686, 0.290551171409,
                       0.290551171409, 0.330142491429, 0.363107770507, 0.487716112656],
    ("spheroid", "0"): [-0.263654290257, 0.929951613069, 0.929951613069, 1.844704925331,
                        3.221951690835, 3.221951690835, 4.860297846422, 4.860297846422],
    ("spheroid", "1/2"): [0.111225358881, 0.111225358881, 1.786672748418, 1.786672748418,
                          2.949753320558, 2.949753320558, 4.560731634698, 4.560731634698],
}
SURFACES = {"torus": torus_profile(2.0, 1.0), "spheroid": spheroid_profile(1.0, 0.5)}


@pytest.mark.parametrize("name, s", list(DACOSTA_LEVELS))
def test_dacosta_levels_converge_spectrally(name, s):
    """Differences between resolutions fall geometrically to rounding: torus (R = 2, r = 1)
    and oblate spheroid (a = 1, c = 0.5), measured 16→24→32→48→64: torus 3e-7, 2e-9, 1e-13,
    2e-15; spheroid 2e-5, 3e-7, 1e-9, 6e-12, 2e-14. Asserted: each step at least 30× below
    the last until rounding, and the 48→64 step < 1e-10. The da Costa term lowers every
    level (it is −(ħ²/2m)(H² − K) ≤ 0)."""
    surf = SURFACES[name]
    ladder = [axisym_spectrum(surf, s, 12, fields=Fields(ordering="dacosta"), resolution=n)
              .eigenvalues for n in (16, 24, 32, 48, 64)]
    steps = [float(np.max(np.abs(b - a))) for a, b in zip(ladder, ladder[1:], strict=False)]
    for a, b in zip(steps, steps[1:], strict=False):
        assert b < a / 30 or b < 1e-12, steps
    assert steps[-1] < 1e-10
    np.testing.assert_allclose(ladder[-1][:8], DACOSTA_LEVELS[name, s], rtol=0, atol=1e-9)
    plain = axisym_spectrum(surf, s, 12, resolution=64).eigenvalues
    assert np.all(ladder[-1] < plain)


def test_dacosta_torus_block_identity():
    """On the torus H² − K = (κ_t − κ_φ)²/4 = R²/(4r²ρ²), which for R = 2, r = 1 is 1/ρ²:
    the da Costa block m = ±1 (s = 0) is the plain block m = 0, level by level."""
    surf = torus_profile(2.0, 1.0)
    dc = axisym_spectrum(surf, "0", 60, fields=Fields(ordering="dacosta"), m_max=1)
    plain = axisym_spectrum(surf, "0", 30, m_max=0)
    for m in (-1, 1):
        a = dc.blocks[Fraction(m)][0][:20]
        np.testing.assert_allclose(a, plain.blocks[Fraction(0)][0][:20], rtol=0, atol=1e-11)


def test_dacosta_equals_its_potential_written_out():
    """The spheroid's da Costa term written as a potential formula from the closed-form
    curvatures gives the same levels: an independent check of the symbolic curvatures and
    of the ħ²/2m units (ħ = 1.2, m = 0.8)."""
    hbar, mass, a, c = 1.2, 0.8, 1.0, 0.5
    d2 = f"({a}**2*cos(theta)**2 + {c}**2*sin(theta)**2)"
    km, kp = f"({a}*{c}/{d2}**1.5)", f"({c}/({a}*sqrt({d2})))"
    V = f"-{hbar**2 / (2 * mass)}*({km} - {kp})**2/4"
    surf = spheroid_profile(a, c)
    dc = axisym_spectrum(surf, "1/2", K, hbar=hbar, mass=mass,
                         fields=Fields(ordering="dacosta"))
    pot = axisym_spectrum(surf, "1/2", K, hbar=hbar, mass=mass, fields=Fields(potential=V))
    assert _rel(dc.eigenvalues, pot.eigenvalues) < EXACT_RTOL


# ---------------------------------------------------------------------------- potential
def test_harmonic_trap_approaches_flat_oscillator():
    """V = ½mω²(Rθ)² (geodesic distance from the pole) on spheres of growing radius tends to
    the flat ħω(n + 1), (n + 1)-fold; the curvature correction is O(ħ²/(mR²)). Measured
    max error × R² over the 15 lowest: 2.674, 2.542, 2.510, 2.503 at R = 4, 8, 16, 32
    (order log₂ of successive ratios 2.07, 2.02, 2.005). Asserted: error ≤ 3.2/R² (1.2×
    the measured constant) and the order within 0.1 of 2."""
    omega, errors = 1.0, []
    flat = np.repeat(np.arange(1, 6) * omega, np.arange(1, 6))            # 15 states
    for R in (4, 8, 16, 32):
        V = f"0.5*{omega}**2*({R}*theta)**2"
        res = axisym_spectrum(sphere_profile(R), "0", 15, fields=Fields(potential=V))
        errors.append(float(np.max(np.abs(res.eigenvalues - flat))))
        assert errors[-1] <= 3.2 / R**2
        mult = [g.multiplicity for g in group_multiplets(res.eigenvalues, rtol=0.05)]
        assert mult[:4] == [1, 2, 3, 4]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2) < 0.1), orders


def test_potential_in_z_and_units():
    """A potential in the embedding's z: V = mω²R²(1 − z/R) = ½mω²(Rθ)² + O(θ⁴) also tends
    to ħω(n + 1) (measured error × R² = 1.75 at R = 32); with ħ = 0.5, m = 2, ω = 1.5 the
    levels scale as ħω."""
    hbar, mass, omega, R = 0.5, 2.0, 1.5, 32.0
    V = f"{mass}*{omega}**2*{R}**2*(1 - z/{R})"
    res = axisym_spectrum(sphere_profile(R), "0", 6, hbar=hbar, mass=mass,
                          fields=Fields(potential=V))
    flat = hbar * omega * np.array([1, 2, 2, 3, 3, 3])
    # the correction scales as ħ²/(mR²): 1.75·0.25/2/R² ≈ 2e-4
    assert np.max(np.abs(res.eigenvalues - flat)) < 3e-4


def test_potential_and_xi_add():
    """Scalar terms add: a constant potential V₀ and ξR shift the sphere levels by
    V₀ + ħ²ξ·2/(2mR²)."""
    res = axisym_spectrum(sphere_profile(2.0), "1", K, fields=Fields(potential="0.7", xi=0.2))
    exact, _ = sphere_eigenvalues(Fraction(1), K, radius=2.0, xi=0.2)
    assert _rel(res.eigenvalues, exact + 0.7) < EXACT_RTOL


# ---------------------------------------------------------------------------- torus
def test_torus_zero_net_flux_field_and_net_flux_refused():
    """On the torus a field of zero net flux is axisymmetric (A_φ periodic): accepted, and
    spectrally convergent; a net flux would couple the blocks: refused, pointing to grid."""
    surf = torus_profile(2.0, 1.0)
    f = Fields(field="0.5*cos(theta)/(2 + cos(theta))")       # ∫B dA ∝ ∫cosθ dθ = 0
    a = axisym_spectrum(surf, "1/2", 20, fields=f, resolution=48, spin_structure="aa")
    b = axisym_spectrum(surf, "1/2", 20, fields=f, resolution=64, spin_structure="aa")
    np.testing.assert_allclose(a.eigenvalues, b.eigenvalues, rtol=0, atol=1e-11)
    plain = axisym_spectrum(surf, "1/2", 20, spin_structure="aa")
    assert np.max(np.abs(a.eigenvalues - plain.eigenvalues)) > 1e-3
    with pytest.raises(InputError, match="grid"):
        axisym_spectrum(surf, "0", 5, fields=Fields(flux=1))


# ---------------------------------------------------------------------------- trivial
def test_trivial_fields_are_bit_identical():
    surf = sphere_profile(1.0)
    plain = axisym_spectrum(surf, "1/2", K)
    for f in (Fields(), Fields(charge=3.0), Fields(flux=0.0), Fields(flux=2, charge=0.0)):
        res = axisym_spectrum(surf, "1/2", K, fields=f)
        assert np.array_equal(res.eigenvalues, plain.eigenvalues)
        assert np.array_equal(res.m, plain.m)
    assert plain.info == {"fields": Fields().to_dict(), "gauge": "north"}


def test_info_records_fields_and_gauge():
    f = Fields(flux=2, xi=0.1, potential="0.1*z")
    res = axisym_spectrum(sphere_profile(1.0), "1", 5, fields=f, gauge="south")
    assert res.info["fields"] == f.to_dict() and res.info["gauge"] == "south"
    assert res.info["flux_quanta"] == 2 and res.info["pole_charges"] == ["-3", "1"]


def test_exact_propagator_with_a_flux():
    """AxisymExact takes the fields: its block energies are Haldane's, and a packet is
    captured by the blocks |m| ≤ 20 (loss measured 8e-10, as without the field)."""
    from curvedspin.quantum.axisym_exact import AxisymExact

    def state(T, P):
        return np.exp(-((T - 1.0) ** 2 + (P - 2.0) ** 2) / 0.1) * np.exp(1j * P)

    ex = AxisymExact(sphere(1.0), "1/2", state, m_max=20, fields=Fields(flux=2))
    levels = np.sort(np.concatenate(list(ex.E.values())))
    exact, _ = haldane_sphere_eigenvalues(Fraction(1, 2), 2, 30)
    assert _rel(levels[:30], exact) < EXACT_RTOL
    assert ex.projection_loss < 1e-8


# ---------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("surf, fields, match", [
    (sphere_profile(1.0), Fields(flux=1.5), r"q∮B dA/ħ/2π = 1\.5, not an integer"),
    (sphere_profile(1.0), Fields(field="x**2 + y**2"), r"= 1\.3333.*not an integer"),
    (sphere_profile(1.0), Fields(field="0.5 + 0.1*x"), r"depends on phi.*--method grid"),
    (sphere_profile(1.0), Fields(potential="cos(phi)"), r"depends on phi.*--method grid"),
    (sphere_profile(1.0), Fields(potential="1/sin(theta)"), r"not finite on the surface"),
    (sphere_profile(1.0), Fields(potential="log(z)"), r"not finite on the surface"),
    (spheroid_profile(1.0, 0.5), Fields(potential="sqrt(z - 0.2)"), r"not finite"),
    (sphere_profile(1.0), Fields(potential="foo*theta"), r"unknown name 'foo'"),
])
def test_bad_fields_refused_with_one_line(surf, fields, match):
    with pytest.raises(InputError, match=match) as err:
        axisym_spectrum(surf, "1/2", 5, fields=fields)
    assert "\n" not in str(err.value)


def test_unknown_gauge_refused():
    with pytest.raises(InputError, match="unknown gauge"):
        axisym_spectrum(sphere_profile(1.0), "0", 5, fields=Fields(flux=1), gauge="east")


# ---------------------------------------------------------------------------- exact refs
def test_exact_reference_functions():
    """Haldane's l starts at |Q| with 2l + 1 states; Landau levels ħω_c(n + ½) with
    ω_c = 2πħ|N|/(m Lx Ly), |N|-fold; unquantised fluxes are refused."""
    levels = haldane_sphere_levels(Fraction(1, 2), -4, 3)
    assert [lev.l for lev in levels] == [Fraction(3, 2), Fraction(5, 2), Fraction(7, 2)]
    assert [lev.multiplicity for lev in levels] == [4, 6, 8]
    assert levels[0].energy == pytest.approx((1.5 * 2.5 - 2.25) / 2)
    E = landau_torus_eigenvalues(-3, 7, Lx=2.0, Ly=3.0, hbar=1.5, mass=0.5, charge=2.0)
    wc = 2 * math.pi * 1.5 * 3 / (0.5 * 2.0 * 3.0)
    np.testing.assert_allclose(E, 1.5 * wc * np.array([0.5] * 3 + [1.5] * 3 + [2.5]))
    assert [lev.multiplicity for lev in landau_torus_levels(4, 2)] == [4, 4]
    for bad in (lambda: haldane_sphere_levels(0, 0.5, 2),
                lambda: landau_torus_eigenvalues(0, 3)):
        with pytest.raises(InputError):
            bad()

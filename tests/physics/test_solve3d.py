"""Spectra of 3D spaces through the front door, solve_space: the acceptance of issue 20.

Tolerances. Spectral levels are exact to rounding: 1e-10 relative is the acceptance bound
(eigh of blocks of size ≤ 100 errs by ≲ 1e-14). The grid is second order with a measured
error ≤ c/N² of the lowest 30 levels, c ≤ 5 (tests/physics/test_grid3d.py); at the default
N = 48 that is ≤ 2.2e-3, inside the 5e-3 the issue asks for by a factor 2.3. Comparisons of two
second-order discretisations of one level are bounded by the sum of their errors, each ≤ 10/N²
(a factor 2 over the worst measured constant). Operators that are exactly equal (an integer
cell shift, a formula metric equal to a catalogue one) agree to 1e-10.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from curvedspin import InputError, s3_levels, solve_space, spectrum
from curvedspin.quantum.peter_weyl import berger_scalar_levels, peter_weyl_spectrum
from curvedspin.quantum.spectral3d import spectral_eigenpairs
from curvedspin.quantum.spin import quaternion_multiply, so3_generators

C_MAX = 10.0


def _rel(E: np.ndarray, exact: np.ndarray) -> np.ndarray:
    return np.abs(E - exact) / np.maximum(np.abs(exact), np.min(exact[exact > 1e-12]))


@pytest.mark.parametrize("radius", [1.0, 2.0])
@pytest.mark.parametrize("j", ["0", "1/2", "1", "3/2"])
def test_spectral_s3_against_the_closed_form(radius, j):
    res = solve_space("s3", params={"radius": radius}, spin=j, k=60, hbar=1.0, mass=0.5)
    exact = s3_levels(j, 60, radius=radius)
    assert np.max(np.abs(res.energies - exact)) <= 1e-10 * exact[-1]
    # multiplicities: the closed form's, except the top one that k may cut
    want = [m.multiplicity for m in spectrum("s3", spin=j, k=60).multiplets][:-1]
    counts = np.unique(np.round(exact, 9), return_counts=True)[1][:-1]
    assert want == list(counts)


@pytest.mark.parametrize("eps", [0.5, 0.8, 1.5])
def test_spectral_berger_scalar(eps):
    res = solve_space("berger", params={"eps": eps}, spin=0, k=60, mass=0.5)
    exact = berger_scalar_levels(60, eps=eps)
    assert np.max(np.abs(res.energies - exact)) <= 1e-10 * exact[-1]


@pytest.fixture(scope="module")
def default_grids():       # nine solves at the default resolution: ~15 s
    out = {}
    for space, params in (("s3", {}), ("berger", {"eps": 0.5}), ("s2xs1", {})):
        for j in ("0", "1/2", "1"):
            out[space, j] = solve_space(space, params=params, spin=j, method="grid", k=30)
    return out


@pytest.mark.parametrize("space", ["s3", "berger", "s2xs1"])
@pytest.mark.parametrize("j", ["0", "1/2", "1"])
def test_default_grid_resolution_is_within_5e_3(default_grids, space, j):
    res = default_grids[space, j]
    assert res.resolution == 48 and res.info["dimension"] == 3
    assert np.max(_rel(res.energies, res.exact)) <= 5e-3
    # the cell volumes add up to the volume of the space (quadrature, test_grid3d)
    volume = {"s3": 2 * math.pi**2, "berger": math.pi**2, "s2xs1": 8 * math.pi**2}[space]
    assert abs(res.info["volume"] - volume) <= 1e-9 * volume


@pytest.mark.parametrize("j", ["0", "1/2", "1"])
def test_s2xs1_matches_the_surface_code_for_each_spin_weight(default_grids, j):
    """The z-independent levels of S² × S¹ (Bloch number 0 along z) are the union over the
    weights m = −j … j of the sphere's levels at spin weight s = −m, computed by the
    surface grid: the same to the sum of the two O(h²) errors."""
    res = default_grids["s2xs1", j]
    flat = np.asarray(res.info["bloch"])[:, 1] == 0
    ours = res.energies[flat]
    jf = float(eval_fraction(j))
    surface = np.sort(np.concatenate([
        spectrum("sphere", spin=-m, method="grid", resolution=48, k=12).energies
        for m in np.arange(-jf, jf + 1)]))[:len(ours)]
    scale = max(float(np.min(surface[surface > 1e-9])), 1.0)
    assert np.max(np.abs(ours - surface)) <= 2 * C_MAX / 48**2 * max(scale, surface[-1])


def eval_fraction(text: str):
    from fractions import Fraction

    return Fraction(text)


def test_spin_structures_of_t3_follow_the_exact_levels():
    for ss in ("ppp", "pap", "aaa"):
        res = solve_space("t3", spin="1/2", method="grid", resolution=16, k=20,
                          spin_structure=ss)
        assert res.exact is not None
        assert np.max(_rel(res.energies, res.exact)) <= C_MAX / 16**2
    with pytest.raises(InputError, match="spin structure"):
        solve_space("s3", spin="1/2", spin_structure="pa")


@pytest.mark.slow
def test_conformal_translation_is_an_isometry():
    """φ(x + a) gives an isometric space: the same levels. A shift by whole cells maps the
    grid onto itself (identical spectrum); a shift by a fraction of a cell changes the
    discretisation only, within its O(h²) error (bounded by the Richardson difference of
    two resolutions, three times over)."""
    base = "0.3*cos(x)*cos(y) + 0.2*sin(z)"
    n = 8
    cell = 2 * math.pi / n

    def levels(phi: str, res: int) -> np.ndarray:
        return solve_space("conformal", params={"phi": phi}, spin="1/2", method="grid",
                           resolution=res, k=12).energies

    E = levels(base, n)
    shifted = levels(base.replace("x", f"(x + {3 * cell!r})"), n)
    assert np.max(np.abs(shifted - E)) <= 1e-10 * E[-1]
    frac = levels(base.replace("x", "(x + 0.37)"), n)
    E2 = levels(base, 2 * n)
    assert np.max(np.abs(frac - E)) <= 3 * np.max(np.abs(E - E2)) + 1e-12


def test_metric_formulas_equal_to_s3_give_s3():
    """A metric typed as formulas, equal to s3's in Hopf coordinates, on a box whose
    x-ends are axes (the circles collapse there): the discretisation is the s3 grid's."""
    params = {"gxx": "1", "gyy": "cos(x)**2", "gzz": "sin(x)**2", "gxy": "0",
              "gxz": "0", "gyz": "0", "xmax": "pi/2", "sides": "dpp"}
    res = solve_space("metric", params=params, spin="1/2", method="grid", resolution=16,
                      k=20)
    ref = solve_space("s3", spin="1/2", method="grid", resolution=16, k=20)
    assert np.max(np.abs(res.energies - ref.energies)) <= 1e-10 * ref.energies[-1]
    assert np.max(_rel(res.energies, ref.exact)) <= C_MAX / 16**2


def _left_derivative(f, q: np.ndarray, a: int, t: float) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives of f(q exp(t x_a)) at t = 0 (central differences)."""
    step = np.zeros(4)
    step[0], step[1 + a] = math.cos(t), math.sin(t)
    back = step * np.array([1, -1, -1, -1])
    fp, f0, fm = f(quaternion_multiply(q, step)), f(q), f(quaternion_multiply(q, back))
    return (fp - fm) / (2 * t), (fp - 2 * f0 + fm) / t**2


@pytest.mark.parametrize("eps", [1.0, 0.5])
def test_peter_weyl_eigenfunctions_solve_the_equation(eps):
    """The sampled spectral eigenfunctions satisfy −Σ_a D_a D_a ψ = λψ pointwise, D_a =
    c_a X_a + A_a with the constant connection A_a = −(i/2)Γ_abc Σ^bc of the left-invariant
    frame; X_a by central differences along q ↦ q exp(t x_a), t = 1e-3: error O(t²)·|ψ''''|
    ≲ 1e-5 relative for the levels here, bounded by 1e-4."""
    from curvedspin.quantum.peter_weyl import (
        connection_coefficients,
        frame_scales,
        peter_weyl_eigenfunctions,
    )

    j = "1"
    spec = peter_weyl_spectrum(j, 12, eps=eps, hbar=1.0, mass=0.5)
    c = frame_scales(1.0, eps)
    G = connection_coefficients(c)
    A = [-0.5j * np.einsum("bc,bcpq->pq", G[a], so3_generators(j)) for a in range(3)]
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)

    def f(points: np.ndarray) -> np.ndarray:
        return peter_weyl_eigenfunctions(spec, points).reshape(len(points), 3, -1)

    psi = f(q)
    lap = np.zeros_like(psi)
    for a in range(3):
        d1, d2 = _left_derivative(f, q, a, 1e-3)
        lap -= (c[a] ** 2 * d2 + 2 * c[a] * np.einsum("pq,nqk->npk", A[a], d1)
                + np.einsum("pq,qr,nrk->npk", A[a], A[a], psi))
    for n, lam in enumerate(spec.energies):
        assert np.max(np.abs(lap[..., n] - lam * psi[..., n])) <= 1e-4 * max(lam, 1) * \
            np.max(np.abs(psi[..., n]))


@pytest.mark.parametrize("space, values", [("s3", {"radius": 1.0}),
                                           ("berger", {"radius": 1.0, "eps": 0.5})])
def test_spectral_eigenvectors_are_eigenvectors_of_the_grid(space, values):
    """The sampled spectral eigenfunctions (chart frame) satisfy the grid's H on the same
    nodes: Rayleigh quotients within the grid's O(h²) error, ≤ C_MAX/12² relative at the
    12-cell sample grid (measured ≤ 1.6e-2)."""
    from fractions import Fraction

    from curvedspin.classical.spaces import make_space
    from curvedspin.quantum.bundle import assemble
    from curvedspin.quantum.discretisations.grid3d import chart_axes
    from curvedspin.quantum.discretisations.grid3d_bloch import grid3d_bundle
    from curvedspin.quantum.spectral3d import SAMPLE_SHAPE

    m = make_space(space, values)
    bundle = grid3d_bundle(m, chart_axes(m, SAMPLE_SHAPE[space]))
    for j in ("1/2", "1"):
        lev, vec, _, _ = spectral_eigenpairs(space, values, Fraction(j), 10, None)
        H, M = assemble(bundle, j, mass=0.5)
        rq = np.array([(v.conj() @ (H @ v)).real / (v.conj() @ (M @ v)).real
                       for v in vec.T])
        assert np.max(np.abs(rq - lev)) <= C_MAX / 12**2 * max(lev.max(), 1.0)


def test_spectral_eigenfunctions_are_normalised():
    """Σ mass·|ψ|² on the sample grid is 1 to the midpoint rule's accuracy: ≤ (h²/24)·max
    of the density's second derivative relative, ≲ 2e-3 on these grids (measured ≤ 1.1e-3)."""
    from fractions import Fraction

    for space, values in (("s3", {"radius": 1.0}), ("berger", {"radius": 1.0, "eps": 0.5}),
                          ("s2xs1", {"radius": 1.0, "length": 2 * math.pi}),
                          ("t3", {"Lx": 2 * math.pi, "Ly": 2 * math.pi, "Lz": 2 * math.pi})):
        j = Fraction(1, 2)
        _, vec, _, mass = spectral_eigenpairs(space, values, j, 10, None)
        norms = (np.repeat(mass, 2)[:, None] * np.abs(vec) ** 2).sum(axis=0)
        assert np.max(np.abs(norms - 1)) <= 5e-3, space


@pytest.mark.parametrize("bad, match", [
    ({"spin": "-1/2"}, "j ≥ 0"),
    ({"spin": "1/3"}, "half-integer"),
    ({"space": "berger", "params": {"eps": "-1"}}, "eps"),
    ({"space": "s3", "params": {"radius": "0"}}, "radius"),
    ({"space": "conformal", "params": {"phi": "0.1*x"}}, "periodic"),
    ({"space": "metric", "params": {"gxy": "2"}}, "positive definite"),
    ({"space": "s3", "method": "mesh"}, "method"),
    ({"space": "conformal", "method": "spectral"}, "spectral"),
    ({"space": "s3", "k": 0}, "k must"),
])
def test_bad_input_is_one_line(bad, match):
    kw = {"space": "s3", "spin": "1/2", "k": 4, **bad}
    with pytest.raises(InputError, match=match) as exc:
        solve_space(kw.pop("space"), **kw)
    assert "\n" not in str(exc.value)

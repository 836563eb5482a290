"""The 3D finite-volume grid (quantum/discretisations/grid3d.py, grid3d_bloch.py) against exact
spectra, its Bloch reduction against the full sparse problem, and its invariances.

Tolerances. The grid is second order: at N cells across η (Hopf coordinates) or θ, the
measured error of the lowest 30 levels is c/N² with c ≤ 5 (S² × S¹, j = 0, the worst case
here: 4.8e-3 at N = 32), so the bounds below are c_max/N² with c_max = 10 (a factor 2 above the
worst measured constant). Orders are fitted over N = 8, 16, 32; the acceptance band is
2 ± 0.2. Identities that hold exactly for the discrete operator (Bloch = full, gauge, s ↔ −s)
are checked at 1e-10 relative: rounding of dense eigensolves of size ≤ 3000 is ≲ 1e-13.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import sympy as sp

from curvedspin.classical.geometry import Manifold
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations.grid3d import Grid3dError, chart_axes, chart_grid
from curvedspin.quantum.discretisations.grid3d_bloch import (
    bloch_operator,
    bloch_spectrum,
    grid3d_bundle,
    invariant_axes,
)
from curvedspin.quantum.peter_weyl import peter_weyl_spectrum
from curvedspin.quantum.spin import quaternion_from_rotvec

K = 30
C_MAX = 10.0


def _berger(eps: float) -> Manifold:
    eta, x1, x2 = sp.symbols("eta xi1 xi2", real=True)
    e2 = sp.nsimplify(eps**2)
    c2, s2 = sp.cos(eta) ** 2, sp.sin(eta) ** 2
    g = sp.Matrix([[1, 0, 0], [0, c2 + (e2 - 1) * c2**2, (e2 - 1) * c2 * s2],
                   [0, (e2 - 1) * c2 * s2, s2 + (e2 - 1) * s2**2]])
    return Manifold([eta, x1, x2], metric=g, periodic=[False, True, True],
                    domain=[(0, np.pi / 2), (0, 2 * np.pi), (0, 2 * np.pi)])


def _s2xs1() -> Manifold:
    th, ph, z = sp.symbols("theta phi z", real=True)
    return Manifold([th, ph, z], metric=sp.diag(1, sp.sin(th) ** 2, 1),
                    periodic=[False, True, True],
                    domain=[(0, np.pi), (0, 2 * np.pi), (0, 2 * np.pi)])


@pytest.fixture(scope="module")
def spaces() -> dict[str, Manifold]:
    return {"s3": _berger(1.0), "berger": _berger(0.5), "s2xs1": _s2xs1()}


def _shape(name: str, n: int) -> tuple[int, int, int]:
    return (n, 4 * n, 4 * n) if name != "s2xs1" else (n, 2 * n, 2 * n)


def _exact(name: str, j: str) -> np.ndarray:
    """∇*∇ levels (the grid's L): Peter–Weyl on S³/Berger, separation on S² × S¹."""
    if name in ("s3", "berger"):
        eps = 1.0 if name == "s3" else 0.5
        return peter_weyl_spectrum(j, K, eps=eps, hbar=1.0, mass=0.5).energies[:K]
    jj = float(sp.Rational(j))
    levels = []
    for m in np.arange(-jj, jj + 1):
        for l in np.arange(abs(m), abs(m) + 8):
            for n in range(-5, 6):
                levels += [l * (l + 1) - m * m + n * n] * int(2 * l + 1)
    return np.sort(levels)[:K]


def _grid_levels(m: Manifold, shape: tuple[int, int, int], j: str) -> np.ndarray:
    axes = chart_axes(m, shape)
    op = bloch_operator(m, axes, invariant_axes(m, axes), j)
    return bloch_spectrum(op, K).eigenvalues


def _relative(E: np.ndarray, exact: np.ndarray) -> np.ndarray:
    return np.abs(E - exact) / np.maximum(np.abs(exact), np.min(exact[exact > 1e-9]))


@pytest.mark.parametrize("name", ["s3", "berger", "s2xs1"])
@pytest.mark.parametrize("j", ["0", "1/2", "1"])
def test_second_order_convergence(spaces, name, j):
    exact = _exact(name, j)
    errs = [np.max(_relative(_grid_levels(spaces[name], _shape(name, n), j), exact))
            for n in (8, 16, 32)]
    order = -np.polyfit(np.log([8, 16, 32]), np.log(errs), 1)[0]
    assert 1.8 <= order <= 2.2, (errs, order)
    assert errs[-1] <= C_MAX / 32**2


def test_bloch_blocks_equal_the_full_sparse_problem(spaces):
    """The Bloch reduction is exact: the same discrete spectrum as the whole grid, with the
    cross terms of the non-orthogonal Berger chart and the antiperiodic lifts of j = ½."""
    m = spaces["berger"]
    axes = chart_axes(m, (4, 7, 9))
    for j in ("1/2", "1"):
        H, M = assemble(grid3d_bundle(m, axes), j, mass=0.5)
        full = sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)[:K]
        red = bloch_spectrum(bloch_operator(m, axes, (1, 2), j), K).eigenvalues
        assert np.max(np.abs(red - full)) <= 1e-10 * full[-1]


def test_random_gauge_hermitian_positive(spaces):
    """A random SU(2) rotation of every node's frame leaves the spectrum unchanged; H is
    Hermitian and positive semi-definite by construction (module docstring of grid3d)."""
    m = spaces["berger"]
    bundle = grid3d_bundle(m, chart_axes(m, (4, 7, 7)))
    rng = np.random.default_rng(7)
    g = quaternion_from_rotvec(rng.normal(size=(bundle.n_nodes, 3)) * 2.0)
    for j in ("1/2", "1", "3/2"):
        H, M = assemble(bundle, j)
        assert abs(H - H.conj().T).max() == 0.0
        w0 = sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)
        H2, M2 = assemble(bundle.regauge(g), j)
        w1 = sla.eigh(H2.toarray(), M2.toarray(), eigvals_only=True)
        assert np.max(np.abs(w1 - w0)) <= 1e-10 * w0[-1]
        assert w0[0] >= -1e-12 * w0[-1]


def test_axis_windings_fix_the_spin_structure(spaces):
    """The coordinate frame winds once round each axis: the wrap links of the collapsing
    circles carry the lift −1 (spinors antiperiodic in φ on S², in ξ1 and ξ2 on S³);
    the z circle of S² × S¹ does not collapse and keeps its 'p'."""
    assert [ax.sign for ax in chart_axes(spaces["s3"], (4, 8, 8))] == [1, -1, -1]
    assert [ax.sign for ax in chart_axes(spaces["s2xs1"], (4, 8, 8))] == [1, -1, 1]
    assert [ax.sign for ax in chart_axes(spaces["s2xs1"], (4, 8, 8), "pa")] == [1, -1, -1]
    with pytest.raises(Grid3dError, match="unique"):
        chart_axes(spaces["s3"], (4, 8, 8), "ap")


def test_volumes(spaces):
    """Σ cell volumes = the exact volume. Composite 3-point Gauss errs by at most
    (b − a) h⁶ max|f⁽⁶⁾| / 2,016,000: for √g = ½ sin 2η at h = π/32 that is 2e-11 of ∫√g dη = ½,
    so 1e-9 relative holds with a factor 20 to spare."""
    for name, exact in (("s3", 2 * np.pi**2), ("berger", np.pi**2),
                        ("s2xs1", 8 * np.pi**2)):
        n = 16 if name != "s2xs1" else 32
        g = chart_grid(spaces[name], chart_axes(spaces[name], (n, 4, 4)))
        assert abs(g.mass.sum() - exact) <= 1e-9 * exact


def test_translation_invariance_detected(spaces):
    m = spaces["berger"]
    assert invariant_axes(m, chart_axes(m, (4, 8, 8))) == (1, 2)
    x, y, z = sp.symbols("x y z", real=True)
    conf = Manifold([x, y, z], metric=sp.exp(sp.Rational(2, 5) * sp.cos(x)) * sp.eye(3),
                    periodic=[True] * 3, domain=[(0, 2 * np.pi)] * 3)
    assert invariant_axes(conf, chart_axes(conf, (6, 6, 6))) == (1, 2)


def test_too_oblique_chart_is_refused():
    """A metric whose inverse has Σ_j |ρ_1j| = 1.2 > 1 cannot be certified positive on this
    grid and is refused rather than solved (positive definite all the same: the inverse
    metric's eigenvalues are 1 and 1 ± 0.6√2)."""
    x, y, z = sp.symbols("x y z", real=True)
    r = sp.Rational(3, 5)
    g = sp.Matrix([[1, r, r], [r, 1, 0], [r, 0, 1]]).inv()
    m = Manifold([x, y, z], metric=g, periodic=[True] * 3, domain=[(0, 2 * np.pi)] * 3)
    with pytest.raises(Grid3dError, match="orthogonal"):
        chart_grid(m, chart_axes(m, (4, 4, 4)))

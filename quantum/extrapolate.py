"""Higher-order spectra: Richardson extrapolation of multiplet means over a refinement ladder.

The grid and mesh discretisations are second order on smooth surfaces; under uniform
refinement the error of a level has an asymptotic expansion in even powers of the spacing h,

    E(h) = E + c₂h² + c₄h⁴ + c₆h⁶ + …,

(measured: the once-extrapolated icosphere levels converge at order 4.0, so there is no h³
term), and Richardson's tableau removes one power per column,

    R_j(i) = R_{j−1}(i) + (R_{j−1}(i) − R_{j−1}(i−1)) / ((h_{i−j}/h_i)² − 1),

R_0 the raw levels; the top of the tableau is the estimate and |R_top − R_{top−1}(finest)|
its (conservative) error estimate. h = dof^{-1/2} (icosphere levels: ratio 2 to 1e-4).

What is extrapolated are *multiplet means*. A (2l+1)-fold level of the smooth surface is split
by the mesh (the icosahedral group keeps at most 5-fold degeneracies) and its individual
members cross and reorder with h, so they have no smooth expansion; but the mean of a
cluster is the trace of Ĥ compressed to its invariant subspace over its dimension, which is
smooth in h as long as the cluster stays separated from its neighbours. The clusters are
matched across levels by sorted position: on the sphere by the exact degeneracies 2l+1,
elsewhere by grouping the finest level (:func:`curvedspin.quantum.spectrum.group_multiplets`); each
level is checked to keep the same clusters apart (the gap at every cluster boundary exceeds
the splitting on either side), else the ladder is refused as too coarse.

Measured on the unit sphere, mesh, s = 1 (levels 5, 6, 7 = 10,242 … 163,842 vertices): see
README "Higher-order spectra" and tests/physics/test_extrapolate.py.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError

from .exact import sphere_levels
from .spectrum import group_multiplets
from .spin import parse_spin

__all__ = ["RichardsonResult", "richardson_spectrum", "richardson_tableau", "ladder",
           "least_squares_order", "ExtrapolationError"]


class ExtrapolationError(InputError):
    """A refinement ladder that cannot be extrapolated (one-line reason)."""


@dataclass
class RichardsonResult:
    """Multiplet means on each rung of a ladder and their Richardson extrapolation.

    ``raw[i, j]`` is the mean of multiplet j on rung i (resolution ``levels[i]``, ``dof[i]``
    unknowns); ``tableau[c]`` has shape (len(levels) − c, n): column c of the tableau
    (order 2c + 2 when the expansion holds). ``energies`` is the top of the tableau with
    ``error_estimate``; ``raw_error_estimate[i]`` = |raw[i] − energies|. ``observed_order``
    comes from the raw differences of the three finest rungs (no exact values needed).
    ``exact``/``l`` are the sphere's exact levels (else None).
    """

    surface: str
    params: dict
    spin: Fraction
    method: str
    levels: tuple[int, ...]
    dof: np.ndarray
    h: np.ndarray
    multiplicity: np.ndarray
    raw: np.ndarray
    tableau: list[np.ndarray]
    energies: np.ndarray
    error_estimate: np.ndarray
    raw_error_estimate: np.ndarray
    observed_order: np.ndarray
    exact: np.ndarray | None = None
    l: np.ndarray | None = None
    timings: dict[str, float] = field(default_factory=dict)
    finest: object | None = None   # the SpectrumResult of the finest rung

    @property
    def relative_error(self) -> np.ndarray | None:
        """|energies − exact| / exact of the extrapolated multiplets (sphere only)."""
        return None if self.exact is None else _rel(self.energies, self.exact)

    @property
    def raw_relative_error(self) -> np.ndarray | None:
        """(rungs × multiplets) relative errors of the raw multiplet means."""
        return None if self.exact is None else _rel(self.raw, self.exact)

    def column_relative_error(self, c: int) -> np.ndarray | None:
        """Relative errors of tableau column c (c = 1: once extrapolated, order 4)."""
        return None if self.exact is None else _rel(self.tableau[c], self.exact)

    def summary(self) -> dict:
        """JSON-ready: the ``extrapolation`` object of ``curvedspin eigs --extrapolate``."""
        def lst(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()
        return {
            "levels": list(self.levels), "dof": [int(d) for d in self.dof],
            "multiplicities": [int(m) for m in self.multiplicity],
            "energies": lst(self.energies), "error_estimate": lst(self.error_estimate),
            "raw": lst(self.raw), "raw_error_estimate": lst(self.raw_error_estimate),
            "observed_order": lst(np.where(np.isfinite(self.observed_order),
                                           self.observed_order, np.nan)),
            "exact": lst(self.exact), "l": lst(self.l),
            "relative_error": lst(self.relative_error),
            "raw_relative_error": lst(self.raw_relative_error),
        }


def _rel(E: np.ndarray, exact: np.ndarray) -> np.ndarray:
    # an exact zero mode (s = 0, l = 0) gets its absolute error in units of the first
    # nonzero level, as SpectrumResult.relative_error does
    scale = np.min(exact[exact > 0]) if np.any(exact > 0) else 1.0
    return np.abs(E - exact) / np.maximum(np.abs(exact), scale)


def richardson_tableau(values: np.ndarray, h: np.ndarray) -> list[np.ndarray]:
    """Richardson's tableau of ``values`` (rungs × quantities, or rungs) at spacings ``h``
    (coarse to fine): Neville's polynomial extrapolation to h = 0 in the variable h², so
    column c is exact for E(h) = E + c₂h² + … + c_{2c}h^{2c}, whatever the rung ratios."""
    values = np.asarray(values, dtype=float)
    x = np.asarray(h, dtype=float) ** 2
    cols = [values]
    for c in range(1, len(x)):
        prev = cols[-1]
        ratio = x[:-c] / x[c:]
        if values.ndim == 2:
            ratio = ratio[:, None]
        cols.append(prev[1:] + (prev[1:] - prev[:-1]) / (ratio - 1.0))
    return cols


def least_squares_order(errors: np.ndarray, h: np.ndarray) -> float:
    """The slope of log|error| against log h (the measured order of convergence)."""
    errors = np.abs(np.asarray(errors, dtype=float))
    return float(np.polyfit(np.log(np.asarray(h, dtype=float)), np.log(errors), 1)[0])


def ladder(method: str, finest: int, rungs: int = 3, *, icosphere: bool = True
           ) -> tuple[int, ...]:
    """Resolutions of a ladder halving h: icosphere levels finest−rungs+1 … finest (each
    level halves the edges), else cells across halved: finest/2^(rungs−1) … finest."""
    if rungs < 2:
        raise ExtrapolationError(f"an extrapolation needs at least 2 rungs, got {rungs}")
    if method == "mesh" and icosphere:
        levels = tuple(range(finest - rungs + 1, finest + 1))
        if levels[0] < 1:
            raise ExtrapolationError(f"icosphere level {finest} is too coarse for {rungs} "
                                     f"rungs (the coarsest would be level {levels[0]})")
        return levels
    step = 2 ** (rungs - 1)
    if finest % step or finest // step < 2:
        raise ExtrapolationError(f"resolution {finest} must be a multiple of {step} (and "
                                 f"at least {2 * step}) for a {rungs}-rung halving ladder")
    return tuple(finest // 2 ** (rungs - 1 - i) for i in range(rungs))


def _sphere_k(s: Fraction, lmax: float) -> int:
    levels = sphere_levels(s, max(1, int(lmax - abs(s)) + 1))
    return sum(lev.multiplicity for lev in levels)


def richardson_spectrum(surface: str = "sphere", params: Mapping[str, str | float] | None = None,
                        spin: str | float | Fraction = 1, method: str = "mesh",
                        levels: Sequence[int] = (5, 6, 7), k: int | None = None, *,
                        hbar: float = 1.0, mass: float = 1.0,
                        spin_structure: str | None = None, group_rtol: float | None = None,
                        on_level: Callable[[int], None] | None = None) -> RichardsonResult:
    """Extrapolated multiplet energies of Ĥ = (ħ²/2m) D*D from a refinement ladder.

    ``levels`` are resolutions of ``method`` ("mesh" or "grid"), coarse to fine, each
    halving h (see :func:`ladder`); ``surface`` may be a 3D space of
    :data:`curvedspin.classical.spaces.SPACES` (grid, h ∝ dof^{-1/3}). ``k`` eigenpairs
    are computed per rung (default: on the sphere every level with l ≤ max(6, |s|), else
    20); only complete multiplets are kept.
    ``on_level(i)`` is called after each rung (progress bars).
    """
    from curvedspin.classical.spaces import SPACES

    from .solve import GROUP_RTOL, solve_spectrum

    s = parse_spin(spin)
    three_d = surface in SPACES
    if three_d:
        from .solve3d import GROUP_RTOL_3D, solve_space

        def solve_spectrum(name, **kw):    # noqa: F811 — the 3D space's solver, same call
            kw.pop("method")
            return solve_space(name, method="grid", **kw)

        GROUP_RTOL = GROUP_RTOL_3D         # noqa: N806
    if method not in ("mesh", "grid"):
        raise ExtrapolationError(f"extrapolate needs method mesh or grid, not {method}",
                                 params=("extrapolate",))
    levels = tuple(int(x) for x in levels)
    if len(levels) < 2 or any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
        raise ExtrapolationError(f"levels must be at least two increasing resolutions, "
                                 f"got {list(levels)}")
    is_sphere = surface == "sphere"
    if k is None:
        k = _sphere_k(s, max(6.0, float(abs(s)))) if is_sphere else 20
    t0 = time.perf_counter()
    results = []
    for i, res in enumerate(levels):
        r = solve_spectrum(surface, params=params, spin=s, method=method, resolution=res,
                           k=k, hbar=hbar, mass=mass, spin_structure=spin_structure)
        if i < len(levels) - 1:
            r.eigenvectors = None      # only the finest rung's vectors are kept
            r.bundle = None
        results.append(r)
        if on_level is not None:
            on_level(i)
    finest = results[-1]
    # the clusters: exact degeneracies on the sphere, else the finest rung's grouping
    if finest.exact_l is not None:
        mult = [2 * lev.l + 1 for lev in sphere_levels(s, k)]
        mult = [int(m) for m in mult]
    elif finest.exact is not None:     # exact levels without l (the flat torus)
        mult = [g.multiplicity for g in group_multiplets(finest.exact, 1e-9)][:-1]
    else:
        rtol = GROUP_RTOL[method] if group_rtol is None else group_rtol
        mult = [g.multiplicity for g in group_multiplets(finest.eigenvalues, rtol)]
        mult = mult[:-1]           # the top group may continue past the k-th eigenvalue
    bounds = np.cumsum([0, *mult])
    keep = int(np.searchsorted(bounds, k, side="right")) - 1   # complete clusters within k
    if keep < 1:
        raise ExtrapolationError(f"k = {k} does not hold one complete multiplet")
    bounds = bounds[:keep + 1]
    mult = np.asarray(mult[:keep])
    raw = np.empty((len(levels), keep))
    for i, r in enumerate(results):
        E = r.eigenvalues
        for j in range(keep):
            raw[i, j] = E[bounds[j]:bounds[j + 1]].mean()
        _check_separated(E, bounds, levels[i])
    dof = np.array([r.dof for r in results])
    # h ∝ dof^{-1/dimension} (3D: cells per axis ∝ resolution, integer ratios)
    h = dof.astype(float) ** (-1.0 / (3 if three_d else 2))
    tab = richardson_tableau(raw, h)
    best = tab[-1][-1]
    est = np.abs(best - tab[-2][-1])
    observed = np.full(keep, np.nan)
    if len(levels) >= 3:
        d1, d2 = raw[-2] - raw[-3], raw[-1] - raw[-2]
        with np.errstate(divide="ignore", invalid="ignore"):
            observed = np.log(np.abs(d1 / d2)) / np.log(h[-2] / h[-1])
    exact = lvals = None
    if finest.exact is not None:
        exact = finest.exact[bounds[:-1]]
        lvals = None if finest.exact_l is None else finest.exact_l[bounds[:-1]]
    return RichardsonResult(
        surface=finest.surface, params=finest.params, spin=s, method=method, levels=levels,
        dof=dof, h=h, multiplicity=mult, raw=raw, tableau=tab, energies=best,
        error_estimate=est, raw_error_estimate=np.abs(raw - best), observed_order=observed,
        exact=exact, l=lvals, timings={"total_s": time.perf_counter() - t0,
                                       **{f"solve_{lv}_s": r.timings.get("solve_s", math.nan)
                                          for lv, r in zip(levels, results, strict=True)}},
        finest=finest)


def _check_separated(E: np.ndarray, bounds: np.ndarray, level: int) -> None:
    """Refuse a rung on which neighbouring clusters are not apart (the gap at a boundary
    must exceed the splitting inside both neighbours), since sorted-position matching
    would then mix members of different levels."""
    for j in range(1, len(bounds) - 1):
        b = bounds[j]
        gap = E[b] - E[b - 1]
        left = E[b - 1] - E[bounds[j - 1]]
        right = E[bounds[j + 1] - 1] - E[b]
        if gap <= max(left, right):
            raise ExtrapolationError(
                f"resolution {level} is too coarse to extrapolate: multiplets {j - 1} and {j} "
                f"(eigenvalues {bounds[j - 1]}–{bounds[j + 1] - 1}) overlap; refine the "
                "coarsest rung or lower k")

"""Exact spin-j spectra on the three-dimensional spaces of :mod:`curvedspin.classical.spaces`.

Every function returns the lowest ``count`` eigenvalues λ of the Bochner Laplacian ∇*∇ =
D*D (D_a = E_a − (i/2)Γ_abc Σ^bc, :mod:`curvedspin.quantum.peter_weyl`) with multiplicity:
a sorted array with one entry per state, ``len == count``. The energies are E = ħ²λ/(2m),
half of them for ħ = m = 1 (:func:`exact_energies`; :func:`exact_levels` gives λ).

**S² × S¹** (radius R, length L; coordinates θ, φ, z). The frame e_1 = ∂_θ/R,
e_2 = ∂_φ/(R sinθ), e_3 = ∂_z has one connection form, ω_12 = −cosθ dφ, so the J_3 = m
component of ψ (m = −j … j) is a spin-weighted field on S² (weight −m; ±m have the same
spectrum, :mod:`curvedspin.quantum.exact`) times a function of z:

    λ = (l(l+1) − m²)/R² + (2π(n + δ)/L)²,   l = |m|, |m| + 1, …,   n ∈ ℤ,

(2l+1)-fold for each (m, l, n). Half-integer j has half-integer m and l and needs nothing
more on S² (its spin structure is unique: the φ letter is 'p'); δ = ½ when j is
half-integer and the z letter (the second) of the spin structure is 'a', else δ = 0.

**T³** (lengths L_i; coordinates x, y, z): ω = 0 in the coordinate frame, so

    λ = Σ_i (2π(n_i + δ_i)/L_i)²,   n_i ∈ ℤ,   2j+1 states each (the components),

δ_i = ½ when j is half-integer and letter i is 'a'. For integer j the frame rotation's
representation is single-valued, so the spin structure changes nothing (as on surfaces,
:func:`curvedspin.quantum.exact.flat_torus_eigenvalues`).

**S³, Berger**: the Peter–Weyl blocks (:func:`~curvedspin.quantum.peter_weyl.s3_levels`,
:func:`~curvedspin.quantum.peter_weyl.peter_weyl_spectrum`, any j and ε).

Completeness of the enumerations: every term is ≥ 0, so a state with λ ≤ T has
l(l+1) ≤ TR² + m² and |n + δ| ≤ L√T/(2π) on each circle; a box of quantum numbers one
beyond those bounds holds every state with λ ≤ T. T starts at the smallest gap scale,
min(1/R², (2π/L)²), and is quadrupled until at least ``count`` states of the box lie at or
below T; then the ``count`` lowest of those are the ``count`` lowest of all (every state
outside the box has λ > T).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.spaces import resolve_space_params, resolve_spin_structure

from .peter_weyl import peter_weyl_spectrum, s3_levels
from .spin import parse_spin

__all__ = ["s2xs1_levels", "t3_levels", "exact_levels", "exact_energies", "EXACT_SPACES"]

EXACT_SPACES = ("s3", "berger", "s2xs1", "t3")   # the spaces with an exact reference
_TWO_PI = 2 * math.pi


def _spin(j: Fraction | float | str) -> Fraction:
    j = parse_spin(j)
    if j < 0:
        raise InputError(f"the spin j must be ≥ 0, got {j}")
    return j


def _count(count: int) -> int:
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(f"count must be a positive integer, got {count}")
    return int(count)


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive finite number, got {value}")
    return float(value)


def _shift(j: Fraction, letter: str) -> float:
    """δ of one loop: ½ for antiperiodic spinors (half-integer j and letter 'a')."""
    return 0.5 if j.denominator == 2 and letter == "a" else 0.0


def _circle(length: float, shift: float, T: float) -> np.ndarray:
    """(2π(n + δ)/L)² for every n with |n + δ| ≤ L√T/(2π), and one beyond each end."""
    nmax = math.ceil(length * math.sqrt(T) / _TWO_PI) + 1
    n = np.arange(-nmax - 1, nmax + 2) + shift
    return (_TWO_PI * n / length) ** 2


def _lowest(box: Callable[[float], np.ndarray], count: int, T: float) -> np.ndarray:
    """The ``count`` lowest of ``box(T)`` (every state with λ ≤ T, and more), T grown until
    at least ``count`` lie at or below it (module doc)."""
    while True:
        vals = box(T)
        vals = vals[vals <= T]
        if len(vals) >= count:
            return np.sort(vals)[:count]
        T *= 4


def s2xs1_levels(radius: float = 1.0, length: float = _TWO_PI,
                 j: Fraction | float | str = 0, spin_structure: str = "pp",
                 count: int = 20) -> np.ndarray:
    """The ``count`` lowest eigenvalues of ∇*∇ for spin j on S² × S¹, with multiplicity.

    Parameters
    ----------
    radius, length
        R of the sphere and L of the circle.
    j
        The spin (0, 1/2, 1, …).
    spin_structure
        ``"pp"`` or ``"pa"``: the letter of z (the second) is 'p' or 'a'; φ has only 'p'.
    count
        How many states.

    Returns
    -------
    numpy.ndarray
        Ascending, one entry per state (module doc: (l(l+1) − m²)/R² + (2π(n+δ)/L)²).
    """
    R, L = _positive("radius", radius), _positive("length", length)
    j, count = _spin(j), _count(count)
    delta = _shift(j, resolve_spin_structure("s2xs1", spin_structure)[1])
    weights = [j - k for k in range(int(2 * j) + 1)]

    def box(T: float) -> np.ndarray:
        kz = _circle(L, delta, T)
        parts = []
        for m in weights:
            # l(l+1) ≤ TR² + m², and one more
            lmax = (math.sqrt(4 * (T * R**2 + float(m) ** 2) + 1) - 1) / 2
            l = float(abs(m)) + np.arange(max(math.floor(lmax - abs(m)), 0) + 2)
            s2 = np.repeat((l * (l + 1) - float(m) ** 2) / R**2, (2 * l + 1).astype(int))
            parts.append(np.add.outer(s2, kz).ravel())
        return np.concatenate(parts)

    return _lowest(box, count, min(1.0 / R**2, (_TWO_PI / L) ** 2))


def t3_levels(lengths: Sequence[float] = (_TWO_PI,) * 3, j: Fraction | float | str = 0,
              spin_structure: str = "ppp", count: int = 20) -> np.ndarray:
    """The ``count`` lowest eigenvalues of ∇*∇ for spin j on the flat torus T³.

    Parameters
    ----------
    lengths
        (Lx, Ly, Lz).
    j
        The spin; each plane wave is (2j+1)-fold.
    spin_structure
        Three letters p/a (x, y, z loops); they matter for half-integer j only.
    count
        How many states.

    Returns
    -------
    numpy.ndarray
        Ascending, one entry per state: Σ_i (2π(n_i + δ_i)/L_i)².
    """
    if len(lengths) != 3:
        raise InputError(f"t3_levels needs three lengths, got {len(lengths)}")
    Ls = [_positive(name, v) for name, v in zip(("Lx", "Ly", "Lz"), lengths, strict=True)]
    j, count = _spin(j), _count(count)
    letters = resolve_spin_structure("t3", spin_structure)
    shifts = [_shift(j, c) for c in letters]

    def box(T: float) -> np.ndarray:
        kx, ky, kz = (_circle(L, d, T) for L, d in zip(Ls, shifts, strict=True))
        vals = (kx[:, None, None] + ky[None, :, None] + kz[None, None, :]).ravel()
        return np.repeat(vals, int(2 * j) + 1)

    return _lowest(box, count, (_TWO_PI / max(Ls)) ** 2)


def exact_levels(name: str, params: Mapping[str, str | float] | None = None,
                 j: Fraction | float | str = 0, spin_structure: str | None = None,
                 count: int = 20) -> np.ndarray | None:
    """The ``count`` lowest eigenvalues λ of ∇*∇ (with multiplicity) of spin j on catalogue
    space ``name``, or None where there is no exact reference (``conformal``, ``metric``).

    ``params`` are resolved (:func:`~curvedspin.classical.spaces.resolve_space_params`:
    names and numbers checked, formulas not parsed) and ``spin_structure`` checked
    (:func:`~curvedspin.classical.spaces.resolve_spin_structure`; None: all 'p').
    s3: :func:`~curvedspin.quantum.peter_weyl.s3_levels`; berger: the Peter–Weyl blocks
    (2 × :func:`~curvedspin.quantum.peter_weyl.peter_weyl_spectrum`'s ħ = m = 1 energies,
    exact in floating point); s2xs1, t3: :func:`s2xs1_levels`, :func:`t3_levels`.
    """
    values = resolve_space_params(name, params)
    letters = resolve_spin_structure(name, spin_structure, params)
    j, count = _spin(j), _count(count)
    if name == "s3":
        return s3_levels(j, count, radius=_positive("radius", float(values["radius"])))
    if name == "berger":
        r = peter_weyl_spectrum(j, count, radius=float(values["radius"]),
                                eps=float(values["eps"]))
        return 2 * r.energies
    if name == "s2xs1":
        return s2xs1_levels(float(values["radius"]), float(values["length"]), j, letters,
                            count)
    if name == "t3":
        return t3_levels([float(values[k]) for k in ("Lx", "Ly", "Lz")], j, letters, count)
    return None


def exact_energies(name: str, params: Mapping[str, str | float] | None = None,
                   j: Fraction | float | str = 0, spin_structure: str | None = None,
                   count: int = 20, *, hbar: float = 1.0, mass: float = 1.0
                   ) -> np.ndarray | None:
    """The exact energies E = ħ²λ/(2m) of :func:`exact_levels` (None where it has none)."""
    _positive("hbar", hbar)
    _positive("mass", mass)
    lam = exact_levels(name, params, j, spin_structure, count)
    return None if lam is None else hbar**2 * lam / (2 * mass)

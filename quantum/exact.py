"""Exact reference spectra.

The sphere of radius R, spin weight s: the spin-weighted spherical harmonics _sY_lm are the
eigenfunctions of the Bochner Laplacian D*D with eigenvalue (l(l+1) − s²)/R², so

    E_l = ħ² (l(l+1) − s²) / (2 m R²),   l = |s|, |s|+1, …,   multiplicity 2l + 1.

The spectrum is symmetric under s → −s; the ground level l = |s| has E = ħ²|s|/(2mR²) (the
lowest Landau level of a charge s in the field B = K = 1/R²).

The flat torus [0, Lx) × [0, Ly) (a ``graph`` surface with h = 0): ω = 0 in the coordinate
frame, so D = d and the eigenfunctions are plane waves e^{i(k_x x + k_y y)} with

    E = ħ² (k_x² + k_y²) / (2m),   k_x = 2π(n_x + a_x/2)/Lx,   k_y = 2π(n_y + a_y/2)/Ly,

n ∈ ℤ, where a = 1 for a loop on which the spinors are antiperiodic (half-integer s and the
letter 'a' of the spin structure, in the coordinate frame) and 0 otherwise: for integer s the
spin structure is irrelevant and the spectrum is that of s = 0.

**Orderings and fields** (:mod:`curvedspin.quantum.fields`). The ξR term adds the constant
ħ²ξ·2K/(2m) = ħ²ξ·2/(2mR²) on the sphere (``xi``); s = ½, ξ = ¼ gives the square of the
Dirac operator (Lichnerowicz), (l + ½)² = (n + 1)², each 2(n + 1)-fold. The da Costa term
−(ħ²/2m)(H² − K) vanishes on the sphere. With a uniform flux N (q∮B dA/ħ = 2πN, an integer
by Dirac's condition) the sphere is Haldane's: the spin's and the charge's monopoles add,
Q = s + N/2, and

    E_l = ħ² (l(l+1) − Q²) / (2 m R²),   l = |Q|, |Q|+1, …,   multiplicity 2l + 1.

On the flat torus Lx × Ly with N flux quanta, B = 2πħN/(q Lx Ly) and the levels are the
Landau levels ħω_c(n + ½), ω_c = |qB|/m = 2πħ|N|/(m Lx Ly), each |N|-fold, whatever the spin
and spin structure (ω = 0; a twist of the boundary conditions only moves the magnetic
translations).

Surfaces with boundary (the flat annulus of a cone, the hemisphere, the whole capped cone by
shooting) have their references in :mod:`curvedspin.quantum.exact_boundary`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError

__all__ = ["Level", "sphere_levels", "sphere_eigenvalues", "flat_torus_eigenvalues",
           "haldane_sphere_levels", "haldane_sphere_eigenvalues", "landau_torus_levels",
           "landau_torus_eigenvalues"]


@dataclass(frozen=True)
class Level:
    """One exact level: energy, angular number l, degeneracy."""

    energy: float
    l: Fraction
    multiplicity: int


def sphere_levels(spin: Fraction | float, count: int, *, radius: float = 1.0,
                  hbar: float = 1.0, mass: float = 1.0, xi: float = 0.0) -> list[Level]:
    """The lowest ``count`` distinct levels on the sphere of radius R (see module doc),
    shifted by ħ²ξ·2/(2mR²) for the ξR ordering."""
    s = Fraction(spin)
    shift = hbar**2 * xi * 2 / (2 * mass * radius**2) if xi else 0.0
    levels = []
    for n in range(count):
        l = abs(s) + n
        E = hbar**2 * float(l * (l + 1) - s * s) / (2 * mass * radius**2)
        levels.append(Level(E + shift if xi else E, l, int(2 * l + 1)))
    return levels


def _expand(levels: list[Level], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The lowest k eigenvalues of ``levels`` counted with multiplicity, and their l."""
    E = np.repeat([lev.energy for lev in levels], [lev.multiplicity for lev in levels])
    ls = np.repeat([float(lev.l) for lev in levels], [lev.multiplicity for lev in levels])
    return E[:k], ls[:k]


def sphere_eigenvalues(spin: Fraction | float, k: int, *, radius: float = 1.0,
                       hbar: float = 1.0, mass: float = 1.0, xi: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The lowest k eigenvalues counted with multiplicity, and the l of each (``xi``: the
    ξR shift)."""
    s = Fraction(spin)
    E, ls = [], []
    n = 0
    while len(E) < k:
        lev = sphere_levels(s, n + 1, radius=radius, hbar=hbar, mass=mass, xi=xi)[n]
        E += [lev.energy] * lev.multiplicity
        ls += [float(lev.l)] * lev.multiplicity
        n += 1
    return np.array(E[:k]), np.array(ls[:k])


def _flux_quanta(flux: float) -> int:
    """N as an integer (Dirac's condition), InputError otherwise."""
    n = round(float(flux))
    if not math.isfinite(float(flux)) or abs(float(flux) - n) > 1e-9:
        raise InputError(f"the flux must be an integer number of quanta, got {flux}",
                         params=("flux",))
    return n


def haldane_sphere_levels(spin: Fraction | float, flux: float, count: int, *,
                          radius: float = 1.0, hbar: float = 1.0, mass: float = 1.0,
                          charge: float = 1.0, xi: float = 0.0) -> list[Level]:
    """The lowest ``count`` distinct levels of Haldane's sphere (module doc): spin s and N
    flux quanta, Q = s + N/2, E_l = ħ²(l(l+1) − Q²)/(2mR²), l = |Q|, |Q| + 1, …, (2l+1)-fold.

    N counts q∮B dA/(2πħ), so the charge enters only through q = 0 (no coupling: Q = s).
    """
    n = _flux_quanta(flux)
    q = Fraction(spin) + (Fraction(n, 2) if charge != 0 else 0)
    return sphere_levels(q, count, radius=radius, hbar=hbar, mass=mass, xi=xi)


def haldane_sphere_eigenvalues(spin: Fraction | float, flux: float, k: int, *,
                               radius: float = 1.0, hbar: float = 1.0, mass: float = 1.0,
                               charge: float = 1.0, xi: float = 0.0
                               ) -> tuple[np.ndarray, np.ndarray]:
    """The lowest k eigenvalues of Haldane's sphere counted with multiplicity, and the l of
    each (:func:`haldane_sphere_levels`)."""
    n = _flux_quanta(flux)
    q = Fraction(spin) + (Fraction(n, 2) if charge != 0 else 0)
    return sphere_eigenvalues(q, k, radius=radius, hbar=hbar, mass=mass, xi=xi)


def landau_torus_levels(flux: float, count: int, *, Lx: float = 2 * np.pi,
                        Ly: float = 2 * np.pi, hbar: float = 1.0, mass: float = 1.0,
                        charge: float = 1.0) -> list[Level]:
    """The lowest ``count`` Landau levels ħω_c(n + ½) of the flat torus with N ≠ 0 flux
    quanta, ω_c = 2πħ|N|/(m Lx Ly), each |N|-fold (``l`` holds the Landau index n)."""
    n = _flux_quanta(flux)
    if n == 0 or charge == 0:
        raise InputError("Landau levels need a nonzero flux and charge", params=("flux",))
    B = 2 * math.pi * hbar * n / (charge * Lx * Ly)
    omega = abs(charge * B) / mass
    return [Level(hbar * omega * (j + 0.5), Fraction(j), abs(n)) for j in range(count)]


def landau_torus_eigenvalues(flux: float, k: int, *, Lx: float = 2 * np.pi,
                             Ly: float = 2 * np.pi, hbar: float = 1.0, mass: float = 1.0,
                             charge: float = 1.0) -> np.ndarray:
    """The lowest k Landau levels of the flat torus counted with multiplicity (module doc)."""
    n = abs(_flux_quanta(flux))
    levels = landau_torus_levels(flux, -(-k // max(n, 1)), Lx=Lx, Ly=Ly, hbar=hbar,
                                 mass=mass, charge=charge)
    return _expand(levels, k)[0]


def flat_torus_eigenvalues(spin: Fraction | float, k: int, *, Lx: float = 2 * np.pi,
                           Ly: float = 2 * np.pi, spin_structure: str = "pp",
                           hbar: float = 1.0, mass: float = 1.0) -> np.ndarray:
    """The lowest k eigenvalues, with multiplicity, of the flat torus (see module doc)."""
    s = Fraction(spin)
    shift = [0.5 if s.denominator == 2 and letter == "a" else 0.0
             for letter in (spin_structure or "pp")]
    # every level below E_k has |n_x + a_x/2| ≤ k_x,max·Lx/2π: a box of k plane waves per
    # axis is enough, since the k-th level is at most the k-th of one axis alone
    n = np.arange(-k - 1, k + 2)
    kx = 2 * np.pi * (n + shift[0]) / Lx
    ky = 2 * np.pi * (n + shift[1]) / Ly
    E = hbar**2 * (kx[:, None] ** 2 + ky[None, :] ** 2) / (2 * mass)
    return np.sort(E.ravel())[:k]

"""Exact reference spectra.

The sphere of radius R, spin weight s: the spin-weighted spherical harmonics _sY_lm are the
eigenfunctions of the Bochner Laplacian D*D with eigenvalue (l(l+1) − s²)/R², so

    E_l = ħ² (l(l+1) − s²) / (2 m R²),   l = |s|, |s|+1, …,   multiplicity 2l + 1.

The spectrum is symmetric under s → −s; the ground level l = |s| has E = ħ²|s|/(2mR²) (the
lowest Landau level of a charge s in the field B = K = 1/R²).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

__all__ = ["Level", "sphere_levels", "sphere_eigenvalues"]


@dataclass(frozen=True)
class Level:
    """One exact level: energy, angular number l, degeneracy."""

    energy: float
    l: Fraction
    multiplicity: int


def sphere_levels(spin: Fraction | float, count: int, *, radius: float = 1.0,
                  hbar: float = 1.0, mass: float = 1.0) -> list[Level]:
    """The lowest ``count`` distinct levels on the sphere of radius R (see module doc)."""
    s = Fraction(spin)
    levels = []
    for n in range(count):
        l = abs(s) + n
        E = hbar**2 * float(l * (l + 1) - s * s) / (2 * mass * radius**2)
        levels.append(Level(E, l, int(2 * l + 1)))
    return levels


def sphere_eigenvalues(spin: Fraction | float, k: int, *, radius: float = 1.0,
                       hbar: float = 1.0, mass: float = 1.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The lowest k eigenvalues counted with multiplicity, and the l of each."""
    s = Fraction(spin)
    E, ls = [], []
    n = 0
    while len(E) < k:
        lev = sphere_levels(s, n + 1, radius=radius, hbar=hbar, mass=mass)[n]
        E += [lev.energy] * lev.multiplicity
        ls += [float(lev.l)] * lev.multiplicity
        n += 1
    return np.array(E[:k]), np.array(ls[:k])

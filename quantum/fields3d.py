"""Potentials and the ξR term on the 3D spaces (:class:`~curvedspin.quantum.fields.Fields`
in three dimensions): what applies there and how it enters, shared by
:func:`~.solve3d.solve_space` and :func:`~.evolution3d.evolve_space_packet`.

A magnetic field (a surface's 2-form here) and the da Costa term (it needs a surface embedded
in R³) are refused. ξR with R the scalar curvature: a constant shift of every level where R is
constant (s3, berger, s2xs1, t3 — checked at the points, not assumed), node values otherwise;
a potential: node values, which break the Bloch blocks' translation invariance.
"""

from __future__ import annotations

import numpy as np

from curvedspin.classical.errors import InputError

__all__ = ["check_space_fields", "xi_shift", "node_terms"]


def check_space_fields(fields) -> None:
    """Refuse what a 3D space does not take: a magnetic field, the da Costa term."""
    if fields.magnetic:
        raise InputError("3D spaces take no magnetic field here (its flux is a 2-form on a "
                         "surface); they take a potential and xi", params=("flux", "field"))
    if fields.ordering == "dacosta":
        raise InputError("the da Costa term needs a surface embedded in R³; a 3D space "
                         "takes the ordering laplace (with xi)", params=("ordering",))


def _scalar_curvature(manifold, coords: np.ndarray) -> np.ndarray:
    """R = Σ_ab R_abab at chart points (N, 3)."""
    import sympy as sp

    f = sp.lambdify(manifold.coords, manifold.scalar_curvature, "numpy")
    c = np.asarray(coords, float)
    return np.broadcast_to(np.asarray(f(*c.T), float), (len(c),)).copy()


def _constant(values: np.ndarray) -> float | None:
    """The common value of an array constant to 1e-10 relative (None otherwise)."""
    top = float(np.max(np.abs(values))) if len(values) else 0.0
    spread = float(np.ptp(values)) if len(values) else 0.0
    return float(np.mean(values)) if spread <= 1e-10 * max(1.0, top) else None


def xi_shift(space: str, values: dict, fields, coords: np.ndarray, scale: float) -> float:
    """(ħ²/2m)ξR on a space whose scalar curvature is constant (checked at the points)."""
    if fields.xi == 0:
        return 0.0
    from .space_cache import cached_space

    R = _constant(_scalar_curvature(cached_space(space, tuple(sorted(values.items()))),
                                    coords))
    if R is None:
        raise InputError(f"the scalar curvature of {space} is not constant: xi needs the "
                         "grid method here", params=("method", "xi"))
    return scale * fields.xi * R


def node_terms(space: str, fields, scale: float):
    """None for the plain Laplacian, else a function of (manifold, node coordinates)
    returning (V_i at the nodes or None, the constant shift or None)."""
    if fields.potential is None and fields.xi == 0:
        return None

    def terms(manifold, coords: np.ndarray):
        from curvedspin.classical.spaces import SPACES

        from .fields import evaluate_formula

        V = np.zeros(len(coords))
        shift = 0.0
        if fields.xi != 0:
            R = _scalar_curvature(manifold, coords)
            c = _constant(R)
            V = V + scale * fields.xi * R
            shift = None if c is None else scale * fields.xi * c
        if fields.potential is not None:
            names = SPACES[space].coords
            V = V + evaluate_formula(fields.potential,
                                     dict(zip(names, np.asarray(coords, float).T,
                                              strict=True)))
            shift = None
        return V, shift

    return terms

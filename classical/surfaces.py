"""The catalogue of surfaces: each entry builds a :class:`~classical.geometry.Manifold`.

Every entry documents its coordinates (in the order that fixes the frame e_1 = ∂_1/|∂_1|,
e_2 = the Gram–Schmidt completion) and its parameters with their defaults. ``SURFACES`` maps
the command-line names to a :class:`SurfaceSpec`; :func:`make_surface` validates user
parameters (numbers or safe formulas, see :mod:`classical.formula`) and builds the manifold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import sympy as sp

from .errors import CurvedspinError
from .formula import FormulaError, parse_number
from .geometry import GeometryError, Manifold

__all__ = ["sphere", "SurfaceSpec", "SURFACES", "make_surface", "SurfaceError"]


class SurfaceError(CurvedspinError):
    """An unknown surface or an invalid parameter (one-line message)."""


def sphere(radius: float = 1.0) -> Manifold:
    """The round sphere of radius R.

    Coordinates (θ, φ) ∈ (0, π) × [0, 2π), X = R (sinθ cosφ, sinθ sinφ, cosθ).
    Frame e_1 = ∂_θ/R, e_2 = ∂_φ/(R sinθ); e_1 × e_2 is the outward normal.
    Coframe θ^1 = R dθ, θ^2 = R sinθ dφ, connection ω = −cosθ dφ, K = 1/R².
    """
    if not radius > 0 or not math.isfinite(radius):
        raise SurfaceError(f"radius must be a positive number, got {radius}")
    th, ph = sp.symbols("theta phi", real=True)
    R = sp.Float(radius) if not float(radius).is_integer() else sp.Integer(int(radius))
    X = [R * sp.sin(th) * sp.cos(ph), R * sp.sin(th) * sp.sin(ph), R * sp.cos(th)]
    return Manifold([th, ph], embedding=X, domain=[(0.0, math.pi), (0.0, 2 * math.pi)],
                    periodic=[False, True], name="sphere", params={"radius": float(radius)})


@dataclass(frozen=True)
class SurfaceSpec:
    """A catalogue entry: the factory, its coordinates and its parameters with defaults."""

    factory: Callable[..., Manifold]
    coords: tuple[str, ...]
    params: Mapping[str, float] = field(default_factory=dict)
    summary: str = ""


SURFACES: dict[str, SurfaceSpec] = {
    "sphere": SurfaceSpec(sphere, ("theta", "phi"), {"radius": 1.0},
                          "round sphere, X = radius (sinθ cosφ, sinθ sinφ, cosθ)"),
}


def resolve_params(name: str, params: Mapping[str, str | float] | None = None
                   ) -> dict[str, float]:
    """The full parameter set of surface ``name``: defaults overridden by ``params``."""
    if name not in SURFACES:
        raise SurfaceError(f"unknown surface {name!r} (known: {', '.join(sorted(SURFACES))})")
    spec = SURFACES[name]
    values = dict(spec.params)
    for key, raw in (params or {}).items():
        if key not in spec.params:
            known = ", ".join(spec.params) or "none"
            raise SurfaceError(f"unknown parameter {key!r} for surface {name!r} "
                               f"(parameters: {known})")
        try:
            values[key] = parse_number(raw, key)
        except FormulaError as exc:
            raise SurfaceError(f"parameter {key}: {exc}") from None
    return values


def make_surface(name: str = "sphere", params: Mapping[str, str | float] | None = None
                 ) -> Manifold:
    """Build catalogue surface ``name`` with ``params`` (strings are parsed safely)."""
    values = resolve_params(name, params)
    try:
        return SURFACES[name].factory(**values)
    except GeometryError as exc:
        raise SurfaceError(str(exc)) from None

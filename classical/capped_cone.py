"""The capped cone: a spherical cap joined C¹ to a flat cone, cut off by walls (issue 25).

In the arclength t along the meridian from the cap's pole (cap radius a, cone half-angle α,
the generator's angle to the axis):

    t ≤ t_c = a(π/2 − α):  ρ = a sin(t/a),               z = a cos(t/a),
    t ≥ t_c:               ρ = a cos α + (t − t_c) sin α,  z = a sin α − (t − t_c) cos α,

so √g_tt = 1 and ω_φ = −ρ' = −cos(t/a) on the cap, −sin α on the cone. ρ, z and their first
derivatives agree at t_c (cos(t_c/a) = sin α): the join is C¹ by construction, and the
curvature jumps there from K = 1/a² to 0. All of it is in the cap: ∬K dA = ∫ω_φ' dt dφ =
2π(1 − sin α) = δ, the cone's deficit angle. r = r₀ + (t − t_c), r₀ = a cot α, is the distance
from the cone's virtual apex along the generator; the walls ``r_outer`` and ``r_inner`` are
r-values. ``r_inner`` = 0 is the whole capped cone from the pole (a pole and one wall);
``r_inner`` ≥ r₀ the flat annulus (two walls, no curvature at all). An inner wall inside the
cap (0 < r_inner < r₀, a curved annulus) is refused: nothing here needs it.

The numeric profile (:func:`capped_cone_profile`, numpy only: the fast path) and the symbolic
Manifold (:func:`capped_cone`, sympy Piecewise pieces, no abs()) describe the same surface;
both declare the ends (a pole, Dirichlet walls) and the joint t_c as a break, where the
axisymmetric solver puts its spectral-element boundary
(:mod:`curvedspin.quantum.discretisations.axisym_elements`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .revolution import RevolutionProfile
from .surface_checks import SurfaceError, positive

if TYPE_CHECKING:
    from .geometry import Manifold

__all__ = ["CappedCone", "capped_cone", "capped_cone_profile"]

WALLS = ("dirichlet", "neumann")


@dataclass(frozen=True)
class CappedCone:
    """The checked numbers of a capped cone (module doc).

    Attributes
    ----------
    a, alpha, r_outer, r_inner
        The parameters: cap radius, half-angle (radians), the walls' apex distances.
    t_c, r0
        The joint's arclength from the pole, a(π/2 − α), and its apex distance, a cot α.
    t_range, ends, breaks
        The chart's t-range, the kinds of its two ends and the joint (if inside the range).
    """

    a: float
    alpha: float
    r_outer: float
    r_inner: float
    t_c: float
    r0: float
    t_range: tuple[float, float]
    ends: tuple[str, str]
    breaks: tuple[float, ...]

    @property
    def deficit(self) -> float:
        """δ = ∬K dA = 2π(1 − sin α), all of it in the cap."""
        return 2 * math.pi * (1 - math.sin(self.alpha))

    @classmethod
    def checked(cls, a: float, alpha: float, r_outer: float, r_inner: float,
                wall: str = "dirichlet") -> CappedCone:
        """The capped cone of these parameters, or a one-line SurfaceError.

        Parameters
        ----------
        a
            Cap radius, > 0.
        alpha
            The cone's half-angle, 0 < α < π/2.
        r_outer
            The outer wall's apex distance, > max(r₀, r_inner).
        r_inner
            0 (no inner wall: the whole capped cone) or ≥ r₀ (the flat annulus).
        wall
            "dirichlet" or "neumann": the walls' condition.

        Returns
        -------
        CappedCone
        """
        positive("a", a)
        if not (math.isfinite(alpha) and 0 < alpha < math.pi / 2):
            raise SurfaceError(f"the capped cone needs 0 < alpha < π/2 (the half-angle of the "
                               f"cone), got alpha={alpha}")
        if wall not in WALLS:
            raise SurfaceError(f"the wall condition is 'dirichlet' or 'neumann', got {wall!r}")
        a, alpha = float(a), float(alpha)
        r0, t_c = a / math.tan(alpha), a * (math.pi / 2 - alpha)
        if not (math.isfinite(r_inner) and r_inner >= 0):
            raise SurfaceError(f"r_inner must be 0 (no inner wall) or at least r0 = a·cot(alpha)"
                               f" = {r0:.6g}, got r_inner={r_inner}")
        if 0 < r_inner < r0:
            raise SurfaceError(f"an inner wall inside the cap is not supported: r_inner must "
                               f"be 0 or at least r0 = a·cot(alpha) = {r0:.6g}, got "
                               f"r_inner={r_inner}")
        lower = max(r_inner, r0)
        if not (math.isfinite(r_outer) and r_outer > lower):
            what = "r_inner" if r_inner > 0 else "r0 = a·cot(alpha), the end of the cap,"
            raise SurfaceError(f"r_outer must exceed {what} {lower:.6g}, got "
                               f"r_outer={r_outer}")
        t1 = t_c + (r_outer - r0)
        if r_inner == 0:
            return cls(a, alpha, float(r_outer), 0.0, t_c, r0, (0.0, t1), ("pole", wall),
                       (t_c,))
        return cls(a, alpha, float(r_outer), float(r_inner), t_c, r0,
                   (t_c + (r_inner - r0), t1), (wall, wall), ())

    @property
    def params(self) -> dict[str, float]:
        """The catalogue parameters."""
        return {"a": self.a, "alpha": self.alpha, "r_outer": self.r_outer,
                "r_inner": self.r_inner}


def capped_cone(a: float = 1.0, alpha: float = math.asin(0.75), r_outer: float = 4.0,
                r_inner: float = 0.0) -> Manifold:
    """A spherical cap of radius a joined C¹ to a flat cone of half-angle α, with walls.

    Coordinates (t, φ), t the arclength from the cap's pole (module doc for the pieces);
    e_1 = ∂_t (the cone's e_r), e_2 = ∂_φ/ρ, e_1 × e_2 the outward normal. The walls are
    Dirichlet (ψ = 0: the grid's and the mesh's boundary condition). The Manifold declares
    its ends and the joint for the axisymmetric solver (``revolution_ends``,
    ``revolution_breaks``).

    Parameters
    ----------
    a
        Cap radius.
    alpha
        The cone's half-angle in radians (a safe formula such as ``asin(3/4)`` through the
        catalogue: sin α = ¾ gives δ = π/2).
    r_outer
        The outer wall's distance from the cone's virtual apex.
    r_inner
        0 for the whole capped cone, or the inner wall's apex distance (≥ a cot α: the flat
        annulus).

    Returns
    -------
    Manifold
    """
    import sympy as sp

    from .geometry import Manifold

    c = CappedCone.checked(a, alpha, r_outer, r_inner)
    t, ph = sp.symbols("t phi", real=True)
    A, al, tc = sp.Float(c.a), sp.Float(c.alpha), sp.Float(c.t_c)
    cone_rho = A * sp.cos(al) + (t - tc) * sp.sin(al)
    cone_z = A * sp.sin(al) - (t - tc) * sp.cos(al)
    if c.r_inner > 0:           # the flat annulus: the cone's pieces alone
        rho, z = cone_rho, cone_z
    else:
        rho = sp.Piecewise((A * sp.sin(t / A), t <= tc), (cone_rho, True))
        z = sp.Piecewise((A * sp.cos(t / A), t <= tc), (cone_z, True))
    X = [rho * sp.cos(ph), rho * sp.sin(ph), z]
    m = Manifold([t, ph], embedding=X, domain=[c.t_range, (0.0, 2 * math.pi)],
                 periodic=[False, True], name="capped_cone", params=c.params)
    m.revolution_ends, m.revolution_breaks = c.ends, c.breaks
    return m


def capped_cone_profile(a: float = 1.0, alpha: float = math.asin(0.75), r_outer: float = 4.0,
                        r_inner: float = 0.0, wall: str = "dirichlet") -> RevolutionProfile:
    """The capped cone (:func:`capped_cone`) numerically, for the axisymmetric solver.

    Parameters
    ----------
    a, alpha, r_outer, r_inner
        As for :func:`capped_cone`.
    wall
        "dirichlet" (ψ = 0, the default) or "neumann" (∂_tψ = 0) at the walls.

    Returns
    -------
    RevolutionProfile
        ρ, ω_φ and z piecewise (cap for t ≤ t_c, cone after), √g_tt = 1; the ends and the
        joint t_c (a break of the spectral elements) declared.
    """
    c = CappedCone.checked(a, alpha, r_outer, r_inner, wall)
    A, sa, ca, tc = c.a, math.sin(c.alpha), math.cos(c.alpha), c.t_c

    def geometry(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cap = t <= tc
        rho = np.where(cap, A * np.sin(t / A), A * ca + (t - tc) * sa)
        return rho, np.ones_like(rho), np.where(cap, -np.cos(t / A), -sa)

    def height(t: np.ndarray) -> np.ndarray:
        return np.where(t <= tc, A * np.cos(t / A), A * sa - (t - tc) * ca)

    return RevolutionProfile.from_closed_form(
        geometry, height, t_range=c.t_range, periodic=False, name="capped_cone",
        params=c.params, coords=("t", "phi"), ends=c.ends, breaks=c.breaks)

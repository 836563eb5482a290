"""Surfaces of revolution, numerically: the profile that the azimuthal-block solver consumes.

A surface of revolution X(t, φ) = (ρ(t) cosφ, ρ(t) sinφ, z(t)) has, in its chart (t, φ), the
metric g = g_tt(t) dt² + ρ(t)² dφ², the frame e_1 = ∂_t/√g_tt, e_2 = ∂_φ/ρ (Gram–Schmidt in
coordinate order, as for every Manifold here) and the connection ω = ω_φ(t) dφ with

    ω_φ = −ρ'/√g_tt        (unit sphere, t = θ: ρ = sinθ, √g_tt = 1, ω_φ = −cosθ),

from dθ² = d(ρ dφ) = −ω^2_1 ∧ θ^1. Everything the spectral solver needs is these three
functions of t, the t-range and what each end of t is: periodic (torus-like), a pole (ρ = 0),
or a wall (ρ > 0: the surface has a boundary there, a ``dirichlet`` ψ = 0 or a ``neumann``
D_n ψ = 0 condition). A profile that is only C¹ (ρ'' jumps where a spherical cap meets a
cone, say) names those t-values as ``breaks``: the spectral solver puts element boundaries
there, since one polynomial across a jump of ρ'' converges only algebraically. The embedding
is only used to place sampled eigenfunctions in R³.

A :class:`RevolutionProfile` comes either from closed forms (the catalogue's sphere, spheroid
and torus, :func:`curvedspin.classical.surfaces.surface_profile`: plain numpy, no sympy,
microseconds) or from any :class:`~curvedspin.classical.geometry.Manifold` whose chart is one of
revolution (:meth:`RevolutionProfile.from_manifold`: its lambdified metric and connection), so a
user formula and a catalogue surface reach the solver through the same object.

This module needs numpy only: it must not import sympy (the fast path's start-up).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError

if TYPE_CHECKING:
    from .geometry import Manifold

__all__ = ["RevolutionProfile", "ProfileGeometry", "END_KINDS"]

# what an end of a non-periodic profile is: ρ = 0 there, or a wall with that condition
END_KINDS = ("pole", "dirichlet", "neumann")

# t ↦ (ρ, √g_tt, ω_φ), arrays of t's shape
ProfileGeometry = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class RevolutionProfile:
    """ρ(t), √g_tt(t), ω_φ(t) of a surface of revolution in the chart (t, φ), φ ∈ [φ_0, φ_0 + 2π).

    Parameters
    ----------
    geometry
        t ↦ (ρ, √g_tt, ω_φ) on numpy arrays (module docstring for the conventions).
    t_range
        (t_0, t_1): the profile's parameter range.
    periodic
        True if the profile closes up (t periodic with period t_1 − t_0: a torus-like
        surface); False if it has two ends (by default both poles, ρ = 0 there).
    ends
        The kinds of the first and last end of a non-periodic profile, each one of
        ``END_KINDS``: "pole" (ρ = 0), "dirichlet" or "neumann" (a wall, ρ > 0: ψ = 0, or
        ∂_t ψ = 0, there). None: ("pole", "pole"), the closed sphere-like surface. Must be
        None for a periodic profile.
    breaks
        t-values strictly inside the range where the profile is only C¹ (ρ'' or √g_tt'
        jumps): the spectral solver's element boundaries.
    embedding
        (t, φ) ↦ X ⊂ R³ with shape ``t.shape + (3,)``, or None if there is none.
    name, params, coords
        The label, the parameter values and the coordinate names, as on a Manifold.
    manifold
        The Manifold this profile was evaluated from (None for closed forms).
    """

    dim = 2

    def __init__(self, geometry: ProfileGeometry, *, t_range: tuple[float, float],
                 periodic: bool,
                 embedding: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 name: str = "", params: Mapping[str, float | str] | None = None,
                 coords: tuple[str, str] = ("t", "phi"), phi0: float = 0.0,
                 manifold: Manifold | None = None, ends: tuple[str, str] | None = None,
                 breaks: Sequence[float] = ()) -> None:
        t0, t1 = (float(x) for x in t_range)
        if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
            raise InputError(f"a profile needs t0 < t1, got {t0}, {t1}")
        if periodic and ends is not None:
            raise InputError("a periodic profile has no ends")
        ends = ("pole", "pole") if ends is None else tuple(str(e).lower() for e in ends)
        if len(ends) != 2 or any(e not in END_KINDS for e in ends):
            raise InputError(f"profile ends must be two of {', '.join(END_KINDS)}, got {ends}")
        brk = tuple(sorted(float(b) for b in breaks))
        if any(not (t0 < b < t1) for b in brk) or len(set(brk)) != len(brk):
            raise InputError(f"profile breaks must be distinct and inside ({t0}, {t1}), "
                             f"got {brk}")
        # ("periodic", "periodic") for a torus-like profile
        self.ends: tuple[str, str] = ("periodic", "periodic") if periodic else ends
        self.breaks: tuple[float, ...] = brk
        self._geometry = geometry
        self._embedding = embedding
        self.domain: tuple[tuple[float, float], tuple[float, float]] = (
            (t0, t1), (float(phi0), float(phi0) + 2 * math.pi))
        self.periodic: tuple[bool, bool] = (bool(periodic), True)
        self.name = name
        self.params = dict(params or {})
        self.coords = tuple(str(c) for c in coords)
        self.manifold = manifold

    def __repr__(self) -> str:
        pars = ", ".join(f"{k}={v}" for k, v in self.params.items())
        return f"<RevolutionProfile {self.name or 'surface'}({pars}) in {self.coords}>"

    @classmethod
    def from_closed_form(cls, geometry: ProfileGeometry,
                         height: Callable[[np.ndarray], np.ndarray], *,
                         t_range: tuple[float, float], periodic: bool, name: str,
                         params: Mapping[str, float | str], coords: tuple[str, str],
                         ends: tuple[str, str] | None = None, breaks: Sequence[float] = ()
                         ) -> RevolutionProfile:
        """A profile from closed forms: ``geometry`` t ↦ (ρ, √g_tt, ω_φ) and the meridian's
        ``height`` t ↦ z, which with geometry's ρ gives X = (ρ cosφ, ρ sinφ, z); ``ends``
        and ``breaks`` as in the constructor."""

        def embed(t: np.ndarray, phi: np.ndarray) -> np.ndarray:
            t, phi = np.broadcast_arrays(np.asarray(t, float), np.asarray(phi, float))
            rho, z = np.broadcast_arrays(geometry(t)[0], height(t))
            return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=-1)

        return cls(geometry, t_range=t_range, periodic=periodic, embedding=embed, name=name,
                   params=params, coords=coords, ends=ends, breaks=breaks)

    @classmethod
    def from_manifold(cls, manifold: Manifold) -> RevolutionProfile:
        """The profile of a Manifold whose chart (t, φ) is one of revolution (the caller
        checks that: :func:`curvedspin.quantum.discretisations.axisym.is_axisymmetric`):
        ρ = √g_φφ, √g_tt and ω_φ = ω_12,φ from its numeric evaluators, at φ = φ_0. Those
        evaluators are verified against the embedding when they are made (Manifold
        ``check``), so a piecewise profile reaches the solver with the geometry of each of
        its pieces. A Manifold with a boundary declares its ends and breaks in the
        attributes ``revolution_ends`` and ``revolution_breaks`` (the catalogue's
        ``capped_cone`` does); without them its ends are poles, as before."""
        (t0, t1), (phi0, _) = manifold.domain

        def geometry(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t = np.asarray(t, dtype=float)
            phi = np.full_like(t, phi0)
            # a user profile's ω_φ is rarely simplified to a closed form: at a pole it is
            # 0/0 (nan, without a warning on stderr); the solver reads only ρ there
            with np.errstate(invalid="ignore", divide="ignore"):
                g = manifold.metric_at(t, phi)
                omega = manifold.connection_form_at(t, phi)[..., 0, 1, 1]
            return np.sqrt(g[..., 1, 1]), np.sqrt(g[..., 0, 0]), np.asarray(omega, float)

        return cls(geometry, t_range=(t0, t1), periodic=manifold.periodic[0],
                   embedding=manifold.embed, name=manifold.name, params=manifold.params,
                   coords=tuple(str(c) for c in manifold.coords), phi0=phi0,
                   manifold=manifold,
                   ends=None if manifold.periodic[0] else getattr(manifold, "revolution_ends",
                                                                  None),
                   breaks=getattr(manifold, "revolution_breaks", ()))

    # ------------------------------------------------------------------ numeric
    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ρ, √g_tt, ω_φ) at the points t (float arrays of t's shape)."""
        t = np.asarray(t, dtype=float)
        rho, sg, omega = self._geometry(t)
        return tuple(np.broadcast_to(np.asarray(v, dtype=float), t.shape)
                     for v in (rho, sg, omega))

    def volume_element_at(self, t: np.ndarray) -> np.ndarray:
        """√det g = ρ√g_tt (the area element, independent of φ)."""
        rho, sg, _ = self.at(t)
        return rho * sg

    def embed(self, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """X(t, φ): points of shape ``t.shape + (3,)``."""
        if self._embedding is None:
            raise InputError("this surface has no embedding")
        return self._embedding(t, phi)

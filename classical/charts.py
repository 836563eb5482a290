"""The charts a trajectory is integrated in: an atlas that avoids the poles of polar charts.

The polar charts (θ, φ) of the sphere and the spheroid are singular at θ = 0, π, where no
frame is smooth: a trajectory is never integrated through such a point. Instead a
:class:`Chart` atlas switches charts. A surface whose chart is the spherical-angle chart of
an ellipsoid, X = A n̂(θ, φ) with n̂ = (sinθ cosφ, sinθ sinφ, cosθ) and A an invertible
matrix (the sphere, spheroids, ``revolution`` with an elliptic profile — detected
numerically, not by name, :func:`sphere_map`), gets a second chart X = A Q n̂(θ', φ') whose
polar axis is perpendicular (Q the cyclic permutation of axes); its poles lie on the first
chart's equator. The integration (:mod:`curvedspin.classical.integrators`) leaves a chart
when sinθ < ½ there (``SWITCH_QUALITY``; the other chart then has sinθ' ≥ √3/2) and
continues in the other one with the state carried over through the embedding
(:func:`_transfer`): X, the velocity E_a v^a, and the spin rotated by the frame change. When
A Q A⁻¹ is a rotation (the sphere) the second chart is the first one turned by that isometry
and shares its derivation; otherwise (spheroids) it is derived once, when first needed.
Surfaces without such an atlas are integrated in their one chart; the ends of its domain
where the frame degenerates (:func:`frame_quality` below ``SINGULAR_QUALITY``) are its
``singular_boundary``, and reaching one is reported as a
:class:`~curvedspin.classical.forms.TrajectoryError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from .cache import per_manifold
from .forms import TrajectoryError, system_for
from .geometry import Manifold
from .mechanics import physical_spin

__all__ = ["Chart", "Atlas", "atlas", "sphere_map", "frame_quality", "SWITCH_QUALITY",
           "SINGULAR_QUALITY"]

#: leave a polar chart when sinθ falls below this (the other chart then has sinθ' ≥ √3/2)
SWITCH_QUALITY = 0.5
#: a chart without a partner counts as singular where its frame's aspect ratio is below this
SINGULAR_QUALITY = 1e-4


def _unit_sphere_point(u: np.ndarray) -> np.ndarray:
    th, ph = u[..., 0], u[..., 1]
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)


def _spherical_angles(n: np.ndarray) -> np.ndarray:
    """(θ, φ) of a direction n (any length): atan2 keeps θ accurate near the poles too."""
    return np.array([math.atan2(math.hypot(n[0], n[1]), n[2]), math.atan2(n[1], n[0])])


_CYCLE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (x,y,z) <- (z,x,y)


@dataclass
class Chart:
    """One chart of an :class:`Atlas`: a manifold (its coordinates, frame and equations),
    placed in space by ``X = rotation · manifold.embed(u)``.

    ``sphere_map`` is the matrix A with X = A n̂(u) for spherical-angle charts (then
    ``quality`` is sinθ and :meth:`coords_of` inverts the embedding exactly), else None.
    """

    manifold: Manifold
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    sphere_map: np.ndarray | None = None

    def embed(self, u: np.ndarray) -> np.ndarray:
        """X in space; for K points (K, n) in, (K, 3) out."""
        u = np.asarray(u, dtype=float)
        if u.ndim == 2:
            return self.manifold.embed(*u.T) @ self.rotation.T
        return self.rotation @ self.manifold.embed(*u)

    def frame_vectors(self, u: np.ndarray) -> np.ndarray:
        """E_a in space, shape (3, n); for K points (K, n) in, (K, 3, n) out."""
        u = np.asarray(u, dtype=float)
        if u.ndim == 2:
            return np.einsum("ij,kja->kia", self.rotation,
                             self.manifold.frame_vectors_at(*u.T))
        return self.rotation @ self.manifold.frame_vectors_at(*u)

    def quality(self, u: np.ndarray) -> float:
        """sinθ for spherical-angle charts (1 on the equator, 0 at the poles)."""
        return abs(math.sin(float(u[0])))

    def coords_of(self, X: np.ndarray) -> np.ndarray:
        """The coordinates of the surface point X (spherical-angle charts only)."""
        if self.sphere_map is None:
            raise TrajectoryError("this chart cannot invert its embedding")
        return _spherical_angles(np.linalg.solve(self.sphere_map, X))


def sphere_map(manifold: Manifold) -> np.ndarray | None:
    """A with X(θ, φ) = A n̂(θ, φ) if the chart is the spherical-angle chart of an ellipsoid.

    Checked numerically at scattered points (a least-squares fit must be exact to rounding),
    so any such parametrisation qualifies whatever the catalogue calls it.
    """
    if manifold.embedding is None or manifold.dim != 2 or manifold.embedding.shape[0] != 3:
        return None
    if manifold.domain is None or manifold.periodic != (False, True):
        return None
    (a0, a1), (b0, b1) = manifold.domain
    if not (abs(a0) < 1e-12 and abs(a1 - math.pi) < 1e-12 and abs(b1 - b0 - 2 * math.pi) < 1e-12):
        return None
    rng = np.random.default_rng(2024)
    u = np.column_stack([rng.uniform(0.1, math.pi - 0.1, 12), rng.uniform(0, 2 * math.pi, 12)])
    try:
        X = np.asarray(manifold.embed(u[:, 0], u[:, 1]), dtype=float)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    N = _unit_sphere_point(u)
    At, *_ = np.linalg.lstsq(N, X, rcond=None)
    A = At.T
    scale = np.max(np.abs(X))
    if np.max(np.abs(N @ At - X)) > 1e-12 * scale or np.linalg.cond(A) > 1e8:
        return None
    return A


def _exact_number(x: float) -> sp.Expr:
    """The float x as an exact sympy number (integers stay small; others exact binary)."""
    return sp.Integer(int(x)) if float(x).is_integer() else sp.Rational(float(x))


class Atlas:
    """The charts a trajectory may use on one manifold (see the module docstring)."""

    def __init__(self, manifold: Manifold) -> None:
        self.manifold = manifold
        from .atlas3d import charts_for

        three = charts_for(manifold)
        if three is not None:          # a 3D catalogue space with axes: its two charts
            self._A, self._charts, self.singular_boundary = None, three, []
            return
        A = sphere_map(manifold)
        self._A = A
        self._charts: list[Chart | None] = [Chart(manifold, sphere_map=A)]
        if A is not None:
            # snap the fitted matrix to the exact one (entries are the surface's parameters)
            self._A = A = np.where(np.abs(A) < 1e-13 * np.max(np.abs(A)), 0.0, A)
            self._charts[0].sphere_map = A
            self._charts.append(None)   # built on first use
        self.singular_boundary = self._singular_boundaries() if A is None else []

    def __len__(self) -> int:
        return len(self._charts)

    def chart(self, i: int) -> Chart:
        c = self._charts[i]
        if c is None:
            c = self._charts[i] = self._second_chart()
        return c

    def _second_chart(self) -> Chart:
        A = self._A
        AQ = A @ _CYCLE
        U = AQ @ np.linalg.inv(A)
        if np.max(np.abs(U.T @ U - np.eye(3))) < 1e-12:
            # A Q A⁻¹ is an isometry of space: the second chart is the first one, rotated
            return Chart(self.manifold, rotation=U, sphere_map=AQ)
        th, ph = self.manifold.coords
        n = sp.Matrix([sp.sin(th) * sp.cos(ph), sp.sin(th) * sp.sin(ph), sp.cos(th)])
        AQe = sp.Matrix(3, 3, [_exact_number(round(x, 15) if abs(x - round(x, 15)) < 1e-15
                                             else x) for x in AQ.ravel()])
        M = Manifold(self.manifold.coords, embedding=list(AQe * n),
                     domain=self.manifold.domain, periodic=self.manifold.periodic,
                     name=f"{self.manifold.name or 'surface'} (second polar chart)",
                     params=self.manifold.params)
        return Chart(M, sphere_map=AQ)

    def _singular_boundaries(self) -> list[tuple[int, float]]:
        """(coordinate, value) of non-periodic domain ends where the frame degenerates."""
        M = self.manifold
        if M.domain is None:
            return []
        out = []
        mid = [0.5 * (lo + hi) for lo, hi in M.domain]
        for i, ((lo, hi), per) in enumerate(zip(M.domain, M.periodic, strict=True)):
            if per:
                continue
            for end in (lo, hi):
                u = list(mid)
                u[i] = end + (1e-6 if end == lo else -1e-6) * (hi - lo)
                if frame_quality(M, np.array(u)) < 1e-3:
                    out.append((i, end))
        return out

    def best(self, X: np.ndarray) -> int:
        """The chart in which the point X is farthest from the chart's poles."""
        qs = [self.chart(i).quality(self.chart(i).coords_of(X)) for i in range(len(self))]
        return int(np.argmax(qs))


def frame_quality(manifold: Manifold, u: np.ndarray) -> float:
    """σ_min/σ_max of the coframe e^a_i: 0 where the chart degenerates (a pole)."""
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(np.asarray(manifold.coframe_at(*u), dtype=float), compute_uv=False)
    if not np.all(np.isfinite(sv)) or sv[0] == 0:
        return 0.0
    return float(sv[-1] / sv[0])


@per_manifold
def atlas(manifold: Manifold) -> Atlas:
    """The (cached) :class:`Atlas` of ``manifold``."""
    return Atlas(manifold)


def _transfer(z: np.ndarray, form: str, mass: float, src: Chart, dst: Chart) -> np.ndarray:
    """The state z of chart ``src`` expressed in chart ``dst`` (same point, velocity, spin).

    The velocity and spin go through space: v' = R v, Σ' = R Σ Rᵀ with E'R = E, the rotation
    between the two frames (a reflection if the charts' orientations differ; in 2D that flips
    Σ_12 together with J, leaving the motion unchanged). R is found by least squares, E'⁺E:
    that is E'ᵀE for frames orthonormal in space and exact as well for the Berger sphere's
    frames, orthonormal for its metric and not R⁴'s (both span one tangent space).
    """
    sys_src, sys_dst = system_for(src.manifold, form), system_for(dst.manifold, form)
    n = src.manifold.dim
    u = z[:n]
    v = sys_src.velocity(z, mass)
    sig = physical_spin(z[2 * n:], n)
    X = src.embed(u)
    u2 = dst.coords_of(X)
    R = np.linalg.lstsq(dst.frame_vectors(u2), src.frame_vectors(u), rcond=None)[0]
    return sys_dst.state(u2, R @ v, R @ sig @ R.T, mass)

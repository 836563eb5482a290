"""Atlases of the 3D catalogue spaces whose chart has coordinate axes: s3, berger, s2xs1.

The Hopf chart (η, ξ₁, ξ₂) of S³ degenerates on the two circles η = 0 and η = π/2, where ξ₂
or ξ₁ collapses, as the polar chart of the sphere does at its poles
(:mod:`curvedspin.classical.charts`). A trajectory is never integrated through them: a second
Hopf chart, the first composed with the right multiplication q ↦ q r̄, r = (1 + j)/√2 — an
isometry of the round S³ *and* of the Berger metric of :mod:`curvedspin.classical.spaces`,
whose squashed fibres are the orbits of q ↦ e^{it} q, which right multiplications preserve —
has its axes where the first has |z₁| = |z₂|: on q = z₁ + z₂ j its coordinates are those of
((z₁ + z₂) + (z₂ − z₁) j)/√2. With the chart quality |sin 2η| = 2|z₁||z₂| and the switch at ½
(charts.SWITCH_QUALITY), the other chart then has quality |z₂² − z₁²| ≥ √(1 − ¼) > ½, so the
pair covers S³ with margin. Both charts are the same :class:`Manifold` (an isometry leaves
the metric's formula unchanged), placed in R⁴ by X = R_c·hopf(u) with R_c the 4×4 matrix of
the right multiplication.

S² × S¹ gets the sphere's pair of polar charts (the second with its polar axis along the
first one's x axis), times the same z: points X = (R_c n̂(θ, φ)·radius, z) ∈ R⁴.

The charts' frame vectors in R⁴ are the analytic Jacobian of the point map times the
manifold's frame: on the Berger sphere they are orthonormal for its metric, not for R⁴'s, so
:func:`curvedspin.classical.charts._transfer` relates two frames by least squares, which is
exact here because both span the same tangent space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import Manifold

__all__ = ["HopfChart", "SphereProductChart", "charts_for"]

_R_HALF = np.array([1.0, 0.0, 1.0, 0.0]) / math.sqrt(2.0)      # r = (1 + j)/√2


def _right_multiplication(r: np.ndarray) -> np.ndarray:
    """The 4×4 matrix of q ↦ q r on quaternions (w, x, y, z) (Hamilton product)."""
    w, x, y, z = r
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def _batch(u: np.ndarray) -> tuple[np.ndarray, bool]:
    u = np.asarray(u, dtype=float)
    return (u[None], True) if u.ndim == 1 else (u, False)


@dataclass
class HopfChart:
    """A Hopf chart of S³ (radius R) placed in R⁴ by X = rotation · hopf(u)."""

    manifold: Manifold
    radius: float = 1.0
    rotation: np.ndarray = field(default_factory=lambda: np.eye(4))

    def _hopf(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        eta, x1, x2 = U.T
        c, s = np.cos(eta), np.sin(eta)
        X = self.radius * np.stack([c * np.cos(x1), c * np.sin(x1), s * np.cos(x2),
                                    s * np.sin(x2)], -1)
        J = np.zeros((len(U), 4, 3))
        J[:, 0, 0], J[:, 1, 0] = -s * np.cos(x1), -s * np.sin(x1)
        J[:, 2, 0], J[:, 3, 0] = c * np.cos(x2), c * np.sin(x2)
        J[:, 0, 1], J[:, 1, 1] = -c * np.sin(x1), c * np.cos(x1)
        J[:, 2, 2], J[:, 3, 2] = -s * np.sin(x2), s * np.cos(x2)
        return X, self.radius * J

    def embed(self, u: np.ndarray) -> np.ndarray:
        U, single = _batch(u)
        X = self._hopf(U)[0] @ self.rotation.T
        return X[0] if single else X

    def frame_vectors(self, u: np.ndarray) -> np.ndarray:
        """E_a in R⁴, shape (4, 3) (or (K, 4, 3) for K points)."""
        U, single = _batch(u)
        J = self._hopf(U)[1]
        F = np.asarray(self.manifold.frame_at(*U.T)).reshape(len(U), 3, 3)
        E = np.einsum("ij,kjl,kla->kia", self.rotation, J, F)
        return E[0] if single else E

    def quality(self, u: np.ndarray) -> float:
        """|sin 2η|: 1 on the Clifford torus, 0 on the axes."""
        return abs(math.sin(2 * float(np.asarray(u)[0])))

    def coords_of(self, X: np.ndarray) -> np.ndarray:
        Y = self.rotation.T @ np.asarray(X, float)
        eta = math.atan2(math.hypot(Y[2], Y[3]), math.hypot(Y[0], Y[1]))
        two_pi = 2 * math.pi
        return np.array([eta, math.atan2(Y[1], Y[0]) % two_pi, math.atan2(Y[3], Y[2]) % two_pi])


_CYCLE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass
class SphereProductChart:
    """A polar chart of S² (radius R) times the z circle, in R⁴ = R³ × R."""

    manifold: Manifold
    radius: float = 1.0
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def _point(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th, ph, z = U.T
        st, ct, sp_, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
        n = np.stack([st * cp, st * sp_, ct], -1)
        dth = np.stack([ct * cp, ct * sp_, -st], -1)
        dph = np.stack([-st * sp_, st * cp, 0 * th], -1)
        X = np.concatenate([self.radius * n @ self.rotation.T, z[:, None]], -1)
        J = np.zeros((len(U), 4, 3))
        J[:, :3, 0] = self.radius * dth @ self.rotation.T
        J[:, :3, 1] = self.radius * dph @ self.rotation.T
        J[:, 3, 2] = 1.0
        return X, J

    def embed(self, u: np.ndarray) -> np.ndarray:
        U, single = _batch(u)
        X = self._point(U)[0]
        return X[0] if single else X

    def frame_vectors(self, u: np.ndarray) -> np.ndarray:
        U, single = _batch(u)
        J = self._point(U)[1]
        F = np.asarray(self.manifold.frame_at(*U.T)).reshape(len(U), 3, 3)
        E = np.einsum("kjl,kla->kja", J, F)
        return E[0] if single else E

    def quality(self, u: np.ndarray) -> float:
        return abs(math.sin(float(np.asarray(u)[0])))

    def coords_of(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, float)
        n = self.rotation.T @ X[:3]
        return np.array([math.atan2(math.hypot(n[0], n[1]), n[2]),
                         math.atan2(n[1], n[0]) % (2 * math.pi), X[3]])


def charts_for(manifold: Manifold) -> list | None:
    """The two-chart atlas of a catalogue space with axes (by its name), else None."""
    if manifold.dim != 3:
        return None
    radius = float(manifold.params.get("radius", 1.0)) if manifold.params else 1.0
    if manifold.name in ("s3", "berger"):
        return [HopfChart(manifold, radius),
                HopfChart(manifold, radius, _right_multiplication(_R_HALF))]
    if manifold.name == "s2xs1":
        return [SphereProductChart(manifold, radius),
                SphereProductChart(manifold, radius, _CYCLE)]
    return None

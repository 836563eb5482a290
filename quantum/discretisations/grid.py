"""Finite volumes on an orthogonal coordinate grid (u¹, u²), as a discrete bundle.

Cells are the coordinate rectangles, nodes their centres (cell-centred in u¹, so no node sits
on a pole), u² periodic. Each pair of neighbouring cells is an edge with

* conductance w = (length of the shared face) / (distance between the centres), both exact
  line integrals of √g_11, √g_22 by Gauss–Legendre quadrature: the two-point flux of
  ∫|Dψ|² dA, second order for orthogonal coordinates;
* transport angle ρ_ij = ∫_j^i ω along the coordinate line joining the centres;
* mass = the cell's area ∫∫√g du¹du².

A pole (√g_22 → 0 at an end of u¹) closes the chart: the frame (e_1, e_2) winds once around
it, so the lift of the u²-wrap link is 2π·k, k = −(1/2π)∮ω round the pole. For half-integer
s this makes ψ antiperiodic in u² (e^{2πis} = −1), matching m ∈ s + ℤ on the sphere.
"""

from __future__ import annotations

import math

import numpy as np

from classical.errors import CurvedspinError
from classical.geometry import Manifold

from ..bundle import DiscreteBundle

__all__ = ["grid_bundle", "GridError", "ORTHOGONALITY_TOLERANCE"]

ORTHOGONALITY_TOLERANCE = 1e-10
_QUAD = 4  # Gauss–Legendre points per cell side: exact enough for every smooth metric here


class GridError(CurvedspinError):
    """The grid method cannot discretise this manifold (one-line message)."""


def _gauss(a: np.ndarray, b: np.ndarray, q: int = _QUAD) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (..., q) and weights (..., q) of Gauss–Legendre on [a, b] (broadcast)."""
    x, w = np.polynomial.legendre.leggauss(q)
    a, b = np.asarray(a, float)[..., None], np.asarray(b, float)[..., None]
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w


def _pole_winding(m: Manifold) -> int:
    """k with ∮ω round the pole = −2πk (0 without a pole); ω_2 is φ-independent at a pole
    only in the limit, so the loop integral is taken numerically just inside the chart."""
    (lo, hi), (lo2, hi2) = m.domain
    u2, w2 = _gauss(np.array(lo2), np.array(hi2), 64)
    for end, sign in ((lo, 1.0), (hi, -1.0)):
        g22_end = m.metric_at(np.full_like(u2, end), u2)[..., 1, 1]
        g22_mid = m.metric_at(np.full_like(u2, 0.5 * (lo + hi)), u2)[..., 1, 1]
        if np.max(np.abs(g22_end)) > 1e-12 * np.max(np.abs(g22_mid)):
            continue
        eps = 1e-7 * (hi - lo)
        u1 = np.full_like(u2, end + sign * eps)
        loop = np.sum(w2 * m.connection_form_at(u1, u2)[..., 0, 1, 1])
        # near a pole ∮ω → ∓2π; the orientation of the loop flips between the two ends
        k = -sign * loop / (2 * math.pi)
        return int(round(k))
    return 0


def grid_bundle(manifold: Manifold, n1: int, n2: int) -> DiscreteBundle:
    """The finite-volume bundle on an n1 × n2 cell grid of an orthogonal chart.

    The first coordinate spans ``domain[0]`` (its ends may be poles), the second must be
    periodic. Non-orthogonal charts are refused (use the mesh method).
    """
    m = manifold
    if m.dim != 2 or m.domain is None:
        raise GridError("the grid method needs a surface with a coordinate domain")
    if not m.periodic[1]:
        raise GridError("the grid method needs the second coordinate to be periodic")
    if m.periodic[0]:
        raise GridError("doubly periodic charts are not supported by this grid yet")
    if n1 < 2 or n2 < 3:
        raise GridError(f"grid too small ({n1} x {n2} cells)")
    (lo1, hi1), (lo2, hi2) = m.domain
    h1, h2 = (hi1 - lo1) / n1, (hi2 - lo2) / n2
    c1 = lo1 + (np.arange(n1) + 0.5) * h1
    c2 = lo2 + (np.arange(n2) + 0.5) * h2

    # orthogonality check on the cell centres
    U1, U2 = np.meshgrid(c1, c2, indexing="ij")
    g = m.metric_at(U1, U2)
    off = np.abs(g[..., 0, 1]) / np.sqrt(g[..., 0, 0] * g[..., 1, 1])
    if np.max(off) > ORTHOGONALITY_TOLERANCE:
        raise GridError("the chart is not orthogonal (g_12 ≠ 0): use --method mesh")

    def sqrt_g(i: int, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
        return np.sqrt(m.metric_at(u1, u2)[..., i, i])

    node = np.arange(n1 * n2).reshape(n1, n2)

    # cell areas: tensor Gauss–Legendre
    x1, w1 = _gauss(c1 - h1 / 2, c1 + h1 / 2)               # (n1, q)
    x2, w2 = _gauss(c2 - h2 / 2, c2 + h2 / 2)               # (n2, q)
    A = m.volume_element_at(x1[:, None, :, None], x2[None, :, None, :])
    area = np.einsum("iq,jr,ijqr->ij", w1, w2, A)

    # u¹-links (i, j) – (i+1, j): face at u¹_{i+1/2}, path along u¹ at u²_j
    f1 = c1[:-1] + h1 / 2
    s2, ws2 = _gauss(c2 - h2 / 2, c2 + h2 / 2)              # face extent in u²
    face = np.einsum("jr,ijr->ij", ws2, sqrt_g(1, f1[:, None, None], s2[None]))
    p1, wp1 = _gauss(c1[:-1], c1[1:])                       # path in u¹, (n1-1, q)
    P1, P2 = p1[:, None, :], c2[None, :, None]
    dist = np.einsum("iq,ijq->ij", wp1, sqrt_g(0, P1, P2))
    # ρ_ab for a = (i, j), b = (i+1, j): transport from b to a, ∫_b^a ω = −∫ ω_1 du¹
    rho1 = -np.einsum("iq,ijq->ij", wp1, m.connection_form_at(P1, P2)[..., 0, 1, 0])
    e1 = np.stack([node[:-1].ravel(), node[1:].ravel()], axis=1)
    w_1 = (face / dist).ravel()

    # u²-links (i, j) – (i, j+1), the last one wrapping round
    s1, ws1 = _gauss(c1 - h1 / 2, c1 + h1 / 2)              # face extent in u¹
    face2 = np.einsum("iq,ijq->ij", ws1,
                      sqrt_g(0, s1[:, None, :], (c2 + h2 / 2)[None, :, None]))
    p2, wp2 = _gauss(c2, c2 + h2)                           # (n2, q)
    Q1, Q2 = c1[:, None, None], p2[None]
    dist2 = np.einsum("jq,ijq->ij", wp2, sqrt_g(1, Q1, Q2))
    rho2 = -np.einsum("jq,ijq->ij", wp2, m.connection_form_at(Q1, Q2)[..., 0, 1, 1])
    rho2[:, -1] -= 2 * math.pi * _pole_winding(m)
    e2 = np.stack([node.ravel(), np.roll(node, -1, axis=1).ravel()], axis=1)
    w_2 = (face2 / dist2).ravel()

    xyz = m.embed(U1, U2).reshape(-1, 3) if m.embedding is not None else np.zeros((n1 * n2, 3))
    return DiscreteBundle(
        xyz=xyz,
        mass=area.ravel(),
        edges=np.concatenate([e1, e2]),
        weights=np.concatenate([w_1, w_2]),
        angles=np.concatenate([rho1.ravel(), rho2.ravel()]),
        info={"method": "grid", "shape": (n1, n2), "coords": np.stack([U1, U2], -1)
              .reshape(-1, 2)},
    )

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
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.geometry import Manifold

from ..bundle import DiscreteBundle
from ..fields import Fields

if TYPE_CHECKING:
    from .fields_bundle import FaceComplex, FaceQuadrature

__all__ = ["grid_bundle", "grid_shape", "spin_structure_lifts", "GridError",
           "SPIN_STRUCTURES", "ORTHOGONALITY_TOLERANCE", "plaquette_holonomy",
           "grid_total_holonomy", "grid_face_complex", "grid_face_quadrature"]

ORTHOGONALITY_TOLERANCE = 1e-10
_QUAD = 4  # Gauss–Legendre points per cell side: exact enough for every smooth metric here


class GridError(InputError):
    """The grid method cannot discretise this manifold (one-line message)."""


def _gauss(a: np.ndarray, b: np.ndarray, q: int = _QUAD) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (..., q) and weights (..., q) of Gauss–Legendre on [a, b] (broadcast)."""
    x, w = np.polynomial.legendre.leggauss(q)
    a, b = np.asarray(a, float)[..., None], np.asarray(b, float)[..., None]
    return 0.5 * (b - a) * x + 0.5 * (b + a), 0.5 * (b - a) * w


def _is_pole(m: Manifold, end: float) -> bool:
    """√g_22 vanishes at this end of the first coordinate (the chart closes there)."""
    (lo, hi), (lo2, hi2) = m.domain
    u2 = np.linspace(lo2, hi2, 17)
    g22_end = m.metric_at(np.full_like(u2, end), u2)[..., 1, 1]
    g22_mid = m.metric_at(np.full_like(u2, 0.5 * (lo + hi)), u2)[..., 1, 1]
    return bool(np.max(np.abs(g22_end)) <= 1e-12 * np.max(np.abs(g22_mid)))


def _pole_winding(m: Manifold) -> int:
    """k with ∮ω round a pole = −2πk (0 without a pole); the loop integral is taken
    numerically just inside the chart."""
    (lo, hi), (lo2, hi2) = m.domain
    u2, w2 = _gauss(np.array(lo2), np.array(hi2), 64)
    for end, sign in ((lo, 1.0), (hi, -1.0)):
        if m.periodic[0] or not _is_pole(m, end):
            continue
        eps = 1e-7 * (hi - lo)
        u1 = np.full_like(u2, end + sign * eps)
        loop = np.sum(w2 * m.connection_form_at(u1, u2)[..., 0, 1, 1])
        # near a pole ∮ω → ∓2π; the orientation of the loop flips between the two ends
        return int(round(-sign * loop / (2 * math.pi)))
    return 0


SPIN_STRUCTURES = ("pp", "pa", "ap", "aa")


def spin_structure_lifts(manifold: Manifold, spin_structure: str | None) -> tuple[int, int]:
    """Extra lifts (multiples of 2π) of the wrap links of the two coordinates.

    The two letters give the periodicity of spinors round the u¹ and u² loops in the
    coordinate frame: 'p' periodic, 'a' antiperiodic. A chart with a pole has a unique
    spin structure (the frame's winding round the pole fixes the u² lift); a non-periodic u¹
    (a boundary) has no u¹ loop. ``None`` is the default: "pp" where there is a choice, and
    "pa" (the only one accepted) with walls at both ends of u¹.
    """
    m = manifold
    has_pole = not m.periodic[0] and any(_is_pole(m, e) for e in m.domain[0])
    if not m.periodic[0] and not has_pole:
        # walls at both ends of u¹ (an annulus, a cylinder): the structure that extends over
        # a cap, as the azimuthal-block solver takes it — antiperiodic round u² in the
        # coordinate frame, which turns once round the loop (the one R² induces on an annulus)
        if spin_structure not in (None, "pa"):
            raise GridError("a surface with walls at both ends takes the spin structure that "
                            "extends over a cap ('pa' in the coordinate frame, as the axisym "
                            "method): leave spin_structure at its default",
                            params=("spin_structure",))
        spin_structure = "pa"
    if spin_structure is None:
        spin_structure = "pp"
    elif spin_structure not in SPIN_STRUCTURES:
        raise GridError(f"unknown spin structure {spin_structure!r} (choose from "
                        f"{', '.join(SPIN_STRUCTURES)})")
    elif has_pole and spin_structure != "pp":
        raise GridError("a surface with poles has a unique spin structure: leave "
                        "spin_structure at its default", params=("spin_structure",))
    elif not m.periodic[0] and spin_structure[0] == "a":
        raise GridError("the first coordinate is not periodic: its letter of the spin "
                        "structure must be 'p'")
    lift1 = 1 if spin_structure[0] == "a" else 0
    lift2 = (1 if spin_structure[1] == "a" else 0) + _pole_winding(m)
    return lift1, lift2


def grid_shape(manifold: Manifold, n1: int) -> tuple[int, int]:
    """(n1, n2): n2 makes the cells square where the u² circles are longest."""
    m = manifold
    (lo1, hi1), (lo2, hi2) = m.domain
    u1 = np.linspace(lo1, hi1, 257)[1:-1]
    g = m.metric_at(u1, np.full_like(u1, 0.5 * (lo2 + hi2)))
    length1 = np.trapezoid(np.sqrt(g[..., 0, 0]), u1) * (hi1 - lo1) / (u1[-1] - u1[0])
    length2 = np.max(np.sqrt(g[..., 1, 1])) * (hi2 - lo2)
    return int(n1), max(3, int(round(n1 * length2 / length1)))


def grid_bundle(manifold: Manifold, n1: int, n2: int | None = None,
                spin_structure: str | None = None, fields: Fields | None = None, *,
                hbar: float = 1.0, mass: float = 1.0) -> DiscreteBundle:
    """The finite-volume bundle on an n1 × n2 cell grid of an orthogonal chart.

    The second coordinate must be periodic; the first is periodic (torus-like), or its ends
    are poles (closed off, no node there) or boundaries (Dirichlet: ψ = 0 on the boundary
    face, through a ghost node per boundary cell). Non-orthogonal charts are refused with a
    pointer to the mesh method. ``n2`` defaults to :func:`grid_shape`. ``fields`` fill the
    bundle's ``phases`` and ``potential`` (energy units, given ``hbar`` and ``mass``;
    :mod:`.fields_bundle`): faces are the plaquettes and pole caps, fluxes by 4 × 4
    Gauss–Legendre (:func:`grid_face_quadrature`), K and H exact at the nodes.
    """
    m = manifold
    if m.dim != 2 or m.domain is None:
        raise GridError("the grid method needs a surface with a coordinate domain")
    if not m.periodic[1]:
        raise GridError("the grid method needs the second coordinate to be periodic")
    if n2 is None:
        n1, n2 = grid_shape(m, n1)
    if n1 < 3 or n2 < 3:
        raise GridError(f"grid too small ({n1} x {n2} cells)")
    lift1, lift2 = spin_structure_lifts(m, spin_structure)
    (lo1, hi1), (lo2, hi2) = m.domain
    h1, h2 = (hi1 - lo1) / n1, (hi2 - lo2) / n2
    c1 = lo1 + (np.arange(n1) + 0.5) * h1
    c2 = lo2 + (np.arange(n2) + 0.5) * h2

    # orthogonality check on the cell centres
    U1, U2 = np.meshgrid(c1, c2, indexing="ij")
    g = m.metric_at(U1, U2)
    off = np.abs(g[..., 0, 1]) / np.sqrt(g[..., 0, 0] * g[..., 1, 1])
    if np.max(off) > ORTHOGONALITY_TOLERANCE:
        raise GridError("the chart is not orthogonal (g_12 ≠ 0), which this finite-volume "
                        "grid does not handle: use method mesh", params=("method",))

    def sqrt_g(i: int, u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
        return np.sqrt(m.metric_at(u1, u2)[..., i, i])

    node = np.arange(n1 * n2).reshape(n1, n2)

    # cell areas: tensor Gauss–Legendre
    x1, w1 = _gauss(c1 - h1 / 2, c1 + h1 / 2)               # (n1, q)
    x2, w2 = _gauss(c2 - h2 / 2, c2 + h2 / 2)               # (n2, q)
    A = m.volume_element_at(x1[:, None, :, None], x2[None, :, None, :])
    area = np.einsum("iq,jr,ijqr->ij", w1, w2, A)

    def u1_links(a1: np.ndarray, b1: np.ndarray, face1: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Conductance and ρ of u¹-links from centres a1 to b1 (path along u¹ at each u²_j),
        through the face at u¹ = face1."""
        s2, ws2 = _gauss(c2 - h2 / 2, c2 + h2 / 2)
        face = np.einsum("jr,ijr->ij", ws2, sqrt_g(1, face1[:, None, None], s2[None]))
        p1, wp1 = _gauss(a1, b1)
        P1, P2 = p1[:, None, :], c2[None, :, None]
        dist = np.einsum("iq,ijq->ij", wp1, sqrt_g(0, P1, P2))
        # ρ_ab, transport from b to a: ∫_b^a ω = −∫_a^b ω_1 du¹
        rho = -np.einsum("iq,ijq->ij", wp1, m.connection_form_at(P1, P2)[..., 0, 1, 0])
        return face / dist, rho

    # u¹-links (i, j) – (i+1, j); on a periodic u¹ the last wraps round
    edges, weights, angles = [], [], []
    if m.periodic[0]:
        w_1, rho1 = u1_links(c1, c1 + h1, c1 + h1 / 2)
        rho1[-1] -= 2 * math.pi * lift1
        edges.append(np.stack([node.ravel(), np.roll(node, -1, axis=0).ravel()], axis=1))
    else:
        w_1, rho1 = u1_links(c1[:-1], c1[1:], c1[:-1] + h1 / 2)
        edges.append(np.stack([node[:-1].ravel(), node[1:].ravel()], axis=1))
    weights.append(w_1.ravel())
    angles.append(rho1.ravel())

    # u²-links (i, j) – (i, j+1), the last one wrapping round
    s1, ws1 = _gauss(c1 - h1 / 2, c1 + h1 / 2)              # face extent in u¹
    face2 = np.einsum("iq,ijq->ij", ws1,
                      sqrt_g(0, s1[:, None, :], (c2 + h2 / 2)[None, :, None]))
    p2, wp2 = _gauss(c2, c2 + h2)                           # (n2, q)
    Q1, Q2 = c1[:, None, None], p2[None]
    dist2 = np.einsum("jq,ijq->ij", wp2, sqrt_g(1, Q1, Q2))
    rho2 = -np.einsum("jq,ijq->ij", wp2, m.connection_form_at(Q1, Q2)[..., 0, 1, 1])
    rho2[:, -1] -= 2 * math.pi * lift2
    edges.append(np.stack([node.ravel(), np.roll(node, -1, axis=1).ravel()], axis=1))
    weights.append((face2 / dist2).ravel())
    angles.append(rho2.ravel())

    xyz = m.embed(U1, U2).reshape(-1, 3) if m.embedding is not None else np.zeros((n1 * n2, 3))
    cell_mass = area.ravel()
    coords = np.stack([U1, U2], -1).reshape(-1, 2)
    dirichlet = None
    # boundary ends of a non-periodic u¹: a ghost node on each boundary face, held at ψ = 0
    ghosts = []
    if not m.periodic[0]:
        for end, row in ((lo1, 0), (hi1, n1 - 1)):
            if _is_pole(m, end):
                continue
            w_b, rho_b = u1_links(c1[[row]], np.array([end]), np.array([end]))
            ghost = n1 * n2 + len(ghosts) * n2 + np.arange(n2)
            ghosts.append(end)
            edges.append(np.stack([node[row], ghost], axis=1))
            weights.append(np.abs(w_b.ravel()))
            angles.append(rho_b.ravel())
    if ghosts:
        n_ghost = len(ghosts) * n2
        gu = np.concatenate([np.stack([np.full(n2, e), c2], -1) for e in ghosts])
        gxyz = m.embed(gu[:, 0], gu[:, 1]) if m.embedding is not None else np.zeros((n_ghost, 3))
        xyz = np.concatenate([xyz, gxyz])
        cell_mass = np.concatenate([cell_mass, np.full(n_ghost, np.min(cell_mass))])
        coords = np.concatenate([coords, gu])
        dirichlet = np.concatenate([np.zeros(n1 * n2, bool), np.ones(n_ghost, bool)])
    bundle = DiscreteBundle(
        xyz=xyz, mass=cell_mass, edges=np.concatenate(edges), weights=np.concatenate(weights),
        angles=np.concatenate(angles), dirichlet=dirichlet,
        info={"method": "grid", "shape": (n1, n2), "coords": coords,
              "spin_structure": spin_structure or "pp", "periodic": bool(m.periodic[0]),
              "poles": tuple(not m.periodic[0] and _is_pole(m, e) for e in (lo1, hi1))},
    )
    if fields is None or fields.trivial:
        return bundle
    from .fields_bundle import apply_fields, chart_mean_curvature

    def curvatures() -> tuple[np.ndarray, np.ndarray]:
        u = bundle.info["coords"]
        return m.gaussian_curvature_at(u[:, 0], u[:, 1]), chart_mean_curvature(m, *u.T)

    closed = m.periodic[0] or all(bundle.info["poles"])
    return apply_fields(bundle, fields, hbar=hbar, mass=mass,
                        complex_=lambda: grid_face_complex(bundle),
                        quadrature=lambda: grid_face_quadrature(m, bundle),
                        curvatures=curvatures, coords=coords, manifold=m,
                        surface_area=None if closed else m.integrate())


def plaquette_holonomy(bundle: DiscreteBundle) -> np.ndarray:
    """The holonomy of every plaquette of a grid bundle: Σ of the transport angles round
    the dual cells (cell centres (i, j), (i+1, j), (i+1, j+1), (i, j+1), counter-clockwise in
    (u¹, u²)) and round each pole (the first or last row of centres), each taken in (−π, π].

    By Stokes each is ∫K dA over the region it encloses (to quadrature accuracy), so on a
    closed surface their sum is 2πχ: Gauss–Bonnet for the discrete connection.
    """
    import scipy.sparse as sps

    n1, n2 = bundle.info["shape"]
    n = n1 * n2
    i, j = bundle.edges.T
    inner = (i < n) & (j < n)                    # ghost nodes (boundary) are not in a loop
    # A[b, a]: the angle of the transport a → b (an edge (i, j) stores ρ_ij, j → i)
    A = sps.coo_matrix((np.concatenate([bundle.angles[inner], -bundle.angles[inner]]),
                        (np.concatenate([i[inner], j[inner]]),
                         np.concatenate([j[inner], i[inner]]))), shape=(n, n)).tocsr()

    def loop(nodes: np.ndarray) -> np.ndarray:      # (loops, length), walked in order
        nxt = np.roll(nodes, -1, axis=1)
        total = np.asarray(A[nxt.ravel(), nodes.ravel()]).reshape(nodes.shape).sum(axis=1)
        return (total + math.pi) % (2 * math.pi) - math.pi

    node = np.arange(n).reshape(n1, n2)
    rows = n1 if bundle.info["periodic"] else n1 - 1
    a = node[:rows]
    b = np.roll(node, -1, axis=0)[:rows]
    cells = np.stack([a, b, np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)], -1)
    parts = [loop(cells.reshape(-1, 4))]
    north, south = bundle.info["poles"]
    # the pole caps, each with the cap on the left (counter-clockwise in (u¹, u²), as the
    # cells): u² increasing round the low end of u¹, decreasing round the high end
    if north:
        parts.append(loop(node[0][None]))
    if south:
        parts.append(loop(node[-1, ::-1][None]))
    return np.concatenate(parts)


def grid_total_holonomy(bundle: DiscreteBundle) -> float:
    """Σ of :func:`plaquette_holonomy`: 2πχ on a closed surface."""
    return float(np.sum(plaquette_holonomy(bundle)))


def grid_face_complex(bundle: DiscreteBundle) -> FaceComplex:
    """The plaquettes (cell centres (i, j), (i+1, j), (i+1, j+1), (i, j+1), counter-clockwise
    in (u¹, u²), the frame's orientation) and pole caps of a grid bundle as signed cycles of
    its edges (:class:`~.fields_bundle.FaceComplex`; the loops of :func:`plaquette_holonomy`).

    Edge layout of :func:`grid_bundle`: u¹-links (i, j)–(i+1, j) first, number i·n2 + j,
    then u²-links (i, j)–(i, j+1), number E1 + i·n2 + j; ghost links belong to no face.
    """
    from .fields_bundle import FaceComplex

    n1, n2 = bundle.info["shape"]
    periodic = bundle.info["periodic"]
    E1 = n1 * n2 if periodic else (n1 - 1) * n2
    i, j = np.meshgrid(np.arange(n1 if periodic else n1 - 1), np.arange(n2), indexing="ij")
    i, j = i.ravel(), j.ravel()
    # walking an edge (a, b) from a to b is against its transport b → a: sign −1
    edge = [i * n2 + j, E1 + ((i + 1) % n1) * n2 + j, i * n2 + (j + 1) % n2, E1 + i * n2 + j]
    sign = [-1, -1, 1, 1]
    face = [np.arange(len(i))] * 4
    nf = len(i)
    north, south = bundle.info["poles"]
    for at, row, sg in ((north, 0, -1), (south, n1 - 1, 1)):
        if at:              # u² increasing round the low end of u¹, decreasing at the high
            edge.append(E1 + row * n2 + np.arange(n2))
            sign.append(sg)
            face.append(np.full(n2, nf))
            nf += 1
    sign = [np.full(len(e), s) for e, s in zip(edge, sign, strict=True)]
    return FaceComplex(face=np.concatenate(face), edge=np.concatenate(edge),
                       sign=np.concatenate(sign), n_faces=nf, n_edges=len(bundle.edges))


def grid_face_quadrature(manifold: Manifold, bundle: DiscreteBundle) -> FaceQuadrature:
    """4 × 4 Gauss–Legendre points (weights · √g) on every face of
    :func:`grid_face_complex`: a plaquette is [c¹_i, c¹_i + h1] × [c²_j, c²_j + h2] between
    cell centres, a pole cap the strip between the pole and the first (last) row of centres,
    split at the cell faces in u². Error O(h⁸) per face for a smooth field: far below the
    grid's O(h²). Coordinates are wrapped into the domain (a periodic chart's formula is read
    on the surface, not beyond the seam)."""
    from .fields_bundle import FaceQuadrature

    m = manifold
    n1, n2 = bundle.info["shape"]
    (lo1, hi1), (lo2, hi2) = m.domain
    h1, h2 = (hi1 - lo1) / n1, (hi2 - lo2) / n2
    c1 = lo1 + (np.arange(n1) + 0.5) * h1
    c2 = lo2 + (np.arange(n2) + 0.5) * h2
    rows = n1 if bundle.info["periodic"] else n1 - 1
    boxes = [(np.repeat(c1[:rows], n2), np.repeat(c1[:rows] + h1, n2),
              np.tile(c2, rows), np.tile(c2 + h2, rows))]
    north, south = bundle.info["poles"]
    edges2 = lo2 + np.arange(n2) * h2
    for at, a, b in ((north, lo1, c1[0]), (south, c1[-1], hi1)):
        if at:
            boxes.append((np.full(n2, a), np.full(n2, b), edges2, edges2 + h2))
    a1, b1, a2, b2 = (np.concatenate(x) for x in zip(*boxes, strict=True))
    face = np.concatenate([np.arange(rows * n2)] + [rows * n2 + k + np.zeros(n2, int)
                                                    for k in range(len(boxes) - 1)])
    x1, w1 = _gauss(a1, b1)
    x2, w2 = _gauss(a2, b2)
    u1 = np.broadcast_to(x1[:, :, None], x1.shape + (_QUAD,)).reshape(len(face), -1)
    u2 = np.broadcast_to(x2[:, None, :], x1.shape + (_QUAD,)).reshape(len(face), -1)
    w = (w1[:, :, None] * w2[:, None, :]).reshape(len(face), -1)
    for u, (lo, hi), per in ((u1, (lo1, hi1), m.periodic[0]), (u2, (lo2, hi2), True)):
        if per:
            u[...] = lo + np.mod(u - lo, hi - lo)
    weight = (w * m.volume_element_at(u1, u2)).ravel()
    u = np.stack([u1.ravel(), u2.ravel()], 1)
    xyz = m.embed(u[:, 0], u[:, 1]) if m.embedding is not None else np.zeros((len(u), 3))
    return FaceQuadrature(face=np.repeat(face, u1.shape[1]), weight=weight, coords=u,
                          xyz=xyz)

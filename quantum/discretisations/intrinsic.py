"""Intrinsic Delaunay triangulations of a mesh, and their cotan / Levi-Civita bundles.

The cotan weight of an edge, ½(cot α + cot β) of its two opposite angles, is negative when
α + β > π, and a mesh with such edges (obtuse and sliver triangles, folds) can give a Dirichlet
form that is not positive. The intrinsic Delaunay triangulation (Bobenko–Springborn;
Fisher–Springborn–Bobenko–Schröder, "An algorithm for the construction of intrinsic Delaunay
triangulations", as geometry-central does it) has the same vertices and the same flat
cone metric — the mesh's triangles, developed — but other edges: geodesics of that metric,
found by flipping every edge that is not locally Delaunay (α + β > π) until none is left.
Every weight is then ≥ 0 and the form is positive; the geometry is unchanged, so the operator
converges to the same limit, and on a Delaunay mesh it *is* today's operator (no flip).

Only edge lengths are needed for the flips: the flipped edge of the quad (i, l, j, k) is laid
out in the plane from the five lengths. Written on numpy rather than a library: potpourri3d
(geometry-central; wheels) builds the same triangulation but exposes only its own operators
(no edges, signposts or lifts for a spin structure or a magnetic field), and a flip queue over
halfedges is short. On tests/data/spot.obj (281 flips) the s = 1 operator built here, with the
given mesh's vertex areas as masses as potpourri3d uses them, has the levels of potpourri3d's
intrinsic-Delaunay connection Laplacian to 6e-15.

**Transports.** Each vertex keeps its tangent polar coordinate ("signposts", as in
geometry-central): the angle φ of every outgoing intrinsic edge, the corner angles accumulated
counter-clockwise from the *given* mesh's reference edge and rescaled by 2π/Θ_v (Θ_v the angle
sum). A new edge k→l in the face (k, i, l) gets φ(k→l) = φ(k→i) + α_k·2π/Θ_k. The transport
along an intrinsic edge is then that of the given mesh's edges (:mod:`.mesh`),
ρ_ij = φ_ij − φ_ji + π, and since the vertex frames are the given mesh's, everything tied to
them (packet frames, the coordinate-frame angles of the torus's spin structure) still holds.

**Spin structure.** The given mesh's lifted angles (a spin structure) are carried through the
flips: the four outer edges of a flipped quad keep theirs, and the new edge takes the 2π lift
that makes one new face's holonomy exactly its curvature K_f = Σ α_c·2π/Θ_c − π; the other's
is then exact too (the two faces' K_f and the quad's boundary holonomy are unchanged by a
flip), or carries the remainder if it was the root face. Loop holonomies are unchanged, so the
spin structure — the torus's chosen one included — survives.

**Masses** are the barycentric (one third per corner) lumped areas of the *intrinsic*
triangles: flips change the vertex areas (not the total), and the lumped mass matrix goes with
the triangles the cotan weights come from. (potpourri3d keeps the given areas; the two differ
at O(h²): on spot.obj by ≤ 3e-4 in the s = 1 levels, on the issue's jittered icosphere 0.6303%
against 0.6308% largest level error.)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..bundle import DiscreteBundle
from .mesh_checks import (
    HalfedgeFaces,
    MeshError,
    _check_face_holonomies,
    edge_numbering,
    primary_halfedges,
)

__all__ = ["IntrinsicTriangulation", "flip_to_delaunay", "intrinsic_bundle", "primary_halfedges",
           "DELAUNAY_TOLERANCE"]

# An edge is flipped when cot α + cot β < −tol. Exactly cocircular quads (a rectangle's
# diagonal: cot sum 0 to rounding, ~1e-16·|cot|) must not flip back and forth; 1e-10 is far
# above that rounding and far below any weight that matters (weights are O(1)).
DELAUNAY_TOLERANCE = 1e-10


def _area(a: float, b: float, c: float) -> float:
    """Area of the triangle with sides a, b, c (Kahan's stable Heron; 0 if degenerate)."""
    a, b, c = sorted((a, b, c), reverse=True)
    q = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.25 * math.sqrt(q) if q > 0 else 0.0


def _areas(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Vectorised :func:`_area`."""
    s = -np.sort(-np.stack([a, b, c]), axis=0)
    a, b, c = s
    q = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))
    return 0.25 * np.sqrt(np.maximum(q, 0.0))


@dataclass(frozen=True, eq=False)
class IntrinsicTriangulation(HalfedgeFaces):
    """A triangulation of a mesh's vertices by intrinsic edges (the duck type of the
    :class:`~.mesh.TriangleMesh` attributes that :mod:`.fields_bundle` reads).

    Halfedge h = 3f + c runs from ``faces[f, c]`` to ``faces[f, (c+1) % 3]``; ``lengths``,
    ``signposts`` (φ at the tail, rescaled to 2π per vertex), ``lifted`` (the lifted
    transport angle tail → head, ρ_{head,tail}) and ``chords`` (head minus tail in R³, across
    seams through the developed faces) are per halfedge. ``coords`` are the chart coordinates
    of the vertices where the mesh has them. ``n_flips`` counts the flips; ``unflippable``
    the edges of the operator (not both ends on the boundary) still not Delaunay: boundary
    edges with an obtuse opposite angle and an interior end, or a quad too degenerate to flip
    (a face glued to itself). Loops and vertices of degree 1 or 2 can occur (a Δ-complex).
    """

    vertices: np.ndarray
    faces: np.ndarray
    twin: np.ndarray
    lengths: np.ndarray
    signposts: np.ndarray
    lifted: np.ndarray
    chords: np.ndarray
    n_flips: int
    unflippable: int
    coords: np.ndarray | None = None

    @property
    def halfedge_vectors(self) -> np.ndarray:
        return self.chords

    @cached_property
    def corner_positions(self) -> np.ndarray:
        """(F, 3, 3): the corners of each intrinsic face, chained by the chords (the flat
        chordal triangle in R³, for normals only)."""
        c = self.chords.reshape(-1, 3, 3)
        p0 = self.vertices[self.faces[:, 0]]
        return np.stack([p0, p0 + c[:, 0], p0 + c[:, 0] + c[:, 1]], axis=1)

    @cached_property
    def face_areas(self) -> np.ndarray:
        L = self.lengths.reshape(-1, 3)
        return _areas(L[:, 0], L[:, 1], L[:, 2])

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """α[h], the angle at the tail of h (between h and the previous halfedge reversed),
        by the law of cosines: atan2(4A, a² + b² − c²)."""
        L = self.lengths.reshape(-1, 3)
        a, b, c = L, np.roll(L, 1, axis=1), np.roll(L, -1, axis=1)
        four_area = np.broadcast_to(4 * self.face_areas[:, None], L.shape)
        return np.arctan2(four_area, a * a + b * b - c * c).reshape(-1)

    @cached_property
    def cotan_weights(self) -> np.ndarray:
        """Per halfedge: ½ cot of the angle opposite it (the edge's weight is the sum over
        its halfedges)."""
        h = np.arange(len(self.tails))
        opp = 3 * (h // 3) + (h % 3 + 2) % 3
        return 0.5 / np.tan(self.corner_angles[opp])


def flip_to_delaunay(mesh, signposts: np.ndarray, lifted: np.ndarray, theta: np.ndarray,
                     boundary: np.ndarray, *, tol: float = DELAUNAY_TOLERANCE,
                     max_flips: int | None = None) -> IntrinsicTriangulation:
    """Flip the intrinsic edges of ``mesh`` (a validated TriangleMesh) until every interior
    edge is locally Delaunay (cot α + cot β ≥ −tol).

    ``signposts`` (3F,) are φ of the given halfedges (rescaled), ``lifted`` (3F,) their lifted
    transports ρ_{head,tail}, ``theta`` (V,) the angle sums, ``boundary`` (V,) the boundary
    mask. A flip queue over halfedges: after a flip only the quad's four outer edges can change
    their status. Flipping a non-Delaunay edge strictly lowers the Dirichlet energy of the
    piecewise-linear interpolation, so the loop ends; ``max_flips`` (default 50 per edge, far
    above the O(E) seen in practice) guards it anyway.
    """
    # numpy arrays indexed one element at a time: the flips are few (O(E) at worst, ~4% of
    # the edges on the jittered sphere) and Python lists of 10⁶-vertex meshes would
    # take gigabytes
    F = mesh.faces.reshape(-1).copy()
    tw = mesh.twin.copy()
    ch = np.array(mesh.halfedge_vectors, dtype=float)
    L = np.linalg.norm(ch, axis=1)
    sp = np.array(signposts, dtype=float)
    rh = np.array(lifted, dtype=float)
    scale = 2 * math.pi / np.asarray(theta, float)
    bnd = np.asarray(boundary, bool)
    deg = np.bincount(F, minlength=mesh.n_vertices)
    n_he = len(F)
    cap = 50 * n_he if max_flips is None else int(max_flips)

    def cot_sum(h: int) -> float:
        t = int(tw[h])
        if t < 0:
            return math.inf
        s = 0.0
        for g in (h, t):
            f3, c = g - g % 3, g % 3
            a, b, c2 = float(L[g]), float(L[f3 + (c + 1) % 3]), float(L[f3 + (c + 2) % 3])
            area = _area(a, b, c2)
            if area <= 0:
                return -math.inf
            s += (b * b + c2 * c2 - a * a) / (4 * area)
        return s

    def angle(a: float, b: float, c: float) -> float:
        """The angle between sides a and b, opposite c."""
        return math.atan2(4 * _area(a, b, c), a * a + b * b - c * c)

    # the initial queue: every edge that is not Delaunay now (vectorised, one per edge)
    h = np.arange(n_he)
    cot = 1.0 / np.tan(mesh.corner_angles[3 * (h // 3) + (h % 3 + 2) % 3])
    w0 = np.where(tw >= 0, cot + cot[np.maximum(tw, 0)], np.inf)
    queue = deque(np.flatnonzero((w0 < -tol) & (F < F[np.maximum(tw, 0)])).tolist())
    flips = 0
    while queue:
        h = queue.popleft()
        if cot_sum(h) >= -tol:
            continue
        t = int(tw[h])
        f0, f1 = h - h % 3, t - t % 3
        h1, h2 = f0 + (h % 3 + 1) % 3, f0 + (h % 3 + 2) % 3
        t1, t2 = f1 + (t % 3 + 1) % 3, f1 + (t % 3 + 2) % 3
        i, j, k, lv = int(F[h]), int(F[h1]), int(F[h2]), int(F[t2])
        # a face glued to itself, or a flip leaving i or j with no edge, is not made. Loops
        # (k = l) and degrees 1 and 2 are valid in a Δ-complex, and needed where a fold puts
        # a vertex inside a single triangle of its neighbours (then two outer halfedges of
        # the quad are twins: the moves below map them together)
        if f0 == f1 or deg[i] <= 1 or deg[j] <= 1:
            continue
        if flips >= cap:
            raise MeshError(f"intrinsic Delaunay flips did not terminate ({flips} flips)")
        lij, ljk, lki, lil, llj = (float(L[g]) for g in (h, h1, h2, t1, t2))
        # lay out the quad: i at 0, j on the x axis, k above, l below
        xk = (lij * lij + lki * lki - ljk * ljk) / (2 * lij)
        yk = 2 * _area(lij, ljk, lki) / lij
        xl = (lij * lij + lil * lil - llj * llj) / (2 * lij)
        yl = -2 * _area(lij, llj, lil) / lij
        lkl = math.hypot(xk - xl, yk - yl)
        # new faces A = (k, i, l) in slot f0, B = (l, j, k) in slot f1
        ak, ai, al = angle(lki, lkl, lil), angle(lki, lil, lkl), angle(lil, lkl, lki)
        bl, bj, bk = angle(llj, lkl, ljk), angle(llj, ljk, lkl), angle(ljk, lkl, llj)
        sp_kl = sp[h2] + ak * scale[k]
        sp_lk = sp[t2] + bl * scale[lv]
        rho = (sp_lk - sp_kl + math.pi + math.pi) % (2 * math.pi) - math.pi  # k → l
        KA = (ak * scale[k] + ai * scale[i] + al * scale[lv]) - math.pi
        KB = (bl * scale[lv] + bj * scale[j] + bk * scale[k]) - math.pi
        if not (bnd[k] or bnd[i] or bnd[lv]) or (bnd[lv] or bnd[j] or bnd[k]):
            n = round((rh[h2] + rh[t1] - rho - KA) / (2 * math.pi))  # face A exact
        else:
            n = round((KB - rh[t2] - rh[h1] - rho) / (2 * math.pi))  # face B exact
        rho += 2 * math.pi * n
        vec = ch[h2] + ch[t1]
        moved = [(f0, h2), (f0 + 1, t1), (f1, t2), (f1 + 1, h1)]
        new_slot = {s: p for p, s in moved}
        old = {s: (F[s], tw[s], L[s], sp[s], rh[s], ch[s].copy()) for _, s in moved}
        for p, s in moved:
            F[p], o, L[p], sp[p], rh[p], ch[p] = old[s]
            o = int(o)
            if o in new_slot:                        # its twin moves too
                tw[p] = new_slot[o]
            else:
                tw[p] = o
                if o >= 0:
                    tw[o] = p
        a, b = f0 + 2, f1 + 2                        # l → k in A, k → l in B
        F[a], F[b] = lv, k
        tw[a], tw[b] = b, a
        L[a] = L[b] = lkl
        sp[a], sp[b] = sp_lk, sp_kl
        rh[b], rh[a] = rho, -rho
        ch[b], ch[a] = vec, -vec
        deg[i] -= 1
        deg[j] -= 1
        deg[k] += 1
        deg[lv] += 1
        flips += 1
        queue.extend((f0, f0 + 1, f1, f1 + 1))
    tri = IntrinsicTriangulation(
        vertices=mesh.vertices, faces=np.asarray(F, dtype=np.int64).reshape(-1, 3),
        twin=np.asarray(tw, dtype=np.int64), lengths=np.asarray(L), signposts=np.asarray(sp),
        lifted=np.asarray(rh), chords=np.asarray(ch).reshape(-1, 3), n_flips=flips,
        unflippable=0, coords=getattr(mesh, "coords", None))
    w = tri.cotan_weights
    wt = w + np.where(tri.twin >= 0, w[np.maximum(tri.twin, 0)], 0.0)
    object.__setattr__(tri, "unflippable", int(np.count_nonzero(
        (wt < -0.5 * tol) & primary_halfedges(tri.tails, tri.heads, tri.twin)
        & ~(np.asarray(boundary)[tri.tails] & np.asarray(boundary)[tri.heads]))))
    return tri


def intrinsic_bundle(mesh, bundle: DiscreteBundle
                     ) -> tuple[DiscreteBundle, IntrinsicTriangulation]:
    """The bundle of the intrinsic Delaunay triangulation of ``mesh``, from its bundle as
    given (:func:`~.mesh.mesh_bundle` with ``intrinsic=False``; its spin structure and
    vertex frames are kept). Returns the bundle and the triangulation (for fields)."""
    info = bundle.info
    e_of, s_of = info["halfedge_edge"], info["halfedge_sign"]
    boundary = np.zeros(bundle.n_nodes, bool) if bundle.dirichlet is None else bundle.dirichlet
    theta = np.bincount(mesh.tails, weights=mesh.corner_angles, minlength=mesh.n_vertices)
    tri = flip_to_delaunay(mesh, info["halfedge_angle"], s_of * bundle.angles[e_of], theta,
                           boundary)
    if tri.n_flips == 0:
        # a Delaunay mesh: the operator is the given one, bit for bit (its weights and areas
        # from the 3D vectors, not the lengths: the same to rounding, and 1.4 s less at 10⁶
        # vertices)
        return replace(bundle, info=dict(info, intrinsic=True, intrinsic_faces=tri.faces,
                                         intrinsic_flips=0)), tri
    tail, head, twin = tri.tails, tri.heads, tri.twin
    primary, hp, edges, edge_of_he, paired = edge_numbering(tail, head, twin)
    w = tri.cotan_weights
    weights = w[hp].copy()
    weights[paired] += w[twin[hp][paired]]
    sign_he = np.where(primary, -1.0, 1.0)
    lifted = -tri.lifted[hp]                         # ρ_ij of edge (tail, head) = −ρ_{head,tail}
    # the carried lifts against the signposts (mod 2π), and the spin structure
    phi = tri.signposts
    back = np.where(twin >= 0, phi[np.maximum(twin, 0)], 0.0)
    inner = ~(boundary[tail] | boundary[head])
    dev = (back - phi + math.pi) - tri.lifted        # ρ_{head,tail} from the signposts
    dev = (dev + math.pi) % (2 * math.pi) - math.pi
    if np.max(np.abs(dev[inner & (twin >= 0)]), initial=0.0) > 1e-6:
        raise MeshError("intrinsic flips: transports disagree with the signposts")
    scale = 2 * math.pi / theta
    K_f = (tri.corner_angles * scale[tail]).reshape(-1, 3).sum(axis=1) - math.pi
    constrained = ~boundary[tri.faces].any(axis=1)
    if bundle.spinor_ok:
        _check_face_holonomies(lifted[edge_of_he] * sign_he, K_f, constrained,
                               info["euler_characteristic"])
    areas = np.bincount(tri.faces.reshape(-1), weights=np.repeat(tri.face_areas / 3, 3),
                        minlength=tri.n_vertices)
    new_info = dict(info, face_curvature=K_f, constrained_faces=constrained,
                    halfedge_edge=edge_of_he, halfedge_sign=sign_he,
                    halfedge_angle=tri.signposts, intrinsic=True,
                    intrinsic_faces=tri.faces, intrinsic_flips=tri.n_flips)
    out = DiscreteBundle(xyz=bundle.xyz, mass=areas, edges=edges, weights=weights,
                         angles=lifted, dirichlet=bundle.dirichlet,
                         spinor_ok=bundle.spinor_ok, info=new_info)
    return out, tri

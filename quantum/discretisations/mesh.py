"""Triangle meshes as discrete bundles: cotan conductances and Levi-Civita transport.

Nodes are the vertices, with lumped (barycentric) areas. Each vertex carries an intrinsic
tangent frame: the outgoing edges are given angles φ_ij by accumulating the corner angles
counter-clockwise, rescaled by 2π/Θ_i (Θ_i the angle sum at i), starting from a reference edge.
The Levi-Civita transport along an edge carries the direction i→j at i to the direction "away
from i" at j, so a vector at angle α in j's frame arrives at angle α + ρ_ij in i's frame with

    ρ_ij = φ_ij − φ_ji + π,

and the holonomy round a face is its share of the curvature, K_f = Σ_corners α_c·2π/Θ_c − π
(ΣK_f = 2πχ). Everything is intrinsic (edge lengths and angles), so a rigid motion of the
mesh cannot change the operator.

Half-integer spin needs more: e^{isρ} depends on ρ modulo 4π. The angles are lifted, edge by
edge along a spanning tree of the dual graph, so that every face holonomy is exactly K_f as a
real number except at the root face, which then carries K_root − 2πχ; on a closed orientable
mesh χ is even and e^{−2πisχ} = 1, so every face holonomy of e^{isρ} is e^{isK_f}. This is a
spin structure (the one whose loop lifts vanish on the tree's complement); principal square
roots of the integer-spin transports would not be one, and give a wrong spectrum.

By default :func:`mesh_bundle` then moves the bundle to the mesh's intrinsic Delaunay
triangulation (:mod:`.intrinsic`: same vertices and metric, edges flipped until every cotan
weight is ≥ 0, so the form is positive on any mesh; the vertex frames, hence the gauge, and the
spin structure carried through the flips; nothing changes on a Delaunay mesh), and reports on
the mesh (:mod:`.mesh_report`, in ``info["mesh_report"]``). ``intrinsic=False`` is the mesh as
given (:func:`given_bundle`). ``info["faces"]`` stays the given faces (frames, plots);
``info["intrinsic_faces"]`` and the halfedge arrays are the triangulation's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..bundle import DiscreteBundle
from ..fields import Fields
from .mesh_checks import (
    HalfedgeFaces,
    MeshError,
    _check_face_holonomies,
    _edge_problem,
    _fans_per_vertex,
    _lift_spin_structure,
    _row_keys,
    check_spin_structure,
    edge_numbering,
)

__all__ = ["TriangleMesh", "MeshError", "icosphere", "jittered_icosphere", "geodesic_sphere",
           "mesh_bundle",
           "given_bundle", "delaunay_bundle", "face_holonomy",
           "total_holonomy", "check_spin_structure"]


@dataclass(frozen=True, eq=False)
class TriangleMesh(HalfedgeFaces):
    """An oriented manifold triangle mesh, closed or with boundary: vertices (V, 3), faces (F, 3).

    Halfedge h = 3f + c runs from ``faces[f, c]`` to ``faces[f, (c+1) % 3]``. Construction
    checks the index ranges only; :meth:`validate` (called by :func:`mesh_bundle`) checks the
    rest and names the first problem it finds.

    ``offsets`` (F, 3, 3), optional, makes the mesh live in R³ modulo translations: face f's
    corner c sits at ``vertices[faces[f, c]] + offsets[f, c]``. A periodic height field
    z = h(x, y) needs it: its seams close up only modulo the periods (x + Lx, y + Ly), and a
    triangle across a seam built from the vertices alone would span the whole domain. All
    geometry (angles, areas, edge vectors) is taken from these developed corners, so the
    operator stays intrinsic.
    """

    vertices: np.ndarray
    faces: np.ndarray
    offsets: np.ndarray | None = None

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        f = np.asarray(self.faces)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise MeshError("a mesh needs vertices of shape (V, 3) and triangles (F, 3)")
        if len(f) == 0:
            raise MeshError("the mesh has no faces")
        if not np.all(np.isfinite(v)):
            i = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
            raise MeshError(f"vertex {i} has a non-finite coordinate")
        if not np.issubdtype(f.dtype, np.integer):
            raise MeshError("face indices must be integers")
        f = f.astype(np.int64)
        if f.min() < 0 or f.max() >= len(v):
            bad = int(np.flatnonzero((f < 0).any(axis=1) | (f >= len(v)).any(axis=1))[0])
            raise MeshError(f"face {bad} refers to vertex {int(f[bad].max())}, but the mesh "
                            f"has only {len(v)} vertices")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        if self.offsets is not None:
            o = np.asarray(self.offsets, dtype=float)
            if o.shape != f.shape + (3,) or not np.all(np.isfinite(o)):
                raise MeshError("corner offsets must be finite, of shape (F, 3, 3)")
            object.__setattr__(self, "offsets", o)

    @cached_property
    def corner_positions(self) -> np.ndarray:
        """(F, 3, 3): the corners of every face where the face is developed (vertex
        positions plus ``offsets``)."""
        P = self.vertices[self.faces]
        return P if self.offsets is None else P + self.offsets

    @cached_property
    def halfedge_vectors(self) -> np.ndarray:
        """(3F, 3): head minus tail of every halfedge, within its face."""
        P = self.corner_positions
        return (np.roll(P, -1, axis=1) - P).reshape(-1, 3)

    @cached_property
    def twin(self) -> np.ndarray:
        """The opposite halfedge of every halfedge, −1 on the boundary."""
        n = self.n_vertices
        tail, head = self.tails, self.heads
        rep = np.flatnonzero(tail == head)
        if rep.size:
            f = int(rep[0] // 3)
            raise MeshError(f"face {f} repeats vertex {int(tail[rep[0]])}")
        undirected = np.minimum(tail, head) * n + np.maximum(tail, head)
        # one sort: on an oriented manifold the halfedges of an edge come in consecutive
        # pairs of opposite direction (_edge_problem's searches only name what is wrong)
        order = np.argsort(undirected, kind="stable")
        su = undirected[order]
        pair = su[1:] == su[:-1]
        a, b = order[:-1][pair], order[1:][pair]
        if np.any(pair[1:] & pair[:-1]) or np.any(tail[a] != head[b]):
            raise MeshError(_edge_problem(tail, head, n))
        twin = np.full(len(tail), -1, dtype=np.int64)
        twin[a], twin[b] = b, a
        return twin

    @cached_property
    def boundary_vertices(self) -> np.ndarray:
        """Mask of the vertices on the boundary (ψ = 0 there: Dirichlet)."""
        mask = np.zeros(self.n_vertices, dtype=bool)
        b = self.twin < 0
        mask[self.tails[b]] = True
        mask[self.heads[b]] = True
        return mask

    @property
    def is_closed(self) -> bool:
        return not np.any(self.twin < 0)

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """α[h]: the interior angle at the tail of halfedge h, between h and the previous
        halfedge reversed."""
        a = self.halfedge_vectors.reshape(-1, 3, 3)  # tail → head, (F, 3 corners, 3)
        # tail → previous vertex is the previous halfedge reversed, and |a × b| is twice the
        # face's area at each of its corners: one gather and no cross products (67 → 20 ms
        # at 40,962 vertices)
        dot = -np.einsum("fck,fck->fc", a, np.roll(a, 1, axis=1))
        two_area = np.broadcast_to(2.0 * self.face_areas[:, None], dot.shape)
        return np.arctan2(two_area, dot).reshape(-1)

    @cached_property
    def face_areas(self) -> np.ndarray:
        P = self.corner_positions
        return 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)

    @property
    def total_area(self) -> float:
        return float(np.sum(self.face_areas))

    @property
    def n_edges(self) -> int:
        return int(np.count_nonzero((self.twin < 0) | (self.tails < self.heads)))

    @property
    def euler_characteristic(self) -> int:
        return self.n_vertices - self.n_edges + len(self.faces)

    def validate(self) -> None:
        """Raise MeshError naming the first problem: repeated, duplicate or degenerate faces,
        non-manifold edges or vertices, inconsistent orientation, unused vertices, several
        connected pieces."""
        F = self.faces
        rep = np.flatnonzero((F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0]))
        if rep.size:
            f = int(rep[0])
            raise MeshError(f"face {f} repeats vertex {int(np.bincount(F[f]).argmax())}")
        srt = np.sort(self.faces, axis=1)
        key = _row_keys(srt, self.n_vertices)
        order = np.argsort(key, kind="stable")
        same = np.flatnonzero(key[order[1:]] == key[order[:-1]])
        if same.size:
            f, g = sorted((int(order[same[0]]), int(order[same[0] + 1])))
            raise MeshError(f"faces {f} and {g} are duplicates (same vertices)")
        self.twin  # noqa: B018 — non-manifold edges, orientation
        area = self.face_areas
        scale = np.max(area)
        if not scale > 0 or np.any(area <= 1e-14 * scale):
            f = int(np.argmin(area))
            raise MeshError(f"face {f} is degenerate (zero area)")
        used = np.bincount(self.tails, minlength=self.n_vertices)
        if np.any(used == 0):
            raise MeshError(f"vertex {int(np.flatnonzero(used == 0)[0])} belongs to no face")
        # vertex manifoldness: the faces round each vertex form one fan
        nfans = _fans_per_vertex(self)
        if np.any(nfans > 1):
            v = int(np.flatnonzero(nfans > 1)[0])
            raise MeshError(f"vertex {v} is non-manifold (its faces form {int(nfans[v])} "
                            "separate fans)")
        # connectedness, through the dual graph
        import scipy.sparse as sps
        from scipy.sparse.csgraph import connected_components

        h = np.flatnonzero(self.twin >= 0)
        nf = len(self.faces)
        adj = sps.coo_matrix((np.ones(len(h)), (h // 3, self.twin[h] // 3)), shape=(nf, nf))
        ncomp, _ = connected_components(adj, directed=False)
        if ncomp > 1:
            raise MeshError(f"the mesh is not connected ({ncomp} separate pieces)")

    def rotated(self, rotation: np.ndarray) -> TriangleMesh:
        """The mesh moved by a rotation matrix (an isometry of R³)."""
        R = np.asarray(rotation)
        return TriangleMesh(self.vertices @ R.T, self.faces,
                            None if self.offsets is None else self.offsets @ R.T)


def icosphere(level: int, radius: float = 1.0) -> TriangleMesh:
    """The icosahedron subdivided ``level`` times onto the sphere: 10·4^level + 2 vertices,
    faces oriented with outward normals."""
    if level < 0:
        raise MeshError(f"icosphere level must be ≥ 0, got {level}")
    t = (1 + math.sqrt(5)) / 2
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
                  [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                  [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(level):
        n = len(V)
        e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        key = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
        uniq, inv = np.unique(key, return_inverse=True)
        mid = V[uniq // n] + V[uniq % n]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = (inv + n).reshape(3, -1)                 # midpoints of edges 01, 12, 20
        a, b, c = F.T
        F = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([b, m[1], m[0]], 1),
                            np.stack([c, m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
        V = np.concatenate([V, mid])
    return TriangleMesh(radius * V, F)


def jittered_icosphere(level: int = 5, amplitude: float = 0.18, seed: int = 1) -> TriangleMesh:
    """A deliberately poor unit-sphere mesh (issue 23's test case): the icosphere of ``level``
    with each vertex moved along the sphere by a Gaussian tangent vector of standard deviation
    ``amplitude`` × the mean edge length per component (``seed`` fixed), projected back.
    Level 5, 0.18, seed 1: 5 folded and 4,463 obtuse triangles, 1,128 negative cotan weights."""
    m = icosphere(level)
    V = m.vertices
    E = m.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    h = float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())
    d = np.random.default_rng(seed).normal(size=V.shape)
    d -= np.einsum("vk,vk->v", d, V)[:, None] * V
    W = V + amplitude * h * d
    return TriangleMesh(W / np.linalg.norm(W, axis=1, keepdims=True), m.faces)


def geodesic_sphere(frequency: int, radius: float = 1.0) -> TriangleMesh:
    """The icosahedral geodesic sphere of ``frequency`` n: each icosahedron face cut into n²
    triangles on a flat barycentric grid, projected onto the sphere: 10·n² + 2 vertices, as
    many as the level-L icosphere for n = 2^L (whose recursive projection places them
    differently beyond n = 2), but any n: n = 317 gives 1,004,892 vertices."""
    n = int(frequency)
    if n < 1:
        raise MeshError(f"geodesic sphere frequency must be ≥ 1, got {frequency}")
    ico = icosphere(0)
    V0, F0 = ico.vertices, ico.faces
    # barycentric grid points (i, j) with i + j ≤ n of one face, and the n² triangles on them
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    ok = i + j <= n
    i, j = i[ok], j[ok]
    index = -np.ones((n + 1, n + 1), dtype=np.int64)
    index[i, j] = np.arange(len(i))
    a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = a + b <= n - 1
    tri = [np.stack([index[a[up], b[up]], index[a[up] + 1, b[up]],
                     index[a[up], b[up] + 1]], 1)]
    dn = a + b <= n - 2
    tri.append(np.stack([index[a[dn] + 1, b[dn]], index[a[dn] + 1, b[dn] + 1],
                         index[a[dn], b[dn] + 1]], 1))
    tri = np.concatenate(tri)
    w = np.stack([n - i - j, i, j], 1) / n
    P = np.einsum("pc,fcx->fpx", w, V0[F0]).reshape(-1, 3)
    F = (tri[None] + (np.arange(len(F0)) * len(i))[:, None, None]).reshape(-1, 3)
    # points on shared edges appear once per face: merge them on the integer key of the
    # barycentric combination of icosahedron vertices (exact, unlike rounded coordinates)
    corner = F0[:, None, :].repeat(len(i), 1).reshape(-1, 3)
    wi = np.stack([n - i - j, i, j], 1)[None].repeat(len(F0), 0).reshape(-1, 3)
    key = np.zeros((len(P), 12), dtype=np.int64)
    np.add.at(key, (np.arange(len(P))[:, None].repeat(3, 1), corner), wi)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)                       # keep the first-seen order
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    V = P[first[order]]
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    # each face's corners were listed in the icosahedron face's orientation: outward
    return TriangleMesh(radius * V, rank[inv.reshape(-1)][F])


def _vertex_angles(mesh: TriangleMesh) -> tuple[np.ndarray, np.ndarray]:
    """φ[h] for every halfedge (angle of h in its tail's frame) and the angle sums Θ_v.

    Boundary vertices get φ = 0 on all their halfedges: ψ vanishes there (Dirichlet), so
    their frames never enter the operator.
    """
    alpha = mesh.corner_angles
    tail = mesh.tails
    nv = mesh.n_vertices
    theta = np.bincount(tail, weights=alpha, minlength=nv)
    valence = np.bincount(tail, minlength=nv)
    if np.any(valence == 0):
        raise MeshError(f"vertex {int(np.flatnonzero(valence == 0)[0])} belongs to no face")
    boundary = mesh.boundary_vertices
    scale = 2 * math.pi / theta
    # next outgoing halfedge counter-clockwise round the tail: across the previous halfedge
    h = np.arange(len(tail))
    prev = 3 * (h // 3) + (h % 3 + 2) % 3
    nxt = mesh.twin[prev]
    ref = np.full(nv, -1)
    ref[tail[::-1]] = h[::-1]                        # the first halfedge out of each vertex
    phi = np.zeros(len(tail))
    inner = ~boundary
    cur, acc = ref.copy(), np.zeros(nv)
    seen = np.zeros(len(tail), dtype=bool)
    for step in range(int(valence.max())):
        active = inner & (step < valence)
        phi[cur[active]] = acc[active]
        seen[cur[active]] = True
        acc[active] += alpha[cur[active]] * scale[active]
        cur[active] = nxt[cur[active]]
    if np.any(~seen[inner[tail]]) or np.any(cur[inner] != ref[inner]):
        raise MeshError("the faces round a vertex do not form a single fan "
                        "(non-manifold vertex)")
    return phi, theta


def mesh_bundle(mesh: TriangleMesh, fields: Fields | None = None, *, hbar: float = 1.0,
                mass: float = 1.0, intrinsic: bool = True) -> DiscreteBundle:
    """The cotan / Levi-Civita bundle of an oriented triangle mesh (validated first).

    ``intrinsic`` (default): on the mesh's intrinsic Delaunay triangulation (same vertices
    and metric, edges flipped until every cotan weight is ≥ 0: :mod:`.intrinsic`), so the form
    is positive on any mesh; False: the mesh as given. Boundary vertices are Dirichlet nodes
    (ψ = 0): the particle is confined to the surface. ``fields`` (formulas in x, y, z) fill
    ``phases`` and ``potential`` (energy units, given ``hbar`` and ``mass``), on the faces the
    operator uses: :func:`~.fields_bundle.mesh_fields`. ``info["mesh_report"]`` is the
    :class:`~.mesh_report.MeshReport`.
    """
    bundle = given_bundle(mesh)
    bundle, geometry = delaunay_bundle(mesh, bundle, intrinsic)
    if fields is None or fields.trivial:
        return bundle
    from .fields_bundle import mesh_fields

    return mesh_fields(bundle, geometry, fields, hbar=hbar, mass=mass)


def delaunay_bundle(mesh: TriangleMesh, bundle: DiscreteBundle, intrinsic: bool = True
                    ) -> tuple[DiscreteBundle, TriangleMesh]:
    """``bundle`` (of ``mesh`` as given) on the intrinsic Delaunay triangulation if
    ``intrinsic``, with its :class:`~.mesh_report.MeshReport` in ``info["mesh_report"]``.
    Returns the bundle and the triangulation its faces are (for :func:`~.fields_bundle.
    mesh_fields`: the mesh itself, or an :class:`~.intrinsic.IntrinsicTriangulation`)."""
    from .intrinsic import intrinsic_bundle
    from .mesh_report import build_report

    geometry, tri = mesh, None
    if intrinsic:
        bundle, tri = intrinsic_bundle(mesh, bundle)
        geometry = tri
    bundle.info["mesh_report"] = build_report(mesh, tri)
    return bundle, geometry


def given_bundle(mesh: TriangleMesh) -> DiscreteBundle:
    """The cotan / Levi-Civita bundle of ``mesh`` as given (validated first), no fields."""
    mesh.validate()
    tail, head, twin = mesh.tails, mesh.heads, mesh.twin
    alpha = mesh.corner_angles
    phi, theta = _vertex_angles(mesh)
    boundary = mesh.boundary_vertices
    if boundary.all():
        raise MeshError("every vertex lies on the boundary: no interior unknowns")

    h = np.arange(len(tail))
    primary, hp, edges, edge_of_he, paired = edge_numbering(tail, head, twin)

    # cotan weights: ½(cot α + cot β) of the corners opposite the edge (one on the boundary)
    opp = 3 * (h // 3) + (h % 3 + 2) % 3
    cot = 1.0 / np.tan(alpha[opp])
    weights = 0.5 * cot[hp]
    weights[paired] += 0.5 * cot[twin[hp][paired]]

    # ρ_ij, transport j → i, for edge (i, j) = (tail, head) of the primary halfedge
    phi_back = np.where(paired, phi[np.where(paired, twin[hp], 0)], 0.0)
    rho = phi[hp] - phi_back + math.pi
    rho = (rho + math.pi) % (2 * math.pi) - math.pi
    # halfedge tail → head contributes the transport tail → head: ρ_{head,tail}
    sign_he = np.where(primary, -1.0, 1.0)
    K_f = (alpha * (2 * math.pi / theta[tail])).reshape(-1, 3).sum(axis=1) - math.pi
    constrained = ~boundary[mesh.faces].any(axis=1)
    rho_he = sign_he * rho[edge_of_he]
    lifted, spinor_ok = _lift_spin_structure(mesh, rho_he, K_f, constrained, edge_of_he,
                                             sign_he, rho)
    if spinor_ok:
        _check_face_holonomies(lifted[edge_of_he] * sign_he, K_f, constrained,
                               mesh.euler_characteristic)
    areas = np.bincount(mesh.faces.reshape(-1), weights=np.repeat(mesh.face_areas / 3, 3),
                        minlength=mesh.n_vertices)
    bundle = DiscreteBundle(
        xyz=mesh.vertices, mass=areas, edges=edges, weights=weights, angles=lifted,
        dirichlet=boundary if boundary.any() else None, spinor_ok=spinor_ok,
        info={"method": "mesh", "faces": mesh.faces, "face_curvature": K_f,
              "constrained_faces": constrained, "halfedge_edge": edge_of_he,
              "halfedge_sign": sign_he, "euler_characteristic": mesh.euler_characteristic,
              "closed": mesh.is_closed, "corner_offsets": mesh.offsets,
              "halfedge_angle": phi, "intrinsic": False},
    )
    return bundle


def face_holonomy(bundle: DiscreteBundle) -> np.ndarray:
    """Σ of the lifted transport angles round each face of a mesh bundle (counter-clockwise)."""
    e, s = bundle.info["halfedge_edge"], bundle.info["halfedge_sign"]
    return (s * bundle.angles[e]).reshape(-1, 3).sum(axis=1)


def total_holonomy(bundle: DiscreteBundle) -> float:
    """Σ_f of the face holonomies taken in (−π, π]: 2πχ on a closed mesh (Gauss–Bonnet for
    the discrete connection) when no face carries curvature beyond ±π."""
    hol = face_holonomy(bundle)
    return float(np.sum((hol + math.pi) % (2 * math.pi) - math.pi))


def vertex_frames(mesh: TriangleMesh) -> tuple[np.ndarray, np.ndarray]:
    """The first axis and the unit normal of every vertex's intrinsic frame, in R³.

    A vertex frame's first axis points along the vertex's first outgoing halfedge (the one
    with φ = 0 in :func:`_vertex_angles`), projected onto the tangent plane whose normal is
    the area-weighted mean of the (oriented) face normals; the second axis is normal × first.
    Returns (first (V, 3), normal (V, 3)), unit vectors.
    """
    F, P = mesh.faces, mesh.corner_positions
    fn = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])              # 2·area·normal
    normal = np.zeros_like(mesh.vertices)
    for c in range(3):
        np.add.at(normal, F[:, c], fn)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    tail = mesh.tails
    h = np.arange(len(tail))
    ref = np.full(mesh.n_vertices, -1)
    ref[tail[::-1]] = h[::-1]
    d = mesh.halfedge_vectors[ref]
    d -= np.einsum("vk,vk->v", d, normal)[:, None] * normal
    first = d / np.linalg.norm(d, axis=1, keepdims=True)
    return first, normal

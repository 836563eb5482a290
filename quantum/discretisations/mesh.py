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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from classical.errors import CurvedspinError

from ..bundle import DiscreteBundle

__all__ = ["TriangleMesh", "MeshError", "icosphere", "mesh_bundle", "face_holonomy",
           "check_spin_structure"]


class MeshError(CurvedspinError):
    """A mesh that cannot be used (one-line message naming the problem)."""


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """A closed, oriented, manifold triangle mesh: vertices (V, 3) and faces (F, 3).

    Halfedge h = 3f + c runs from ``faces[f, c]`` to ``faces[f, (c+1) % 3]``.
    """

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        f = np.asarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise MeshError("a mesh needs vertices of shape (V, 3) and triangles (F, 3)")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise MeshError("a face refers to a vertex that does not exist")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @cached_property
    def tails(self) -> np.ndarray:
        return self.faces.reshape(-1)

    @cached_property
    def heads(self) -> np.ndarray:
        return np.roll(self.faces, -1, axis=1).reshape(-1)

    @cached_property
    def twin(self) -> np.ndarray:
        """The opposite halfedge of every halfedge (closed, oriented manifold required)."""
        n = self.n_vertices
        tail, head = self.tails, self.heads
        if np.any(tail == head):
            f = int(np.flatnonzero(tail == head)[0] // 3)
            raise MeshError(f"face {f} repeats a vertex")
        key = tail * n + head
        order = np.argsort(key, kind="stable")
        sk = key[order]
        dup = np.flatnonzero(sk[1:] == sk[:-1])
        if dup.size:
            h = order[dup[0]]
            raise MeshError(f"edge ({tail[h]}, {head[h]}) is shared by faces with the same "
                            "orientation or by more than 2 faces (not an oriented manifold)")
        rev = head * n + tail
        pos = np.searchsorted(sk, rev)
        pos = np.minimum(pos, len(sk) - 1)
        found = sk[pos] == rev
        if not np.all(found):
            h = int(np.flatnonzero(~found)[0])
            raise MeshError(f"edge ({tail[h]}, {head[h]}) has only one face: the mesh has a "
                            "boundary (not supported by this solver yet)")
        return order[pos]

    @cached_property
    def corner_angles(self) -> np.ndarray:
        """α[h]: the interior angle at the tail of halfedge h, between h and the previous
        halfedge reversed."""
        V, F = self.vertices, self.faces
        a = V[np.roll(F, -1, axis=1)] - V[F]       # tail → head
        b = V[np.roll(F, 1, axis=1)] - V[F]        # tail → previous vertex
        cross = np.linalg.norm(np.cross(a, b), axis=-1)
        return np.arctan2(cross, np.einsum("fck,fck->fc", a, b)).reshape(-1)

    @cached_property
    def face_areas(self) -> np.ndarray:
        V, F = self.vertices, self.faces
        return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]],
                                             V[F[:, 2]] - V[F[:, 0]]), axis=1)

    @property
    def euler_characteristic(self) -> int:
        n_edges = len(self.tails) // 2
        return self.n_vertices - n_edges + len(self.faces)

    def rotated(self, rotation: np.ndarray) -> TriangleMesh:
        """The mesh moved by a rotation matrix (an isometry of R³)."""
        return TriangleMesh(self.vertices @ np.asarray(rotation).T, self.faces)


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


def _vertex_angles(mesh: TriangleMesh) -> tuple[np.ndarray, np.ndarray]:
    """φ[h] for every halfedge (angle of h in its tail's frame) and the angle sums Θ_v."""
    alpha = mesh.corner_angles
    tail = mesh.tails
    nv = mesh.n_vertices
    theta = np.bincount(tail, weights=alpha, minlength=nv)
    valence = np.bincount(tail, minlength=nv)
    if np.any(valence == 0):
        raise MeshError(f"vertex {int(np.flatnonzero(valence == 0)[0])} belongs to no face")
    if np.any(theta <= 0):
        raise MeshError("a vertex has zero angle sum (degenerate faces)")
    scale = 2 * math.pi / theta
    # next outgoing halfedge counter-clockwise round the tail: across the previous halfedge
    h = np.arange(len(tail))
    prev = 3 * (h // 3) + (h % 3 + 2) % 3
    nxt = mesh.twin[prev]
    ref = np.full(nv, -1)
    ref[tail[::-1]] = h[::-1]                        # the first halfedge out of each vertex
    phi = np.full(len(tail), np.nan)
    cur, acc = ref.copy(), np.zeros(nv)
    for step in range(int(valence.max())):
        active = step < valence
        phi[cur[active]] = acc[active]
        acc[active] += alpha[cur[active]] * scale[active]
        cur[active] = nxt[cur[active]]
    if np.any(np.isnan(phi)) or np.any(cur != ref):
        raise MeshError("the faces round a vertex do not form a single fan "
                        "(non-manifold vertex)")
    return phi, theta


def _lift_spin_structure(mesh: TriangleMesh, rho_he: np.ndarray, K_f: np.ndarray,
                         edge_of_he: np.ndarray, sign_he: np.ndarray, rho_e: np.ndarray
                         ) -> tuple[np.ndarray, bool]:
    """Add 2π multiples to the edge angles so that face holonomies equal K_f exactly
    (all faces but the root, which takes the remainder −2πχ); returns the lifted angles and
    whether the lift is a spin structure (the remainder an even multiple of 2π)."""
    nf = len(mesh.faces)
    hol = rho_he.reshape(nf, 3).sum(axis=1)
    dev = np.rint((hol - K_f) / (2 * math.pi)).astype(np.int64)
    if np.max(np.abs(hol - K_f - 2 * math.pi * dev)) > 1e-6:
        raise MeshError("face holonomies do not match the angle defects (inconsistent mesh)")
    twin = mesh.twin
    depth = np.full(nf, -1)
    parent_he = np.full(nf, -1)
    depth[0] = 0
    frontier, levels = np.array([0]), [np.array([0])]
    while frontier.size:
        hs = (3 * frontier[:, None] + np.arange(3)).reshape(-1)
        nb = twin[hs] // 3
        new = depth[nb] == -1
        faces_new, first = np.unique(nb[new], return_index=True)
        depth[faces_new] = len(levels)
        parent_he[faces_new] = twin[hs[new][first]]  # the child's halfedge facing the parent
        frontier = faces_new
        if faces_new.size:
            levels.append(faces_new)
    if np.any(depth < 0):
        raise MeshError("the mesh is not connected")
    lifted = rho_e.copy()
    for faces in reversed(levels[1:]):
        he = parent_he[faces]
        t = -dev[faces] * sign_he[he]
        np.add.at(lifted, edge_of_he[he], 2 * math.pi * t)
        np.add.at(dev, twin[he] // 3, dev[faces])
        dev[faces] = 0
    # the root keeps Σ dev = −χ: a spin structure exists iff it is even
    return lifted, bool(dev[0] % 2 == 0)


def mesh_bundle(mesh: TriangleMesh) -> DiscreteBundle:
    """The cotan / Levi-Civita bundle of a closed oriented triangle mesh."""
    tail, head, twin = mesh.tails, mesh.heads, mesh.twin
    alpha = mesh.corner_angles
    if np.any(mesh.face_areas <= 1e-14 * np.max(mesh.face_areas)):
        f = int(np.argmin(mesh.face_areas))
        raise MeshError(f"face {f} is degenerate (zero area)")
    phi, theta = _vertex_angles(mesh)

    h = np.arange(len(tail))
    primary = tail < head                            # one halfedge per edge
    hp = h[primary]
    edges = np.stack([tail[hp], head[hp]], axis=1)
    edge_of_he = np.empty(len(tail), dtype=np.int64)
    edge_of_he[hp] = np.arange(len(hp))
    edge_of_he[twin[hp]] = np.arange(len(hp))

    # cotan weights: ½(cot α + cot β) of the two corners opposite the edge
    opp = 3 * (h // 3) + (h % 3 + 2) % 3
    cot = 1.0 / np.tan(alpha[opp])
    weights = 0.5 * (cot[hp] + cot[twin[hp]])

    # ρ_ij, transport j → i, for edge (i, j) = (tail, head) of the primary halfedge
    rho = phi[hp] - phi[twin[hp]] + math.pi
    rho = (rho + math.pi) % (2 * math.pi) - math.pi
    # halfedge tail → head contributes the transport tail → head: ρ_{head,tail}
    sign_he = np.where(primary, -1.0, 1.0)
    K_f = (alpha * (2 * math.pi / theta[tail])).reshape(-1, 3).sum(axis=1) - math.pi
    rho_he = sign_he * rho[edge_of_he]
    lifted, spinor_ok = _lift_spin_structure(mesh, rho_he, K_f, edge_of_he, sign_he, rho)

    if spinor_ok:
        _check_face_holonomies(lifted[edge_of_he] * sign_he, K_f, mesh.euler_characteristic)
    mass = np.bincount(mesh.faces.reshape(-1), weights=np.repeat(mesh.face_areas / 3, 3),
                       minlength=mesh.n_vertices)
    return DiscreteBundle(
        xyz=mesh.vertices, mass=mass, edges=edges, weights=weights, angles=lifted,
        spinor_ok=spinor_ok,
        info={"method": "mesh", "faces": mesh.faces, "face_curvature": K_f,
              "halfedge_edge": edge_of_he, "halfedge_sign": sign_he,
              "euler_characteristic": mesh.euler_characteristic},
    )


def _check_face_holonomies(rho_he: np.ndarray, K_f: np.ndarray, chi: int,
                           tol: float = 1e-9) -> None:
    """e^{is·hol_f} = e^{isK_f} for every face at s = 1/2 (hence for every half-integer s)."""
    hol = rho_he.reshape(-1, 3).sum(axis=1)
    bad = np.abs(np.exp(0.5j * hol) - np.exp(0.5j * K_f)) > tol
    if np.any(bad):
        f = int(np.flatnonzero(bad)[0])
        raise MeshError(f"no spin structure: the holonomy of face {f} is {hol[f]:.6g}, "
                        f"not its curvature {K_f[f]:.6g} modulo 4π (χ = {chi})")


def check_spin_structure(bundle: DiscreteBundle, tol: float = 1e-9) -> None:
    """Raise MeshError, naming the face, unless every face holonomy of e^{isρ} is e^{isK_f}
    for half-integer s (i.e. the lifted angles are a spin structure)."""
    e, s = bundle.info["halfedge_edge"], bundle.info["halfedge_sign"]
    _check_face_holonomies(s * bundle.angles[e], bundle.info["face_curvature"],
                           bundle.info["euler_characteristic"], tol)


def face_holonomy(bundle: DiscreteBundle) -> np.ndarray:
    """Σ of the lifted transport angles round each face of a mesh bundle (counter-clockwise)."""
    e, s = bundle.info["halfedge_edge"], bundle.info["halfedge_sign"]
    return (s * bundle.angles[e]).reshape(-1, 3).sum(axis=1)

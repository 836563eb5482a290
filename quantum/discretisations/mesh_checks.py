"""Checks of a triangle mesh, named for the first problem they find: edges of more than two
faces or of inconsistent orientation, non-manifold vertices (several fans), and a fast row
key for duplicate faces (used by
:meth:`curvedspin.quantum.discretisations.mesh.TriangleMesh.validate`); and the check that a
mesh bundle's lifted angles are a spin structure (:func:`check_spin_structure`), and the lift
of a mesh's transport angles to one along a spanning tree of the dual graph
(:func:`_lift_spin_structure`); the numbering of a halfedge mesh's edges
(:func:`edge_numbering`), which the mesh and the intrinsic bundles share.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    from ..bundle import DiscreteBundle
    from .mesh import TriangleMesh


class MeshError(InputError):
    """A mesh that cannot be used (one-line message naming the problem)."""


class HalfedgeFaces:
    """The halfedges of a triangulation with ``vertices`` and ``faces`` (F, 3): halfedge
    h = 3f + c runs from ``faces[f, c]`` to ``faces[f, (c+1) % 3]`` — shared by the mesh as
    given (:class:`~.mesh.TriangleMesh`) and its intrinsic triangulation
    (:class:`~.intrinsic.IntrinsicTriangulation`)."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @cached_property
    def tails(self) -> np.ndarray:
        return self.faces.reshape(-1)

    @cached_property
    def heads(self) -> np.ndarray:
        return np.roll(self.faces, -1, axis=1).reshape(-1)


def primary_halfedges(tails: np.ndarray, heads: np.ndarray, twin: np.ndarray) -> np.ndarray:
    """One halfedge per edge: tail < head, the boundary ones, and of a loop (tail = head,
    which flips can make) the one of smaller index."""
    h = np.arange(len(tails))
    return (tails < heads) | (twin < 0) | ((tails == heads) & (h < twin))


class EdgeNumbering(NamedTuple):
    """The edges of a halfedge mesh: ``primary`` (the mask of :func:`primary_halfedges`),
    ``halfedges`` (their indices, one per edge, in edge order), ``edges`` (tail, head) of
    each, ``of_halfedge`` (the edge of every halfedge) and ``paired`` (per edge: it has a
    twin, i.e. is not on the boundary)."""

    primary: np.ndarray
    halfedges: np.ndarray
    edges: np.ndarray
    of_halfedge: np.ndarray
    paired: np.ndarray


def edge_numbering(tails: np.ndarray, heads: np.ndarray, twin: np.ndarray) -> EdgeNumbering:
    """Number the edges by their primary halfedges (:class:`EdgeNumbering`)."""
    primary = primary_halfedges(tails, heads, twin)
    hp = np.flatnonzero(primary)
    of_halfedge = np.empty(len(tails), dtype=np.int64)
    of_halfedge[hp] = np.arange(len(hp))
    paired = twin[hp] >= 0
    of_halfedge[twin[hp][paired]] = np.arange(len(hp))[paired]
    return EdgeNumbering(primary, hp, np.stack([tails[hp], heads[hp]], axis=1), of_halfedge,
                         paired)


def _edge_problem(tail: np.ndarray, head: np.ndarray, n: int) -> str:
    """What makes the halfedges (tail → head) no oriented manifold: the first edge of more
    than two faces, else the first edge two faces traverse in the same direction."""
    undirected = np.minimum(tail, head) * n + np.maximum(tail, head)
    uniq, count = np.unique(undirected, return_counts=True)
    if np.any(count > 2):
        e = int(np.flatnonzero(count > 2)[0])
        return (f"edge ({int(uniq[e] // n)}, {int(uniq[e] % n)}) is shared by "
                f"{int(count[e])} faces (not a manifold)")
    key = tail * n + head
    order = np.argsort(key, kind="stable")
    sk = key[order]
    h1, h2 = (int(h) for h in order[np.flatnonzero(sk[1:] == sk[:-1])[0] + np.arange(2)])
    return (f"faces {h1 // 3} and {h2 // 3} both traverse edge ({tail[h1]}, {head[h1]}) in "
            "the same direction: the mesh is not consistently oriented")


def _fans_per_vertex(mesh: TriangleMesh) -> np.ndarray:
    """Number of separate fans of faces round each vertex (1 on a manifold).

    Each outgoing halfedge links to the next one round its tail (across the previous
    halfedge's twin), so a fan is a chain or a cycle of links. Labelling every halfedge with
    the smallest index downstream, then upstream, by pointer doubling (log₂ of the valence
    passes; a graph search took 6× longer) gives each fan one label: its smallest member.
    """
    tail, twin = mesh.tails, mesh.twin
    h = np.arange(len(tail))
    prev = 3 * (h // 3) + (h % 3 + 2) % 3
    nxt = twin[prev]                                 # −1 where the fan meets the boundary
    linked = nxt >= 0
    fwd = np.where(linked, nxt, h)                   # a chain's end points to itself
    bwd = h.copy()
    bwd[nxt[linked]] = h[linked]
    passes = int(np.bincount(tail).max()).bit_length()
    label = h
    for step in (fwd, bwd):
        for _ in range(passes):
            label = np.minimum(label, label[step])
            step = step[step]
    return np.bincount(tail[label == h], minlength=mesh.n_vertices)


def _row_keys(rows: np.ndarray, base: int) -> np.ndarray:
    """One integer per row of small non-negative integers (< base), equal iff the rows are:
    a 1-D sort instead of numpy's row-wise unique (which sorts a structured view, ~10×
    slower on a 10⁵-face mesh)."""
    rows = np.asarray(rows, dtype=np.int64)
    if base ** rows.shape[1] < 2**63:
        key = np.zeros(len(rows), dtype=np.int64)
        for col in rows.T:
            key = key * base + col
        return key
    return np.unique(rows, axis=0, return_inverse=True)[1].ravel()


def _check_face_holonomies(rho_he: np.ndarray, K_f: np.ndarray, constrained: np.ndarray,
                           chi: int, tol: float = 1e-9) -> None:
    """e^{is·hol_f} = e^{isK_f} on every constrained face at s = 1/2 (hence for every
    half-integer s)."""
    hol = rho_he.reshape(-1, 3).sum(axis=1)
    bad = (np.abs(np.exp(0.5j * hol) - np.exp(0.5j * K_f)) > tol) & constrained
    if np.any(bad):
        f = int(np.flatnonzero(bad)[0])
        raise MeshError(f"no spin structure: the holonomy of face {f} is {hol[f]:.6g}, "
                        f"not its curvature {K_f[f]:.6g} modulo 4π (χ = {chi})")


def check_spin_structure(bundle: DiscreteBundle, tol: float = 1e-9) -> None:
    """Raise MeshError, naming the face, unless every face holonomy of e^{isρ} is e^{isK_f}
    for half-integer s (i.e. the lifted angles are a spin structure)."""
    e, s = bundle.info["halfedge_edge"], bundle.info["halfedge_sign"]
    _check_face_holonomies(s * bundle.angles[e], bundle.info["face_curvature"],
                           bundle.info["constrained_faces"],
                           bundle.info["euler_characteristic"], tol)


def _lift_spin_structure(mesh: TriangleMesh, rho_he: np.ndarray, K_f: np.ndarray,
                         constrained: np.ndarray, edge_of_he: np.ndarray,
                         sign_he: np.ndarray, rho_e: np.ndarray) -> tuple[np.ndarray, bool]:
    """Add 2π multiples to the edge angles so that the holonomy of every constrained face
    (all three vertices interior) is exactly K_f.

    A breadth-first spanning tree of the dual graph is grown from the unconstrained faces
    (which absorb any remainder: their holonomy never enters the operator) or, on a closed
    mesh, from face 0, which keeps the remainder −2πχ. Returns the lifted angles and whether
    they are a spin structure (that remainder an even multiple of 2π: always, for a closed
    orientable surface).
    """
    nf = len(mesh.faces)
    hol = rho_he.reshape(nf, 3).sum(axis=1)
    dev = np.rint((hol - K_f) / (2 * math.pi)).astype(np.int64)
    dev[~constrained] = 0
    if np.max(np.abs((hol - K_f - 2 * math.pi * dev)[constrained]), initial=0) > 1e-6:
        raise MeshError("face holonomies do not match the angle defects (inconsistent mesh)")
    twin = mesh.twin
    depth = np.full(nf, -1)
    parent_he = np.full(nf, -1)
    roots = np.flatnonzero(~constrained) if np.any(~constrained) else np.array([0])
    depth[roots] = 0
    frontier, levels = roots, [roots]
    while frontier.size:
        hs = (3 * frontier[:, None] + np.arange(3)).reshape(-1)
        hs = hs[twin[hs] >= 0]
        nb = twin[hs] // 3
        new = (depth[nb] == -1) & constrained[nb]
        faces_new, first = np.unique(nb[new], return_index=True)
        depth[faces_new] = len(levels)
        parent_he[faces_new] = twin[hs[new][first]]  # the child's halfedge facing the parent
        frontier = faces_new
        if faces_new.size:
            levels.append(faces_new)
    if np.any(depth[constrained] < 0):
        raise MeshError("the mesh is not connected")
    lifted = rho_e.copy()
    for faces in reversed(levels[1:]):
        he = parent_he[faces]
        t = -dev[faces] * sign_he[he]
        np.add.at(lifted, edge_of_he[he], 2 * math.pi * t)
        np.add.at(dev, twin[he] // 3, dev[faces])
        dev[faces] = 0
    # what is left sits on the roots: on a closed mesh Σ dev = −χ, a spin structure iff even
    return lifted, bool(np.all(dev[roots][constrained[roots]] % 2 == 0))

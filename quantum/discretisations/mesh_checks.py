"""Checks of a triangle mesh, named for the first problem they find: edges of more than two
faces or of inconsistent orientation, non-manifold vertices (several fans), and a fast row
key for duplicate faces (used by
:meth:`curvedspin.quantum.discretisations.mesh.TriangleMesh.validate`); and the check that a
mesh bundle's lifted angles are a spin structure (:func:`check_spin_structure`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    from ..bundle import DiscreteBundle
    from .mesh import TriangleMesh


class MeshError(InputError):
    """A mesh that cannot be used (one-line message naming the problem)."""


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

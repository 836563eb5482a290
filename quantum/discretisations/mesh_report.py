"""A report on a triangle mesh before a solve: what it is, what is suspect, what was repaired.

What cannot be solved is refused, in one line naming the first problem, by
:meth:`~.mesh.TriangleMesh.validate` (and the constructor): non-finite coordinates, repeated
or duplicate faces, edges of more than two faces, inconsistent orientation, non-manifold
vertices, zero-area faces, unused vertices, several pieces. What is solved but suspect gets a
one-line :meth:`MeshReport.warning`:

* **folded** triangles: the face's normal points against the mean of its corners' vertex
  normals (n_f · Σ_c n_{v_c} < 0, vertex normals the area-weighted mean of the adjacent
  face normals). A signed-area test needs a chart, which a mesh file does not have; a fold is
  a triangle turned over against its neighbourhood, which this sees.
* edges whose cotan weight is still negative after the intrinsic flips (a quad too
  degenerate to flip; edges with both ends on the boundary do not count: ψ = 0 there), or any
  negative weight when the mesh is used as given (the form may then not be positive);
* distinct vertices at the same position (an unmerged seam, solved as a boundary).

Obtuse triangles are counted (they make negative weights; the intrinsic flips repair those)
but are no warning on their own.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from .mesh_checks import primary_halfedges

if TYPE_CHECKING:
    from .intrinsic import IntrinsicTriangulation
    from .mesh import TriangleMesh

__all__ = ["MeshReport", "build_report", "mesh_report"]

# A weight counts as negative below −1e-10 (cocircular quads give ±1e-16: not a defect; the
# same tolerance decides the flips, :data:`.intrinsic.DELAUNAY_TOLERANCE`).
NEGATIVE_WEIGHT = 1e-10


@dataclass(frozen=True)
class MeshReport:
    """Counts and extremes of a mesh (module docstring). ``*_given``: the mesh as given;
    ``*_intrinsic``: its intrinsic Delaunay triangulation (None when not built)."""

    vertices: int
    faces: int
    edges: int
    boundary_loops: int
    euler_characteristic: int
    genus: int
    closed: bool
    duplicate_vertices: int
    obtuse_faces: int
    folded_faces: int
    min_angle_deg: float
    max_angle_deg: float
    negative_weights_given: int
    min_weight_given: float
    intrinsic: bool
    flips: int | None = None
    negative_weights_intrinsic: int | None = None
    min_weight_intrinsic: float | None = None

    def to_dict(self) -> dict:
        """A JSON-ready dict (plain ints, floats, bools and None; no NaN)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}

    @property
    def negative_weights(self) -> int:
        """Negative-weight edges of the operator actually used."""
        if self.intrinsic and self.negative_weights_intrinsic is not None:
            return self.negative_weights_intrinsic
        return self.negative_weights_given

    def warning(self) -> str | None:
        """One line for a mesh that is solved but suspect, else None."""
        parts = []
        if self.folded_faces:
            parts.append(f"{self.folded_faces} folded triangle"
                         f"{'s' if self.folded_faces != 1 else ''} (turned against their "
                         "neighbours: the surface may not be the one meant)")
        if self.negative_weights:
            where = ("left after the intrinsic flips (degenerate quads)" if self.intrinsic
                     else "(the form may not be positive: use the intrinsic default)")
            parts.append(f"{self.negative_weights} negative cotan weight"
                         f"{'s' if self.negative_weights != 1 else ''} {where}")
        if self.duplicate_vertices:
            parts.append(f"{self.duplicate_vertices} vertices share a position with another "
                         "(an unmerged seam, solved as a boundary)")
        return ("mesh: " + "; ".join(parts)) if parts else None


def _edge_weights(tails: np.ndarray, heads: np.ndarray, twin: np.ndarray,
                  half: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """The weights (one per edge) of the edges that enter the operator (not both ends on
    the boundary, where ψ = 0), from the per-halfedge ½cot values."""
    primary = primary_halfedges(tails, heads, twin) & ~(boundary[tails] & boundary[heads])
    w = half + np.where(twin >= 0, half[np.maximum(twin, 0)], 0.0)
    return w[primary]


def _boundary_loops(mesh: TriangleMesh) -> int:
    """The number of boundary loops (components of the boundary edges)."""
    b = np.flatnonzero(mesh.twin < 0)
    if not b.size:
        return 0
    import scipy.sparse as sps
    from scipy.sparse.csgraph import connected_components

    t, h = mesh.tails[b], mesh.heads[b]
    verts, inv = np.unique(np.concatenate([t, h]), return_inverse=True)
    n = len(verts)
    adj = sps.coo_matrix((np.ones(len(b)), (inv[:len(b)], inv[len(b):])), shape=(n, n))
    return int(connected_components(adj, directed=False)[0])


def _folded(mesh: TriangleMesh) -> int:
    """Faces whose normal opposes the sum of their corners' vertex normals."""
    P = mesh.corner_positions
    fn = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])            # 2·area·normal
    # bincount, not np.add.at (4× slower at 10⁶ vertices)
    vn = np.stack([np.bincount(mesh.faces.ravel(), weights=np.repeat(fn[:, k], 3),
                               minlength=mesh.n_vertices) for k in range(3)], 1)
    vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
    return int(np.count_nonzero(np.einsum("fk,fk->f", fn, vn[mesh.faces].sum(axis=1)) < 0))


def build_report(mesh: TriangleMesh, tri: IntrinsicTriangulation | None = None) -> MeshReport:
    """The report of a validated ``mesh`` and, if built, its intrinsic triangulation."""
    alpha = mesh.corner_angles
    h = np.arange(len(alpha))
    opp = 3 * (h // 3) + (h % 3 + 2) % 3
    bnd = mesh.boundary_vertices
    w_given = _edge_weights(mesh.tails, mesh.heads, mesh.twin, 0.5 / np.tan(alpha[opp]), bnd)
    chi = mesh.euler_characteristic
    loops = _boundary_loops(mesh)
    distinct = np.unique(mesh.vertices, axis=0).shape[0]
    extra: dict = {}
    if tri is not None:
        # no flip: the triangulation is the mesh, and so are its weights
        w = w_given if tri.n_flips == 0 else _edge_weights(tri.tails, tri.heads, tri.twin,
                                                           tri.cotan_weights, bnd)
        extra = dict(flips=tri.n_flips,
                     negative_weights_intrinsic=int(np.count_nonzero(w < -NEGATIVE_WEIGHT)),
                     min_weight_intrinsic=float(w.min(initial=math.inf)))
    return MeshReport(
        vertices=mesh.n_vertices, faces=len(mesh.faces), edges=mesh.n_edges,
        boundary_loops=loops, euler_characteristic=chi, genus=(2 - chi - loops) // 2,
        closed=mesh.is_closed, duplicate_vertices=mesh.n_vertices - distinct,
        obtuse_faces=int(np.count_nonzero(alpha.reshape(-1, 3).max(axis=1)
                                          > math.pi / 2 + 1e-12)),
        folded_faces=_folded(mesh),
        min_angle_deg=float(np.degrees(alpha.min())),
        max_angle_deg=float(np.degrees(alpha.max())),
        negative_weights_given=int(np.count_nonzero(w_given < -NEGATIVE_WEIGHT)),
        min_weight_given=float(w_given.min(initial=math.inf)), intrinsic=tri is not None, **extra)


def mesh_report(mesh: TriangleMesh, intrinsic: bool = True) -> MeshReport:
    """Validate ``mesh`` (refusing, in one line, what cannot be solved) and report on it,
    with its intrinsic Delaunay flips if ``intrinsic`` (without building the operator's
    fields; :func:`~.mesh.mesh_bundle` puts the same report in ``info["mesh_report"]``)."""
    mesh.validate()
    if not intrinsic:
        return build_report(mesh)
    from .intrinsic import flip_to_delaunay

    # the flips need only the lengths: zero signposts and transports (not used here)
    n = len(mesh.tails)
    theta = np.bincount(mesh.tails, weights=mesh.corner_angles, minlength=mesh.n_vertices)
    tri = flip_to_delaunay(mesh, np.zeros(n), np.zeros(n), theta, mesh.boundary_vertices)
    return build_report(mesh, tri)

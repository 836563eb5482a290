"""Triangle meshes of the catalogue surfaces, and the spin structure of their bundles.

* sphere, spheroid: the icosphere of subdivision level L, mapped onto the surface
  (x, y, z) → (a x, a y, c z): 10·4^L + 2 vertices;
* surfaces of revolution with poles: the (t, φ) grid with one vertex at each pole and fans of
  triangles round it ("UV sphere"); with boundary ends: the grid rows on the ends are the
  boundary (Dirichlet);
* torus-like (periodic) charts — torus, closed revolution profiles, height fields: the
  periodic (u¹, u²) grid, each cell split into two triangles.

Faces are oriented like the coordinate frame (normal ∥ ∂_1X × ∂_2X = e_1 × e_2), so a mesh
and the grid describe the same oriented surface and agree on the sign of s.

On periodic charts the four spin structures are chosen as on the grid: "pp" means spinors
are periodic round both coordinate loops *in the coordinate frame*. The mesh's vertex frames
are intrinsic; the loop parity is measured by regauging the lifted angles to the coordinate
frame along each generator loop, and corrected with 2π on the edges crossing the other seam.
"""

from __future__ import annotations

import math

import numpy as np

from curvedspin.classical.geometry import Manifold

from ..bundle import DiscreteBundle
from ..fields import Fields
from .grid import SPIN_STRUCTURES, GridError, grid_shape
from .mesh import (
    MeshError,
    TriangleMesh,
    _vertex_angles,
    check_spin_structure,
    delaunay_bundle,
    given_bundle,
    icosphere,
)

__all__ = ["mesh_surface", "surface_mesh_bundle", "SurfaceMesh"]


class SurfaceMesh(TriangleMesh):
    """A catalogue mesh: a TriangleMesh that knows the chart coordinates of its vertices
    and, on periodic charts, its grid shape (for the spin structure)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, coords: np.ndarray,
                 shape: tuple[int, int] | None = None,
                 offsets: np.ndarray | None = None) -> None:
        super().__init__(vertices, faces, offsets)
        object.__setattr__(self, "coords", np.asarray(coords, float))
        object.__setattr__(self, "shape", shape)


def _pole_ends(m: Manifold) -> tuple[bool, bool]:
    from .grid import _is_pole

    lo, hi = m.domain[0]
    return (not m.periodic[0] and _is_pole(m, lo), not m.periodic[0] and _is_pole(m, hi))


def _grid_faces(n1: int, n2: int, wrap1: bool) -> tuple[np.ndarray, np.ndarray]:
    """Two triangles per cell of an n1 × n2 vertex grid, periodic in the second index
    (and the first if wrap1), ordered (i, j), (i+1, j), (i+1, j+1) and (i, j), (i+1, j+1),
    (i, j+1): counter-clockwise in (u¹, u²). Returns the faces and, for every corner, its
    grid index (i, j) before wrapping round (F, 3, 2): where the corner lies beyond a seam."""
    rows = n1 if wrap1 else n1 - 1
    i, j = np.meshgrid(np.arange(rows), np.arange(n2), indexing="ij")
    i, j = i.ravel(), j.ravel()
    corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)]
    unwrapped = np.stack([np.stack(corners[c], -1) for c in (0, 1, 2)]
                         + [np.stack(corners[c], -1) for c in (0, 2, 3)], 1)  # (cells, 6, 2)
    unwrapped = unwrapped.reshape(-1, 2, 3, 2).transpose(1, 0, 2, 3).reshape(-1, 3, 2)
    faces = (unwrapped[..., 0] % n1) * n2 + unwrapped[..., 1] % n2
    return faces, unwrapped


def _corner_offsets(m: Manifold, vertices: np.ndarray, faces: np.ndarray,
                    corner_coords: np.ndarray) -> np.ndarray | None:
    """The offsets that develop every face across the chart's seams: the embedding of each
    corner's unwrapped chart point minus its vertex (a lattice translation on a periodic
    height field, zero where the embedding closes up by itself: then None)."""
    offsets = m.embed(corner_coords[..., 0], corner_coords[..., 1]) - vertices[faces]
    scale = np.max(np.abs(vertices))
    return offsets if np.max(np.abs(offsets)) > 1e-12 * scale else None


def mesh_surface(manifold: Manifold, resolution: int) -> SurfaceMesh:
    """Mesh a catalogue surface at ``resolution`` (icosphere level for sphere and spheroid,
    otherwise the number of cells across the first coordinate)."""
    m = manifold
    if m.dim != 2 or m.domain is None or m.embedding is None or m.embedding.shape[0] != 3:
        raise MeshError("only embedded surfaces with a coordinate domain can be meshed")
    if m.name in ("sphere", "spheroid"):
        a = m.params.get("a", m.params.get("radius"))
        c = m.params.get("c", m.params.get("radius"))
        ico = icosphere(resolution)
        V = ico.vertices * np.array([a, a, c])
        th = np.arccos(np.clip(ico.vertices[:, 2], -1, 1))
        ph = np.mod(np.arctan2(ico.vertices[:, 1], ico.vertices[:, 0]), 2 * math.pi)
        return SurfaceMesh(V, ico.faces, np.stack([th, ph], 1))
    if not m.periodic[1]:
        raise MeshError("the structured mesher needs a periodic second coordinate")
    (lo1, hi1), (lo2, hi2) = m.domain
    n1, n2 = grid_shape(m, resolution)
    h2 = (hi2 - lo2) / n2
    if m.periodic[0]:
        h1 = (hi1 - lo1) / n1
        U1, U2 = np.meshgrid(lo1 + h1 * np.arange(n1), lo2 + h2 * np.arange(n2), indexing="ij")
        coords = np.stack([U1.ravel(), U2.ravel()], 1)
        F, grid_index = _grid_faces(n1, n2, wrap1=True)
        corner = np.stack([lo1 + h1 * grid_index[..., 0], lo2 + h2 * grid_index[..., 1]], -1)
        V = m.embed(coords[:, 0], coords[:, 1])
        return SurfaceMesh(V, F, coords, (n1, n2), _corner_offsets(m, V, F, corner))
    north, south = _pole_ends(m)
    u1 = np.linspace(lo1, hi1, n1 + 1)
    rows = u1[1 if north else 0: n1 if south else n1 + 1]
    U1, U2 = np.meshgrid(rows, lo2 + h2 * np.arange(n2), indexing="ij")
    coords = [np.stack([U1.ravel(), U2.ravel()], 1)]
    F, grid_index = _grid_faces(len(rows), n2, wrap1=False)
    F, corners = [F], [np.stack([rows[grid_index[..., 0]], lo2 + h2 * grid_index[..., 1]], -1)]
    nv = len(rows) * n2
    j = np.arange(n2)
    for end, at_end, row in ((lo1, north, 0), (hi1, south, len(rows) - 1)):
        if not at_end:
            continue
        pole = np.full(n2, nv)
        ring, ring_next = row * n2 + j, row * n2 + (j + 1) % n2
        # counter-clockwise in (u¹, u²): the pole first at the north end, second at the south
        F.append(np.stack([pole, ring, ring_next] if row == 0 else [ring, pole, ring_next], 1))
        pc = np.stack([np.full(n2, end), np.zeros(n2)], -1)
        rc = np.stack([np.full(n2, rows[row]), lo2 + h2 * j], -1)
        rn = np.stack([np.full(n2, rows[row]), lo2 + h2 * (j + 1)], -1)
        corners.append(np.stack([pc, rc, rn] if row == 0 else [rc, pc, rn], 1))
        coords.append([[end, 0.0]])
        nv += 1
    coords = np.concatenate([np.asarray(c, float) for c in coords])
    F, corners = np.concatenate(F), np.concatenate(corners)
    V = m.embed(coords[:, 0], coords[:, 1])
    return SurfaceMesh(V, F, coords, offsets=_corner_offsets(m, V, F, corners))


def _coordinate_frame_angles(mesh: SurfaceMesh, manifold: Manifold) -> np.ndarray:
    """β_v: the angle of the coordinate frame's e_1 in vertex v's intrinsic frame (the
    circular mean over v's outgoing edges of intrinsic minus coordinate edge angles)."""
    phi, _ = _vertex_angles(mesh)
    tail = mesh.tails
    u = mesh.coords
    E = manifold.frame_vectors_at(u[:, 0], u[:, 1])            # (V, 3, 2)
    d = mesh.halfedge_vectors
    gamma = np.arctan2(np.einsum("hk,hk->h", d, E[tail, :, 1]),
                       np.einsum("hk,hk->h", d, E[tail, :, 0]))
    z = np.bincount(tail, weights=np.cos(phi - gamma), minlength=mesh.n_vertices) + 1j * \
        np.bincount(tail, weights=np.sin(phi - gamma), minlength=mesh.n_vertices)
    return np.angle(z)


def _cap_structure(manifold: Manifold, mesh: SurfaceMesh, bundle: DiscreteBundle,
                   spin_structure: str | None) -> DiscreteBundle:
    """Walls at both ends of u¹ (an annulus): the spin structure that extends over a cap,
    antiperiodic round the u² loop in the coordinate frame — the grid's and the axisym
    method's (:func:`~.grid.spin_structure_lifts`); the dual-tree lift of the mesh may have
    given the other one."""
    from dataclasses import replace

    if spin_structure not in (None, "pa"):
        raise GridError("a surface with walls at both ends takes the spin structure that "
                        "extends over a cap ('pa' in the coordinate frame, as the axisym "
                        "method): leave spin_structure at its default",
                        params=("spin_structure",))
    if not bundle.spinor_ok:
        return bundle
    n2 = int(np.unique(np.round(mesh.coords[:, 1], 12)).size)   # rows × n2, row-major
    rows = mesh.n_vertices // n2
    beta = _coordinate_frame_angles(mesh, manifold)
    # an interior row: the walls' rows are Dirichlet nodes, whose edges' transports are
    # never used (the dual-tree lift may leave them at another parity)
    loop = np.arange(n2) + (rows // 2) * n2
    if _loop_parity(bundle, beta, loop) != 1:
        bundle = replace(bundle, angles=_flip_across_seam(bundle, mesh, 1, (rows, n2)))
    check_spin_structure(bundle)
    if any(_loop_parity(bundle, beta, np.arange(n2) + r * n2) != 1
           for r in {1, rows // 2, rows - 2}):
        raise MeshError("could not set the spin structure on this mesh")
    bundle.info["spin_structure"] = "pa"
    return bundle


def _loop_parity(bundle: DiscreteBundle, beta: np.ndarray, loop: np.ndarray) -> int:
    """Parity of the number of 2π turns of the lifted transport round a closed vertex loop,
    measured in the coordinate frame (0: spinors periodic round it, 1: antiperiodic)."""
    key = {(int(a), int(b)): e for e, (a, b) in enumerate(bundle.edges)}
    total, reduced = 0.0, 0.0
    for a, b in zip(loop, np.roll(loop, -1), strict=True):
        # transport a → b is ρ_{ba}; stored edges are (i, j) with ρ_ij (j → i)
        if (b, a) in key:
            rho = bundle.angles[key[b, a]]
        elif (a, b) in key:
            rho = -bundle.angles[key[a, b]]
        else:
            raise MeshError(f"vertices {a} and {b} of the loop are not joined by an edge")
        total += rho
        coord = rho - beta[b] + beta[a]
        reduced += (coord + math.pi) % (2 * math.pi) - math.pi
    return int(round((total - reduced) / (2 * math.pi))) % 2


def _flip_across_seam(bundle: DiscreteBundle, mesh: SurfaceMesh, axis: int,
                      shape: tuple[int, int] | None = None) -> np.ndarray:
    """Angles with +2π on every edge crossing the seam of coordinate ``axis`` (oriented):
    flips the spin structure round the loops along that coordinate, keeps face holonomies.
    ``shape``: the vertex grid's, if the mesh has none (walls at both ends of u¹)."""
    n1, n2 = mesh.shape if shape is None else shape
    idx = np.arange(n1 * n2).reshape(n1, n2)
    last, first = (idx[-1], idx[0]) if axis == 0 else (idx[:, -1], idx[:, 0])
    side = np.zeros(mesh.n_vertices, dtype=int)
    side[last], side[first] = 1, 2
    i, j = bundle.edges.T
    angles = bundle.angles.copy()
    # ρ_ij is the transport j → i: crossing forward (last row → first row) is +2π
    angles[(side[i] == 2) & (side[j] == 1)] += 2 * math.pi
    angles[(side[i] == 1) & (side[j] == 2)] -= 2 * math.pi
    return angles


def surface_mesh_bundle(manifold: Manifold, resolution: int,
                        spin_structure: str | None = None, fields: Fields | None = None, *,
                        hbar: float = 1.0, mass: float = 1.0,
                        intrinsic: bool | None = None) -> DiscreteBundle:
    """The mesh bundle of a catalogue surface, with the requested spin structure and
    ``fields`` (formulas in the surface's coordinates and x, y, z; energy units given
    ``hbar``, ``mass``: :func:`~.fields_bundle.mesh_fields`).

    ``intrinsic``: on the intrinsic Delaunay triangulation of the mesh (:mod:`.intrinsic`),
    the spin structure chosen on the mesh as given and carried through the flips. None (the
    default) is False: the catalogue's meshes are smooth, regular and all but Delaunay (the
    icosphere exactly: 0 flips; the curved height field's most negative weight is −0.009 at
    resolution 24, the others ≥ −1e-15), and flipping their few non-Delaunay edges makes
    the pattern irregular from one resolution to the next, which keeps the order h² but not
    the smooth error expansion that convergence studies and Richardson extrapolation rest on
    (measured: the height field's 8th level at resolution 24, error 0.0068 against 0.0050
    as given; the mapped spheroid's da Costa levels at icosphere levels 4 → 5 fall outside
    1.5× their Richardson estimate, and its extrapolated levels miss axisym by 5e-5 instead
    of < 1e-5). Mesh files, which are not so regular, get the intrinsic default
    (:func:`~.mesh.mesh_bundle`).
    """
    from .fields_bundle import mesh_fields

    mesh = mesh_surface(manifold, resolution)
    if intrinsic is None:
        intrinsic = False
    bundle = _with_spin_structure(manifold, mesh, spin_structure)
    bundle, geometry = delaunay_bundle(mesh, bundle, intrinsic)
    return mesh_fields(bundle, geometry, fields, hbar=hbar, mass=mass, manifold=manifold)


def _with_spin_structure(manifold: Manifold, mesh: SurfaceMesh,
                         spin_structure: str | None) -> DiscreteBundle:
    """The bundle of ``mesh`` as given with the requested spin structure (module
    docstring)."""
    from dataclasses import replace

    bundle = given_bundle(mesh)
    bundle.info["coords"] = mesh.coords
    periodic = mesh.shape is not None
    if spin_structure is not None and spin_structure not in SPIN_STRUCTURES:
        raise GridError(f"unknown spin structure {spin_structure!r} (choose from "
                        f"{', '.join(SPIN_STRUCTURES)})")
    if not periodic:
        if not any(_pole_ends(manifold)):
            return _cap_structure(manifold, mesh, bundle, spin_structure)
        if spin_structure not in (None, "pp"):
            raise GridError("this surface has a unique spin structure here (poles or a "
                            "boundary): leave spin_structure at its default",
                            params=("spin_structure",))
        return bundle
    want = spin_structure or "pp"
    n1, n2 = mesh.shape
    idx = np.arange(n1 * n2).reshape(n1, n2)
    beta = _coordinate_frame_angles(mesh, manifold)
    for axis, loop in ((0, idx[:, 0]), (1, idx[0, :])):
        target = 1 if want[axis] == "a" else 0
        if _loop_parity(bundle, beta, loop) != target:
            bundle = replace(bundle, angles=_flip_across_seam(bundle, mesh, axis))
    check_spin_structure(bundle)
    for axis, loop in ((0, idx[:, 0]), (1, idx[0, :])):
        if _loop_parity(bundle, beta, loop) != (1 if want[axis] == "a" else 0):
            raise MeshError("could not set the spin structure on this mesh")
    bundle.info["spin_structure"] = want
    return bundle

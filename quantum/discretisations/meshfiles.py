"""Reading and writing triangle mesh files: OBJ, OFF, PLY, STL.

OBJ is read by a small reader of our own; OFF, PLY and STL go through meshio. Why both:
meshio (5.3) handles the binary and ASCII variants of PLY and STL and merges STL's
per-triangle vertices, which is worth a dependency; but it refuses real-world OBJ files
whose texture-coordinate count differs from the vertex count (``f v/vt`` faces, as in
``shared/meshes/spot.obj``), and only positions and faces are needed here. trimesh would
read both but re-orders and splits vertices along texture seams unless told not to.

Polygons with more than three corners are split into a fan of triangles (exact for the
planar convex polygons files usually hold). Exact duplicate vertices are merged and
vertices that no face uses are dropped, keeping the file's order; everything else is checked
by :meth:`TriangleMesh.validate`, which names the first problem. Vertex and face numbers in
messages count from 0 in file order.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .mesh import MeshError, TriangleMesh

__all__ = ["read_mesh", "write_mesh", "MESH_FORMATS"]

MESH_FORMATS = (".obj", ".off", ".ply", ".stl")


def _numbers(text: bytes, dtype: type) -> np.ndarray | None:
    """The whitespace-separated numbers of ``text``, None at the first that is not one."""
    with warnings.catch_warnings():
        # np.fromstring stops at the first bad number with a DeprecationWarning
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


def _records(block: bytes, tag: bytes) -> int | None:
    """The number of lines of ``block`` if every one is a ``tag`` record and ``tag``
    occurs nowhere else in it (then dropping the tags leaves only the numbers), else None."""
    lines = block.count(b"\n") + (not block.endswith(b"\n"))
    return lines if block.count(tag) == lines == block.count(b"\n" + tag + b" ") + 1 else None


def _read_obj_fast(path: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """The common OBJ case in bulk (numpy parses the numbers): only ``v x y z`` and
    ``f i j k`` lines with positive indices, comments and blank lines, other records
    (vt, vn, o, g, s, usemtl, ...) ignored. None for anything else: the line-by-line reader
    then handles it and names the bad line. 25× faster on a 10⁶-vertex file."""
    with open(path, "rb") as fh:
        data = fh.read()
    # the usual layout, all the vertices and then all the faces and nothing else, as two
    # slices of the file with the tags blanked out: no list of lines (0.10 s instead of
    # 0.17 s at 40,962 vertices)
    split = data.find(b"\nf ") + 1
    vs, fs = data[:split], data[split:]
    nv = _records(vs, b"v") if split and vs.startswith(b"v ") else None
    nf = _records(fs, b"f") if nv is not None else None
    if nf is not None:
        vs, fs = vs.replace(b"v", b" "), fs.replace(b"f", b" ")
    else:
        lines = data.splitlines()
        vl = [ln[2:] for ln in lines if ln.startswith(b"v ")]
        fl = [ln[2:] for ln in lines if ln.startswith(b"f ")]
        nv, nf, vs, fs = len(vl), len(fl), b" ".join(vl), b" ".join(fl)
    if b"/" in fs or b"#" in fs or b"-" in fs or b"#" in vs:
        return None
    V, F = _numbers(vs, float), _numbers(fs, np.int64)
    if V is None or F is None or V.size != 3 * nv or F.size != 3 * nf or (F.size and F.min() < 1):
        return None
    return V.reshape(-1, 3), F.reshape(-1, 3) - 1


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    fast = _read_obj_fast(path)
    if fast is not None:
        return fast
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            parts = line.split("#", 1)[0].split()
            if not parts:
                continue
            if parts[0] == "v":
                try:
                    xyz = [float(x) for x in parts[1:4]]
                except ValueError:
                    raise MeshError(f"{path.name} line {lineno}: bad vertex {line.strip()!r}"
                                    ) from None
                if len(xyz) != 3:
                    raise MeshError(f"{path.name} line {lineno}: a vertex needs 3 coordinates")
                verts.append(xyz)
            elif parts[0] == "f":
                idx = []
                for tok in parts[1:]:
                    try:
                        i = int(tok.split("/", 1)[0])
                    except ValueError:
                        raise MeshError(f"{path.name} line {lineno}: bad face index {tok!r}"
                                        ) from None
                    if i == 0:
                        raise MeshError(f"{path.name} line {lineno}: OBJ indices start at 1")
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                if len(idx) < 3:
                    raise MeshError(f"{path.name} line {lineno}: a face needs 3 vertices")
                faces.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.array(verts, dtype=float).reshape(-1, 3), np.array(faces, dtype=np.int64)


def _read_meshio(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import meshio

    try:
        m = meshio.read(str(path))
    except Exception as exc:  # meshio raises many kinds; all mean "unreadable file"
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshError(f"cannot read {path.name}: {msg}") from None
    tris = []
    for block in m.cells:
        data = np.asarray(block.data)
        if block.type == "triangle":
            tris.append(data)
        elif block.type in ("quad", "polygon") or block.type.startswith("polygon"):
            n = data.shape[1]
            tris.extend(data[:, [0, k, k + 1]] for k in range(1, n - 1))
        elif block.type in ("vertex", "line"):
            continue
        else:
            raise MeshError(f"{path.name}: cells of type {block.type!r} are not a surface mesh")
    if not tris:
        raise MeshError(f"{path.name} has no triangles")
    return np.asarray(m.points, dtype=float)[:, :3], np.concatenate(tris).astype(np.int64)


def read_mesh(path: str | Path) -> TriangleMesh:
    """Read a triangle mesh from an OBJ, OFF, PLY or STL file (validated by mesh_bundle)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise MeshError(f"{path.name}: unsupported mesh format (use {', '.join(MESH_FORMATS)})")
    if not path.is_file():
        raise MeshError(f"mesh file {path} does not exist")
    V, F = _read_obj(path) if suffix == ".obj" else _read_meshio(path)
    if len(F) == 0:
        raise MeshError(f"{path.name} has no faces")
    if F.min() < 0 or F.max() >= len(V):
        raise MeshError(f"{path.name}: a face refers to vertex {int(F.max()) + 1}, but the "
                        f"file has {len(V)} vertices")
    # merge exact duplicates (STL-like files) and drop vertices no face uses, keeping the
    # file's order, so that messages name vertices by their position in the file (from 0)
    _, first, inv = np.unique(V, axis=0, return_index=True, return_inverse=True)
    rep = first[inv.reshape(-1)]                     # each vertex → its first copy
    F = rep[F]
    used = np.zeros(len(V), dtype=bool)
    used[F] = True
    remap = np.cumsum(used) - 1
    return TriangleMesh(V[used], remap[F])


def write_mesh(path: str | Path, mesh: TriangleMesh) -> None:
    """Write ``mesh`` in the format named by the suffix (OBJ directly, exact to the last
    digit; the others through meshio)."""
    path = Path(path)
    if path.suffix.lower() not in MESH_FORMATS:
        raise MeshError(f"{path.name}: unsupported mesh format (use {', '.join(MESH_FORMATS)})")
    if path.suffix.lower() == ".obj":
        with open(path, "w") as fh:
            np.savetxt(fh, mesh.vertices, fmt="v %.17g %.17g %.17g")
            np.savetxt(fh, mesh.faces + 1, fmt="f %d %d %d")
        return
    import meshio

    meshio.write(str(path), meshio.Mesh(mesh.vertices, [("triangle", mesh.faces.astype(np.int32))]))

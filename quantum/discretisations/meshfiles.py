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

Hostile files: every reader runs inside :func:`_guarded`, which turns any failure of the
reader — an exception, a library's ``sys.exit`` (meshio's on an unreadable file), its
console lines, a run past a time limit proportional to the file's size — into one
:class:`MeshError` line. Before meshio sees a PLY, OFF or STL file its header is checked
against the file's size (:func:`_check_header`): a header cut short, or one announcing more
vertices or faces than the file's bytes could hold, is refused at once (meshio would loop
forever on a 4-byte ``ply`` file or try to allocate the announced arrays).
"""

from __future__ import annotations

import contextlib
import io
import re
import signal
import threading
import warnings
from collections.abc import Callable, Iterator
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


_HEADER_BYTES = 1 << 16           # a PLY or OFF header longer than this is refused
_SECONDS_BASE, _BYTES_PER_SECOND = 5.0, 5e6   # the readers' time limit: 5 s + 0.2 s/MB
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2,
              "int16": 2, "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4,
              "float": 4, "float32": 4, "double": 8, "float64": 8}


class _ReaderTimeout(Exception):
    """Raised by the alarm of :func:`_time_limit`."""


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Raise :class:`_ReaderTimeout` in the block after ``seconds`` (SIGALRM; only in the
    main thread, where signals are delivered, and only if no other alarm is set)."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getitimer(signal.ITIMER_REAL)[0] > 0):
        yield
        return

    def expire(signum, frame):
        raise _ReaderTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _guarded(path: Path, read: Callable[[Path], tuple[np.ndarray, np.ndarray]]
             ) -> tuple[np.ndarray, np.ndarray]:
    """``read(path)`` with every way a reader can fail turned into one MeshError line:
    exceptions, SystemExit, RecursionError, lines it prints (captured), a run past
    5 s + 0.2 s per MB of file."""
    seconds = _SECONDS_BASE + path.stat().st_size / _BYTES_PER_SECOND
    captured = io.StringIO()
    try:
        with (contextlib.redirect_stdout(captured), contextlib.redirect_stderr(captured),
              warnings.catch_warnings(), _time_limit(seconds)):
            warnings.simplefilter("ignore")
            return read(path)
    except MeshError:
        raise
    except _ReaderTimeout:
        raise MeshError(f"cannot read {path.name}: not parsed within {seconds:.0f} s "
                        "(a malformed file?)") from None
    except MemoryError:
        raise MeshError(f"cannot read {path.name}: it asks for more memory than there is "
                        "(a malformed header?)") from None
    except (Exception, SystemExit) as exc:  # meshio raises many kinds, and exits
        # the reason: the exception's text, else the first line the reader printed
        # (meshio prints its ReadError, then exits with status 1)
        said = "" if isinstance(exc, SystemExit) else str(exc)
        lines = [ln for ln in [*said.splitlines(), *captured.getvalue().splitlines()]
                 if ln.strip()]
        msg = " ".join(lines[0].split()) if lines else type(exc).__name__
        raise MeshError(f"cannot read {path.name}: {msg}") from None


def _check_header(path: Path, size: int) -> None:
    """Refuse a PLY, OFF or STL file whose header is missing, cut short, or announces more
    elements than ``size`` bytes could hold (before a reader loops or allocates)."""
    suffix = path.suffix.lower()
    with open(path, "rb") as fh:
        head = fh.read(_HEADER_BYTES)

    def refuse(why: str) -> None:
        raise MeshError(f"cannot read {path.name}: {why}")

    def too_many(count: int, what: str, least: int) -> None:
        refuse(f"the header announces {count:,} {what}, more than its {size:,} bytes could "
               f"hold (at least {least} bytes each)")

    if suffix == ".ply":
        end = head.find(b"end_header")
        if not head.startswith(b"ply") or end < 0:
            refuse("not a PLY file or its header is cut short (no 'ply' ... 'end_header' "
                   f"in the first {_HEADER_BYTES:,} bytes)")
        text = head[:end].decode("ascii", errors="replace")
        fmt = re.search(r"^format\s+(\S+)", text, re.M)
        if fmt is None:
            refuse("the PLY header has no format line")
        ascii_ = fmt.group(1) == "ascii"
        body = size - end
        total, element = 0, None
        for line in text.splitlines():
            words = line.split()
            if words[:1] == ["element"]:
                if len(words) != 3 or not words[2].isdigit():
                    refuse(f"bad PLY element line {line.strip()!r}")
                element = [words[1], int(words[2]), 0]
            elif words[:1] == ["property"] and element is not None:
                # a list property holds at least its count; a scalar its size
                kind = words[2] if words[1:2] == ["list"] and len(words) > 2 else words[1:2]
                least = 2 if ascii_ else _PLY_SIZES.get("".join(kind), 1)
                total += element[1] * least
                element[2] += least
                if total > body:
                    too_many(element[1], f"{element[0]} elements", element[2])
        return
    if suffix == ".off":
        text = head.decode("ascii", errors="replace")
        words = re.sub(r"#[^\n]*", " ", text).split()
        if not words or not words[0].endswith("OFF"):
            refuse("not an OFF file (it must start with OFF)")
        counts = words[1:4]
        if len(counts) < 3 or not all(w.isdigit() for w in counts):
            refuse("the OFF header is cut short or malformed (OFF, then the counts of "
                   "vertices, faces and edges)")
        nv, nf = int(counts[0]), int(counts[1])
        if 6 * nv + 8 * nf > size:
            if 6 * nv > size:
                too_many(nv, "vertices", 6)
            too_many(nf, "faces", 8)
        return
    if suffix == ".stl" and size >= 84 and not head.lstrip().startswith(b"solid"):
        count = int.from_bytes(head[80:84], "little")
        if 84 + 50 * count > size:
            too_many(count, "triangles", 50)


def _read_meshio(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import meshio

    _check_header(path, path.stat().st_size)
    m = meshio.read(str(path))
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
    V, F = _guarded(path, _read_obj if suffix == ".obj" else _read_meshio)
    if V.ndim != 2 or V.shape[1] != 3 or not np.isfinite(V).all():
        raise MeshError(f"{path.name}: the vertex coordinates are not finite 3D points")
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

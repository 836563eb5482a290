"""The mesh reader on hostile files: any bytes give a mesh or one MeshError line, quickly.

Fuzzes :func:`curvedspin.quantum.discretisations.meshfiles.read_mesh` with random bytes under
each suffix, truncations of a real file (tests/data/spot.obj, and it written as OFF, PLY and
STL) and headers announcing huge counts. The default run is bounded to about 20 s; set
``CURVEDSPIN_FUZZ_EXAMPLES`` (e.g. ``CURVEDSPIN_FUZZ_EXAMPLES=5000``) for a longer run of
that many examples per test.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from curvedspin.quantum.discretisations.mesh import MeshError
from curvedspin.quantum.discretisations.meshfiles import read_mesh, write_mesh

SPOT = Path(__file__).parents[1] / "data" / "spot.obj"
EXAMPLES = int(os.environ.get("CURVEDSPIN_FUZZ_EXAMPLES", "300"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="CURVEDSPIN_FUZZ_EXAMPLES"
                not in os.environ,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
SUFFIXES = (".obj", ".off", ".ply", ".stl")


@pytest.fixture(scope="module")
def real_files(tmp_path_factory) -> dict[str, bytes]:
    """spot.obj's bytes, and spot written as OFF, PLY and STL."""
    d = tmp_path_factory.mktemp("real")
    mesh = read_mesh(SPOT)
    out = {".obj": SPOT.read_bytes()}
    for suffix in (".off", ".ply", ".stl"):
        write_mesh(d / f"spot{suffix}", mesh)
        out[suffix] = (d / f"spot{suffix}").read_bytes()
    return out


def _read(tmp_path: Path, suffix: str, data: bytes) -> None:
    """Read ``data`` as a file with ``suffix``: a mesh or one MeshError line, under 10 s."""
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(data)
    start = time.perf_counter()
    try:
        read_mesh(path)
    except MeshError as exc:
        assert "\n" not in str(exc) and str(exc)
    assert time.perf_counter() - start < 10


@pytest.mark.parametrize("data", [b"", b"ply\n", b"ply", b"OFF", b"OFF\n", b"solid\n",
                                  b"\0" * 84, b"ply\nformat ascii 1.0\nend_header\n",
                                  b"OFF\n3 1 0\n0 0 0\n"])
@pytest.mark.parametrize("suffix", SUFFIXES)
def test_tiny_files_are_refused_in_one_line(tmp_path, suffix, data):
    """The files that looped forever (``ply\\n``, ``OFF``) or made meshio sys.exit."""
    _read(tmp_path, suffix, data)


@pytest.mark.parametrize("suffix, data", [
    (".off", b"OFF\n1000000000 1000000000 0\n0 0 0\n"),
    (".ply", b"ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\n"
             b"property float y\nproperty float z\nend_header\n0 0 0\n"),
    (".ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100000000\n"
             b"property double x\nend_header\n" + b"\0" * 64),
    (".stl", b"\0" * 80 + (10**9).to_bytes(4, "little") + b"\0" * 50),
])
def test_headers_announcing_huge_counts_are_refused_at_once(tmp_path, suffix, data):
    path = tmp_path / f"huge{suffix}"
    path.write_bytes(data)
    start = time.perf_counter()
    with pytest.raises(MeshError, match="announces|cannot read"):
        read_mesh(path)
    assert time.perf_counter() - start < 1


@FUZZ
@given(suffix=st.sampled_from(SUFFIXES), data=st.binary(max_size=400))
def test_random_bytes(tmp_path, suffix, data):
    _read(tmp_path, suffix, data)


@FUZZ
@given(suffix=st.sampled_from(SUFFIXES), cut=st.floats(0, 1), flip=st.integers(0, 255))
def test_truncated_real_files(tmp_path, real_files, suffix, cut, flip):
    """A real file cut anywhere, with one byte changed before the cut."""
    data = bytearray(real_files[suffix][: int(cut * len(real_files[suffix]))])
    if data:
        data[flip * 7919 % len(data)] = flip
    _read(tmp_path, suffix, bytes(data))


@FUZZ
@given(suffix=st.sampled_from((".off", ".ply")), count=st.integers(0, 2**63),
       lines=st.integers(0, 5))
def test_huge_counts_in_a_header(tmp_path, suffix, count, lines):
    if suffix == ".off":
        data = f"OFF\n{count} {count} 0\n".encode() + b"0 0 0\n" * lines
    else:
        data = (f"ply\nformat ascii 1.0\nelement vertex {count}\nproperty float x\n"
                f"property float y\nproperty float z\nelement face {count}\n"
                "property list uchar int vertex_indices\nend_header\n").encode()
        data += b"0 0 0\n" * lines
    _read(tmp_path, suffix, data)

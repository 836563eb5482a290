"""The memory a solve will need, estimated before anything large is allocated.

:func:`check_fits` refuses, with the numbers, a problem whose estimated peak exceeds the
memory available (:class:`~curvedspin.classical.errors.MemoryLimitError`); the estimate is
calibrated on the block-Lanczos solves (:func:`estimate_memory`). It lives apart from the
discretisations and the eigen-solver because it needs both: the unknowns of a resolution
(:func:`curvedspin.quantum.discretisations.estimate_dof`) and the solver's Krylov sizes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING

from curvedspin.classical.errors import InputError, MemoryLimitError

from .discretisations import _MAX_RESOLUTION, _icosphere_surface, estimate_dof

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

__all__ = ["estimate_memory", "available_memory", "check_fits", "LARGE_SOLVE",
           "memory_limit_variable", "MEMORY_ENV", "check_states_fit"]


# calibration of estimate_memory (README, "Eigen-solver"): peak RSS (getrusage, /usr/bin/time
# -v) of `curvedspin eigs --mesh FILE --spin 1 --k 50` (lanczos, METIS ordering) was 411 MiB /
# 1.43 GiB / 6.44 GiB at 40,962 / 163,842 / 1,004,892 vertices. Beyond the Krylov basis
# (m + b vectors, spectrum.krylov_basis, as restarts are in place; 2·nev + 16 when this was
# fitted) it grows like N·(165·log₂N + 3800) bytes: LU fill ∝ N log N, plus the mesh,
# halfedge, bundle and matrix arrays, and up to 500,000
# unknowns the copy of U that the interior shift's inertia check makes; fitted at the two
# smaller sizes, so it overestimates the 10⁶ solve (10.4 against 6.4 GiB), 10% margin on top
_BYTES_BASE = 80e6               # interpreter, numpy/scipy
_BYTES_PER_DOF_LOG2 = 165.0
_BYTES_PER_DOF = 3800.0
LARGE_SOLVE = 200_000            # unknowns above which the estimate is reported
# the intrinsic Delaunay step of a mesh file (discretisations.intrinsic.flip_to_delaunay),
# not in the calibration above (fitted before it existed): per halfedge (3 per face) its
# connectivity, twin, length, signpost and lift arrays, the halfedge vector (3 floats) and the
# initial cot and queue masks, 11 numbers of 8 bytes; the flip queue, at worst one Python int
# (~36 bytes) per edge (1.5 per face); and the intrinsic bundle's edge arrays (two ends, weight,
# angle, lift and the halfedge map: ~48 bytes per edge). Counted on top of the solve's peak,
# though the flips' work arrays are freed before it: 390 bytes per face, ~0.8 KiB per vertex
# (two faces each), against ~10 KiB per vertex for the solve at 10⁶ vertices (k = 50): +8 %
_BYTES_PER_INTRINSIC_FACE = 3 * 11 * 8 + 1.5 * 36 + 1.5 * 48


def estimate_memory(dof: int, k: int, complex_valued: bool = True, *,
                    intrinsic_faces: int = 0) -> int:
    """Bytes at the peak of a k-eigenpair block-Lanczos solve of a mesh with ``dof``
    unknowns (the calibration above; a real problem, s = 0, counts its Krylov basis at 8
    bytes per entry and is otherwise assumed as large: not measured separately), plus the
    intrinsic Delaunay step's arrays for a mesh of ``intrinsic_faces`` triangles."""
    from .solver_sizes import buffered_pairs, krylov_basis

    value = 16 if complex_valued else 8
    b, _, m = krylov_basis(buffered_pairs(k), dof)
    per_dof = _BYTES_PER_DOF_LOG2 * math.log2(max(dof, 2)) + _BYTES_PER_DOF
    return int(1.1 * (_BYTES_BASE + dof * (per_dof + value * (m + b))
                      + _BYTES_PER_INTRINSIC_FACE * max(int(intrinsic_faces), 0)))


MEMORY_ENV = "CURVEDSPIN_MEMORY_LIMIT"


def memory_limit_variable() -> float | None:
    """The byte count of ``CURVEDSPIN_MEMORY_LIMIT`` (None when unset); anything but a
    positive finite number (``2e9``; a unit suffix is not understood) is an InputError."""
    return positive_variable(MEMORY_ENV, "bytes", "2e9")


def positive_variable(name: str, unit: str, example: str) -> float | None:
    """The environment variable ``name`` as a positive finite number (None when unset); any
    other value is an InputError naming the ``unit`` and an ``example``."""
    text = os.environ.get(name)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}={text[:40]!r}: expected a positive number of {unit} "
                         f"(e.g. {example})")
    return value


def available_memory() -> int:
    """MemAvailable from /proc/meminfo (bytes); a large number where it cannot be read.
    ``CURVEDSPIN_MEMORY_LIMIT`` (bytes) overrides it."""
    limit = memory_limit_variable()
    if limit is not None:
        return int(limit / 0.8)
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 62


def check_fits(manifold: Manifold | None, method: str, resolution: int | None, k: int, *,
               dof: int | None = None, spin: object = 1,
               report: Callable[[str], None] | None = None, faces: int | None = None,
               intrinsic: bool = False) -> int:
    """Refuse, with the numbers, a solve that would not fit in memory; returns the estimated
    number of unknowns (0 where it is not known in advance).

    ``dof`` gives the unknowns directly (a mesh file), else they follow from ``resolution``.
    ``faces`` and ``intrinsic``: a mesh file of that many triangles whose intrinsic Delaunay
    triangulation is built first (its flips' arrays are counted). Above LARGE_SOLVE unknowns
    the estimate is passed to ``report`` (one line) first.
    """
    if dof is None:
        if resolution is None:
            return 0
        kind = "mesh-structured" if (method == "mesh" and manifold is not None
                                     and not _icosphere_surface(manifold)) else method
        top = _MAX_RESOLUTION[kind]
        if resolution < 1 or resolution > top:
            raise InputError(f"resolution must be between 1 and {top} for method "
                                      f"{method} here, got {resolution}")
        dof = estimate_dof(manifold, method, resolution)
        what = f"resolution {resolution} ({dof:,} unknowns)"
    else:
        what = f"{dof:,} unknowns"
    if method == "axisym":
        return dof
    from fractions import Fraction

    need = estimate_memory(dof, k, complex_valued=Fraction(spin) != 0,
                           intrinsic_faces=int(faces or 0) if intrinsic else 0)
    limit = int(0.8 * available_memory())
    if report is not None and dof > LARGE_SOLVE:
        report(f"memory estimate: {what}, k = {k}: about {need / 2**30:.1f} GiB of "
               f"{limit / 2**30:.1f} GiB available")
    if need > limit:
        raise MemoryLimitError(
            f"{what} needs about {need / 2**30:.1f} GiB, more than the "
            f"{limit / 2**30:.1f} GiB available: lower resolution or k, or use a "
            "coarser mesh", params=("resolution", "k"))
    return dof


def check_states_fit(states: int, unknowns: int, what: str, *, bytes_per_entry: int = 16,
                     params: tuple[str, ...] = ()) -> int:
    """Refuse, with the numbers, ``states`` arrays of ``unknowns`` entries (complex: 16
    bytes each) that would not fit in the memory available: the cost estimate of the time
    evolutions (recorded snapshots), the comparisons and the ensembles. Returns the bytes."""
    need = int(states) * int(unknowns) * bytes_per_entry
    limit = int(0.8 * available_memory())
    if need > limit:
        raise MemoryLimitError(
            f"{what}: {states:,} x {unknowns:,} entries need about {need / 2**30:.1f} GiB, "
            f"more than the {limit / 2**30:.1f} GiB available", params=params)
    return need

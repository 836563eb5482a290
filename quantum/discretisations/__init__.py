"""Discretisations of Ĥ on a surface.

* ``grid`` — finite volumes on an orthogonal coordinate chart (:mod:`.grid`), a bundle;
  resolution N = cells across the first coordinate (the second gets enough for square cells
  where its circles are longest: 2N on the sphere, 3N on the torus R = 2, r = 1).
* ``mesh`` — the cotan / Levi-Civita bundle of a triangle mesh (:mod:`.mesh`): a mesh file, or
  a catalogue surface meshed by :mod:`.surface_mesh`; resolution = icosphere level (sphere,
  spheroid: 10·4^L + 2 vertices) or cells across the first coordinate (the others).
* ``axisym`` — the spectral azimuthal-block solver for surfaces of revolution
  (:mod:`.axisym`); resolution = basis functions per block (None: automatic).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING

from classical.errors import CurvedspinError

if TYPE_CHECKING:
    from classical.geometry import Manifold

    from ..bundle import DiscreteBundle

# the discretisation modules are imported when first used: grid and surface_mesh need the
# symbolic geometry (sympy), so the mesh-file path starts without it; mesh (and the bundle,
# scipy.sparse) is not needed by the axisym path
_LAZY = {"GridError": "grid", "grid_bundle": "grid", "grid_shape": "grid",
         "mesh_surface": "surface_mesh", "surface_mesh_bundle": "surface_mesh",
         "MeshError": "mesh", "TriangleMesh": "mesh", "geodesic_sphere": "mesh",
         "icosphere": "mesh", "mesh_bundle": "mesh"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["METHODS", "DEFAULT_RESOLUTION", "DiscretisationError", "discretise",
           "default_resolution", "estimate_dof", "estimate_memory", "available_memory",
           "check_fits", "LARGE_SOLVE", "grid_bundle", "mesh_bundle", "mesh_surface",
           "surface_mesh_bundle", "icosphere", "geodesic_sphere", "TriangleMesh", "GridError",
           "MeshError"]

METHODS = ("grid", "mesh", "axisym")
DEFAULT_RESOLUTION = {"grid": 128, "mesh": 6, "mesh-structured": 96}
_MAX_RESOLUTION = {"grid": 1 << 20, "mesh": 16, "mesh-structured": 1 << 20, "axisym": 4096}


class DiscretisationError(CurvedspinError):
    """A method / resolution that cannot be used (one-line message)."""


def _icosphere_surface(manifold: Manifold) -> bool:
    return manifold.name in ("sphere", "spheroid")


def default_resolution(manifold: Manifold | None, method: str) -> int | None:
    """The default resolution of ``method`` on ``manifold`` (None: the method chooses)."""
    if method == "axisym":
        return None
    if method == "mesh" and manifold is not None and not _icosphere_surface(manifold):
        return DEFAULT_RESOLUTION["mesh-structured"]
    return DEFAULT_RESOLUTION[method]


def estimate_dof(manifold: Manifold | None, method: str, resolution: int) -> int:
    """Unknowns of a discretisation, computed before building it."""
    from .grid import grid_shape

    if method == "grid":
        n1, n2 = grid_shape(manifold, resolution) if manifold is not None else (
            resolution, 2 * resolution)
        return n1 * n2
    if method == "mesh":
        if manifold is None or _icosphere_surface(manifold):
            return 10 * 4**resolution + 2
        n1, n2 = grid_shape(manifold, resolution)
        return (n1 + 1) * n2
    if method == "axisym":
        return 0
    raise DiscretisationError(f"unknown method {method!r} (known: {', '.join(METHODS)})")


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


def estimate_memory(dof: int, k: int, complex_valued: bool = True) -> int:
    """Bytes at the peak of a k-eigenpair block-Lanczos solve of a mesh with ``dof``
    unknowns (the calibration above; a real problem, s = 0, counts its Krylov basis at 8
    bytes per entry and is otherwise assumed as large: not measured separately)."""
    from ..spectrum import buffered_pairs, krylov_basis

    value = 16 if complex_valued else 8
    b, _, m = krylov_basis(buffered_pairs(k), dof)
    per_dof = _BYTES_PER_DOF_LOG2 * math.log2(max(dof, 2)) + _BYTES_PER_DOF
    return int(1.1 * (_BYTES_BASE + dof * (per_dof + value * (m + b))))


def available_memory() -> int:
    """MemAvailable from /proc/meminfo (bytes); a large number where it cannot be read.
    ``CURVEDSPIN_MEMORY_LIMIT`` (bytes) overrides it."""
    if "CURVEDSPIN_MEMORY_LIMIT" in os.environ:
        return int(float(os.environ["CURVEDSPIN_MEMORY_LIMIT"]) / 0.8)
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
               report: Callable[[str], None] | None = None) -> int:
    """Refuse, with the numbers, a solve that would not fit in memory; returns the estimated
    number of unknowns (0 where it is not known in advance).

    ``dof`` gives the unknowns directly (a mesh file), else they follow from ``resolution``.
    Above LARGE_SOLVE unknowns the estimate is passed to ``report`` (one line) first.
    """
    if dof is None:
        if resolution is None:
            return 0
        kind = "mesh-structured" if (method == "mesh" and manifold is not None
                                     and not _icosphere_surface(manifold)) else method
        top = _MAX_RESOLUTION[kind]
        if resolution < 1 or resolution > top:
            raise DiscretisationError(f"resolution must be between 1 and {top} for method "
                                      f"{method} here, got {resolution}")
        dof = estimate_dof(manifold, method, resolution)
        what = f"resolution {resolution} ({dof:,} unknowns)"
    else:
        what = f"{dof:,} unknowns"
    if method == "axisym":
        return dof
    from fractions import Fraction

    need = estimate_memory(dof, k, complex_valued=Fraction(spin) != 0)
    limit = int(0.8 * available_memory())
    if report is not None and dof > LARGE_SOLVE:
        report(f"memory estimate: {what}, k = {k}: about {need / 2**30:.1f} GiB of "
               f"{limit / 2**30:.1f} GiB available")
    if need > limit:
        raise DiscretisationError(
            f"{what} needs about {need / 2**30:.1f} GiB, more than the "
            f"{limit / 2**30:.1f} GiB available: lower --resolution or --k, or use a "
            "coarser mesh")
    return dof


def discretise(manifold: Manifold, method: str, resolution: int | None = None,
               spin_structure: str | None = None) -> DiscreteBundle:
    """The bundle of ``manifold`` by ``method`` (grid or mesh) at ``resolution``."""
    if method not in ("grid", "mesh"):
        raise DiscretisationError(f"method {method!r} does not produce a bundle "
                                  "(grid and mesh do)")
    from .grid import grid_bundle
    from .surface_mesh import surface_mesh_bundle

    res = default_resolution(manifold, method) if resolution is None else int(resolution)
    if method == "grid":
        bundle = grid_bundle(manifold, res, spin_structure=spin_structure)
    else:
        bundle = surface_mesh_bundle(manifold, res, spin_structure)
    bundle.info["resolution"] = res
    return bundle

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

from classical.errors import CurvedspinError
from classical.geometry import Manifold

from ..bundle import DiscreteBundle
from .grid import GridError, grid_bundle, grid_shape
from .mesh import MeshError, TriangleMesh, icosphere, mesh_bundle
from .surface_mesh import mesh_surface, surface_mesh_bundle

__all__ = ["METHODS", "DEFAULT_RESOLUTION", "DiscretisationError", "discretise",
           "default_resolution", "estimate_dof", "estimate_memory", "available_memory",
           "check_fits", "grid_bundle", "mesh_bundle", "mesh_surface", "surface_mesh_bundle",
           "icosphere", "TriangleMesh", "GridError", "MeshError"]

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


def estimate_memory(dof: int, k: int) -> int:
    """Bytes for H, M, the LU factors and the Krylov basis of a k-eigenpair solve.

    The fill of SuperLU's COLAMD factorisation of a 2D Laplacian grows like N log N: 175
    complex entries per unknown were measured at 40,962 unknowns (≈ 12 log₂N).
    """
    fill = 12 * math.log2(max(dof, 2))
    per_dof = 2 * 7 + fill + (2 * k + 1) + 10       # H and M, LU, ARPACK basis, work vectors
    return int(16 * dof * per_dof * 1.5)             # complex128, 50% slack for temporaries


def available_memory() -> int:
    """MemAvailable from /proc/meminfo (bytes); a large number where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 1 << 62


def check_fits(manifold: Manifold | None, method: str, resolution: int | None, k: int) -> int:
    """Refuse, with the numbers, a resolution whose solve would not fit in memory; returns
    the estimated number of unknowns."""
    if resolution is None:
        return 0
    kind = "mesh-structured" if (method == "mesh" and manifold is not None
                                 and not _icosphere_surface(manifold)) else method
    top = _MAX_RESOLUTION[kind]
    if resolution < 1 or resolution > top:
        raise DiscretisationError(f"resolution must be between 1 and {top} for method "
                                  f"{method} here, got {resolution}")
    dof = estimate_dof(manifold, method, resolution)
    need, have = estimate_memory(dof, k), available_memory()
    limit = int(0.8 * have) if "CURVEDSPIN_MEMORY_LIMIT" not in os.environ else int(
        float(os.environ["CURVEDSPIN_MEMORY_LIMIT"]))
    if need > limit:
        raise DiscretisationError(
            f"resolution {resolution} ({dof:,} unknowns) needs about {need / 2**30:.1f} GiB, "
            f"more than the {limit / 2**30:.1f} GiB available: lower --resolution")
    return dof


def discretise(manifold: Manifold, method: str, resolution: int | None = None,
               spin_structure: str | None = None) -> DiscreteBundle:
    """The bundle of ``manifold`` by ``method`` (grid or mesh) at ``resolution``."""
    if method not in ("grid", "mesh"):
        raise DiscretisationError(f"method {method!r} does not produce a bundle "
                                  "(grid and mesh do)")
    res = default_resolution(manifold, method) if resolution is None else int(resolution)
    if method == "grid":
        bundle = grid_bundle(manifold, res, spin_structure=spin_structure)
    else:
        bundle = surface_mesh_bundle(manifold, res, spin_structure)
    bundle.info["resolution"] = res
    return bundle

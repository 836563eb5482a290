"""Discretisations: each turns a Manifold into a :class:`~quantum.bundle.DiscreteBundle`.

* ``grid`` — finite volumes on an orthogonal coordinate chart (:mod:`.grid`);
  resolution N = cells across the first coordinate (the second gets 2N on the sphere).
* ``mesh`` — cotan / Levi-Civita bundle on a triangle mesh (:mod:`.mesh`);
  resolution = icosphere subdivision level (10·4^L + 2 vertices).
"""

from __future__ import annotations

import math
import os

from classical.errors import CurvedspinError
from classical.geometry import Manifold

from ..bundle import DiscreteBundle
from .grid import GridError, grid_bundle
from .mesh import MeshError, TriangleMesh, icosphere, mesh_bundle

__all__ = ["METHODS", "DEFAULT_RESOLUTION", "DiscretisationError", "discretise",
           "estimate_dof", "estimate_memory", "available_memory", "check_fits", "grid_bundle",
           "mesh_bundle", "icosphere", "TriangleMesh", "GridError", "MeshError"]

METHODS = ("grid", "mesh")
DEFAULT_RESOLUTION = {"grid": 128, "mesh": 6}
_MAX_RESOLUTION = {"grid": 1 << 20, "mesh": 16}


class DiscretisationError(CurvedspinError):
    """A method / resolution that cannot be used (one-line message)."""


def estimate_dof(method: str, resolution: int) -> int:
    """Unknowns of a discretisation, computed before building it."""
    if method == "grid":
        return 2 * resolution * resolution
    if method == "mesh":
        return 10 * 4**resolution + 2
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


def check_fits(method: str, resolution: int, k: int) -> int:
    """Refuse, with the numbers, a resolution whose solve would not fit in memory."""
    if resolution < 1 or resolution > _MAX_RESOLUTION.get(method, 1 << 20):
        raise DiscretisationError(f"resolution must be between 1 and "
                                  f"{_MAX_RESOLUTION.get(method)} for method {method}, "
                                  f"got {resolution}")
    dof = estimate_dof(method, resolution)
    need, have = estimate_memory(dof, k), available_memory()
    limit = int(0.8 * have) if "CURVEDSPIN_MEMORY_LIMIT" not in os.environ else int(
        float(os.environ["CURVEDSPIN_MEMORY_LIMIT"]))
    if need > limit:
        raise DiscretisationError(
            f"resolution {resolution} ({dof:,} unknowns) needs about {need / 2**30:.1f} GiB, "
            f"more than the {limit / 2**30:.1f} GiB available: lower --resolution")
    return dof


def discretise(manifold: Manifold, method: str, resolution: int | None = None
               ) -> DiscreteBundle:
    """The bundle of ``manifold`` by ``method`` at ``resolution`` (None: the default)."""
    if method not in METHODS:
        raise DiscretisationError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    res = DEFAULT_RESOLUTION[method] if resolution is None else int(resolution)
    if method == "grid":
        (lo1, hi1), (lo2, hi2) = manifold.domain
        n2 = max(3, round(res * (hi2 - lo2) / (hi1 - lo1)))
        bundle = grid_bundle(manifold, res, n2)
    else:
        if manifold.name != "sphere":
            raise DiscretisationError(f"no mesh generator for surface {manifold.name!r} yet")
        bundle = mesh_bundle(icosphere(res, manifold.params["radius"]))
    bundle.info["resolution"] = res
    return bundle

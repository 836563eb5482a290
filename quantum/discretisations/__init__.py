"""Discretisations of Ĥ on a surface.

* ``grid`` — finite volumes on an orthogonal coordinate chart (:mod:`.grid`), a bundle;
  resolution N = cells across the first coordinate (the second gets enough for square cells
  where its circles are longest: 2N on the sphere, 3N on the torus R = 2, r = 1).
* ``mesh`` — the cotan / Levi-Civita bundle of a triangle mesh (:mod:`.mesh`): a mesh file, or
  a catalogue surface meshed by :mod:`.surface_mesh`; resolution = icosphere level (sphere,
  spheroid: 10·4^L + 2 vertices) or cells across the first coordinate (the others).
* ``axisym`` — the spectral azimuthal-block solver for surfaces of revolution
  (:mod:`.axisym`); resolution = basis functions per block (None: automatic).

External fields and ordering terms (:class:`~curvedspin.quantum.fields.Fields`) enter the
grid and mesh bundles through one mechanism, :mod:`.fields_bundle`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    from ..bundle import DiscreteBundle
    from ..fields import Fields

# the discretisation modules are imported when first used: grid and surface_mesh need the
# symbolic geometry (sympy), so the mesh-file path starts without it; mesh (and the bundle,
# scipy.sparse) is not needed by the axisym path
_LAZY = {"GridError": "grid", "grid_bundle": "grid", "grid_shape": "grid",
         "mesh_surface": "surface_mesh", "surface_mesh_bundle": "surface_mesh",
         "MeshError": "mesh", "TriangleMesh": "mesh", "geodesic_sphere": "mesh",
         "icosphere": "mesh", "mesh_bundle": "mesh", "mesh_fields": "fields_bundle",
         "edge_phases": "fields_bundle"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["METHODS", "DEFAULT_RESOLUTION", "DiscretisationError", "discretise",
           "default_resolution", "estimate_dof", "grid_bundle", "mesh_bundle", "mesh_surface",
           "surface_mesh_bundle", "icosphere", "geodesic_sphere", "TriangleMesh", "GridError",
           "MeshError", "mesh_fields", "edge_phases"]

METHODS = ("grid", "mesh", "axisym")
DEFAULT_RESOLUTION = {"grid": 128, "mesh": 6, "mesh-structured": 96}
_MAX_RESOLUTION = {"grid": 1 << 20, "mesh": 16, "mesh-structured": 1 << 20, "axisym": 4096}


class DiscretisationError(InputError):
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


def discretise(manifold: Manifold, method: str, resolution: int | None = None,
               spin_structure: str | None = None, fields: Fields | None = None, *,
               hbar: float = 1.0, mass: float = 1.0) -> DiscreteBundle:
    """The bundle of ``manifold`` by ``method`` (grid or mesh) at ``resolution``.

    ``fields`` (:class:`~curvedspin.quantum.fields.Fields`) fill the bundle's ``phases`` and
    ``potential`` (:mod:`.fields_bundle`); the potential is stored in energy units, so it
    needs ``hbar`` and ``mass`` (the ordering terms carry ħ²/2m) — pass the values the
    bundle will be assembled with. None or trivial fields give the plain bundle.
    """
    if method not in ("grid", "mesh"):
        raise DiscretisationError(f"method {method!r} does not produce a bundle "
                                  "(grid and mesh do)")
    from .grid import grid_bundle
    from .surface_mesh import surface_mesh_bundle

    res = default_resolution(manifold, method) if resolution is None else int(resolution)
    if method == "grid":
        bundle = grid_bundle(manifold, res, spin_structure=spin_structure, fields=fields,
                             hbar=hbar, mass=mass)
    else:
        bundle = surface_mesh_bundle(manifold, res, spin_structure, fields, hbar=hbar,
                                     mass=mass)
    bundle.info["resolution"] = res
    return bundle

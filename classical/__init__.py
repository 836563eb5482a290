"""Geometry and classical mechanics of the tangent rigid body (spinning particle).

``classical`` never imports ``quantum``: quantisation builds on the classical description.
"""

from .geometry import GeometryError, Manifold
from .surfaces import SURFACES, SurfaceError, make_surface, sphere

__all__ = ["Manifold", "GeometryError", "SURFACES", "SurfaceError", "make_surface", "sphere"]

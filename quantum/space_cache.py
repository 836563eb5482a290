"""Catalogue spaces built once per parameter set, shared by the 3D solvers.

A space's symbolic geometry takes seconds to derive (the Berger sphere ~2 s, a formula metric
more); a resolution ladder, a sweep, a packet and its spectrum ask for the same space again.
A module of its own so that the solvers (solve3d, spectral3d, packets3d, …) share it without
importing one another.
"""

from __future__ import annotations

import functools

from curvedspin.classical.geometry import Manifold

__all__ = ["cached_space"]


@functools.lru_cache(maxsize=8)
def cached_space(name: str, items: tuple) -> Manifold:
    """``make_space(name, dict(items))``, built once per (name, sorted parameter items)."""
    from curvedspin.classical.spaces import make_space

    return make_space(name, dict(items))

"""``curvedspin spaces``: the catalogue of three-dimensional spaces and of surfaces.

Each entry is listed with its dimension, coordinates (in the order that fixes the frame),
parameters with their defaults and a one-line summary; the three-dimensional spaces also
with their spin structures (one letter per periodic coordinate, the default first).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping

from .common import format_params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("spaces", help="list the catalogue of spaces (3D) and surfaces (2D)")
    p.add_argument("--quiet", action="store_true", help="accepted for uniformity (the "
                   "listing prints nothing else)")
    p.set_defaults(func=run)


def _parameters(params: Mapping[str, float | str]) -> str:
    return format_params(params, quote=True)


def run(args: argparse.Namespace) -> int:
    from curvedspin.classical.spaces import SPACES
    from curvedspin.classical.surfaces import SURFACES

    for name, spec in SPACES.items():
        print(f"{name}  (dimension {spec.dimension})")
        print(f"    coordinates ({', '.join(spec.coords)});  parameters: "
              f"{_parameters(spec.params)}")
        print(f"    spin structures: {', '.join(spec.spin_structures)}")
        print(f"    {spec.summary}")
    for name, surface in SURFACES.items():
        print(f"{name}  (dimension 2)")
        print(f"    coordinates ({', '.join(surface.coords)});  parameters: "
              f"{_parameters(surface.params)}")
        print(f"    {surface.summary}")
    return 0

"""``curvedspin surfaces``: the catalogue with coordinates and parameters."""

from __future__ import annotations

import argparse

from .common import format_params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("surfaces", help="list the catalogue of surfaces")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from curvedspin.classical.surfaces import SURFACES

    for name, spec in SURFACES.items():
        pars = format_params(spec.params, quote=True)
        print(f"{name}")
        print(f"    coordinates ({', '.join(spec.coords)});  parameters: {pars}")
        print(f"    {spec.summary}")
    return 0

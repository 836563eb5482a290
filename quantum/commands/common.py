"""Pieces every sub-command shares: one-line errors, argument types, safe output, progress."""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from classical.errors import CurvedspinError
from quantum.progress import progress  # noqa: F401 — re-exported for the sub-commands

__all__ = ["UsageError", "Parser", "positive_float", "surface_param", "check_output",
           "atomic_write", "save_npz", "progress", "add_surface_arguments", "PLOT_FORMATS"]

PLOT_FORMATS = (".png", ".pdf", ".svg")


class UsageError(CurvedspinError):
    """Bad command-line input: reported as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise UsageError(message)


def real_number(text: str) -> float:
    """A finite real number (argparse type); safe formulas such as ``pi/2`` are accepted."""
    from classical.formula import FormulaError, parse_number

    try:
        return float(parse_number(text))
    except FormulaError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive_float(text: str) -> float:
    """A positive number; accepts safe formulas such as ``2*pi``."""
    from classical.formula import FormulaError, parse_number

    try:
        value = parse_number(text)
    except FormulaError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def surface_param(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` of ``--param``."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def add_surface_arguments(parser: argparse.ArgumentParser) -> None:
    """``--surface NAME`` and repeatable ``--param KEY=VALUE``."""
    parser.add_argument("--surface", default="sphere",
                        help="catalogue surface (default sphere; see `curvedspin surfaces`)")
    parser.add_argument("--param", action="append", type=surface_param, default=[],
                        metavar="KEY=VALUE", help="surface parameter, e.g. radius=2 "
                        "(repeatable)")


def add_spin_structure_argument(parser: argparse.ArgumentParser) -> None:
    """``--spin-structure pp|pa|ap|aa`` (default: None, the discretisation's pp)."""
    parser.add_argument("--spin-structure", default=None, choices=("pp", "pa", "ap", "aa"),
                        help="spinor periodicity round the two coordinate loops of a "
                        "torus-like surface, in the coordinate frame (default pp); "
                        "half-integer spin only")


def add_units_arguments(parser: argparse.ArgumentParser) -> None:
    """``--hbar`` and ``--mass`` (both default 1: the conventions' natural units)."""
    parser.add_argument("--hbar", type=positive_float, default=1.0, help="ħ (default 1)")
    parser.add_argument("--mass", type=positive_float, default=1.0, help="m (default 1)")


def check_mesh_or_surface(args: argparse.Namespace) -> None:
    """Refuse ``--mesh`` together with ``--surface``/``--param`` (one geometry per run)."""
    if args.mesh is not None and (args.surface != "sphere" or args.param):
        raise UsageError("give either --mesh or --surface/--param, not both")


def check_output(path: Path | None, suffixes: Sequence[str], flag: str) -> None:
    """Refuse an output path before any work is done."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {path}: the file name must end in {' or '.join(suffixes)}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"{flag} {path}: directory {parent} is not writable")


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place,
    so that a failure never leaves a partial file under the requested name."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix,
                               dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_npz(path: Path, arrays: dict) -> None:
    """np.savez of ``arrays`` to ``path``, atomically (see :func:`atomic_write`)."""
    import numpy as np

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:   # a file object: savez must not append ".npz"
            np.savez(fh, **arrays)

    atomic_write(path, write)



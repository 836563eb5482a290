"""Pieces every sub-command shares: one-line errors, argument types, safe output, progress,
one-line warnings and the note of a defaulted spin."""

from __future__ import annotations

import argparse
import contextlib
import itertools
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NoReturn

from curvedspin.classical.errors import InputError
from curvedspin.files import (  # noqa: F401 — re-exported for the sub-commands
    OutputError,
    _create_beside,
    atomic_write,
    save_npz,
)
from curvedspin.progress import progress  # noqa: F401 — re-exported for the sub-commands

__all__ = ["UsageError", "OutputError", "Parser", "positive_float", "surface_param",
           "check_output", "atomic_write", "save_npz", "progress", "add_surface_arguments",
           "PLOT_FORMATS", "one_line_warnings", "take_default_spin", "note_default_spin",
           "space_packet_vectors", "format_params", "add_field_arguments", "fields_from_args"]

PLOT_FORMATS = (".png", ".pdf", ".svg")
MOVIE_FORMATS = (".gif", ".mp4")


class UsageError(InputError):
    """Bad command-line input: reported as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise UsageError(message)


def real_number(text: str) -> float:
    """A finite real number (argparse type); safe formulas such as ``pi/2`` are accepted."""
    from curvedspin.classical.formula import FormulaError, parse_number

    try:
        return float(parse_number(text))
    except FormulaError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive_float(text: str) -> float:
    """A positive number; accepts safe formulas such as ``2*pi``."""
    from curvedspin.classical.formula import FormulaError, parse_number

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


SPIN_STRUCTURES = ("pp", "pa", "ap", "aa",
                   *("".join(c) for c in itertools.product("pa", repeat=3)))


def add_spin_structure_argument(parser: argparse.ArgumentParser) -> None:
    """``--spin-structure`` (default: None, all 'p'): two letters on a surface, one per
    periodic coordinate of a 3D space (see ``curvedspin spaces``)."""
    parser.add_argument("--spin-structure", default=None, choices=SPIN_STRUCTURES,
                        metavar="{pp,pa,ap,aa,ppp,...,aaa}",
                        help="spinor periodicity (p or a) round each coordinate loop, in "
                        "the coordinate frame: two letters on a torus-like surface, one "
                        "per periodic coordinate of a 3D space (default all p); "
                        "half-integer spin only")


def add_units_arguments(parser: argparse.ArgumentParser) -> None:
    """``--hbar`` and ``--mass`` (both default 1: the conventions' natural units)."""
    parser.add_argument("--hbar", type=positive_float, default=1.0, help="ħ (default 1)")
    parser.add_argument("--mass", type=positive_float, default=1.0, help="m (default 1)")


def add_field_arguments(parser: argparse.ArgumentParser, *, ordering: bool = True) -> None:
    """``--charge``, ``--flux``, ``--field``, ``--potential`` and (``ordering``) ``--ordering``,
    ``--xi``: the external fields and the ordering of Ĥ (:mod:`curvedspin.quantum.fields`)."""
    g = parser.add_argument_group("fields and ordering")
    g.add_argument("--charge", type=real_number, default=None, metavar="Q",
                   help="electric charge q of the particle (default 1 when a field is given)")
    g.add_argument("--flux", type=real_number, default=None, metavar="N",
                   help="a uniform magnetic field of N flux quanta (q∮B dA = 2πħN; an integer "
                   "on a closed surface)")
    g.add_argument("--field", default=None, metavar="FORMULA",
                   help="the magnetic field density B, a formula in the surface's coordinates "
                   "(or x, y, z)")
    g.add_argument("--potential", default=None, metavar="FORMULA",
                   help="a scalar potential V, a formula in the surface's coordinates "
                   "(or x, y, z)")
    if ordering:
        g.add_argument("--ordering", default=None, metavar="{laplace,dacosta}",
                       help="laplace: (ħ²/2m)D*D (default); dacosta: adds the thin-layer "
                       "potential −(ħ²/2m)(H² − K)")
        g.add_argument("--xi", type=real_number, default=None, metavar="XI",
                       help="adds (ħ²/2m)·ξR, R = 2K the scalar curvature (ξ = 1/4 at spin "
                       "1/2: the squared Dirac operator)")


def fields_from_args(args: argparse.Namespace):
    """The :class:`~curvedspin.quantum.fields.Fields` of the parsed flags (validated)."""
    from curvedspin.quantum.fields import make_fields

    return make_fields(charge=args.charge, flux=args.flux, field=args.field,
                       potential=args.potential, ordering=getattr(args, "ordering", None),
                       xi=getattr(args, "xi", None))


def check_mesh_or_surface(args: argparse.Namespace) -> None:
    """Refuse ``--mesh`` together with ``--surface``/``--param`` (one geometry per run)."""
    if args.mesh is not None and (args.surface != "sphere" or args.param):
        raise UsageError("give either --mesh or --surface/--param, not both")


def format_params(params, quote: bool = False) -> str:
    """``radius=2, phi=0.2*cos(x)``: numbers by ``:g``, formulas as text (``quote``: repr)."""
    return ", ".join(f"{k}={v:g}" if not isinstance(v, str)
                     else (f"{k}={v!r}" if quote else f"{k}={v}") for k, v in params.items())


def space_packet_vectors(args: argparse.Namespace) -> list[float]:
    """The 3D packet's vectors of ``evolve``/``compare --space``: refuse a missing
    --wavevector or a --at, --wavevector or --spin-direction that is not three numbers;
    return the spin direction (default e_3)."""
    if args.wavevector is None:
        raise UsageError("a 3D packet needs --wavevector K1 K2 K3")
    direction = [0.0, 0.0, 1.0] if args.spin_direction is None else args.spin_direction
    for flag, value, what in (("--at", args.at, "the chart coordinates U1 U2 U3"),
                              ("--wavevector", args.wavevector, "K1 K2 K3"),
                              ("--spin-direction", direction, "N1 N2 N3")):
        if len(value) != 3:
            raise UsageError(f"on a 3D space {flag} takes three numbers, {what}; got "
                             f"{len(value)}")
    return direction


def check_movie_output(path: Path | None, flag: str = "--movie") -> None:
    """:func:`check_output` for a movie (.gif, or .mp4 where ffmpeg is installed)."""
    import shutil

    check_output(path, MOVIE_FORMATS, flag)
    if path is not None and path.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise UsageError(f"{flag} {path}: MP4 needs ffmpeg, which is not installed here; "
                         "write a .gif instead")


def check_output(path: Path | None, suffixes: Sequence[str], flag: str) -> None:
    """Refuse an output path before any work is done: a wrong suffix, a directory or other
    non-regular file in its place, a missing parent directory or one that is not a
    directory, and a directory in which a file cannot be created. The last is found by
    creating and removing a probe file there, as the final write will: permission bits do
    not tell (root ignores them; read-only file systems and /proc or /sys set none)."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        raise UsageError(f"{flag} {path}: the file name must end in {' or '.join(suffixes)}")
    parent = path.parent
    try:
        if path.is_dir():
            raise UsageError(f"{flag} {path}: is a directory")
        if path.exists() and not path.is_file():
            raise UsageError(f"{flag} {path}: exists and is not a regular file")
        if not parent.exists():
            raise UsageError(f"{flag} {path}: directory {parent} does not exist")
        if not parent.is_dir():
            raise UsageError(f"{flag} {path}: {parent} is not a directory")
        fd, probe = _create_beside(path)
    except OSError as exc:
        raise UsageError(f"{flag} {path}: directory {parent} is not writable "
                         f"({exc.strerror or exc})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        probe.unlink()


@contextlib.contextmanager
def one_line_warnings(quiet: bool) -> Iterator[None]:
    """Warnings raised inside (the library's ``UnderResolvedWarning`` and the like) are
    printed at once, one line each, as ``curvedspin: warning: ...`` on stderr, each
    message once; none when ``quiet`` (the choice of --quiet: a clean stderr for scripts;
    a Python caller of the library still gets them through :mod:`warnings`)."""
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = " ".join(str(message).split())         # one line, whatever the message
        print(f"curvedspin: warning: {text}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        if quiet:
            warnings.simplefilter("ignore")
        else:
            # UserWarning and its subclasses: ours and the library's; a fresh filter list
            # also clears the registries, so a second run in one process warns again
            warnings.simplefilter("default", UserWarning)
        warnings.showwarning = show
        yield


def take_default_spin(args: argparse.Namespace, default: str) -> bool:
    """``--spin`` not given (its argparse default is None): set ``args.spin`` to the
    sub-command's ``default`` and return True, for :func:`note_default_spin`."""
    if args.spin is None:
        args.spin = default
        return True
    return False


def note_default_spin(args: argparse.Namespace, defaulted: bool, spin: object) -> None:
    """The one-line note ``curvedspin: spin s = 1 (the default; --spin to change)`` on stderr
    when the spin was defaulted (the sub-commands' defaults differ: eigs 1, evolve 0), unless
    --quiet. Called once the run has succeeded, so that a failing run keeps its one error
    line; never on stdout, which may carry the --json object."""
    if defaulted and not getattr(args, "quiet", False):
        print(f"curvedspin: spin s = {spin} (the default; --spin to change)", file=sys.stderr,
              flush=True)

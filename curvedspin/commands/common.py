"""Pieces every sub-command shares: one-line errors, argument types, safe output, progress,
one-line warnings and the note of a defaulted spin; the central range check of the parsed
numbers (:func:`validate_args`), the strict JSON of every --json object (:func:`json_text`)
and the library warnings held back on a refusal (:func:`pending_warnings`)."""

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
           "space_packet_vectors", "format_params", "add_field_arguments", "fields_from_args",
           "json_text", "pending_warnings", "validate_args", "check_ranges"]

PLOT_FORMATS = (".png", ".pdf", ".svg")
MOVIE_FORMATS = (".gif", ".mp4")


class UsageError(InputError):
    """Bad command-line input: reported as one line, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise UsageError(message)


def real_number(text: str) -> float:
    """A finite real number (argparse type); safe formulas such as ``pi/2`` are accepted."""
    from curvedspin.classical.formula_syntax import FormulaError, parse_number

    try:
        return float(parse_number(text))
    except FormulaError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive_float(text: str) -> float:
    """A positive number; accepts safe formulas such as ``2*pi``."""
    from curvedspin.classical.formula_syntax import FormulaError, parse_number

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
        if _PENDING and not _ours(category, filename):
            _PENDING[-1].add(message)    # a library's: shown only if the run succeeds
            return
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
    line; never on stdout, which may carry the --json object. Under the CLI's
    :func:`pending_warnings` the line waits until stdout has been written and flushed (a
    full stdout is then the run's one error line)."""
    if defaulted and not getattr(args, "quiet", False):
        line = f"curvedspin: spin s = {spin} (the default; --spin to change)"
        if _PENDING:        # the CLI: once stdout is written (a full stdout is one error)
            _PENDING[-1].notes.append(line)
        else:
            print(line, file=sys.stderr, flush=True)


# ---------------------------------------------------------------- strict JSON on stdout

def _strict(value):
    """``value`` with every non-finite float (NaN, ±inf, numpy's too) replaced by None and
    numpy scalars and arrays made plain Python."""
    import math

    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    tolist = getattr(value, "tolist", None)     # numpy scalars and arrays
    if callable(tolist) and type(value).__module__ == "numpy":
        return _strict(tolist())
    return value


def json_text(obj, **kwargs) -> str:
    """The one way every --json object is written: strict JSON, NaN and ±inf as null
    (``allow_nan=False`` then checks that none is left)."""
    import json

    return json.dumps(_strict(obj), allow_nan=False, **kwargs)


# ---------------------------------------------------------------- warnings on a refusal

class _Pending:
    """Library warnings held back until the run has succeeded (see pending_warnings)."""

    def __init__(self) -> None:
        self.messages: list[str] = []
        self.notes: list[str] = []      # lines printed as they are (note_default_spin)

    def add(self, message: object) -> None:
        text = " ".join(str(message).split())
        if text not in self.messages:
            self.messages.append(text)

    def show(self) -> None:
        """Print the held warnings, one line each (called once the run succeeded)."""
        for text in self.messages:
            print(f"curvedspin: warning: {text}", file=sys.stderr, flush=True)
        for line in self.notes:
            print(line, file=sys.stderr, flush=True)
        self.messages.clear()
        self.notes.clear()


_PENDING: list[_Pending] = []


@contextlib.contextmanager
def pending_warnings() -> Iterator[_Pending]:
    """Hold back the warnings of numpy, scipy and other libraries (anything not a
    curvedspin warning): shown one line each by ``show()`` when the run succeeds, dropped
    when it ends in an error, so that a refusal stays one line. The CLI's ``main`` wraps
    every run in it; :func:`one_line_warnings` defers to it for library warnings."""
    pending = _Pending()
    with warnings.catch_warnings():
        warnings.showwarning = lambda message, *args, **kwargs: pending.add(message)
        _PENDING.append(pending)
        try:
            yield pending
        finally:
            _PENDING.remove(pending)


def _ours(category: type, filename: str) -> bool:
    """Whether a warning is curvedspin's own (shown at once), not a library's."""
    parts = Path(filename).parts
    return issubclass(category, UserWarning) and not any(
        p in ("numpy", "scipy", "sympy", "matplotlib", "meshio", "distributed", "dask")
        for p in parts)


# ---------------------------------------------------------------- numbers in range

MAX_SPIN = 100            # |s| (surfaces, 3D spaces and the classical spin alike)
MAX_K = 10_000            # eigenpairs
MAX_SAMPLES = 1_000_000   # time samples (--samples, --snapshots)
MAX_ENSEMBLE = 1_000_000  # classical ensemble members
# the longest run, in natural time units: t_end·ħ/m for a propagated state (1e4: the
# steps grow with it; --propagator exact, any time at one cost, 1e6), t_end/m·max(1, |s|)
# for a classical path (1e6)
MAX_TIME = 1e6
MAX_TIME_STEPPED = 1e4
SCALE_RANGE = (1e-100, 1e100)   # ħ and m, and ħ²/m
MAX_THREADS = 1024
# the largest size of the other numbers (the field's strength and the ordering's ξ set the
# spectrum's scale, and the packet's wavenumber its needed resolution: beyond these no run
# is feasible, and the solvers' own checks would meet numbers too large to print)
MAGNITUDES = {"flux": 500, "charge": 1e6, "xi": 1e6, "wavenumber": 1e6, "wavevector": 1e6,
              "width": 1e6, "speed": 1e6, "velocity": 1e6, "spin_vector": 1e6,
              # an angle in radians: beyond 1e6 its rounding (ulp 1e-10 there) grows, and at
              # 1e308 the direction is noise
              "heading": 1e6}


def _spin_number(value: object) -> float | None:
    """The spin's size as a float, for the range check: a number or fraction (``1/2``);
    None for text that is neither (the library refuses it with its own message)."""
    from fractions import Fraction

    if isinstance(value, int | float):
        return float(value)
    try:
        return float(Fraction(str(value).strip()))
    except (ValueError, ZeroDivisionError, TypeError):
        return None
    except OverflowError:
        raise UsageError(f"--spin {str(value)[:60]}: not finite") from None


def check_ranges(*, spins: Sequence[object] = (), **counts: object) -> None:
    """Refuse a spin beyond ±MAX_SPIN and a count (``k``, ``samples``, ``snapshots``,
    ``ensemble``) above its bound: :func:`validate_args`'s table, also for the values a
    sweep specification gives."""
    for spin in spins:
        size = None if spin is None else _spin_number(spin)
        if size is not None and abs(size) > MAX_SPIN:
            raise UsageError(f"--spin {spin}: at most {MAX_SPIN} in size")
    tops = {"k": MAX_K, "samples": MAX_SAMPLES, "snapshots": MAX_SAMPLES,
            "ensemble": MAX_ENSEMBLE, "threads": MAX_THREADS}
    for name, value in counts.items():
        if isinstance(value, int) and not isinstance(value, bool) and value > tops[name]:
            raise UsageError(f"--{name} {value:,}: at most {tops[name]:,}")


def validate_args(args: argparse.Namespace) -> None:
    """The central range check of the parsed numbers, before any work: every sub-command's
    flags of the same name mean the same thing, so one table serves them all. Refuses with
    the numbers: a spin beyond ±MAX_SPIN, more than MAX_K eigenpairs, ħ or m (or ħ²/m)
    outside 1e-100 … 1e100, a run longer than MAX_TIME natural time units (ħ/m), a dt that
    the propagator does not use (one too small to use is check_times's), too many samples
    or ensemble members (or their paths beyond the memory), and a non-numeric
    CURVEDSPIN_MEMORY_LIMIT."""
    get = vars(args).get
    spins = get("spin")
    check_ranges(spins=spins if isinstance(spins, list) else [spins], k=get("k"),
                 samples=get("samples"), snapshots=get("snapshots"), ensemble=get("ensemble"),
                 threads=get("threads"))
    for name, top in MAGNITUDES.items():
        values = get(name)
        for value in (values if isinstance(values, list) else [values]):
            if isinstance(value, int | float) and not abs(value) <= top:
                flag = "--" + name.replace("_", "-")
                raise UsageError(f"{flag} {value:g}: at most {top:g} in size")
    hbar, mass = get("hbar"), get("mass")
    lo, hi = SCALE_RANGE
    for flag, value in (("--hbar", hbar), ("--mass", mass)):
        if value is not None and not lo <= value <= hi:
            raise UsageError(f"{flag} {value:g}: must be between {lo:g} and {hi:g}")
    hbar = 1.0 if hbar is None else hbar
    mass = 1.0 if mass is None else mass
    if not lo <= hbar**2 / mass <= hi:
        raise UsageError(f"ħ²/m = {hbar**2 / mass:g} (--hbar {hbar:g}, --mass {mass:g}) must "
                         f"be between {lo:g} and {hi:g}")
    t_end = get("t_end")
    if t_end is not None:
        _check_duration(args, t_end, hbar, mass)
    _check_memory_variable()
    _check_space_grid(args)
    _check_constant_field(get("field"))
    ensemble, samples = get("ensemble"), get("samples")
    if isinstance(ensemble, int) and isinstance(samples, int) and ensemble * samples > 10**7:
        # the classical ensemble's paths: a position (3 floats) per member and sample
        from curvedspin.quantum.memory import check_states_fit

        check_states_fit(ensemble, samples, "--ensemble x --samples (the ensemble's paths)",
                         bytes_per_entry=24, params=("ensemble", "samples"))


def _check_constant_field(text: object) -> None:
    """A --field without variables is a uniform density: its size is bounded like --flux
    (a varying field's flux is the library's to estimate)."""
    if not isinstance(text, str):
        return
    from curvedspin.classical.formula_syntax import FormulaError, evaluate

    try:
        value = evaluate(text)
    except FormulaError:
        return                   # variables (or an error the field parser reports)
    if abs(value) > MAGNITUDES["flux"]:
        raise UsageError(f"--field {text[:40]}: a uniform density of {value:g}, at most "
                         f"{MAGNITUDES['flux']:g} in size")


def _check_space_grid(args: argparse.Namespace) -> None:
    """A 3D space's grid holds at least resolution³ nodes per state (the other axes are in
    proportion, no coarser): refuse, with the numbers, k such states that would not fit in
    memory (the Bloch-reduced solves have no estimate of their own)."""
    get = vars(args).get
    space, resolution = get("space"), get("resolution")
    if space is None or not isinstance(resolution, int) or resolution < 1:
        return
    from curvedspin.classical.spaces import SPACES

    if space not in SPACES:
        return
    from curvedspin.quantum.memory import check_states_fit

    check_states_fit(max(int(get("k") or 1), 1), resolution**3,
                     f"--resolution {resolution} on {space} (k states of at least "
                     "resolution³ grid nodes)", params=("resolution", "k"))


def _check_duration(args: argparse.Namespace, t_end: float, hbar: float, mass: float
                    ) -> None:
    """t_end against MAX_TIME (the work of a run grows with it) and a given dt."""
    get = vars(args).get
    classical = get("command") == "classical"
    spin = get("spin")
    if classical:
        size = abs(float(spin)) if isinstance(spin, int | float) else 0.0
        natural, what = t_end / mass * max(1.0, size), "t-end/m·max(1, |s|)"
    else:
        natural, what = t_end * hbar / mass, "t-end·ħ/m"
    top = MAX_TIME if classical or get("propagator") == "exact" else MAX_TIME_STEPPED
    if not natural <= top:
        raise UsageError(f"--t-end {t_end:g}: {what} = {natural:g} time units, more than "
                         f"{top:g} (the work grows with it): a shorter run")
    dt = get("dt")
    if dt is None:
        return
    propagator = get("propagator")
    if propagator not in (None, "cn", "auto"):
        raise UsageError(f"--dt is the Crank–Nicolson step: --propagator {propagator} does "
                         "not use it")
    # its size against t-end (MAX_STEPS steps at most) is check_times's, in the library


def _check_memory_variable() -> None:
    """CURVEDSPIN_MEMORY_LIMIT, if set, must be a positive number of bytes."""
    if "CURVEDSPIN_MEMORY_LIMIT" in os.environ:
        from curvedspin.quantum.memory import memory_limit_variable

        memory_limit_variable()

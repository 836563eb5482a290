"""The ``curvedspin`` command: a thin layer over the library.

    curvedspin [eigs] [--surface sphere] [--param radius=1] [--spin S] [--method grid|mesh|auto]
               [--resolution N] [--k K] [--hbar H] [--mass M] [--json] [--out FILE.npz]
               [--plot FILE.png] [--quiet]
    curvedspin surfaces

Bad input gives one line on stderr and exit status 2; output files are written to a
temporary name and renamed, so a failed run leaves none behind.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

from classical.errors import CurvedspinError

__all__ = ["main", "UsageError"]

PROG = "curvedspin"
SUBCOMMANDS = ("eigs", "surfaces")
PLOT_FORMATS = (".png", ".pdf", ".svg")


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + message
        raise UsageError(message)


def _positive_float(text: str) -> float:
    from classical.formula import FormulaError, parse_number

    try:
        value = parse_number(text)
    except FormulaError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _param(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Spectra of a spinning particle on curved "
                     "surfaces: H = (hbar^2/2m) D*D, D = d - i s omega.")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    eigs = sub.add_parser("eigs", help="the k lowest levels (the default command)")
    eigs.add_argument("--surface", default="sphere", help="catalogue surface (default sphere)")
    eigs.add_argument("--param", action="append", type=_param, default=[], metavar="KEY=VALUE",
                      help="surface parameter, e.g. radius=2 (repeatable)")
    eigs.add_argument("--spin", default="1", help="spin weight s: integer or half-integer "
                      "(1, -2, 1/2, 0.5); default 1")
    eigs.add_argument("--method", default="auto", choices=("auto", "grid", "mesh"))
    eigs.add_argument("--resolution", type=int, default=None,
                      help="grid: cells in theta (default 128); mesh: icosphere level "
                      "(default 6)")
    eigs.add_argument("--k", type=int, default=20, help="number of eigenpairs (default 20)")
    eigs.add_argument("--hbar", type=_positive_float, default=1.0)
    eigs.add_argument("--mass", type=_positive_float, default=1.0)
    eigs.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    eigs.add_argument("--out", type=Path, help="write eigenvalues, eigenvectors, xyz (.npz)")
    eigs.add_argument("--plot", type=Path, help="write a figure (.png, .pdf, .svg)")
    eigs.add_argument("--quiet", action="store_true", help="no progress output")
    sub.add_parser("surfaces", help="list the catalogue of surfaces")
    return parser


def _check_output(path: Path | None, suffixes: Sequence[str], flag: str) -> None:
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
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix,
                               dir=path.parent if str(path.parent) else ".")
    os.close(fd)
    try:
        write(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def _progress(total: int, quiet: bool, desc: str):
    """A tqdm bar on a terminal; nothing when piped or quiet."""
    from tqdm import tqdm

    disable = quiet or not sys.stderr.isatty()
    bar = tqdm(total=total, desc=desc, disable=disable, leave=False, file=sys.stderr)
    try:
        yield bar
    finally:
        bar.close()


def _run_eigs(args: argparse.Namespace) -> int:
    import numpy as np

    from quantum.solve import solve_spectrum

    _check_output(args.out, (".npz",), "--out")
    _check_output(args.plot, PLOT_FORMATS, "--plot")
    params = dict(args.param)
    with _progress(1, args.quiet, f"{args.surface}: eigenpairs") as bar:
        res = solve_spectrum(args.surface, params=params, spin=args.spin, method=args.method,
                             resolution=args.resolution, k=args.k, hbar=args.hbar,
                             mass=args.mass)
        bar.update()
    spin_text = str(res.spin)
    if args.out is not None:
        payload = {"eigenvalues": res.eigenvalues, "eigenvectors": res.eigenvectors,
                   "xyz": res.bundle.xyz[_free_nodes(res)], "spin": float(res.spin),
                   "exact": res.exact if res.exact is not None else np.array([])}

        def write_npz(tmp: Path) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, **payload)

        atomic_write(args.out, write_npz)
    if args.plot is not None:
        from quantum.plotting import plot_spectrum

        atomic_write(args.plot, lambda tmp: plot_spectrum(res, tmp))
    if args.json:
        obj = {
            "surface": res.surface, "params": res.params, "spin": spin_text,
            "method": res.method, "resolution": res.resolution, "dof": res.dof,
            "eigenvalues": res.eigenvalues.tolist(),
            "exact": res.exact.tolist() if res.exact is not None else None,
            "multiplets": [{"energy": m.energy, "multiplicity": m.multiplicity}
                           for m in res.multiplets],
            "timings": {k: round(v, 6) for k, v in res.timings.items()},
        }
        print(json.dumps(obj))
    else:
        print(format_table(res))
    return 0


def _free_nodes(res) -> slice | object:
    d = res.bundle.dirichlet
    return slice(None) if d is None else ~d


def format_table(res) -> str:
    """The human-readable report: one row per eigenvalue, then unknowns and timings."""
    pars = ", ".join(f"{k}={v:g}" for k, v in res.params.items())
    lines = [f"{res.surface} ({pars}), spin s = {res.spin}, method {res.method}, "
             f"resolution {res.resolution}"]
    # the top multiplet may continue past the k-th eigenvalue: marked "+" unless the exact
    # degeneracy shows it is complete
    mult = {}
    for m in res.multiplets:
        text = str(m.multiplicity)
        if m.start + m.multiplicity == len(res.eigenvalues):
            complete = res.exact_l is not None and 2 * res.exact_l[m.start] + 1 == m.multiplicity
            text += "" if complete else "+"
        for i in range(m.start, m.start + m.multiplicity):
            mult[i] = text
    if res.exact is not None:
        lines.append(f"{'n':>4} {'E':>14} {'exact E':>14} {'rel. error':>11} {'l':>5} "
                     f"{'mult':>5}")
        rel = res.relative_error
        for i, E in enumerate(res.eigenvalues):
            l = res.exact_l[i]
            l_text = f"{int(l)}" if float(l).is_integer() else f"{int(2 * l)}/2"
            lines.append(f"{i:>4} {E:>14.8f} {res.exact[i]:>14.8f} {rel[i]:>11.2e} "
                         f"{l_text:>5} {mult[i]:>5}")
    else:
        lines.append(f"{'n':>4} {'E':>14} {'mult':>5}")
        for i, E in enumerate(res.eigenvalues):
            lines.append(f"{i:>4} {E:>14.8f} {mult[i]:>5}")
    t = res.timings
    lines.append(f"unknowns: {res.dof}   assemble: {t['assemble_s']:.2f} s   "
                 f"solve: {t['solve_s']:.2f} s")
    return "\n".join(lines)


def _run_surfaces(args: argparse.Namespace) -> int:
    from classical.surfaces import SURFACES

    for name, spec in SURFACES.items():
        pars = ", ".join(f"{k}={v:g}" for k, v in spec.params.items())
        print(f"{name:<12} coordinates ({', '.join(spec.coords)})  parameters: {pars}")
        print(f"{'':<12} {spec.summary}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: returns the exit status (0 success, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS and argv[0] not in ("-h", "--help")):
        argv = ["eigs", *argv]
    try:
        args = build_parser().parse_args(argv)
        if args.command == "surfaces":
            return _run_surfaces(args)
        return _run_eigs(args)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except CurvedspinError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{PROG}: error: out of memory: lower --resolution or --k", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

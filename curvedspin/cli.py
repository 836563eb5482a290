"""The ``curvedspin`` command: a thin layer over the library.

    curvedspin [eigs] ...     the k lowest levels (default command; see curvedspin.commands.eigs)
    curvedspin surfaces       the catalogue of surfaces
    curvedspin spaces         the catalogue of 3D spaces (and surfaces)

Bad input, and an output file the OS refuses, give one line on stderr and exit status 2,
never a traceback; output targets are checked before the work starts, and files are written
to a temporary name and renamed, so a failed run leaves none behind.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .commands.common import Parser

__all__ = ["main", "build_parser", "SUBCOMMANDS", "os_error_text", "configure_process"]


def configure_process() -> None:
    """The command line's process settings, made before numpy is first imported (the CLI's
    :func:`main` calls it first; importing this module changes nothing).

    One BLAS thread unless the user chose a threading: the solvers pin BLAS to one thread
    anyway (threaded OpenBLAS made SuperLU up to 28× slower on a busy 2-core machine), and
    left unset OpenBLAS starts worker threads and buffers that cost ~0.4 s of a 5 s mesh solve
    here (fresh memory is expensive on these VMs). The solvers' own threads (block Lanczos's
    split solves and Gram–Schmidt) then come from CURVEDSPIN_THREADS, set to the cores
    available: a threading the user chose instead (e.g. OPENBLAS_NUM_THREADS=1) is their
    budget (:func:`curvedspin.quantum.threads.thread_budget`).

    Small pages for numpy's arrays unless the user chose (numpy reads this at import): numpy
    asks the kernel for transparent huge pages on large arrays, and on these VMs a fresh huge
    page costs ~3.7 ms/MB against ~0.45 ms/MB for small pages; that was 0.6 s of a 4.8 s mesh
    solve (docs, "Performance").
    """
    from .quantum.threads import THREADS_ENV, available_cores  # no numpy

    if not any(v in os.environ for v in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS",
                                         "OMP_NUM_THREADS")):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
        os.environ.setdefault(THREADS_ENV, str(available_cores()))
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")


PROG = "curvedspin"
# sub-command name -> module in curvedspin.commands; the first is the default
SUBCOMMANDS = {"eigs": "eigs", "surfaces": "surfaces", "spaces": "spaces", "evolve": "evolve",
               "classical": "classical", "compare": "compare", "sweep": "sweep"}


def build_parser() -> Parser:
    from . import __version__
    from .commands.common import Parser

    parser = Parser(prog=PROG, description="Spinning particles in curved spaces: spectra "
                    "of H = (hbar^2/2m) D*D, D = d - i s omega, on surfaces.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    for module in SUBCOMMANDS.values():
        importlib.import_module(f"curvedspin.commands.{module}").register(sub)
    return parser


def os_error_text(exc: OSError) -> str:
    """``PATH: reason`` (both paths of a rename) for an OSError, on one line."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    names = [str(n) for n in (exc.filename, exc.filename2) if n is not None]
    text = f"{' -> '.join(names)}: {reason}" if names else reason
    return " ".join(text.split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: returns the exit status (0 success, 2 bad input)."""
    configure_process()
    from .classical.errors import CurvedspinError

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS
                    and argv[0] not in ("-h", "--help", "--version")):
        argv = [next(iter(SUBCOMMANDS)), *argv]
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except CurvedspinError as exc:
        print(f"{PROG}: error: {exc.message_for_flags()}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{PROG}: error: out of memory: lower --resolution or --k", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (`curvedspin | head`): nothing is wrong, and nothing more
        # can be said on that stream; point it at /dev/null so the interpreter's own flush
        # at exit stays quiet
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:
        # the last guard of the one-line contract: outputs are checked before the work and
        # written through atomic_write (OutputError), but the OS can still fail a file late
        print(f"{PROG}: error: {os_error_text(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

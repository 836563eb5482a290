"""The ``curvedspin`` command: a thin layer over the library.

    curvedspin [eigs] ...     the k lowest levels (default command; see curvedspin.commands.eigs)
    curvedspin surfaces       the catalogue of surfaces
    curvedspin spaces         the catalogue of 3D spaces (and surfaces)

Bad input, and an output file the OS refuses, give one line on stderr and exit status 2,
never a traceback; output targets are checked before the work starts, and files are written
to a temporary name and renamed, so a failed run leaves none behind.
"""

from __future__ import annotations

import contextlib
import errno
import importlib
import os
import signal
import sys
import threading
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
    """Entry point: returns the exit status (0 success, 2 bad input, 130 interrupted).

    Every refusal is one line: library warnings (numpy's, scipy's) raised during a run
    that ends in an error are dropped (:func:`~curvedspin.commands.common.pending_warnings`),
    a failing stdout (closed, full, a reader gone) is reported or quiet, never a traceback,
    and a second Ctrl-C ends the process at once with the same one line."""
    configure_process()
    _open_standard_streams()
    from .classical.errors import CurvedspinError
    from .commands.common import pending_warnings

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or (argv[0] not in SUBCOMMANDS
                    and argv[0] not in ("-h", "--help", "--version")):
        argv = [next(iter(SUBCOMMANDS)), *argv]
    previous = _second_interrupt_exits()
    try:
        with pending_warnings() as pending:
            args = build_parser().parse_args(argv)
            from .commands.common import validate_args

            validate_args(args)
            status = args.func(args)
            _flush_stdout()
            pending.show()
        return status
    except CurvedspinError as exc:
        return _error(exc.message_for_flags())
    except MemoryError:
        return _error("out of memory: lower --resolution or --k")
    except BrokenPipeError:
        return _quiet_stdout()
    except RecursionError:
        return _error("the input is nested too deeply (recursion limit reached)")
    except (OverflowError, FloatingPointError) as exc:
        reason = exc.args[-1] if exc.args else "overflow"   # (errno, text) from math
        return _error(f"a number is out of range ({reason}): use smaller values")
    except OSError as exc:
        # the last guard of the one-line contract: outputs are checked before the work and
        # written through atomic_write (OutputError), but the OS can still fail a file late
        if _is_stdout_error(exc):
            return _error(f"cannot write to standard output: {os_error_text(exc)}",
                          quiet_stdout=True)
        return _error(os_error_text(exc))
    except UnicodeEncodeError:
        return _error("the output cannot be written in this terminal's encoding (set "
                      "PYTHONIOENCODING=utf-8)", quiet_stdout=True)
    except KeyboardInterrupt:
        # further Ctrl-C stay ignored until the process has exited (a second one during
        # the interpreter's shutdown would otherwise kill it by the signal)
        _signal_ignore()
        previous = None
        print(f"{PROG}: interrupted", file=sys.stderr, flush=True)
        return 130
    finally:
        _restore_interrupt(previous)


def _error(text: str, quiet_stdout: bool = False) -> int:
    """Print ``curvedspin: error: TEXT`` (one line) and return 2; ``quiet_stdout``: point a
    failing stdout at /dev/null first, so the interpreter's flush at exit stays quiet."""
    if quiet_stdout:
        _quiet_stdout()
    print(f"{PROG}: error: {' '.join(text.split())}", file=sys.stderr, flush=True)
    return 2


def _flush_stdout() -> None:
    """Flush stdout inside the error handling (a full disk shows here, not at exit)."""
    if sys.stdout is not None:
        sys.stdout.flush()


def _is_stdout_error(exc: OSError) -> bool:
    """Whether ``exc`` came from writing stdout (no file name, and stdout holds unwritten
    bytes or is the failing stream)."""
    return exc.filename is None and exc.filename2 is None and exc.errno in (
        errno.ENOSPC, errno.EPIPE, errno.EBADF, errno.EIO, errno.EFBIG, errno.EDQUOT)


def _quiet_stdout() -> int:
    """The reader went away (``curvedspin | head``) or stdout failed: nothing more can be
    said on that stream; point it at /dev/null so the interpreter's own flush at exit
    stays quiet. Returns 0 (the conventional quiet exit of a closed pipe)."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, AttributeError, ValueError):
        pass
    return 0


def _open_standard_streams() -> None:
    """Standard streams the caller closed (``curvedspin >&-``) are opened on /dev/null, so
    that no output file is created as descriptor 1 and written by print."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            with contextlib.suppress(OSError):
                null = os.open(os.devnull, os.O_RDWR)
                if null != fd:
                    os.dup2(null, fd)
                    os.close(null)
    # Python leaves sys.stdout/sys.stderr None for a descriptor closed at its start
    for name in ("stdout", "stderr"):
        if getattr(sys, name) is None:
            setattr(sys, name, open(os.devnull, "w"))  # for the process


def _second_interrupt_exits():
    """Install the SIGINT handler: the first Ctrl-C raises KeyboardInterrupt (the run
    unwinds, removing its temporary files), a second one during that unwinding prints the
    one line and exits 130 at once, without a traceback. Returns the previous handler."""
    if threading.current_thread() is not threading.main_thread():
        return None
    seen = [False]

    def handler(signum, frame):
        if seen[0]:
            with contextlib.suppress(OSError, ValueError):
                os.write(2, f"{PROG}: interrupted\n".encode())
            os._exit(130)
        seen[0] = True
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGINT, handler)
    except (ValueError, OSError):
        return None


def _signal_ignore() -> None:
    """Ignore further Ctrl-C while the interrupted run reports and exits."""
    if threading.current_thread() is threading.main_thread():
        with contextlib.suppress(ValueError, OSError):
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _restore_interrupt(previous) -> None:
    if previous is not None and threading.current_thread() is threading.main_thread():
        with contextlib.suppress(ValueError, OSError, TypeError):
            signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

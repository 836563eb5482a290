"""Threads for the solvers: BLAS on one thread, the solvers' own threads within a budget.

SuperLU makes many small BLAS calls: a multi-threaded OpenBLAS made the s = 1 factorisation of
a 40,962-vertex mesh 25× slower (28 s CPU against 1.0 s) and every solve 3–9× slower on a busy
2-core machine; the axisym blocks (48 × 48) are far too small to gain from threads either (a
threaded eigh took 6 ms instead of 0.3 ms with the other core busy). One threadpoolctl
controller, which finds the loaded BLAS libraries (~3 ms), is made per process.

Block Lanczos on a mesh can still use the cores it is given (:func:`thread_budget`): its
block solves split across Python threads (SuperLU releases the GIL) and its basis products
split by rows (numpy's matmul releases it too), every thread on one BLAS thread: OpenBLAS's
own threads for those products left a spinning worker that slowed the solves by 40 %.
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager, nullcontext

__all__ = ["one_blas_thread", "thread_budget", "available_cores", "THREADS_ENV"]

# the threads curvedspin's solvers may use; the command line sets it (before it pins
# OPENBLAS_NUM_THREADS to 1) to the cores available unless the user chose a threading
THREADS_ENV = "CURVEDSPIN_THREADS"
# the user's choices that thread_budget honours, in this order
_USER_THREADING = (THREADS_ENV, "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS",
                   "MKL_NUM_THREADS")

_CONTROLLER: list = []


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def thread_budget() -> int:
    """Threads for the solvers: CURVEDSPIN_THREADS, else OMP_NUM_THREADS, OPENBLAS_NUM_THREADS,
    GOTO_NUM_THREADS or MKL_NUM_THREADS as the user set them (``OPENBLAS_NUM_THREADS=1``
    means one core), else every available core; never more than the available cores."""
    for name in _USER_THREADING:
        value = os.environ.get(name, "").split(",")[0].strip()
        if value.isdigit() and int(value) > 0:
            return min(int(value), available_cores())
    return available_cores()


def _controller():
    """The process's threadpoolctl controller, or None without threadpoolctl. Made on first
    use, so that the command line can import this module before numpy (to set the BLAS
    environment first)."""
    if not _CONTROLLER:
        # loads scipy's own OpenBLAS (SuperLU's and LAPACK's) beside numpy's before the
        # controller looks for the libraries to limit
        import scipy.linalg  # noqa: F401

        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - threadpoolctl is a dependency
            _CONTROLLER.append(None)
        else:
            _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0]


def one_blas_thread() -> AbstractContextManager:
    """A context in which every loaded BLAS (numpy's and scipy's) runs on one thread."""
    controller = _controller()
    if controller is None:  # pragma: no cover - threadpoolctl is a dependency
        return nullcontext()
    return controller.limit(limits=1, user_api="blas")

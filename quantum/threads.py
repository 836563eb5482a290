"""BLAS on one thread, for the solvers' inner loops.

SuperLU makes many small BLAS calls: a multi-threaded OpenBLAS made the s = 1 factorisation of
a 40,962-vertex mesh 25× slower (28 s CPU against 1.0 s) and every solve 3–9× slower on a busy
2-core machine; the axisym blocks (48 × 48) are far too small to gain from threads either (a
threaded eigh took 6 ms instead of 0.3 ms with the other core busy). One threadpoolctl
controller, which finds the loaded BLAS libraries (~3 ms), is made per process.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext

# loads scipy's own OpenBLAS (SuperLU's and LAPACK's) beside numpy's before the controller
# looks for the libraries to limit
import scipy.linalg  # noqa: F401

try:
    from threadpoolctl import ThreadpoolController
except ImportError:  # pragma: no cover - threadpoolctl is a dependency
    ThreadpoolController = None

__all__ = ["one_blas_thread"]

_CONTROLLER: list = []


def one_blas_thread() -> AbstractContextManager:
    """A context in which every loaded BLAS (numpy's and scipy's) runs on one thread."""
    if ThreadpoolController is None:  # pragma: no cover - threadpoolctl is a dependency
        return nullcontext()
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")

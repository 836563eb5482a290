"""The Chebyshev recurrence's inner loop: sums of T_k(X)φ, in place, on row blocks in threads.

:func:`chebyshev_sums` returns y_j = Σ_k C[j, k] T_k(X) φ for several coefficient rows j at
once (the outputs of one expansion: :class:`~.chebyshev.Chebyshev`'s sample times), from one
recurrence on B = 2X,

    t_0 = φ,   t_1 = Bφ/2,   t_{k+1} = B t_k − t_{k−1}     (t_k = T_k(X)φ).

Why it is written this way (issue 24: the sparse product is nearly all of an evolution):

* **In place.** t_{k+1} overwrites t_{k−1}'s slot: the new vector is first set to −t_{k−1},
  then scipy's ``csr_matvec`` kernel adds B t_k into it (y += Ax). ``B @ x`` would allocate a
  vector and take a subtraction pass every term (~15 % of a product at 40,962 unknowns).
* **Sums by matrix products.** The t_k of ``CHUNK`` terms stay in a ring of slots and are
  added to the outputs by one matrix product, C[:, chunk] @ slots, instead of one BLAS axpy
  per output and term (which also holds the GIL).
* **Rows in threads.** With ``threads`` > 1 the rows are cut into blocks of equal nonzeros;
  each thread runs the whole recurrence on its rows (its products and sums release the GIL)
  and waits at one barrier per term, the next product needing every row of t_k. A slot is
  rewritten only ≥ 2 terms after it was last read in full, so one barrier per term is enough.

The private ``scipy.sparse._sparsetools.csr_matvec`` (stable since scipy 0.x) is used when it
imports; otherwise each block computes ``y += B_rows @ x`` (the same arithmetic, one
temporary).
"""

from __future__ import annotations

import threading

import numpy as np
import scipy.sparse as sps

try:  # y += A x in place, without the GIL
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a scipy without the private kernel
    _csr_matvec = None

__all__ = ["chebyshev_sums", "CHUNK", "MIN_NNZ_PER_THREAD"]

CHUNK = 8                     # terms kept per ring of slots (≥ 3: t_{k−1}, t_{k−2}, t_k)
MIN_NNZ_PER_THREAD = 60_000   # below it a barrier (~10–20 µs) costs more than it saves


class _Rows:
    """One block of rows of B: its CSR arrays, and y[rows] += B[rows] x."""

    def __init__(self, B: sps.csr_matrix, lo: int, hi: int) -> None:
        a, b = B.indptr[lo], B.indptr[hi]
        self.lo, self.hi, self.n_col = lo, hi, B.shape[1]
        self.indptr = np.ascontiguousarray(B.indptr[lo:hi + 1] - a)
        self.indices = B.indices[a:b]
        self.data = B.data[a:b]
        self._sub = None if _csr_matvec is not None else sps.csr_matrix(
            (self.data, self.indices, self.indptr), shape=(hi - lo, self.n_col))

    def add_product(self, x: np.ndarray, y: np.ndarray) -> None:
        if self._sub is None:
            _csr_matvec(self.hi - self.lo, self.n_col, self.indptr, self.indices, self.data,
                        x, y)
        else:  # pragma: no cover - fallback
            y += self._sub @ x


def row_blocks(B: sps.csr_matrix, threads: int) -> list[_Rows]:
    """B's rows cut into ``threads`` blocks of about equal nonzeros (fewer if B is small)."""
    n = B.shape[0]
    threads = max(1, min(int(threads), B.nnz // MIN_NNZ_PER_THREAD, n))
    cuts = [0] + [int(np.searchsorted(B.indptr, B.nnz * i // threads))
                  for i in range(1, threads)] + [n]
    return [_Rows(B, lo, hi) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True) if hi > lo]


def chebyshev_sums(blocks: list[_Rows], phi: np.ndarray, C: np.ndarray) -> np.ndarray:
    """y_j = Σ_k C[j, k] t_k (rows j of the result) by the recurrence on B's row ``blocks``
    (:func:`row_blocks`; one thread per block). ``C`` has shape (outputs, terms ≥ 2)."""
    C = np.asarray(C, dtype=complex)
    p, K = C.shape
    n = blocks[-1].hi
    slots = np.empty((min(CHUNK, max(K, 3)), n), dtype=complex)
    L = slots.shape[0]
    slots[0] = phi
    out = np.zeros((p, n), dtype=complex)
    barrier = threading.Barrier(len(blocks)) if len(blocks) > 1 else None
    errors: list[BaseException] = []

    def run(block: _Rows) -> None:
        lo, hi = block.lo, block.hi
        try:
            first = 0                  # the term in slot 0 of the current ring
            for k in range(1, K):
                s = k % L
                y = slots[s, lo:hi]
                if k == 1:
                    y[:] = 0.0
                    block.add_product(slots[0], y)
                    y *= 0.5
                else:
                    # through float views: numpy's complex negative is 5× slower
                    np.negative(slots[(k - 2) % L, lo:hi].view(np.float64),
                                out=y.view(np.float64))
                    block.add_product(slots[(k - 1) % L], y)
                if s == L - 1 or k == K - 1:      # the ring is full: add it to the outputs
                    m = k - first + 1
                    out[:, lo:hi] += C[:, first:k + 1] @ slots[:m, lo:hi]
                    first = k + 1
                if barrier is not None:
                    barrier.wait()
        except threading.BrokenBarrierError:
            pass                       # another block failed: its error is re-raised below
        except BaseException as exc:   # noqa: BLE001 - re-raised in the calling thread
            errors.append(exc)
            if barrier is not None:
                barrier.abort()

    workers = [threading.Thread(target=run, args=(b,), daemon=True) for b in blocks[1:]]
    for w in workers:
        w.start()
    try:
        run(blocks[0])
    finally:
        if barrier is not None and errors:
            barrier.abort()
        for w in workers:
            w.join()
    if errors:
        raise errors[0]
    if K == 1:
        out += C[:, :1] * slots[0]
    return out

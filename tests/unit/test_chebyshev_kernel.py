"""The Chebyshev kernel (quantum.chebyshev_kernel): its sums against the textbook recurrence,
on one thread and on row blocks in threads, and the propagator's banded order.

Tolerances: the kernel and the reference add the same terms in another order, so they agree
to rounding, a few ε·Σ|C||t_k| (|t_k| ≤ ‖φ‖ for B = 2X with X's spectrum in [−1, 1]); 1e-12
is that with a safety factor of about 100 for the sizes here.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps

import curvedspin.quantum.chebyshev_kernel as kernel
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.chebyshev import Chebyshev
from curvedspin.quantum.discretisations.mesh import icosphere, mesh_bundle


def _hermitian_B(n: int, seed: int = 0) -> sps.csr_matrix:
    """B = 2X for a random sparse Hermitian X with spectrum inside [−1, 1]."""
    rng = np.random.default_rng(seed)
    R = sps.random(n, n, density=6 / n, random_state=rng, format="csr")
    R = R + 1j * sps.random(n, n, density=6 / n, random_state=rng, format="csr")
    X = R + R.conj().T
    X = X / abs(X).sum(axis=1).max()            # Gershgorin: ‖X‖ ≤ 1
    B = sps.csr_matrix(2 * X)
    B.sort_indices()
    return B


def _reference(B, phi, C):
    t = [phi, 0.5 * (B @ phi)]
    while len(t) < C.shape[1]:
        t.append(B @ t[-1] - t[-2])
    return C @ np.array(t[:C.shape[1]])


@pytest.mark.parametrize("K", [1, 2, 3, 7, 8, 9, 17, 40])
@pytest.mark.parametrize("threads", [1, 3])
def test_sums_equal_the_recurrence(K, threads, monkeypatch):
    monkeypatch.setattr(kernel, "MIN_NNZ_PER_THREAD", 100)
    B = _hermitian_B(500)
    rng = np.random.default_rng(K)
    phi = rng.standard_normal(500) + 1j * rng.standard_normal(500)
    phi /= np.linalg.norm(phi)
    C = rng.standard_normal((4, K)) + 1j * rng.standard_normal((4, K))
    blocks = kernel.row_blocks(B, threads)
    assert len(blocks) == threads
    assert [b.lo for b in blocks][0] == 0 and blocks[-1].hi == 500
    got = kernel.chebyshev_sums(blocks, phi, C)
    ref = _reference(B, phi, C)
    assert np.max(np.abs(got - ref)) < 1e-12 * max(1.0, np.abs(C).sum())


def test_small_matrices_stay_on_one_thread():
    B = _hermitian_B(300)
    assert len(kernel.row_blocks(B, 8)) == 1       # nnz ≪ MIN_NNZ_PER_THREAD


def test_an_error_in_a_worker_reaches_the_caller(monkeypatch):
    monkeypatch.setattr(kernel, "MIN_NNZ_PER_THREAD", 100)
    B = _hermitian_B(400)
    blocks = kernel.row_blocks(B, 2)

    def broken(x, y):
        raise RuntimeError("worker failed")

    blocks[1].add_product = broken
    with pytest.raises(RuntimeError, match="worker failed"):
        kernel.chebyshev_sums(blocks, np.ones(400, complex), np.ones((1, 30)))


def test_banded_order_and_threads_leave_the_propagator_unchanged(monkeypatch):
    """10,242 vertices (past the reverse Cuthill–McKee threshold): one thread and three give
    the same states, in the caller's node order, as expm_multiply on A = M^{-1/2}HM^{-1/2}
    (agreement 1e-9: the series is cut at tol = 1e-12 and expm_multiply's own error is
    ~1e-13 here, with margin for the rounding of ~10³ terms)."""
    from scipy.sparse.linalg import expm_multiply

    monkeypatch.setattr(kernel, "MIN_NNZ_PER_THREAD", 1000)
    b = mesh_bundle(icosphere(5))
    H, M = assemble(b, 1)
    rng = np.random.default_rng(1)
    psi = rng.standard_normal(b.dof) + 1j * rng.standard_normal(b.dof)
    m = np.real(M.diagonal())
    psi /= np.sqrt(np.sum(m * np.abs(psi) ** 2))
    one = Chebyshev(H, M, tol=1e-12, threads=1)
    three = Chebyshev(H, M, tol=1e-12, lam_max=one.lam_max, threads=3)
    assert one._perm is not None and len(three._options) == 2
    times = np.linspace(0.0, 0.004, 41)       # more intervals than one expansion takes
    runs = []
    for ch in (one, three):
        out = []
        ch.run(psi, times, lambda t, s, out=out: out.append(s))
        runs.append(np.array(out))
    r = 1 / np.sqrt(m)
    A = sps.diags(r) @ H @ sps.diags(r)
    ref = expm_multiply(-1j * sps.csc_matrix(A), np.sqrt(m) * psi, start=0.0, stop=0.004,
                        num=41, endpoint=True) * r
    for states in runs:
        err = np.sqrt(np.sum(m * np.abs(states - ref) ** 2, axis=1))
        assert np.max(err) < 1e-9
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-12
    assert three._calls >= 2 and None not in three._seconds_per_term   # both were timed

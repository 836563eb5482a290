"""The Chebyshev propagator of iħMψ̇ = Hψ, its spectral bound and its cost unit.

:class:`Chebyshev` evolves ψ by the Chebyshev series of e^{−iAt/ħ}, A = M^{−1/2}HM^{−1/2},
on [0, λ] (:func:`spectral_bound`); :func:`chebyshev_terms` is the number of terms one
expansion takes, the unit of the cost model in :mod:`.propagators`. Re-exported by
:mod:`.evolution` with the other propagators.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.special import jv

from curvedspin.progress import ProgressCallback, steps

from .chebyshev_kernel import chebyshev_sums, row_blocks
from .evolution_errors import EvolutionError

__all__ = ["Chebyshev", "chebyshev_terms", "spectral_bound", "UPDATE_COST"]

# one output's update by one term, in units of N/(nnz + N) sparse products: measured 0.25–0.35
# at 40,962 vertices (nnz/N = 7) on one and two threads, for 4–32 outputs
UPDATE_COST = 0.3


class Chebyshev:
    """e^{−iHt/ħ} (with the mass matrix) by a Chebyshev expansion, error ``tol`` per call.

    A = M^{−1/2} H M^{−1/2} has its spectrum in [0, λ] with λ from :func:`spectral_bound`
    (a Lanczos Ritz value plus its residual, which bounds the top eigenvalue, capped by
    Gershgorin). The recurrence runs on B = 2X = (4/λ)A − 2I, so a term is one sparse product
    and one subtraction; the coefficients of a sample interval are computed once and reused
    for every interval of the same length (a run's samples are equally spaced). A call of
    length τ is cut into sub-steps of at most ``MAX_Z`` (= λτ/2ħ) each; a sub-step keeps the
    terms until the rest of the series, Σ_{k>K} |c_k|, is below ``tol`` — a rigorous bound of
    the truncation error (‖T_k(X)‖ ≤ 1 on [−1, 1]), summed into ``error_bound``.

    The recurrence runs in :mod:`.chebyshev_kernel` (in place, sums by matrix products), on
    the unknowns in reverse Cuthill–McKee order, and on up to ``threads`` row blocks
    (default :func:`~.threads.thread_budget`) when that measures faster than one thread.
    """

    name = "chebyshev"
    MAX_Z = 10000.0

    def __init__(self, H, M, hbar: float = 1.0, tol: float = 1e-12,
                 lam_max: float | None = None, threads: int | None = None) -> None:
        if not (math.isfinite(tol) and tol > 0):
            raise EvolutionError(f"tol must be positive, got {tol:g}")
        self.hbar, self.tol = float(hbar), float(tol)
        m = np.real(M.diagonal())
        if sps.issparse(M) and (M - sps.diags(M.diagonal())).count_nonzero():
            raise EvolutionError("the Chebyshev propagator needs a diagonal (lumped) mass "
                                 "matrix")
        self._r = 1.0 / np.sqrt(m)
        A = sps.csr_matrix(sps.diags(self._r) @ sps.csr_matrix(H) @ sps.diags(self._r))
        self.lam_max = spectral_bound(A) if lam_max is None else float(lam_max)
        self._half = 0.5 * self.lam_max + 1e-300     # spectrum = half·(1 + [−1, 1])
        B = (A * (2.0 / self._half)).tocsr()
        B.setdiag(B.diagonal() - 2.0)
        # the unknowns in reverse Cuthill–McKee order inside (a banded B: its product reads
        # x from cache, ~8 % faster at 40,962 vertices, and the thread blocks are contiguous)
        self._perm = _bandwidth_order(B)
        if self._perm is not None:
            B = B[self._perm][:, self._perm]
            self._inverse = np.argsort(self._perm)
            self._r = self._r[self._perm]
        B = sps.csr_matrix(B, dtype=complex)
        B.sort_indices()
        self._B = B
        if threads is None:
            from .threads import thread_budget

            threads = thread_budget()
        # one thread, and the row blocks of the threads allowed: the faster by measurement
        # (threads that wait at a barrier every term lose on a busy machine)
        self._options = [row_blocks(B, 1)]
        threaded = row_blocks(B, threads)
        if len(threaded) > 1:
            self._options.append(threaded)
        self._seconds_per_term: list[float | None] = [None] * len(self._options)
        self._calls = 0
        self._coef: dict[float, np.ndarray] = {}
        self.terms = 0            # sparse products so far
        self.error_bound = 0.0    # the truncation bounds of all calls so far, summed

    def coefficients(self, tau: float) -> np.ndarray:
        """The series' coefficients for one sub-step τ = t/ħ (the phase e^{−iλτ/2} folded
        in), cut where the remaining |c_k| sum to less than ``tol``; cached per τ."""
        key = float(tau)
        if key not in self._coef:
            z = self._half * tau
            K = int(abs(z) + 12 * abs(z) ** (1 / 3) + 30)
            ks = np.arange(K + 1)
            b = 2.0 * np.abs(jv(ks, abs(z)))
            b[0] *= 0.5
            tail = np.cumsum(b[::-1])[::-1]        # tail[k] = Σ_{j ≥ k} |c_j|
            keep = np.flatnonzero(tail > self.tol)
            last = max(int(keep[-1]) if len(keep) else 0, 1)
            c = 2.0 * (-1j) ** ks[:last + 1] * jv(ks[:last + 1], z)
            c[0] *= 0.5
            c *= np.exp(-1j * z)
            bound = float(tail[last + 1]) if last + 1 <= K else 0.0
            self._coef[key] = (c, bound)
        return self._coef[key]

    def _chebyshev(self, phi: np.ndarray, tau: float) -> np.ndarray:
        """e^{−iAτ} φ for one sub-step: one product and one update per term."""
        coef, bound = self.coefficients(tau)
        out = self._sums(phi, coef[None, :])[0]
        self.terms += len(coef) - 1
        self.error_bound += bound
        return out

    def _inward(self, psi: np.ndarray) -> np.ndarray:
        """φ = M^{1/2}ψ in the internal (banded) order."""
        psi = np.asarray(psi, dtype=complex)
        return (psi if self._perm is None else psi[self._perm]) / self._r

    def _outward(self, phi: np.ndarray) -> np.ndarray:
        """ψ = M^{−1/2}φ in the caller's order."""
        psi = phi * self._r
        return psi if self._perm is None else psi[self._inverse]

    def substeps(self, t: float) -> int:
        """How many sub-steps a call of length t takes."""
        return max(1, math.ceil(self._half * abs(float(t) / self.hbar) / self.MAX_Z))

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        tau = float(t) / self.hbar
        if tau == 0:
            return np.array(psi, dtype=complex)
        nsub = self.substeps(t)
        phi = self._inward(psi)
        for _ in range(nsub):
            phi = self._chebyshev(phi, tau / nsub)
        return self._outward(phi)

    def block_size(self, tau: float, intervals: int) -> int:
        """How many equal sample intervals τ (= t/ħ) one expansion should cover, by the cost
        model: an expansion over p intervals takes K(pτ) products and, for its j-th
        output, K(jτ) updates, each ``UPDATE_COST``·N/(nnz + N) of a product (the updates are
        matrix products over chunks of terms, :mod:`.chebyshev_kernel`); p minimises the cost
        per interval (one interval each when they are long: restarts are cheap then)."""
        z = self._half * abs(tau)
        top = max(1, min(int(intervals), 16, int(self.MAX_Z // max(z, 1e-300))))
        if top == 1:
            return 1
        n, nnz = self._B.shape[0], self._B.nnz
        w = UPDATE_COST * n / (nnz + n)
        K = [chebyshev_terms(self.lam_max, j * tau, self.tol) for j in range(1, top + 1)]
        cost = [(K[p - 1] + w * sum(K[:p])) * math.ceil(intervals / p) for p in
                range(1, top + 1)]
        return int(np.argmin(cost)) + 1

    def _block(self, phi: np.ndarray, tau: float, p: int) -> np.ndarray:
        """e^{−iAjτ} φ for j = 1 … p (rows) from one recurrence (each output keeps the terms
        its own series needs: the rest of its coefficient row is zero)."""
        sets = [self.coefficients(j * tau) for j in range(1, p + 1)]
        K = max(len(c) for c, _ in sets)
        C = np.zeros((p, K), dtype=complex)
        for row, (c, _) in zip(C, sets, strict=True):
            row[:len(c)] = c
        self.terms += K - 1
        self.error_bound += max(b for _, b in sets)
        return self._sums(phi, C)

    def _sums(self, phi: np.ndarray, C: np.ndarray) -> np.ndarray:
        """:func:`~.chebyshev_kernel.chebyshev_sums` on one thread or on the allowed threads,
        whichever ran faster per term: each is timed on its first call, then the faster
        runs, the other re-timed every 16th call (the machine's load changes)."""
        i = 0
        if len(self._options) > 1:
            rates = self._seconds_per_term
            i = next((j for j, r in enumerate(rates) if r is None), None)
            if i is None:
                best = min(range(len(rates)), key=rates.__getitem__)
                i = best if self._calls % 16 != 15 else 1 - best
        t0 = time.perf_counter()
        out = chebyshev_sums(self._options[i], phi, C)
        self._seconds_per_term[i] = (time.perf_counter() - t0) / C.shape[1]
        self._calls += 1
        return out

    def expansions(self, times: np.ndarray) -> tuple[int, int, int]:
        """(block size, expansions, products) that :meth:`run` takes for these samples."""
        times = np.asarray(times, dtype=float)
        n = len(times) - 1
        if n < 1:
            return 1, 0, 0
        tau = (times[-1] - times[0]) / n / self.hbar
        if not np.allclose(np.diff(times), tau * self.hbar, rtol=1e-9, atol=0):
            nsub = sum(self.substeps(h) for h in np.diff(times))
            return 1, nsub, sum(chebyshev_terms(self.lam_max, h / self.hbar / self.substeps(h),
                                                self.tol) * self.substeps(h)
                                for h in np.diff(times))
        p = self.block_size(tau, n)
        if p == 1:
            ns = self.substeps(tau * self.hbar)
            return 1, n * ns, n * ns * chebyshev_terms(self.lam_max, tau / ns, self.tol)
        full, rest = divmod(n, p)
        products = full * chebyshev_terms(self.lam_max, p * tau, self.tol)
        if rest:
            products += chebyshev_terms(self.lam_max, rest * tau, self.tol)
        return p, full + (1 if rest else 0), products

    def run(self, psi: np.ndarray, times: np.ndarray, record: Callable[[float, np.ndarray], None],
            quiet: bool = True, progress: ProgressCallback | None = None) -> np.ndarray:
        """Through the sample times, recording at each: equal intervals share their
        coefficients, and blocks of :meth:`block_size` intervals one recurrence."""
        times = np.asarray(times, dtype=float)
        n = len(times) - 1
        p = self.expansions(times)[0]
        with steps(n, progress, quiet=quiet, desc="Chebyshev") as bar:
            record(float(times[0]), psi)
            if p == 1:
                h = np.diff(times)
                if n and np.allclose(h, h[0], rtol=1e-9, atol=0):
                    h = np.full(n, (times[-1] - times[0]) / n)   # one τ: one coefficient set
                for dt, b in zip(h, times[1:], strict=True):
                    psi = self.propagate(psi, dt)
                    bar.update()
                    record(float(b), psi)
                return psi
            tau = (times[-1] - times[0]) / n / self.hbar
            done = 0
            phi = self._inward(psi)
            while done < n:
                q = min(p, n - done)
                outs = self._block(phi, tau, q)
                for j, o in enumerate(outs, start=1):
                    psi = self._outward(o)
                    bar.update()
                    record(float(times[done + j]), psi)
                phi = outs[-1]
                done += q
        return psi


def _bandwidth_order(B) -> np.ndarray | None:
    """A reverse Cuthill–McKee order of B's unknowns, or None where it cannot pay (small B,
    or an order that does not narrow the band)."""
    n = B.shape[0]
    if n < 4096:
        return None
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    perm = np.asarray(reverse_cuthill_mckee(sps.csr_matrix(B, dtype=complex),
                                            symmetric_mode=True), dtype=np.intp)
    coo = B.tocoo()
    inverse = np.empty(n, dtype=np.intp)
    inverse[perm] = np.arange(n)
    before = np.abs(coo.row - coo.col).mean()
    after = np.abs(inverse[coo.row] - inverse[coo.col]).mean()
    return perm if after < 0.5 * before else None


@functools.lru_cache(maxsize=4096)
def chebyshev_terms(lam_max: float, tau: float, tol: float) -> int:
    """The terms of one Chebyshev expansion of e^{−iAτ} on [0, λ_max] to ``tol`` (as
    :meth:`Chebyshev.coefficients` cuts it): the cost model's unit. Only the Bessel values
    from k ≈ z − 2z^{1/3} on are computed (the cut lies beyond z = λτ/2: below it |J_k(z)|
    is of order z^{−1/2}), so a long interval is priced in microseconds."""
    z = 0.5 * lam_max * abs(tau)
    K = int(z + 12 * z ** (1 / 3) + 30)
    lo = max(0, int(z - 2 * z ** (1 / 3)) - 2)
    while True:
        ks = np.arange(lo, K + 1)
        b = 2.0 * np.abs(jv(ks, z))
        if lo == 0:
            b[0] *= 0.5
        keep = np.flatnonzero(np.cumsum(b[::-1])[::-1] > tol)
        if lo == 0 or (len(keep) and keep[0] == 0):
            return max(int(ks[keep[-1]]) if len(keep) else 0, 1)
        lo = 0      # the cut fell below the window (a loose tol): the whole series


def spectral_bound(A) -> float:
    """An upper bound of the largest eigenvalue of the Hermitian A: the largest Ritz value θ
    of a Lanczos run plus its residual ‖Ax − θx‖ (an eigenvalue lies within it; Lanczos
    finds the extreme one first) and 0.1 % for safety, capped by the Gershgorin bound
    (rigorous, but often 1.5–2× loose)."""
    gersh = float(np.max(np.asarray(abs(A).sum(axis=1)).ravel()))
    if A.shape[0] <= 64:
        return gersh
    try:
        # loosely converged: the residual added below keeps the bound an upper one
        theta, x = spla.eigsh(A, k=1, which="LA", tol=1e-4, ncv=min(24, A.shape[0] - 1))
    except (spla.ArpackNoConvergence, spla.ArpackError):
        return gersh
    x = x[:, 0] / np.linalg.norm(x[:, 0])
    res = float(np.linalg.norm(A @ x - theta[0] * x))
    return min(gersh, (float(np.real(theta[0])) + res) * 1.001 + 1e-12)

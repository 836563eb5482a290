"""The Chebyshev propagator of iħMψ̇ = Hψ, its spectral bound and its cost unit.

:class:`Chebyshev` evolves ψ by the Chebyshev series of e^{−iAt/ħ}, A = M^{−1/2}HM^{−1/2},
on [0, λ] (:func:`spectral_bound`); :func:`chebyshev_terms` is the number of terms one
expansion takes, the unit of the cost model in :mod:`.propagators`. Re-exported by
:mod:`.evolution` with the other propagators.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.linalg.blas import zaxpy as _zaxpy
from scipy.special import jv

from curvedspin.progress import ProgressCallback, steps

from .evolution_errors import EvolutionError

__all__ = ["Chebyshev", "chebyshev_terms", "spectral_bound"]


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
    """

    name = "chebyshev"
    MAX_Z = 10000.0

    def __init__(self, H, M, hbar: float = 1.0, tol: float = 1e-12,
                 lam_max: float | None = None) -> None:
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
        B.sort_indices()
        self._B = B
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
        """e^{−iAτ} φ for one sub-step: one product and two vector updates per term."""
        coef, bound = self.coefficients(tau)
        B = self._B
        t0 = phi
        t1 = B @ phi
        t1 *= 0.5
        out = coef[0] * t0
        out += coef[1] * t1
        for c in coef[2:]:
            t2 = B @ t1
            t2 -= t0
            t0, t1 = t1, t2
            _axpy(t1, out, c)
        self.terms += len(coef) - 1
        self.error_bound += bound
        return out

    def substeps(self, t: float) -> int:
        """How many sub-steps a call of length t takes."""
        return max(1, math.ceil(self._half * abs(float(t) / self.hbar) / self.MAX_Z))

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        tau = float(t) / self.hbar
        if tau == 0:
            return np.array(psi, dtype=complex)
        nsub = self.substeps(t)
        phi = np.asarray(psi, dtype=complex) / self._r
        for _ in range(nsub):
            phi = self._chebyshev(phi, tau / nsub)
        return phi * self._r

    def block_size(self, tau: float, intervals: int) -> int:
        """How many equal sample intervals τ (= t/ħ) one expansion should cover, by the cost
        model: an expansion over p intervals takes K(pτ) products and, for its j-th
        output, K(jτ) vector updates of N/(nnz + N) the cost of a product; p minimises the
        cost per interval (one interval each when they are long: restarts are cheap then)."""
        z = self._half * abs(tau)
        top = max(1, min(int(intervals), 16, int(self.MAX_Z // max(z, 1e-300))))
        if top == 1:
            return 1
        n, nnz = self._B.shape[0], self._B.nnz
        w = n / (nnz + n)
        K = [chebyshev_terms(self.lam_max, j * tau, self.tol) for j in range(1, top + 1)]
        cost = [(K[p - 1] + w * sum(K[:p])) * math.ceil(intervals / p) for p in
                range(1, top + 1)]
        return int(np.argmin(cost)) + 1

    def _block(self, phi: np.ndarray, tau: float, p: int) -> list[np.ndarray]:
        """e^{−iAjτ} φ for j = 1 … p from one recurrence (each output keeps the terms its
        own series needs)."""
        sets = [self.coefficients(j * tau) for j in range(1, p + 1)]
        coefs = [c for c, _ in sets]
        K = max(len(c) for c in coefs)
        B = self._B
        t0 = phi
        t1 = B @ phi
        t1 *= 0.5
        outs = [c[0] * t0 for c in coefs]
        for o, c in zip(outs, coefs, strict=True):
            if len(c) > 1:
                _axpy(t1, o, c[1])
        for k in range(2, K):
            t2 = B @ t1
            t2 -= t0
            t0, t1 = t1, t2
            for o, c in zip(outs, coefs, strict=True):
                if k < len(c):
                    _axpy(t1, o, c[k])
        self.terms += K - 1
        self.error_bound += max(b for _, b in sets)
        return outs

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
            phi = np.asarray(psi, dtype=complex) / self._r
            while done < n:
                q = min(p, n - done)
                outs = self._block(phi, tau, q)
                for j, o in enumerate(outs, start=1):
                    psi = o * self._r
                    bar.update()
                    record(float(times[done + j]), psi)
                phi = outs[-1]
                done += q
        return psi


def _axpy(x: np.ndarray, y: np.ndarray, a: complex) -> None:
    """y += a·x in place (BLAS zaxpy: no temporary)."""
    _zaxpy(x, y, a=a)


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

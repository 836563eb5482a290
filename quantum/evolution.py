"""Propagators for iħ M ψ̇ = H ψ (H Hermitian, M the diagonal mass matrix of the bundle).

* :class:`CrankNicolson` — (M + i dt H/2ħ) ψ_{n+1} = (M − i dt H/2ħ) ψ_n: one sparse LU
  factorisation (SuperLU) reused for every step. The step is a Cayley transform, unitary in the
  M norm (norm drift is rounding only) and energy-conserving; its phase error is
  (E dt/ħ)³/12 per step, so order 2 in dt over a fixed time.
* :class:`Chebyshev` (its own module, :mod:`.chebyshev`) — e^{−iAt/ħ},
  A = M^{−1/2} H M^{−1/2}, by the Chebyshev expansion on the spectral interval [0, λ_max]
  (λ_max: a Lanczos Ritz value plus its residual, capped by Gershgorin,
  :func:`spectral_bound`); coefficients are Bessel functions, computed once per sample
  interval, blocks of sample intervals share one recurrence, and the series is cut when the
  remaining terms sum to less than ``tol`` (relative, in the M norm: a rigorous truncation
  bound, summed in ``error_bound``).

* :class:`Krylov` — one state evolved in its shift-invert Krylov space (Rayleigh–Ritz),
  grown until the state (or the autocorrelation) converges to ``tol``; the cost follows the
  state's spectral content, not λ_max.
* :class:`EigenDecomposition` — exact on a bundle by its full (dense) eigen-decomposition
  (small bundles: reference solutions).
* :class:`~curvedspin.quantum.axisym_exact.AxisymExact` — exact on a surface of revolution
  by the azimuthal-block eigenbasis (FFT in φ, block eigenvectors in t): any time, near
  machine precision (its own module).

The bundle propagators expose ``propagate(psi, t)`` and ``run(psi, times, record)``, which
steps to each sample time in turn and hands the state to ``record(t, psi)`` (no state is
stored).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.sparse as sps

from curvedspin.progress import ProgressCallback, steps

from .chebyshev import Chebyshev, chebyshev_terms, spectral_bound
from .evolution_errors import EvolutionError
from .threads import one_blas_thread

__all__ = ["EvolutionError", "CrankNicolson", "Chebyshev", "Krylov", "EigenDecomposition",
           "cn_energy", "chebyshev_terms", "spectral_bound",
           "check_times", "DENSE_LIMIT"]

DENSE_LIMIT = 4000   # unknowns up to which EigenDecomposition diagonalises densely
MAX_STEPS = 10_000_000   # time steps of a fixed dt (check_times)


def check_times(t_end: float, dt: float | None = None, samples: int = 2) -> np.ndarray:
    """The sample times 0 … t_end (inclusive, ``samples`` of them), after checking t_end,
    dt and samples."""
    if not (math.isfinite(t_end) and t_end > 0):
        raise EvolutionError(f"t-end must be positive, got {t_end:g}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise EvolutionError(f"dt must be positive, got {dt:g}")
    if dt is not None and dt > t_end:
        raise EvolutionError(f"dt = {dt:g} is larger than t-end = {t_end:g}")
    if dt is not None and t_end / dt > MAX_STEPS:
        # a dt too small to be used (1e-300) is an error, not silently replaced
        raise EvolutionError(f"dt = {dt:g} gives t-end/dt = {t_end / dt:.3g} steps, more "
                             f"than {MAX_STEPS:,}: a larger dt")
    if isinstance(samples, bool) or int(samples) != samples or samples < 2:
        raise EvolutionError(f"samples must be an integer ≥ 2 (0 and t-end), got {samples}")
    return np.linspace(0.0, t_end, int(samples))


def cn_energy(E: np.ndarray, dt: float, hbar: float = 1.0) -> np.ndarray:
    """The energy a Crank–Nicolson step of size dt gives the level E: its step operator
    (M + iHdt/2ħ)⁻¹(M − iHdt/2ħ) multiplies that eigenvector by e^{−2i arctan(E dt/2ħ)}, so
    the effective energy is (2ħ/dt) arctan(E dt/2ħ) = E − E³dt²/12ħ² + … (order 2)."""
    return 2 * hbar / dt * np.arctan(np.asarray(E) * dt / (2 * hbar))


class CrankNicolson:
    """Crank–Nicolson with a fixed step ``dt`` (the LU of M + i dt H/2ħ is computed once)."""

    name = "cn"

    def __init__(self, H, M, dt: float, hbar: float = 1.0,
                 coords: np.ndarray | None = None) -> None:
        from .spectrum import ShiftInvert

        if not (math.isfinite(dt) and dt > 0):
            raise EvolutionError(f"dt must be positive, got {dt:g}")
        self.dt, self.hbar = float(dt), float(hbar)
        a = 1j * self.dt / (2 * self.hbar)
        H, M = sps.csc_matrix(H, dtype=complex), sps.csc_matrix(M, dtype=complex)
        # ShiftInvert factors "H − σM"; with (M, H, σ = −a) that is M + aH. Its Hermitian
        # part M is positive definite, so the nested-dissection LU without pivoting that
        # ``coords`` (node positions) select is stable (as for H − σM, σ < 0)
        self._lu = ShiftInvert(M, H, -a, coords)
        self._rhs = sps.csr_matrix(M - a * H)
        self.steps = 0

    def step(self, psi: np.ndarray, n: int = 1) -> np.ndarray:
        with one_blas_thread():        # threaded BLAS inside SuperLU's solves is far slower
            for _ in range(n):
                psi = self._lu.solve(self._rhs @ psi)
        self.steps += n
        return psi

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        """ψ(t): t must be a whole number of steps (to 1e-9 relative)."""
        n = round(t / self.dt)
        if abs(n * self.dt - t) > 1e-9 * max(abs(t), self.dt):
            raise EvolutionError(f"t = {t:g} is not a multiple of dt = {self.dt:g}")
        return self.step(psi, n)

    def run(self, psi: np.ndarray, times: np.ndarray, record: Callable[[float, np.ndarray], None],
            quiet: bool = True, progress: ProgressCallback | None = None) -> np.ndarray:
        """Step from times[0] through each sample time, recording at each; ``progress``
        receives the fraction done (:mod:`curvedspin.progress`)."""
        counts = np.rint((np.asarray(times) - times[0]) / self.dt).astype(int)
        with steps(int(counts[-1]), progress, quiet=quiet, desc="Crank–Nicolson") as bar:
            record(float(times[0]), psi)
            done = 0
            for t, c in zip(times[1:], counts[1:], strict=True):
                psi = self.step(psi, int(c - done))
                bar.update(int(c - done))
                done = int(c)
                record(float(t), psi)
        return psi


class Krylov:
    """Rational (shift-invert) Krylov propagation of one state ψ₀, error-controlled.

    The basis V_m (M-orthonormal) of K_m((H − σM)⁻¹M, ψ₀), σ < 0 below the spectrum, holds
    ψ₀'s low-energy content first; Rayleigh–Ritz on it gives pairs (θ_j, x_j) and
    ψ_m(t) = Σ_j c_j e^{−iθ_j t/ħ} x_j, with ψ₀ = Σ_j c_j x_j exactly. The basis grows in
    blocks until the quantity that is asked for changes by less than ``tol`` (relative to
    ‖ψ₀‖_M) between blocks, at every one of a few times up to ``t_max``: the state
    (``target="state"``) or the autocorrelation ⟨ψ₀, Mψ(t)⟩ (``target="autocorrelation"``,
    a Gauss-quadrature-like functional that converges about twice as fast). The rigorous
    a-posteriori bound ‖ψ(t_max) − ψ_m(t_max)‖_M ≤ (t_max/ħ) Σ_j |c_j| ‖Hx_j − θ_j Mx_j‖_{M⁻¹}
    (Duhamel) is reported as ``bound``; it is usually pessimistic by orders of magnitude.

    Unlike Chebyshev, the cost does not grow with the stiffest mode (λ_max ∝ h⁻²), only with
    ψ₀'s spectral content: long runs on fine meshes (revivals) are cheap. One LU of H − σM,
    m solves, O(N m²) orthogonalisation, N·m complex numbers of memory. Only ψ₀ itself can be
    propagated.
    """

    name = "krylov"

    def __init__(self, H, M, psi0: np.ndarray, t_max: float, *, hbar: float = 1.0,
                 tol: float = 1e-8, target: str = "state", block: int = 40,
                 max_dim: int = 4000, sigma: float | None = None,
                 coords: np.ndarray | None = None) -> None:
        from .spectrum import ShiftInvert, default_shift

        if not (math.isfinite(t_max) and t_max >= 0):
            raise EvolutionError(f"t_max must be a non-negative time, got {t_max:g}")
        if target not in ("state", "autocorrelation"):
            raise EvolutionError(f"target must be 'state' or 'autocorrelation', not {target!r}")
        self.hbar, self.tol, self.t_max = float(hbar), float(tol), float(t_max)
        H, M = sps.csr_matrix(H), sps.csr_matrix(M)
        n = H.shape[0]
        real = H.dtype.kind != "c" or not np.any(H.data.imag)
        if real:
            H, M = sps.csr_matrix(H.real), sps.csr_matrix(M.real)
        self.sigma = default_shift(H, M) if sigma is None else float(sigma)
        lu = ShiftInvert(H, M, self.sigma, coords)      # coords: nested dissection
        diag = not (M - sps.diags(M.diagonal())).count_nonzero()
        m_diag = np.real(M.diagonal())

        def solve(b: np.ndarray) -> np.ndarray:
            if real:   # a real factor: solve the real and imaginary parts separately
                return lu.solve(np.ascontiguousarray(b.real)) + 1j * lu.solve(
                    np.ascontiguousarray(b.imag))
            return lu.solve(b)

        psi0 = np.asarray(psi0, dtype=complex)
        nrm = math.sqrt(float(np.real(np.vdot(psi0, M @ psi0))))
        if not nrm > 0:
            raise EvolutionError("the Krylov propagator needs a nonzero initial state")
        probe = self.t_max * np.array([0.25, 0.5, 0.75, 1.0]) / self.hbar
        # column-major: appending a basis vector touches only its own pages, so memory grows
        # with the basis actually built, not with max_dim
        V = np.empty((n, min(max_dim, n)), dtype=complex, order="F")
        V[:, 0] = psi0 / nrm
        m, w, last = 1, V[:, 0], None
        self.change = math.inf
        with one_blas_thread():        # threaded BLAS inside SuperLU's solves is far slower
            while True:
                target_dim = min(m + block, V.shape[1])
                exhausted = False
                while m < target_dim:
                    w = solve(M @ w)
                    for _ in range(2):                     # classical Gram–Schmidt, twice
                        w = w - V[:, :m] @ (V[:, :m].conj().T @ (M @ w))
                    beta = math.sqrt(max(float(np.real(np.vdot(w, M @ w))), 0.0))
                    if beta < 1e-12:                       # an invariant subspace: exact
                        exhausted = True
                        break
                    w = w / beta
                    V[:, m] = w
                    m += 1
                Vm = V[:, :m]
                Hm = Vm.conj().T @ (H @ Vm)
                theta, Y = np.linalg.eigh(0.5 * (Hm + Hm.conj().T))
                y0 = Y[0].conj()                            # V e₁ = Σ_j y0_j (V y_j)
                phases = np.exp(-1j * np.outer(probe, theta))
                if target == "state":     # coefficients in the basis V: same norm as the state
                    now = np.zeros((len(probe), V.shape[1]), dtype=complex)
                    now[:, :m] = (phases * y0) @ Y.T
                else:
                    now = phases @ np.abs(y0) ** 2
                if last is not None:
                    self.change = float(np.max(np.linalg.norm(np.atleast_2d(now - last), axis=-1)))
                last = now
                if self.change <= self.tol or exhausted or m >= V.shape[1]:
                    break
        if exhausted:
            self.change = 0.0
        if self.change > self.tol:
            raise EvolutionError(f"the Krylov basis reached {m} vectors with a change "
                                 f"{self.change:.2g} > tol {self.tol:g} at t ≤ {self.t_max:g}: "
                                 "shorten t_max, loosen tol or raise max_dim")
        X = Vm @ Y
        R = H @ X - (M @ X) * theta
        rn = (np.sqrt(np.sum(np.abs(R) ** 2 / m_diag[:, None], axis=0)) if diag else
              np.linalg.norm(R, axis=0) / math.sqrt(float(np.min(m_diag))))
        self.bound = self.t_max / self.hbar * float(np.sum(np.abs(y0) * rn))
        self.dim, self.theta, self.c, self._X = m, theta, y0 * nrm, X
        self._psi0 = psi0

    @property
    def weights(self) -> np.ndarray:
        """|c_j|²: ψ₀'s weight on each Ritz vector (sums to ‖ψ₀‖²_M)."""
        return np.abs(self.c) ** 2

    def autocorrelation(self, t: float, cn_dt: float | None = None) -> complex:
        """⟨ψ₀, Mψ(t)⟩ = Σ_j |c_j|² e^{−iθ_j t/ħ}; with ``cn_dt``, the autocorrelation of
        Crank–Nicolson with that step instead (t a multiple of it): the Cayley step has the
        same eigenvectors and the phase 2 arctan(θ dt/2ħ) per step (:func:`cn_energy`)."""
        theta = self.theta if cn_dt is None else cn_energy(self.theta, cn_dt, self.hbar)
        return complex(np.sum(self.weights * np.exp(-1j * theta * float(t) / self.hbar)))

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        if psi is not self._psi0 and not np.array_equal(psi, self._psi0):
            raise EvolutionError("the Krylov propagator evolves only the state it was built "
                                 "from")
        if abs(t) > self.t_max * (1 + 1e-12):
            raise EvolutionError(f"t = {t:g} is beyond the Krylov basis' t_max = "
                                 f"{self.t_max:g}")
        return self._X @ (self.c * np.exp(-1j * self.theta * float(t) / self.hbar))

    def run(self, psi: np.ndarray, times: np.ndarray, record: Callable[[float, np.ndarray], None],
            quiet: bool = True, progress: ProgressCallback | None = None) -> np.ndarray:
        with steps(len(times), progress, quiet=quiet, desc="Krylov") as bar:
            for t in times:
                out = self.propagate(psi, float(t - times[0]))
                record(float(t), out)
                bar.update()
        return out


class EigenDecomposition:
    """ψ(t) = Σ_n e^{−iE_n t/ħ} ψ_n ⟨ψ_n, Mψ⟩ from the dense generalised eigenproblem."""

    name = "eigen"

    def __init__(self, H, M, hbar: float = 1.0) -> None:
        import scipy.linalg as sla

        n = H.shape[0]
        if n > DENSE_LIMIT:
            raise EvolutionError(f"exact propagation by dense diagonalisation is limited to "
                                 f"{DENSE_LIMIT} unknowns, this bundle has {n}")
        self.hbar = float(hbar)
        Hd = H.toarray() if sps.issparse(H) else np.asarray(H)
        Md = M.toarray() if sps.issparse(M) else np.asarray(M)
        self.E, self.V = sla.eigh(Hd, Md)
        self._M = M

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        c = self.V.conj().T @ (self._M @ psi)
        return self.V @ (np.exp(-1j * self.E * t / self.hbar) * c)

    def run(self, psi: np.ndarray, times: np.ndarray, record: Callable[[float, np.ndarray], None],
            quiet: bool = True, progress: ProgressCallback | None = None) -> np.ndarray:
        with steps(len(times), progress, quiet=quiet, desc="eigenbasis") as bar:
            for t in times:
                out = self.propagate(psi, float(t - times[0]))
                record(float(t), out)
                bar.update()
        return out

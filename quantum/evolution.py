"""Propagators for iħ M ψ̇ = H ψ (H Hermitian, M the diagonal mass matrix of the bundle).

* :class:`CrankNicolson` — (M + i dt H/2ħ) ψ_{n+1} = (M − i dt H/2ħ) ψ_n: one sparse LU
  factorisation (SuperLU) reused for every step. The step is a Cayley transform, unitary in the
  M norm (norm drift is rounding only) and energy-conserving; its phase error is
  (E dt/ħ)³/12 per step, so order 2 in dt over a fixed time.
* :class:`Chebyshev` — e^{−iAt/ħ}, A = M^{−1/2} H M^{−1/2}, by the Chebyshev expansion on the
  spectral interval [0, λ_max] (λ_max from Gershgorin: a rigorous bound); coefficients are
  Bessel functions, the series is cut when the remaining terms sum to less than ``tol``
  (relative, in the M norm) and long times are split into sub-steps of ≤ 200 terms each.
  λ_max is the smaller of the Gershgorin bound and 1.02 × the Lanczos estimate.

* :class:`EigenDecomposition` — exact on a bundle by its full (dense) eigen-decomposition
  (small bundles: reference solutions).
* :class:`AxisymExact` — exact on a surface of revolution by the azimuthal-block eigenbasis
  (FFT in φ, block eigenvectors in t): any time, near machine precision.

The bundle propagators expose ``propagate(psi, t)`` and ``run(psi, times, record)``, which
steps to each sample time in turn and hands the state to ``record(t, psi)`` (no state is
stored).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla
from scipy.special import jv

from classical.errors import CurvedspinError

__all__ = ["EvolutionError", "CrankNicolson", "Chebyshev", "EigenDecomposition", "AxisymExact",
           "check_times", "DENSE_LIMIT"]

DENSE_LIMIT = 4000   # unknowns up to which EigenDecomposition diagonalises densely


class EvolutionError(CurvedspinError):
    """Bad time-stepping input (one-line message)."""


def check_times(t_end: float, dt: float | None = None, samples: int = 2) -> np.ndarray:
    """The sample times 0 … t_end (inclusive, ``samples`` of them), after checking t_end,
    dt and samples."""
    if not (math.isfinite(t_end) and t_end > 0):
        raise EvolutionError(f"t-end must be positive, got {t_end:g}")
    if dt is not None and not (math.isfinite(dt) and dt > 0):
        raise EvolutionError(f"dt must be positive, got {dt:g}")
    if dt is not None and dt > t_end:
        raise EvolutionError(f"dt = {dt:g} is larger than t-end = {t_end:g}")
    if isinstance(samples, bool) or int(samples) != samples or samples < 2:
        raise EvolutionError(f"samples must be an integer ≥ 2 (0 and t-end), got {samples}")
    return np.linspace(0.0, t_end, int(samples))


def _progress(total: int, quiet: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=quiet or not sys.stderr.isatty(),
                leave=False, file=sys.stderr)


class CrankNicolson:
    """Crank–Nicolson with a fixed step ``dt`` (the LU of M + i dt H/2ħ is computed once)."""

    name = "cn"

    def __init__(self, H, M, dt: float, hbar: float = 1.0) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise EvolutionError(f"dt must be positive, got {dt:g}")
        self.dt, self.hbar = float(dt), float(hbar)
        a = 1j * self.dt / (2 * self.hbar)
        H, M = sps.csc_matrix(H, dtype=complex), sps.csc_matrix(M, dtype=complex)
        self._lu = spla.splu(sps.csc_matrix(M + a * H))
        self._rhs = sps.csr_matrix(M - a * H)
        self.steps = 0

    def step(self, psi: np.ndarray, n: int = 1) -> np.ndarray:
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
            quiet: bool = True) -> np.ndarray:
        """Step from times[0] through each sample time, recording at each."""
        counts = np.rint((np.asarray(times) - times[0]) / self.dt).astype(int)
        with _progress(int(counts[-1]), quiet, "Crank–Nicolson") as bar:
            record(float(times[0]), psi)
            done = 0
            for t, c in zip(times[1:], counts[1:], strict=True):
                psi = self.step(psi, int(c - done))
                bar.update(int(c - done))
                done = int(c)
                record(float(t), psi)
        return psi


class Chebyshev:
    """e^{−iHt/ħ} (with the mass matrix) by a Chebyshev expansion, error ``tol`` per call."""

    name = "chebyshev"
    MAX_TERMS = 200

    def __init__(self, H, M, hbar: float = 1.0, tol: float = 1e-12) -> None:
        self.hbar, self.tol = float(hbar), float(tol)
        m = np.real(M.diagonal())
        if sps.issparse(M) and (M - sps.diags(M.diagonal())).count_nonzero():
            raise EvolutionError("the Chebyshev propagator needs a diagonal (lumped) mass "
                                 "matrix")
        self._r = 1.0 / np.sqrt(m)
        self._A = sps.csr_matrix(sps.diags(self._r) @ sps.csr_matrix(H) @ sps.diags(self._r))
        lam_max = float(np.max(np.asarray(abs(self._A).sum(axis=1)).ravel()))  # Gershgorin
        if self._A.shape[0] > 64:
            try:   # Lanczos estimate with a 2 % margin: the Gershgorin bound is often loose
                est = spla.eigsh(self._A, k=1, which="LA", tol=1e-6,
                                 return_eigenvectors=False)[0]
                lam_max = min(lam_max, 1.02 * float(np.real(est)) + 1e-12)
            except (spla.ArpackNoConvergence, spla.ArpackError):
                pass
        self.lam_max = lam_max
        self._c = 0.5 * lam_max            # spectrum in [0, λ_max] = c + r[−1, 1]
        self._half = 0.5 * lam_max * (1 + 1e-12) + 1e-300
        self.terms = 0

    def _chebyshev(self, phi: np.ndarray, tau: float) -> np.ndarray:
        """e^{−iAτ} φ (τ = t/ħ) for one sub-step."""
        z = self._half * tau
        K = int(max(abs(z) + 10 * abs(z) ** (1 / 3) + 20, 20))
        ks = np.arange(K + 1)
        b = jv(ks, z)
        # the tail beyond k is bounded by |J_k| decay: stop when the remaining sum < tol
        tail = np.cumsum(np.abs(b[::-1]))[::-1]
        last = int(np.flatnonzero(tail > self.tol / 4)[-1]) + 1 if np.any(
            tail > self.tol / 4) else 1
        coef = (2.0 * (-1j) ** ks[:last + 1] * b[:last + 1])
        coef[0] *= 0.5

        def X(v: np.ndarray) -> np.ndarray:
            return (self._A @ v - self._c * v) / self._half

        t0, t1 = phi, X(phi)
        out = coef[0] * t0 + (coef[1] * t1 if last >= 1 else 0)
        for k in range(2, last + 1):
            t0, t1 = t1, 2 * X(t1) - t0
            out = out + coef[k] * t1
        self.terms += last
        return np.exp(-1j * self._c * tau) * out

    def propagate(self, psi: np.ndarray, t: float) -> np.ndarray:
        tau = float(t) / self.hbar
        if tau == 0:
            return np.array(psi, dtype=complex)
        nsub = max(1, math.ceil(self._half * abs(tau) / (0.8 * self.MAX_TERMS)))
        phi = np.asarray(psi, dtype=complex) / self._r
        for _ in range(nsub):
            phi = self._chebyshev(phi, tau / nsub)
        return phi * self._r

    def run(self, psi: np.ndarray, times: np.ndarray, record: Callable[[float, np.ndarray], None],
            quiet: bool = True) -> np.ndarray:
        with _progress(len(times) - 1, quiet, "Chebyshev") as bar:
            record(float(times[0]), psi)
            for a, b in zip(times[:-1], times[1:], strict=True):
                psi = self.propagate(psi, b - a)
                bar.update()
                record(float(b), psi)
        return psi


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
            quiet: bool = True) -> np.ndarray:
        for t in times:
            out = self.propagate(psi, float(t - times[0]))
            record(float(t), out)
        return out


class AxisymExact:
    """Exact propagation on a surface of revolution by its azimuthal-block eigenbasis.

    The initial state ψ(t, φ) (a callable on chart points, components in the coordinate frame
    e_1 ∥ ∂_t, e_2 ∥ ∂_φ) is sampled on an n_t × n_φ grid — Gauss–Legendre in t (uniform on a
    periodic t), uniform in φ — and projected: FFT-like sums in φ give g_m(t) for every
    computed block m (m ∈ s + ℤ on sphere-like surfaces), then a_mn = ∫ f̄_mn g_m ρ√g_tt dt
    with the block eigenfunctions f_mn of :func:`axisym_spectrum`. Evolution multiplies
    a_mn by e^{−iE_mn t/ħ}: exact to the accuracy of the block spectra (≲ 1e-13 relative on
    the catalogue surfaces), at any time. ``projection_loss`` = 1 − Σ|a|²/∫|ψ|² measures how
    much of ψ the blocks |m| ≤ m_max, n basis functions, do not capture.

    Only the default spin structure "pp" on torus-like surfaces.
    """

    name = "exact"

    def __init__(self, manifold, spin, state, *, m_max: float, hbar: float = 1.0,
                 mass: float = 1.0, resolution: int = 48, n_t: int | None = None,
                 n_phi: int | None = None) -> None:
        from .discretisations.axisym import axisym_spectrum

        self.manifold, self.hbar = manifold, float(hbar)
        self.spectrum = spec = axisym_spectrum(manifold, spin, 1, hbar=hbar, mass=mass,
                                               resolution=resolution, m_max=m_max)
        self.ms = sorted(spec.blocks)
        (t0, t1), _ = manifold.domain
        n_t = n_t or 2 * resolution + 2 * int(m_max) + 64
        n_phi = n_phi or 2 * (2 * int(m_max) + 32)
        if manifold.periodic[0]:
            self.t = t0 + (t1 - t0) * np.arange(n_t) / n_t
            wt = np.full(n_t, (t1 - t0) / n_t)
        else:
            x, w = np.polynomial.legendre.leggauss(n_t)
            self.t = t0 + 0.5 * (t1 - t0) * (x + 1)
            wt = 0.5 * (t1 - t0) * w
        self.phi = 2 * math.pi * np.arange(n_phi) / n_phi
        T, P = np.meshgrid(self.t, self.phi, indexing="ij")
        self.weights = (wt * manifold.volume_element_at(self.t, np.zeros_like(self.t)))[:, None] \
            * np.full((1, n_phi), 2 * math.pi / n_phi)
        self.xyz = manifold.embed(T, P)                                   # (n_t, n_phi, 3)
        self.offset = float(self.ms[0] - math.floor(self.ms[0]))
        psi0 = np.asarray(state(T, P), dtype=complex)
        self._phase = np.exp(-1j * np.outer(np.array([float(m) for m in self.ms]), self.phi))
        self.F = {m: spec.block_functions(float(m), self.t) for m in self.ms}   # (n_t, n)
        self.E = {m: spec.blocks[m][0] for m in self.ms}
        self.a = self._project(psi0)
        total = float(np.sum(self.weights * np.abs(psi0) ** 2))
        self.projection_loss = 1.0 - self.norm(self.a) / total
        self._scale = 1.0 / math.sqrt(self.norm(self.a))
        self.a = {m: c * self._scale for m, c in self.a.items()}

    def _project(self, psi: np.ndarray) -> dict:
        n_phi = len(self.phi)
        g = (math.sqrt(2 * math.pi) / n_phi) * (psi @ self._phase.T)        # (n_t, n_m)
        wt = self.weights[:, 0] * n_phi / (2 * math.pi)                   # ρ√g_tt dt weights
        return {m: self.F[m].conj().T @ (wt * g[:, i]) for i, m in enumerate(self.ms)}

    @staticmethod
    def norm(a: dict) -> float:
        return float(sum(np.sum(np.abs(c) ** 2) for c in a.values()))

    def coefficients(self, t: float) -> dict:
        """a_mn(t) = a_mn e^{−iE_mn t/ħ}."""
        return {m: c * np.exp(-1j * self.E[m] * t / self.hbar) for m, c in self.a.items()}

    def overlap(self, t: float) -> complex:
        """⟨ψ(0)|ψ(t)⟩."""
        at = self.coefficients(t)
        return complex(sum(np.vdot(self.a[m], at[m]) for m in self.ms))

    def energy(self) -> float:
        return float(sum(np.sum(self.E[m] * np.abs(c) ** 2) for m, c in self.a.items())
                     / self.norm(self.a))

    def evaluate(self, t: float) -> np.ndarray:
        """ψ(t) on the (t, φ) grid, shape (n_t, n_φ)."""
        at = self.coefficients(t)
        g = np.stack([self.F[m] @ at[m] for m in self.ms], axis=1)        # (n_t, n_m)
        return (g @ self._phase.conj()) / math.sqrt(2 * math.pi)

    def centroid(self, psi: np.ndarray) -> np.ndarray:
        p = self.weights * np.abs(psi) ** 2
        return np.einsum("ab,abk->k", p, self.xyz) / np.sum(p)

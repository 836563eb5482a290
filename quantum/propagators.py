"""Choosing a packet's propagator by a cost model, and refusing a run too large to do.

:func:`plan_propagator` takes the Hamiltonian (spectrum from 0: the floor taken out), the
sample times and a target accuracy, predicts the work of each candidate in flops-equivalent
at the sparse product's rate (a complex multiply-add = 8 flops) and builds the one asked for,
or for ``auto`` the cheapest:

* ``chebyshev`` — :class:`~.evolution.Chebyshev`: products = Σ K over its expansions (its
  own :meth:`~.evolution.Chebyshev.expansions`), each 8·nnz(H) + 16 N + PRODUCT_OVERHEAD
  (the ~20 µs of interpreter work per term, measured at 162-2,562 unknowns, as flops at the
  ~5 Gflop/s of the product); the target accuracy is split evenly over the chained
  expansions, so the summed truncation bounds stay below it;
* ``eigen`` — :class:`~.evolution.EigenDecomposition` (dense, up to DENSE_LIMIT unknowns):
  ≈ 30 N³ flops for the generalised Hermitian eigen-decomposition, counted as 10 N³ since
  dense LAPACK ran ~3× the sparse product's rate (15 against 5 Gflop/s at 2,562 unknowns),
  and 16 N² per sample; exact to rounding at any time, so it wins for long runs on small
  bundles;
* ``cn`` — :class:`~.evolution.CrankNicolson`: one LU (not counted) and per step a solve of
  ≈ 16·8 N log₂N (the nested-dissection fill of :mod:`.memory`'s calibration) plus a product.
  Its accuracy is set by dt, not by a tolerance, so ``auto`` takes it only when dt is given;
* ``krylov`` — :class:`~.evolution.Krylov` (shift-invert, one state): its cost follows the
  packet's spectral content and is not predicted; on mesh bundles the packet's high-energy
  tail is O(h²) in amplitude, not exponentially small (a KPM density of the 40,962-vertex
  benchmark packet: 5e-7 of the probability above E = 300, 6e-9 above 2000, for ⟨E⟩ = 53),
  so tight tolerances make its basis grow without end: never chosen by ``auto``.

The predicted work is refused above ``CURVEDSPIN_WORK_LIMIT`` flops-equivalent (the one budget of
:mod:`.work`, default 10¹², about 3 minutes at the ~5 Gflop/s one core reaches on the sparse
product), with the numbers and what to lower, before any
propagation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from curvedspin.classical.errors import InputError

from .evolution import (
    DENSE_LIMIT,
    Chebyshev,
    CrankNicolson,
    EigenDecomposition,
    EvolutionError,
    Krylov,
    spectral_bound,
)
from .work import DEFAULT_WORK_LIMIT, WORK_ENV, WorkLimitError, work_limit

__all__ = ["WORK_ENV", "DEFAULT_WORK_LIMIT", "DEFAULT_TOLERANCE", "TOLERANCE_RANGE",
           "work_limit", "check_tolerance", "Plan", "plan_propagator", "WorkLimitError"]

DEFAULT_TOLERANCE = 1e-8       # auto's target: the state at every sample, relative, M norm
PRODUCT_OVERHEAD = 1e5         # flops-equivalent of one recurrence term's interpreter work
CHEBYSHEV_TOL = 1e-12          # --propagator chebyshev without --tolerance: per expansion
KRYLOV_TOL = 1e-6              # --propagator krylov without --tolerance (block to block)
# below ~1e-14 the rounding of thousands of recurrence terms (≈ 1e-16 each) dominates; a
# tolerance of 1 or more asks for nothing
TOLERANCE_RANGE = (1e-14, 1.0)


def check_tolerance(tolerance: float | None) -> None:
    """A tolerance that cannot be used (not a number in TOLERANCE_RANGE) is an InputError."""
    if tolerance is None:
        return
    lo, hi = TOLERANCE_RANGE
    if isinstance(tolerance, bool) or not (isinstance(tolerance, int | float)
                                           and math.isfinite(tolerance)
                                           and lo <= tolerance < hi):
        raise InputError(f"tolerance {tolerance!r}: must be a number from {lo:g} to below "
                         f"{hi:g} (the state's relative error in the mass norm)",
                         params=("tolerance",))


@dataclass
class Plan:
    """A propagator built for a run: ``name`` the one used, ``work`` the predicted
    flops-equivalent, ``operations`` its count of ``kind`` (products, solves, dense),
    ``tolerance`` the target it was built for (None: cn's, set by dt)."""

    propagator: object
    name: str
    work: float
    operations: int
    kind: str
    tolerance: float | None
    dt: float | None
    candidates: dict

    def error_estimate(self, psi0: np.ndarray | None = None) -> float | None:
        """After the run: the propagator's own estimate of the state's error (relative, M
        norm) at the last sample (a bound for chebyshev and eigen, see the module doc)."""
        p = self.propagator
        if self.name == "chebyshev":
            return float(p.error_bound + 1e-16 * p.terms)
        if self.name == "eigen":
            return float(self.candidates.get("eigen_error", 1e-12))
        if self.name == "krylov":
            return float(p.change)
        return self.candidates.get("cn_error")


def _too_much(name: str, work: float, operations: int, kind: str, dof: int,
              limit: float) -> WorkLimitError:
    return WorkLimitError(
        f"evolve: the propagation ({name}) needs about {operations:.3g} {kind} of the "
        f"{dof:,}-unknown Hamiltonian ({work:.2g} flops), more than the limit {limit:.2g} "
        f"({WORK_ENV}): a shorter t_end, fewer samples, a looser tolerance or a coarser "
        "mesh", params=("t_end", "tolerance"))


def plan_propagator(H, M, psi: np.ndarray, times: np.ndarray, propagator: str, *,
                    tolerance: float | None = None, dt: float | None = None,
                    hbar: float = 1.0, energy: float | None = None,
                    coords: np.ndarray | None = None) -> Plan:
    """Predict, check against :func:`work_limit` and build the propagator (module doc).

    Parameters
    ----------
    H, M
        The Hamiltonian with its spectrum from 0, and the (diagonal) mass matrix.
    psi, times
        The initial state and the sample times (from 0).
    propagator
        ``auto``, ``chebyshev``, ``cn``, ``krylov`` or ``eigen``.
    tolerance
        The target accuracy of the state at every sample (relative, M norm); None: the
        propagator's default (auto 1e-8, chebyshev 1e-12 per expansion, krylov 1e-6).
    dt
        Crank–Nicolson's step (auto with a dt runs cn); None: ⟨E⟩dt/ħ = 0.02.
    hbar, energy, coords
        ħ; ⟨H⟩ of ψ (for cn's default step); node positions (LU orderings).
    """
    import scipy.sparse as sps

    check_tolerance(tolerance)
    if propagator == "auto" and dt is not None:
        propagator = "cn"
    if propagator == "cn" and tolerance is not None:
        raise EvolutionError("the tolerance is not used by Crank–Nicolson (its accuracy "
                             "follows dt): give dt, or use auto or chebyshev")
    n = H.shape[0]
    t_end = float(times[-1] - times[0])
    interval = float(times[1] - times[0])
    nnz = sps.csr_matrix(H).nnz
    limit = work_limit()
    cand: dict = {}
    if propagator == "cn":
        E0 = float(energy) if energy is not None else 1.0
        step = dt if dt is not None else min(0.02 * hbar / max(E0, 1e-300), t_end / 100)
        steps = max(1, math.ceil(interval / step - 1e-9))
        dt_used = interval / steps
        total = steps * (len(times) - 1)
        work = total * (16.0 * 8 * n * math.log2(max(n, 2)) + 8.0 * nnz)
        if work > limit:
            raise _too_much("cn", work, total, "steps", n, limit)
        cand["cn_error"] = _cn_error(H, M, psi, dt_used, t_end, hbar)
        prop = CrankNicolson(H, M, dt_used, hbar=hbar, coords=coords)
        return Plan(prop, "cn", work, total, "steps", None, dt_used, cand)
    if propagator == "krylov":
        prop = Krylov(H, M, psi, t_end, hbar=hbar,
                      tol=KRYLOV_TOL if tolerance is None else tolerance, coords=coords)
        return Plan(prop, "krylov", math.nan, prop.dim, "solves", tolerance or KRYLOV_TOL,
                    None, cand)
    m = np.real(M.diagonal())
    r = 1.0 / np.sqrt(m)
    A = sps.csr_matrix(sps.diags(r) @ sps.csr_matrix(H) @ sps.diags(r))
    lam = spectral_bound(A)
    target = DEFAULT_TOLERANCE if tolerance is None else float(tolerance)
    cheb = Chebyshev(H, M, hbar=hbar, tol=CHEBYSHEV_TOL, lam_max=lam)
    if propagator == "auto" or tolerance is not None:
        # split the target over the chained expansions (their count depends on the tol)
        nexp = max(1, cheb.expansions(times)[1])
        for _ in range(3):
            cheb.tol = target / nexp
            now = max(1, cheb.expansions(times)[1])
            if now == nexp:
                break
            nexp = now
        cheb.tol = target / max(nexp, now)
    _, _, products = cheb.expansions(times)
    cand["chebyshev"] = products * (8.0 * nnz + 16.0 * n + PRODUCT_OVERHEAD)
    if n <= DENSE_LIMIT:
        cand["eigen"] = 10.0 * n**3 + 16.0 * n * n * len(times)
        cand["eigen_error"] = 1e-15 * (lam * t_end / hbar + n) * 10
    name = propagator
    if propagator == "auto":
        # the eigenbasis only where its rounding estimate (ε·λt/ħ, ten-fold) meets the target
        fits = cand.get("eigen_error", math.inf) <= target
        name = "eigen" if fits and cand["eigen"] < cand["chebyshev"] else "chebyshev"
    if name == "eigen":
        work, ops, kind = cand["eigen"], n, "unknowns diagonalised"
        if work > limit:
            raise _too_much("eigen", work, ops, kind, n, limit)
        return Plan(EigenDecomposition(H, M, hbar=hbar), "eigen", work, ops, "dense",
                    target, None, cand)
    work = cand["chebyshev"]
    if work > limit:
        raise _too_much("chebyshev", work, products, "products", n, limit)
    return Plan(cheb, "chebyshev", work, products, "products",
                cheb.tol if tolerance is None and propagator == "chebyshev" else target,
                None, cand)


def _cn_error(H, M, psi, dt: float, t_end: float, hbar: float) -> float:
    """Crank–Nicolson's phase error to leading order: a level E turns by E − E³dt²/12ħ²
    (:func:`~.evolution.cn_energy`), so after t the state is off by about
    (t dt²/12ħ³)‖A³φ‖/‖φ‖ (A = M^{−1/2}HM^{−1/2}, φ = M^{1/2}ψ), capped at 2. The packet's
    high-energy tail makes this pessimistic where E dt is not small."""
    m = np.real(M.diagonal())
    phi = np.sqrt(m) * psi
    v = phi
    for _ in range(3):
        v = (H @ (v / np.sqrt(m))) / np.sqrt(m)
    est = t_end * dt**2 / (12 * hbar**3) * float(np.linalg.norm(v) / np.linalg.norm(phi))
    return float(min(2.0, est))

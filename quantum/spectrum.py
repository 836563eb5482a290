"""The k lowest eigenpairs of Hψ = E Mψ, grouped into degenerate multiplets.

Solver choice (measured on this machine, 2 cores, scipy 1.17; numbers in README, "Eigen-solver"):

* H is Hermitian positive semi-definite and M positive definite, so a negative shift σ makes
  A = H − σM positive definite: shift-invert about σ < 0 is always safe, converges to the
  lowest levels first, and A can be factored without pivoting.
* SuperLU runs with one BLAS thread: its many small complex BLAS calls made a multi-threaded
  OpenBLAS factor a 40,962-unknown s = 1 problem 25× slower (28 s CPU against 1.0 s) on a
  busy machine, and every solve 3–9× slower.
* ``lanczos`` (the default above DENSE_LIMIT): a geometric nested-dissection ordering of the
  nodes (recursive median cuts along the principal axis, one-sided vertex separators), then
  SuperLU with that ordering and no pivoting — 4.2M instead of COLAMD's 7.2M factor entries on
  the 40,962-vertex icosphere, factored 3.5× faster — and a thick-restart *block* Lanczos
  iteration on M^{1/2}A^{-1}M^{1/2} (M is diagonal) with full re-orthogonalisation. The
  blocks make the solves 2.6–3× cheaper per vector (SuperLU's multi-right-hand-side solve)
  and the orthogonalisation BLAS-3, and a block of b ≥ 6 vectors resolves the exact
  degeneracies of symmetric meshes (icosahedral irreducible representations have dimension
  ≤ 6), which a single-vector Krylov method finds only through rounding. It is Hermitian
  for complex H too, where scipy's eigsh falls back to ARPACK's non-Hermitian Arnoldi.
* ``arpack``: the previous path (COLAMD SuperLU, scipy eigsh; non-Hermitian Arnoldi for
  complex H), kept as a reference. ``dense``: LAPACK on the full matrices (the automatic
  choice up to DENSE_LIMIT unknowns). ``slepc``: :mod:`quantum.slepc` (PETSc/SLEPc, MPI).
* Every path ends with a Rayleigh–Ritz step on H and M, so eigenvectors come back exactly
  M-orthonormal and degenerate clusters unmixed in the eigenbasis of the projected H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from classical.errors import CurvedspinError

__all__ = ["Multiplet", "lowest_eigenpairs", "group_multiplets", "default_shift",
           "block_lanczos", "nested_dissection", "ShiftInvert", "DENSE_LIMIT", "SOLVERS"]

DENSE_LIMIT = 1500


@dataclass(frozen=True)
class Multiplet:
    """A group of (nearly) degenerate eigenvalues: their mean energy and count."""

    energy: float
    multiplicity: int
    start: int  # index of the first member in the sorted eigenvalue list


def default_shift(H: sps.spmatrix, M: sps.spmatrix) -> float:
    """σ = −0.01 · tr H / (N tr M): below zero by a small fraction of the lowest level scale.

    tr H / tr M is the mean node stiffness (∝ N/area); dividing by N gives the scale
    (ħ²/2m)/area of the lowest nonzero levels, so σ sits safely below the spectrum
    (H PSD) without being so far down that the lowest levels converge slowly.
    """
    n = H.shape[0]
    trH = float(np.real(H.diagonal().sum()))
    trM = float(np.real(M.diagonal().sum()))
    return -0.01 * trH / (n * trM) if trH > 0 else -1e-3


SOLVERS = ("auto", "lanczos", "arpack", "dense", "slepc")
STALL_TOL = 1e-8   # block Lanczos: a stalled residual (relative to θ_max) accepted below this


def _one_blas_thread():
    """A context in which BLAS runs on one thread (see the module notes)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        from contextlib import nullcontext

        return nullcontext()
    return threadpool_limits(1, user_api="blas")


def nested_dissection(xyz: np.ndarray, A: sps.spmatrix, leaf: int = 32) -> np.ndarray:
    """A fill-reducing elimination order of the nodes of a surface graph, from their positions.

    The node set is cut at the median of its projection on the principal axis (of its
    coordinates' covariance); the nodes of the first half with a neighbour (a nonzero of A)
    in the second form the separator, ordered last, after the two halves ordered recursively.
    On a surface mesh a separator has O(√N) nodes, so the Cholesky/LU fill grows like N log N.
    Any permutation is correct; the geometry only decides how good it is.
    """
    A = sps.csr_matrix(A)
    n = A.shape[0]
    xyz = np.asarray(xyz, dtype=float).reshape(n, -1)
    indptr, indices = A.indptr, A.indices
    mark = np.zeros(n, dtype=bool)
    order: list[np.ndarray] = []
    stack: list[tuple[np.ndarray, bool]] = [(np.arange(n), False)]
    while stack:                      # explicit stack: (nodes, separator already placed?)
        S, done = stack.pop()
        if done or len(S) <= leaf:
            order.append(S)
            continue
        X = xyz[S] - xyz[S].mean(axis=0)
        axis = np.linalg.eigh(X.T @ X)[1][:, -1]
        proj = X @ axis
        first = proj < np.median(proj)
        if not first.any() or first.all():          # coincident nodes: no geometric cut
            order.append(S)
            continue
        a, rest = S[first], S[~first]
        mark[rest] = True
        cnt = indptr[a + 1] - indptr[a]
        start = np.repeat(indptr[a] - np.cumsum(cnt) + cnt, cnt)
        nb = indices[np.arange(cnt.sum()) + start]
        hit = np.zeros(len(a), dtype=bool)
        np.logical_or.at(hit, np.repeat(np.arange(len(a)), cnt), mark[nb])
        mark[rest] = False
        # pushed in reverse: first half, second half, then its separator
        stack.extend([(a[hit], True), (rest, False), (a[~hit], False)])
    return np.concatenate(order)


class NotConverged(CurvedspinError):
    """An iterative eigen-solver stopped before its tolerance."""


class ShiftInvert:
    """x ↦ (H − σM)⁻¹ x by SuperLU, for one vector or a block.

    ``coords`` (node positions) select the nested-dissection ordering and no pivoting (A is
    positive definite for σ below the spectrum); without them, SuperLU's COLAMD with partial
    pivoting.
    """

    def __init__(self, H: sps.spmatrix, M: sps.spmatrix, sigma: float,
                 coords: np.ndarray | None = None) -> None:
        A = sps.csc_matrix(H - sigma * M)
        self.shape, self.dtype = A.shape, A.dtype
        with _one_blas_thread():
            if coords is None:
                self.perm = None
                self.lu = spla.splu(A)
            else:
                p = nested_dissection(coords, A)
                self.perm, self.iperm = p, np.argsort(p)
                self.lu = spla.splu(sps.csc_matrix(A[p][:, p]), permc_spec="NATURAL",
                                    diag_pivot_thresh=0.0, options={"SymmetricMode": True})

    @property
    def fill(self) -> int:
        """Entries of the L and U factors."""
        return int(self.lu.L.nnz + self.lu.U.nnz)

    def solve(self, x: np.ndarray) -> np.ndarray:
        """A⁻¹x (call it inside one-BLAS-thread context, as lowest_eigenpairs does)."""
        if self.perm is None:
            return self.lu.solve(np.asarray(x, dtype=self.dtype))
        y = self.lu.solve(np.ascontiguousarray(x[self.perm], dtype=self.dtype))
        return y[self.iperm]


def _rayleigh_ritz(H: sps.spmatrix, M: sps.spmatrix, v: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of H and M projected on span(v), back in the full space (M-orthonormal)."""
    G = v.conj().T @ (M @ v)
    Hr = v.conj().T @ (H @ v)
    wr, c = sla.eigh(0.5 * (Hr + Hr.conj().T), 0.5 * (G + G.conj().T))
    return wr, v @ c


def block_lanczos(op: ShiftInvert, mass: np.ndarray, nev: int, *, block: int = 8,
                  tol: float = 1e-10, max_restarts: int = 100, seed: int = 20261212,
                  info: dict | None = None, basis_factor: float = 2.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The nev largest eigenpairs θ of the Hermitian T = D A⁻¹ D (D = M^{1/2} diagonal).

    Thick-restart block Lanczos (Krylov–Schur form) with two-pass classical Gram–Schmidt
    against the whole basis: a basis of up to m ≈ 2·nev vectors is grown ``block`` vectors at
    a time; after Rayleigh–Ritz on the projected matrix its nev + block best Ritz vectors
    and the residual block are kept. Converged when every wanted Ritz pair has
    ‖T y − θ y‖ ≤ tol·θ_max. Returns (θ descending, the vectors x = D⁻¹y of Hψ = λMψ with
    λ = σ + 1/θ), x M-orthonormal.
    """
    n = op.shape[0]
    d = np.sqrt(np.asarray(mass, dtype=float))
    dtype = np.result_type(op.dtype, np.float64)
    b = max(1, min(block, n // 4))
    keep = nev + b
    m = max(int(basis_factor * nev), keep + 4 * b)
    m = min(b * (-(-m // b)), n - b)
    if keep + b > m:
        raise CurvedspinError(f"{nev} eigenpairs of {n} unknowns: too many for block "
                              "Lanczos (use the dense solver)")
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, b))
    if dtype.kind == "c":
        X = X + 1j * rng.standard_normal((n, b))
    V = np.empty((n, m + b), dtype=dtype, order="F")
    V[:, :b] = np.linalg.qr(X)[0]
    T = np.zeros((m + b, m), dtype=dtype)
    cols = b                                   # basis vectors so far; the last block is open
    info = {} if info is None else info
    info.update(block=b, basis=m, solves=0, restarts=0)
    history: list[float] = []
    for restart in range(max_restarts + 1):
        info["restarts"] = restart
        while cols <= m:
            W = d[:, None] * op.solve(d[:, None] * V[:, cols - b:cols])
            info["solves"] += b
            Vb = V[:, :cols]
            # (Wᴴ V)ᴴ conjugates the thin block, not a copy of the whole basis
            before = np.linalg.norm(W, axis=0)
            h = (W.conj().T @ Vb).conj().T
            W -= Vb @ h
            # a second pass only where the first cancelled much of the block (the DGKS
            # criterion, η = 1/√2): that is where rounding leaves W off orthogonal
            if np.any(np.linalg.norm(W, axis=0) < 0.7071 * before):
                h2 = (W.conj().T @ Vb).conj().T
                W -= Vb @ h2
                h += h2
                info["second_passes"] = info.get("second_passes", 0) + 1
            Q, R = np.linalg.qr(W)
            # a (near) rank-deficient block: an invariant subspace was found; continue
            # with fresh random directions orthogonal to the basis
            small = np.abs(np.diag(R)) <= 1e-12 * max(1.0, np.abs(h).max())
            if small.any():
                Z = rng.standard_normal((n, int(small.sum()))).astype(dtype)
                for _pass in range(2):
                    Z -= Vb @ (Z.conj().T @ Vb).conj().T
                    Z -= Q[:, ~small] @ (Z.conj().T @ Q[:, ~small]).conj().T
                Q[:, small] = np.linalg.qr(Z)[0]
                R[small, :] = 0.0
            T[:cols, cols - b:cols] = h
            T[cols:cols + b, cols - b:cols] = R
            V[:, cols:cols + b] = Q
            cols += b
        cols -= b                              # basis V[:, :cols]; residual block after it
        Tm = T[:cols, :cols]
        theta, S = np.linalg.eigh(0.5 * (Tm + Tm.conj().T))
        theta, S = theta[::-1], S[:, ::-1]     # descending: the lowest λ first
        resid = np.linalg.norm(T[cols:cols + b, cols - b:cols] @ S[cols - b:cols, :nev],
                               axis=0)
        # relative to ‖T‖ = θ_max, as the rounding floor of the restarts is (a residual
        # relative to each θ_i stalls near 1e-8 for the smallest θ on fine grids)
        worst = float(np.max(resid)) / theta[0]
        history.append(worst)
        # a stall at the rounding floor (seen at 1.6e-9 on the latitude-longitude grid,
        # whose polar cells make M badly conditioned) is accepted below STALL_TOL once 8
        # restarts have not halved the residual: the eigenvalue error is O(r²/gap), far
        # below 1e-14 relative; without this the restarts ran on to max_restarts and then
        # to the ARPACK fallback (15 s of the 20 s grid-128 solve)
        stalled = (len(history) > 16 and worst <= STALL_TOL
                   and min(history[-8:]) > 0.5 * min(history[-16:-8]))
        if np.all(resid <= tol * theta[0]) or stalled:
            if stalled:
                info["stalled_at"] = worst
            x = (V[:, :cols] @ S[:, :nev]) / d[:, None]
            return theta[:nev], x
        # thick restart: Ritz vectors, then the residual block; T in arrow form. The kept
        # set must not cut a cluster of close Ritz values (convergence stalls there)
        p = nev + b
        while p < cols - 3 * b and theta[p - 1] - theta[p] < 1e-3 * abs(theta[p - 1]):
            p += 1
        Y = V[:, :cols] @ S[:, :p]
        V[:, :p] = Y
        V[:, p:p + b] = V[:, cols:cols + b]
        coupling = T[cols:cols + b, cols - b:cols] @ S[cols - b:cols, :p]
        T[:] = 0.0
        T[:p, :p] = np.diag(theta[:p])
        T[p:p + b, :p] = coupling
        T[:p, p:p + b] = coupling.conj().T
        cols = p + b
    raise NotConverged(f"block Lanczos did not converge in {max_restarts} restarts "
                       f"(largest relative residual {np.max(resid) / theta[0]:.1e})")


def lowest_eigenpairs(H: sps.spmatrix, M: sps.spmatrix, k: int, *,
                      sigma: float | None = None, tol: float = 0.0,
                      solver: str = "auto", coords: np.ndarray | None = None,
                      info: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The k lowest eigenvalues (sorted, real) and M-orthonormal eigenvectors (columns).

    ``solver``: auto (dense up to DENSE_LIMIT unknowns, else lanczos), lanczos, arpack,
    dense or slepc (see the module notes). ``coords`` (N, 3) node positions give the
    lanczos path its nested-dissection ordering (else COLAMD). ``tol`` is the relative
    residual tolerance (0: 1e-8 for lanczos, machine precision for ARPACK). ``info``, if
    given, receives timings and solver details. The shift σ (default
    :func:`default_shift`) must lie below the spectrum.
    """
    n = H.shape[0]
    if not 1 <= k <= n:
        raise CurvedspinError(f"k must be between 1 and the number of unknowns ({n}), got {k}")
    if solver not in SOLVERS:
        raise CurvedspinError(f"unknown solver {solver!r} (known: {', '.join(SOLVERS)})")
    info = {} if info is None else info
    real = H.dtype.kind != "c" or not np.any(H.data.imag)
    if real:
        H = sps.csr_matrix(H.real) if H.dtype.kind == "c" else H
        M = sps.csr_matrix(M.real) if M.dtype.kind == "c" else M
    if solver == "auto":
        solver = "dense" if n <= DENSE_LIMIT or k >= n - 1 else "lanczos"
    if solver != "dense" and k >= n - 1:
        raise CurvedspinError(f"k = {k} of {n} unknowns: use the dense solver")
    info["solver"] = solver
    if solver == "dense":
        w, v = sla.eigh(H.toarray(), M.toarray(), subset_by_index=(0, k - 1))
        return w, v
    if sigma is None:
        sigma = default_shift(H, M)
    # a few eigenpairs beyond k: a Krylov method can miss a member of the (2l+1)-fold
    # cluster that the k-th level cuts through (seen with ARPACK on the mesh, s = 3/2,
    # k = 20); the buffer makes the k-th value the k-th of a converged, larger set
    nev = min(n - 2, k + max(6, k // 4))
    if solver == "slepc":
        from .slepc import eigensolve

        w, v = eigensolve(H, M, k, sigma)
        return w, v
    with _one_blas_thread():
        return _shift_invert_solve(H, M, k, nev, sigma, tol, solver, coords, info)


def _shift_invert_solve(H: sps.spmatrix, M: sps.spmatrix, k: int, nev: int, sigma: float,
                        tol: float, solver: str, coords: np.ndarray | None, info: dict
                        ) -> tuple[np.ndarray, np.ndarray]:
    import time

    n = H.shape[0]
    t0 = time.perf_counter()
    diagonal = M.nnz <= n and bool(np.all(M.diagonal().real > 0))
    use_nd = solver == "lanczos" and coords is not None and sigma < 0
    op = ShiftInvert(H, M, sigma, coords if use_nd else None)
    t1 = time.perf_counter()
    info.update(factor_s=t1 - t0, fill=op.fill, ordering="nested dissection" if use_nd
                else "COLAMD", sigma=sigma)
    v = None
    if solver == "lanczos" and diagonal:
        # residual 1e-10·θ_max: eigenvalue errors ≲ r²/gap, measured ≤ 1e-14 relative against
        # ARPACK at machine precision (s = 0, 1/2, 1, 2 on icospheres and grids)
        try:
            _, v = block_lanczos(op, M.diagonal().real, nev, tol=tol or 1e-10, info=info)
        except NotConverged as exc:       # never seen in the tests; ARPACK as a safety net
            info["fallback"] = f"arpack ({exc})"
    if v is None:
        calls = [0]

        def matvec(x: np.ndarray) -> np.ndarray:
            calls[0] += 1
            return op.solve(x)

        lin = spla.LinearOperator(H.shape, matvec=matvec, dtype=op.dtype)
        rng = np.random.default_rng(20261212)
        v0 = rng.standard_normal(n) + (1j * rng.standard_normal(n) if H.dtype.kind == "c"
                                       else 0)
        w, v = spla.eigsh(H, nev, M=M, sigma=sigma, OPinv=lin, which="LM", tol=tol, v0=v0)
        v = v[:, np.argsort(np.real(w))]
        info["solves"] = calls[0]
    t2 = time.perf_counter()
    # M-orthonormalise and unmix: Arnoldi (complex case) returns vectors orthonormal only to
    # its tolerance, and degenerate clusters may come back mixed
    wr, vr = _rayleigh_ritz(H, M, v)
    info.update(iterate_s=t2 - t1, rayleigh_ritz_s=time.perf_counter() - t2)
    return wr[:k], vr[:, :k]


def group_multiplets(eigenvalues: np.ndarray, rtol: float = 1e-2,
                     atol: float = 1e-12) -> list[Multiplet]:
    """Group sorted eigenvalues: consecutive values closer than rtol·|E| + atol are one level.

    The default rtol = 1e-2 is above the splitting a second-order discretisation leaves in
    a (2l+1)-fold multiplet at the default resolutions (≲ 3e-3 relative) and below the
    relative gap between neighbouring levels of the low spectrum (≥ 0.1 for l ≤ 20).
    """
    E = np.asarray(eigenvalues, dtype=float)
    groups: list[Multiplet] = []
    start = 0
    for i in range(1, len(E) + 1):
        if i == len(E) or E[i] - E[i - 1] > rtol * max(abs(E[i]), abs(E[i - 1])) + atol:
            members = E[start:i]
            groups.append(Multiplet(float(members.mean()), len(members), start))
            start = i
    return groups

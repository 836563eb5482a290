"""The k lowest eigenpairs of Hψ = E Mψ, grouped into degenerate multiplets.

Solver choice (measured on this machine, 2 cores, scipy 1.17; see README):

* H is Hermitian positive semi-definite and M positive definite, so a negative shift σ makes
  H − σM positive definite: shift-invert about σ < 0 is always safe and converges to the
  lowest levels first.
* The factorisation is SuperLU with its default COLAMD ordering. On the 40,962-vertex
  icosphere (s = 1) it factored in 1.4 s with 7.2M fill, against 44 s for MMD_AT_PLUS_A with
  partial pivoting (4.0 s with symmetric-mode pivoting, 5.1M fill) — the opposite of what the
  2D grid in NOTES.md suggests, so it is the measured default here.
* scipy's eigsh sends complex Hermitian problems to ARPACK's non-Hermitian (Arnoldi) driver;
  that is still the fastest robust option measured (LOBPCG with the same factorisation as a
  preconditioner was 9× slower and lost accuracy on the (2l+1)-fold clusters). Real problems
  (s = 0) use the symmetric Lanczos driver. Small problems (≤ 1500 unknowns) are solved dense.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from classical.errors import CurvedspinError

__all__ = ["Multiplet", "lowest_eigenpairs", "group_multiplets", "default_shift",
           "DENSE_LIMIT"]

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


def lowest_eigenpairs(H: sps.spmatrix, M: sps.spmatrix, k: int, *,
                      sigma: float | None = None, tol: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The k lowest eigenvalues (sorted, real) and M-orthonormal eigenvectors (columns).

    ``tol`` is ARPACK's relative tolerance (0: machine precision).
    """
    n = H.shape[0]
    if not 1 <= k <= n:
        raise CurvedspinError(f"k must be between 1 and the number of unknowns ({n}), got {k}")
    real = H.dtype.kind != "c" or not np.any(H.data.imag)
    if real:
        H = sps.csr_matrix(H.real) if H.dtype.kind == "c" else H
        M = sps.csr_matrix(M.real) if M.dtype.kind == "c" else M
    if n <= DENSE_LIMIT or k >= n - 1:
        w, v = sla.eigh(H.toarray(), M.toarray(), subset_by_index=(0, k - 1))
        return w, v
    if sigma is None:
        sigma = default_shift(H, M)
    lu = spla.splu(sps.csc_matrix(H - sigma * M))
    op = spla.LinearOperator(H.shape, matvec=lu.solve, dtype=H.dtype)
    # A few eigenpairs beyond k: Arnoldi can miss a member of the (2l+1)-fold cluster that
    # the k-th level cuts through (seen on the mesh with s = 3/2, k = 20); the buffer makes
    # the k-th value the k-th of a converged, larger set. A seeded start vector makes runs
    # reproducible.
    nev = min(n - 2, k + max(6, k // 4))
    rng = np.random.default_rng(20261212)
    v0 = rng.standard_normal(n) + (1j * rng.standard_normal(n) if H.dtype.kind == "c" else 0)
    w, v = spla.eigsh(H, nev, M=M, sigma=sigma, OPinv=op, which="LM", tol=tol, v0=v0)
    w = np.real(w)
    order = np.argsort(w)[:k]
    w, v = w[order], v[:, order]
    # M-orthonormalise: Arnoldi (complex case) returns vectors that are orthonormal only
    # to the convergence tolerance, and degenerate clusters may come back mixed
    G = v.conj().T @ (M @ v)
    G = 0.5 * (G + G.conj().T)
    Hr = v.conj().T @ (H @ v)
    Hr = 0.5 * (Hr + Hr.conj().T)
    wr, c = sla.eigh(Hr, G)
    return wr, v @ c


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

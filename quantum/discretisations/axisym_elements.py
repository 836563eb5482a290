"""The polynomial bases of the axisymmetric solver: poles, walls and spectral elements.

A non-periodic profile (:mod:`.axisym_basis`) is solved in x ∈ [−1, 1], linear in t. Each end
of the t-range is a pole (ρ = 0), a Dirichlet wall or a Neumann wall (ρ > 0), and the basis
builds the behaviour there into its functions:

* **Pole** of block m: f ∼ r^e, e = |m − σ(pole)| (σ = sω_φ, plus qA_φ/ħ with a field), and
  the measure ρ√g_tt dt has a simple zero (ρ does): factor (1 ∓ x)^e, weight exponent 2e + 1.
* **Dirichlet wall**: f = 0 there, f' ≠ 0 in general: factor (1 ∓ x), and the measure has
  no zero (ρ > 0): weight exponent 2·1 + 0 = 2.
* **Neumann wall**: f'(wall) = 0 is the natural condition of the weak form (D_t ψ = ∂_t ψ,
  as ω = ω_φ dφ has no dt part, so the boundary term of ∫ D̄ψ̄·Dχ vanishes exactly when
  f' = 0): plain polynomials, factor 1, weight exponent 0.

With a single element the basis is f_j = (1 − x)^{e_1}(1 + x)^{e_0} p_j(x), p_j orthonormal
for the Jacobi weight (1 − x)^{w_1}(1 + x)^{w_0} (e_0, w_0 at the first end): the mass
matrix is the identity perturbed by the smooth positive factor left of the measure (for poles
exactly the basis of the closed surfaces, unchanged).

**Spectral elements.** A profile that is only C¹ (a spherical cap joined to a cone: ρ'' jumps,
K = 1/a² on one side and 0 on the other) has eigenfunctions that are C¹ but not C² at the
joint, so one polynomial over the whole range converges only algebraically. The range is cut
at the profile's ``breaks`` into elements, each mapped to ξ ∈ [−1, 1] (x linear in ξ). An
interior joint is treated like a Dirichlet end by the element's "bubbles" (factor (1 ∓ ξ),
weight 2), and one vertex function per joint, equal to 1 there and 0 on every other element,
carries the value: on the element left of the joint ((1 + ξ)/2)^{e_left}, on the one right of
it ((1 − ξ)/2)^{e_right}, where e is that element's other end's exponent (1 at a joint). On each
element the span is then the factor of its outer end times all polynomials of degree ≤ n_k
(n_k + 1 for an element between two joints): the Galerkin space is the C⁰ piecewise-polynomial
space with the end behaviour built in. The longest element gets n polynomials, a shorter one
n_k = ⌈n·h_k/h_max⌉ (at least min(n, 16)): the local wavelength is the same on both sides of a
joint, so the degree per unit length is what has to match (the capped cone's cap, 0.72 long
against 11 on the cone out to r = 12, needs 16, not 160). Only C⁰ continuity is imposed;
the weak form makes the flux ρf'/√g_tt continuous at the joint in the limit, and the levels
converge spectrally again (each element's data are analytic). The basis is ordered vertices
first, then the bubbles by relative degree j/n_k (element order within a tie), so that the
last coefficients are the highest degrees of every element; the solver's coefficient-tail
test reads the top n_k/8 of each element (``tail_rows``). Gauss–Legendre quadrature on each
element with 2n + e_0 + e_1 + 32 nodes (as for one element, n that of the longest) integrates
the polynomial parts exactly and the analytic factors to rounding.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    from .axisym_basis import _Coupling, _Profile

__all__ = ["AxisymError", "PolynomialBasis", "jacobi_orthonormal", "assemble"]

_MIN_ELEMENT = 16           # polynomials on an element, at least (a short element)
_SHARED_ENTRIES = 8         # point sets whose m-free element values are kept (a few MiB each)
_SHARED_BYTES = 1 << 24     # ... if their values take at most 16 MiB


class AxisymError(InputError):
    """The axisymmetric solver cannot treat this input (one-line message)."""


def jacobi_orthonormal(n: int, alpha: float | np.ndarray, beta: float | np.ndarray,
                       x: np.ndarray, derivative: bool = True
                       ) -> tuple[np.ndarray, np.ndarray | None]:
    """p_j(x), j < n, orthonormal for the weight (1 − x)^α (1 + x)^β on [−1, 1], and p_j'.

    Three-term recurrence of the Jacobi matrix (stable upward in j), differentiated for p_j';
    shape (n, len(x)). α and β may be arrays (one value per member of a batch): the shape is
    then (batch, n, len(x)) and the batch shares each step's vector operations, which is what
    the cost is at these sizes (a few μs per operation, whatever the length).

    Parameters
    ----------
    n
        Number of polynomials (degrees 0 … n − 1).
    alpha, beta
        The weight's exponents at x = 1 and x = −1 (scalars or equal-length arrays).
    x
        Evaluation points in [−1, 1].
    derivative
        Also return the derivatives d p_j/dx.

    Returns
    -------
    (P, D)
        Values and derivatives (None without ``derivative``).
    """
    x = np.asarray(x, dtype=float).ravel()
    scalar = np.ndim(alpha) == 0 and np.ndim(beta) == 0
    alpha, beta = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (alpha, beta))
    alpha, beta = np.broadcast_arrays(alpha, beta)
    ab = (alpha + beta)[:, None]
    log_mu0 = np.array([(p + q + 1) * math.log(2.0) + math.lgamma(p + 1) + math.lgamma(q + 1)
                        - math.lgamma(p + q + 2) for p, q in zip(alpha, beta, strict=True)])
    al, be = alpha[:, None], beta[:, None]
    j = np.arange(n + 1, dtype=float)
    two = 2 * j + ab
    with np.errstate(divide="ignore", invalid="ignore"):
        diag = (be**2 - al**2) / (two * (two + 2))
        off = np.sqrt(4 * j * (j + al) * (j + be) * (j + ab)
                      / (two**2 * (two + 1) * (two - 1)))
        inv = 1.0 / off          # inv[:, 0] = ∞ is never used
    diag[:, 0] = (beta - alpha) / (alpha + beta + 2)
    # the Neumann weight (0, 0) has j + α + β = 0 at j = 0 only in the unused off[:, 0]
    # columns (one coefficient per batch member and step), shaped to broadcast over x
    diag, off, inv = (np.ascontiguousarray(c.T)[:, :, None] for c in (diag, off, inv))
    batch = len(alpha)
    P = np.empty((n, batch, x.size))
    P[0] = np.exp(-0.5 * log_mu0)[:, None]
    D = None
    if derivative:
        D = np.empty((n, batch, x.size))
        D[0] = 0.0
    for i in range(n - 1):
        # x p_i = off_{i+1} p_{i+1} + diag_i p_i + off_i p_{i−1}
        xi = x - diag[i]
        nxt = xi * P[i]
        if i:
            nxt -= off[i] * P[i - 1]
        np.multiply(nxt, inv[i + 1], out=P[i + 1])
        if derivative:
            nd = xi * D[i]
            nd += P[i]
            if i:
                nd -= off[i] * D[i - 1]
            np.multiply(nd, inv[i + 1], out=D[i + 1])
    P = P.transpose(1, 0, 2)
    D = D.transpose(1, 0, 2) if derivative else None
    if scalar:
        return P[0], (D[0] if derivative else None)
    return P, D


def _factor(e_right: np.ndarray, e_left: np.ndarray, xi: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """(1 − ξ)^{e_right} (1 + ξ)^{e_left} and its logarithmic derivative, shapes
    (blocks, 1, len(ξ)) for exponent columns (blocks, 1); an exponent 0 is no factor (also
    at ξ = ±1, where 0·log 0 would be NaN)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        logw = (np.where(e_right > 0, e_right * np.log1p(-xi), 0.0)
                + np.where(e_left > 0, e_left * np.log1p(xi), 0.0))
        dlog = (np.where(e_left > 0, e_left / (1 + xi), 0.0)
                - np.where(e_right > 0, e_right / (1 - xi), 0.0))
    return np.exp(logw)[:, None, :], dlog[:, None, :]


class PolynomialBasis:
    """The basis of a non-periodic profile: poles and walls at its ends, spectral elements
    between its breaks (module doc). ``n`` polynomials on the longest element, and on each
    other one in proportion to its length (at least min(n, 16)), since the local wavelength
    is the same on both sides of a joint; ``size`` basis functions in all (the bubbles and
    one vertex per joint)."""

    def __init__(self, profile: _Profile, spin: Fraction, n: int, coupling: _Coupling) -> None:
        self.profile, self.spin, self.n = profile, spin, n
        self.coupling = coupling
        self.ends = profile.ends
        self.xb = profile.x_breaks                  # element boundaries in x, −1 … 1
        self.n_el = len(self.xb) - 1
        lengths = np.diff(self.xb)
        self.n_k = [max(min(n, _MIN_ELEMENT), math.ceil(n * h / lengths.max() - 1e-9))
                    for h in lengths]
        # vertices first, then the bubbles by relative degree j/n_k (ties: element order)
        order = sorted((j / nk, k, j) for k, nk in enumerate(self.n_k) for j in range(nk))
        self._cols = [np.empty(nk, dtype=int) for nk in self.n_k]
        for pos, (_, k, j) in enumerate(order):
            self._cols[k][j] = self.n_el - 1 + pos
        self.size = sum(self.n_k) + self.n_el - 1
        # an element without a pole has the same functions for every block: its values (per
        # point set) and its K, M and scalar-term matrices (per grid) are computed once
        self._shared_values: dict[tuple, tuple] = {}
        self._shared_matrices: dict[tuple, tuple] = {}

    def _m_free(self, k: int) -> bool:
        """True when element k has no pole at its ends: its functions do not depend on m."""
        return not ((k == 0 and self.ends[0] == "pole")
                    or (k == self.n_el - 1 and self.ends[1] == "pole"))

    def _element_shared(self, k: int, exps: np.ndarray, wts: np.ndarray, xi: np.ndarray,
                        derivative: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``_element``; for an element without a pole evaluated for one block and kept per
        point set (values of shape (1, len(ξ), columns), read-only, broadcasting over the
        blocks), since the recurrence of its n polynomials is the cost (337–402 calls for
        201 blocks before)."""
        if not self._m_free(k):
            return self._element(k, exps, wts, xi, derivative)
        key = (k, derivative, xi.tobytes())
        hit = self._shared_values.get(key)
        if hit is None:
            hit = self._element(k, exps[:1], wts[:1], xi, derivative)
            if hit[1].nbytes > _SHARED_BYTES:
                return hit        # a large point set (a plot): keeping it would double memory
            for a in hit:
                if a is not None:
                    a.setflags(write=False)
            if len(self._shared_values) >= _SHARED_ENTRIES:
                self._shared_values.pop(next(iter(self._shared_values)))
            self._shared_values[key] = hit
        return hit

    def exponents(self, m: Fraction) -> tuple[int, int]:
        """(e_1, e_0): the exponents of the factors (1 − x)^{e_1}(1 + x)^{e_0} at the last
        and the first end (|m − s|, |m + s| at poles for the spin alone; 1 at a Dirichlet
        wall, 0 at a Neumann wall)."""
        first, last = self.coupling.pole_charges
        out = []
        for kind, charge in ((self.ends[1], last), (self.ends[0], first)):
            if kind != "pole":
                out.append(1 if kind == "dirichlet" else 0)
                continue
            e = abs(m - charge)
            if e.denominator != 1:
                raise AxisymError(f"m = {m} is not in s + ℤ (s = {self.spin})")
            out.append(int(e))
        return out[0], out[1]

    def _weights(self, m: Fraction) -> tuple[int, int]:
        """The Jacobi weight exponents at the last and the first end: 2e + 1 at a pole (the
        measure's zero), 2e at a wall."""
        a, b = self.exponents(m)
        return (2 * a + (self.ends[1] == "pole"), 2 * b + (self.ends[0] == "pole"))

    def quadrature_size(self, m: Fraction) -> int:
        """Gauss nodes per element (each element gets as many as the longest needs)."""
        a, b = self.exponents(m)
        nq = 2 * self.n + a + b + 32
        return -(-nq // 32) * 32  # rounded up: neighbouring m share one geometry evaluation

    def quadrature_nodes(self, m: Fraction) -> int:
        """Gauss nodes in all (every element)."""
        return self.n_el * self.quadrature_size(m)

    def values(self, m: Fraction, x: np.ndarray, derivative: bool = False
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """Basis values (and d/dt) at x ∈ [−1, 1]; shape (len(x), size)."""
        return self.values_many([m], x, derivative)[0]

    def _element(self, k: int, exps: np.ndarray, wts: np.ndarray, xi: np.ndarray,
                 derivative: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Element k's functions at its local points ξ for every block: (global columns,
        values (blocks, len(ξ), columns), d/dt or None); its bubbles, then the vertex
        functions of its joints (1 at the joint, the element's other end's factor)."""
        nb = len(exps)
        one = np.ones((nb, 1))
        last, first = k == self.n_el - 1, k == 0
        # exponents and weights of this element's ends: the outer ends' or a joint's
        e_r = exps[:, :1] if last else one
        e_l = exps[:, 1:] if first else one
        w_r = wts[:, 0] if last else 2 * one[:, 0]
        w_l = wts[:, 1] if first else 2 * one[:, 0]
        dxi_dt = (2 / (self.xb[k + 1] - self.xb[k])) * (2 / self.profile.L)
        P, D = jacobi_orthonormal(self.n_k[k], w_r, w_l, xi, derivative)
        w, dlog = _factor(e_r, e_l, xi)
        F = [(P * w).transpose(0, 2, 1)]
        dF = None
        with np.errstate(divide="ignore", invalid="ignore"):
            if derivative:
                dF = [((D + dlog * P) * (w * dxi_dt)).transpose(0, 2, 1)]
            cols = [self._cols[k]]
            for joint, base, e, sign in ((k - 1, 0.5 * (1 - xi), e_r, -1.0),
                                         (k, 0.5 * (1 + xi), e_l, 1.0)):
                if not 0 <= joint < self.n_el - 1:
                    continue
                cols.append(np.array([joint]))
                F.append(np.where(e > 0, base[None, :] ** e, 1.0)[:, :, None])
                if derivative:
                    dv = np.where(e > 0, e * base[None, :] ** (e - 1), 0.0)
                    dF.append((sign * 0.5 * dxi_dt * dv)[:, :, None])
        return (np.concatenate(cols), np.concatenate(F, axis=2),
                np.concatenate(dF, axis=2) if derivative else None)

    def _local(self, x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The points of x in element k (indices) and their local coordinates ξ."""
        elem = np.clip(np.searchsorted(self.xb, x, side="right") - 1, 0, self.n_el - 1)
        sel = np.flatnonzero(elem == k)
        lo, hi = self.xb[k], self.xb[k + 1]
        return sel, np.clip(2 * (x[sel] - lo) / (hi - lo) - 1, -1.0, 1.0)

    def values_many(self, ms: list[Fraction], x: np.ndarray, derivative: bool = False
                    ) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """``values`` of several blocks at the same points, in one batched recurrence per
        element (derivatives only at points inside the elements)."""
        x = np.asarray(x, dtype=float).ravel()
        exps = np.array([self.exponents(m) for m in ms], dtype=float).reshape(-1, 2)
        wts = np.array([self._weights(m) for m in ms], dtype=float).reshape(-1, 2)
        if self.n_el == 1:
            # one element: the bubbles are the whole basis (the closed surfaces' basis)
            P, D = jacobi_orthonormal(self.n, wts[:, 0], wts[:, 1], x, derivative)
            w, dlog = _factor(exps[:, :1], exps[:, 1:], x)
            F = (P * w).transpose(0, 2, 1)
            if not derivative:
                return [(f, None) for f in F]
            with np.errstate(divide="ignore", invalid="ignore"):
                dF = ((D + dlog * P) * (w * (2 / self.profile.L))).transpose(0, 2, 1)
            return list(zip(F, dF, strict=True))
        nb = len(ms)
        F = np.zeros((nb, x.size, self.size))
        dF = np.zeros((nb, x.size, self.size)) if derivative else None
        for k in range(self.n_el):
            sel, xi = self._local(x, k)
            if not sel.size:
                continue
            cols, Fk, dFk = self._element_shared(k, exps, wts, xi, derivative)
            F[:, sel[:, None], cols[None, :]] = Fk
            if derivative:
                dF[:, sel[:, None], cols[None, :]] = dFk
        if not derivative:
            return [(f, None) for f in F]
        return list(zip(F, dF, strict=True))

    def matrices(self, m: Fraction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kinetic, potential, mass) matrices of block m, without the factor ħ²/2m."""
        return self.matrices_many([m])[0]

    def matrices_many(self, ms: list[Fraction]
                      ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``matrices`` of several blocks: one quadrature grid (the largest they need; more
        Gauss nodes only integrate more accurately) and one batched basis evaluation; with
        several elements each is assembled on its own columns and added in."""
        nq = max(self.quadrature_size(m) for m in ms)
        x, t, wt, rho, sg, om = self.profile.grid("legendre", nq)
        sig, w = self.coupling.on_grid("legendre", nq, t, om)
        if self.n_el == 1:
            return [assemble(F, dF, wt, rho, sg, sig, float(m), w)
                    for m, (F, dF) in zip(ms, self.values_many(ms, x, derivative=True),
                                          strict=True)]
        exps = np.array([self.exponents(m) for m in ms], dtype=float).reshape(-1, 2)
        wts = np.array([self._weights(m) for m in ms], dtype=float).reshape(-1, 2)
        out = [tuple(np.zeros((self.size, self.size)) for _ in range(3)) for _ in ms]
        for k in range(self.n_el):
            sel = np.arange(k * nq, (k + 1) * nq)          # the grid is element by element
            lo, hi = self.xb[k], self.xb[k + 1]
            xi = 2 * (x[sel] - lo) / (hi - lo) - 1
            ws = None if w is None else w[sel]
            cols, Fk, dFk = self._element_shared(k, exps, wts, xi, True)
            ix = np.ix_(cols, cols)
            if self._m_free(k):
                # K, M and the scalar term's part of V are the same for every block
                key = (k, nq)
                if key not in self._shared_matrices:
                    self._shared_matrices[key] = _kinetic_mass(Fk[0], dFk[0], wt[sel],
                                                               rho[sel], sg[sel], ws)
                Kk, Wk, Mk = self._shared_matrices[key]
                for i, m in enumerate(ms):
                    Vk = _potential(Fk[0], wt[sel], rho[sel], sg[sel], sig[sel], float(m), Wk)
                    for total, part in zip(out[i], (Kk, Vk, Mk), strict=True):
                        total[ix] += part
                continue
            for i, m in enumerate(ms):
                parts = assemble(Fk[i], dFk[i], wt[sel], rho[sel], sg[sel], sig[sel],
                                 float(m), ws)
                for total, part in zip(out[i], parts, strict=True):
                    total[ix] += part
        return out

    def tail_rows(self) -> np.ndarray:
        """The coefficient rows of the highest n_k/8 (≥ 2) degrees of every element."""
        return np.concatenate([c[-max(2, len(c) // 8):] for c in self._cols])

    def to_x(self, t: np.ndarray) -> np.ndarray:
        """Chart t → x ∈ [−1, 1] (AxisymError outside the chart)."""
        p = self.profile
        x = 2 * (np.asarray(t, dtype=float) - p.t0) / p.L - 1
        if np.any(np.abs(x) > 1 + 1e-12):
            raise AxisymError(f"t outside the chart [{p.t0:.6g}, {p.t1:.6g}]")
        return np.clip(x, -1.0, 1.0)


def assemble(F: np.ndarray, dF: np.ndarray, wt: np.ndarray, rho: np.ndarray, sg: np.ndarray,
             sig: np.ndarray, m: float, w: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """∫ f_i' f_j' ρ/√g_tt, ∫ f_i f_j [(m − σ)² √g_tt/ρ + W ρ√g_tt], ∫ f_i f_j ρ√g_tt (all
    dt), σ = sω_φ (+ qA_φ/ħ) the azimuthal charge and W the scalar term (if any), both at
    the nodes.

    Parameters
    ----------
    F, dF
        Basis values and t-derivatives at the quadrature nodes, shape (nodes, size).
    wt
        Quadrature weights in t.
    rho, sg, sig
        ρ, √g_tt and σ at the nodes.
    m
        The block's azimuthal number.
    w
        The scalar term W at the nodes, or None.

    Returns
    -------
    (K, V, M)
        Symmetric kinetic, potential and mass matrices.
    """
    K, W, M = _kinetic_mass(F, dF, wt, rho, sg, w)
    return K, _potential(F, wt, rho, sg, sig, m, W), M


def _kinetic_mass(F: np.ndarray, dF: np.ndarray, wt: np.ndarray, rho: np.ndarray,
                  sg: np.ndarray, w: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """The m-independent parts of ``assemble``: symmetric K and M, and the scalar term's
    matrix ∫ f_i f_j W ρ√g_tt dt unsymmetrised (None without W)."""
    K = (dF * (wt * rho / sg)[:, None]).T @ dF
    W = None if w is None else (F * (wt * w * rho * sg)[:, None]).T @ F
    M = (F * (wt * rho * sg)[:, None]).T @ F
    return 0.5 * (K + K.T), W, 0.5 * (M + M.T)


def _potential(F: np.ndarray, wt: np.ndarray, rho: np.ndarray, sg: np.ndarray,
               sig: np.ndarray, m: float, W: np.ndarray | None) -> np.ndarray:
    """V of ``assemble`` for block m, the scalar term's matrix W (or None) added before
    the symmetrisation (the order of the one-block sum, so the result is the same)."""
    V = (F * (wt * (m - sig) ** 2 * sg / rho)[:, None]).T @ F
    if W is not None:
        V = V + W
    return 0.5 * (V + V.T)

"""One azimuthal block of the axisymmetric solver: the profile, the bases, the block matrices.

The solver (:mod:`.axisym`, whose docstring states the method) reduces Ĥ on a surface of
revolution, metric g = g_tt(t) dt² + ρ(t)² dφ², frame e_1 = ∂_t/√g_tt, e_2 = ∂_φ/ρ and
connection ω = ω_φ(t) dφ (ω_φ = −ρ'/√g_tt), to one 1D problem per azimuthal number m,
ψ = f(t)e^{imφ}. This module holds everything about a single block: the checked profile
(:class:`_Profile`), which m exist, the Galerkin bases (:class:`_PoleBasis`,
:class:`_FourierBasis`), the quadrature, the block matrices (:func:`block_matrices`) and the
lower bound B(m) of a block's levels (:func:`block_lower_bound`).

**Which m.** The frame winds once round a pole (ω_φ → ∓1 at the first/last end), so for
half-integer s the component ψ is antiperiodic in φ and m ∈ s + ℤ on sphere-like surfaces (a
pole at both ends of t). On torus-like surfaces (t periodic, ρ > 0) the frame is global and the
spin structure is a choice, ``spin_structure`` = (t-letter)(φ-letter), each 'p' (ψ periodic in
that coordinate, in this frame) or 'a' (antiperiodic): φ-letter 'p' → m ∈ ℤ, 'a' → m ∈ ℤ + ½;
t-letter 'a' → f(t + L) = −f(t). "pp" (the default) is the structure trivialised by the frame
(e_t, e_φ), the torus's non-bounding "Lie group" structure; relative to a constant frame of R³
this frame turns once round each generator of an embedded torus, so the structure induced by
the embedding (restricting the spinors of R³) is "aa". The choice matters only for
half-integer s: integer s (a line bundle, not a spinor) requires "pp".

**Basis (poles).** Near a pole f ∼ r^{|m_eff|}·(analytic), m_eff = m − sω_φ(pole): m + s at
the first end, m − s at the last (integers, since m ∈ s + ℤ; a magnetic field adds its pole
values of qA_φ/ħ to sω_φ, :mod:`.axisym_fields`). With x ∈ [−1, 1] linear in t, and
b = |m + s|, a = |m − s|, the Galerkin basis is

    f_j(x) = (1 − x)^a (1 + x)^b p_j(x),   j = 0 … n−1,

p_j the orthonormal Jacobi polynomials of weight (1 − x)^{2a+1}(1 + x)^{2b+1}. As ρ has a
simple zero at each pole, ρ√g_tt dt = (1 − x²)·μ(x) dx with μ analytic and positive, so the
mass matrix is the identity perturbed by a bounded positive weight: well conditioned for every
m. Every integrand is a polynomial times an analytic function (the factor (m − sω_φ)²/ρ
is analytic: its 1/ρ is cancelled by (1 ± x)^{2b}, or by (m − sω_φ)² = O(ρ²) where m_eff = 0),
so Gauss–Legendre quadrature with 2n + a + b + 32 nodes converges geometrically. On the unit
sphere the eigenfunctions are (1 − cosθ)^{b/2}(1 + cosθ)^{a/2}·P^{(b,a)}_n(cosθ), entire in θ
after the weight is divided out, and the blocks give l(l + 1) − s² to rounding (tests).

**Basis (periodic t).** A real Fourier basis cos kτ, sin kτ, τ = 2π(t − t_0)/L, k ∈ ℤ≥0
('p') or k ∈ ℤ≥0 + ½ ('a'), with the trapezoid rule (spectral for periodic analytic data).

**Geometry.** The blocks read the surface only through a
:class:`~curvedspin.classical.revolution.RevolutionProfile` (ρ, √g_tt, ω_φ as functions of t):
given a Manifold, :func:`revolution_profile` checks that the chart is one of revolution and
evaluates the profile from its lambdified metric and connection; the catalogue's sphere,
spheroid and torus give closed forms directly
(:func:`curvedspin.classical.surfaces.surface_profile`), which needs no sympy at all.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.revolution import RevolutionProfile

from ..spin import is_half_integer, parse_spin

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    Surface = Manifold | RevolutionProfile

__all__ = ["AxisymError", "SPIN_STRUCTURES", "is_axisymmetric", "revolution_profile",
           "allowed_m", "block_lower_bound", "block_matrices"]

SPIN_STRUCTURES = ("pp", "pa", "ap", "aa")
_BOUND_SAMPLES = 4096
_POLE_TOL = 1e-12       # g_φφ(end) / max g_φφ below this: the end is a pole (as in grid.py)
_SYMMETRY_TOL = 1e-10   # relative φ-dependence / off-diagonal metric allowed


class AxisymError(InputError):
    """The axisymmetric solver cannot treat this input (one-line message)."""


# ---------------------------------------------------------------------------- geometry
def _symmetry_problem(manifold: Surface) -> str | None:
    """Why ``manifold`` is not a surface of revolution in its chart, or None if it is."""
    if isinstance(manifold, RevolutionProfile):
        return None
    m = manifold
    if m.dim != 2:
        return f"the axisymmetric solver needs a surface, got dimension {m.dim}"
    if m.domain is None:
        return "the axisymmetric solver needs the coordinate domain"
    (t0, t1), (p0, p1) = m.domain
    u, v = (str(c) for c in m.coords)
    if not m.periodic[1] or abs((p1 - p0) - 2 * math.pi) > 1e-12 * 2 * math.pi:
        return f"not a surface of revolution: {v} must be periodic with period 2π"
    g = m.metric
    if not (g[0, 1] == 0 and not g.has(m.coords[1])):
        # symbolic test inconclusive (or negative): decide numerically at sample points
        tt = t0 + (t1 - t0) * np.linspace(0.03, 0.97, 17)
        pp = p0 + (p1 - p0) * np.linspace(0.0, 1.0, 9, endpoint=False)
        T, P = np.meshgrid(tt, pp, indexing="ij")
        gv = m.metric_at(T, P)
        with np.errstate(all="ignore"):
            off = np.abs(gv[..., 0, 1]) / np.sqrt(np.abs(gv[..., 0, 0] * gv[..., 1, 1]))
        if not np.all(off <= _SYMMETRY_TOL):
            return f"not a surface of revolution in ({u}, {v}): the metric is not diagonal"
        for i in (0, 1):
            d = gv[..., i, i]
            if np.max(np.abs(d - d[:, :1])) > _SYMMETRY_TOL * np.max(np.abs(d)):
                return (f"not a surface of revolution in ({u}, {v}): the metric depends "
                        f"on {v}")
    return None


def is_axisymmetric(manifold: Surface) -> bool:
    """True if the chart is (t, φ) with g = g_tt(t) dt² + ρ(t)² dφ², φ of period 2π (always
    for a RevolutionProfile)."""
    return _symmetry_problem(manifold) is None


def revolution_profile(manifold: Surface) -> RevolutionProfile:
    """The numeric profile of a surface of revolution (a RevolutionProfile is returned as it
    is); AxisymError if the Manifold's chart is not one of revolution."""
    if isinstance(manifold, RevolutionProfile):
        return manifold
    problem = _symmetry_problem(manifold)
    if problem:
        raise AxisymError(problem)
    return RevolutionProfile.from_manifold(manifold)


class _Profile:
    """The checked profile of a surface of revolution, with cached quadrature grids."""

    def __init__(self, manifold: Surface) -> None:
        self.surface = surface = revolution_profile(manifold)
        (self.t0, self.t1), (self.phi0, _) = surface.domain
        self.L = self.t1 - self.t0
        self.periodic = bool(surface.periodic[0])
        self._grids: dict[tuple[str, int], tuple[np.ndarray, ...]] = {}
        mid = self.t0 + self.L * np.linspace(0.01, 0.99, 99)
        g_mid = self.at(mid)[0] ** 2
        g_end = self.at(np.array([self.t0, self.t1]))[0] ** 2
        scale = float(np.max(g_mid))
        if not np.all(np.isfinite(g_mid)) or np.min(g_mid) <= 0:
            raise AxisymError("the profile radius ρ must be positive inside the chart")
        pole = [bool(abs(x) <= _POLE_TOL * scale) for x in g_end]
        if self.periodic and any(pole):
            raise AxisymError("a periodic profile cannot have a pole (ρ = 0)")
        if not self.periodic and not all(pole):
            where = "either end" if not any(pole) else "one end"
            raise AxisymError(f"the profile has a boundary at {where} (no pole, not periodic):"
                              " only closed surfaces are supported by the axisymmetric solver")
        if not self.periodic:
            # a smooth pole has ω_φ → −1 at the first end and +1 at the last (|ρ'| = √g_tt);
            # anything else is a cone point, where f ∼ r^{|m_eff|} would not hold
            eps = 1e-7 * self.L
            _, _, w = self.at(np.array([self.t0 + eps, self.t1 - eps]))
            for end, val, want in ((self.t0, w[0], -1.0), (self.t1, w[1], 1.0)):
                if not abs(val - want) < 1e-4:
                    raise AxisymError(f"the pole at t = {end:.6g} is not smooth (a cone "
                                      f"point: ω_φ → {val:.6g}, not {want:+.0f})")
        # samples for the lower bound B(m) (interior points: the poles are excluded)
        ts = self.t0 + self.L * (np.arange(_BOUND_SAMPLES) + 0.5) / _BOUND_SAMPLES
        rho, sg, w = self.at(ts)
        self.bound_rho2, self.bound_omega = rho**2, w
        # the shift of the inverted block pencils: 4π/area, the scale of the lowest levels
        self.sigma0 = 2.0 / float(np.sum(rho * sg) * self.L / _BOUND_SAMPLES)
        self.omega_max = float(np.max(np.abs(w)))

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ρ, √g_tt, ω_φ) at the points t."""
        return self.surface.at(t)

    def grid(self, kind: str, nq: int) -> tuple[np.ndarray, ...]:
        """Quadrature (x, t, weights in t) and (ρ, √g_tt, ω_φ) there: once per size."""
        key = (kind, nq)
        if key not in self._grids:
            if kind == "legendre":
                x, w = _leggauss(nq)
                t = self.t0 + 0.5 * self.L * (x + 1.0)
                wt = 0.5 * self.L * w
            else:  # uniform trapezoid on the period; x is the angle τ
                x = 2 * math.pi * np.arange(nq) / nq
                t = self.t0 + self.L * np.arange(nq) / nq
                wt = np.full(nq, self.L / nq)
            self._grids[key] = (x, t, wt, *self.at(t))
        return self._grids[key]


@lru_cache(maxsize=64)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


class _Coupling:
    """The azimuthal charge σ = sω_φ of the spin alone, no scalar term: the plain Ĥ.
    :class:`.axisym_fields.FieldCoupling` adds a charge's (q/ħ)A_φ to σ and a scalar term W
    (units of ħ²/2m) to the blocks. ``pole_charges``: σ's limits at the first and the last
    end (f ∼ r^{|m − σ|} there); ``bound_sigma``, ``bound_w``: σ and W − w_low at the bound
    samples; ``sigma_max`` = max |σ|; ``w_low`` ≤ 0, a lower bound of W."""

    scalar = False
    w_low = 0.0
    bound_w: np.ndarray | None = None

    def __init__(self, profile: _Profile, spin: Fraction) -> None:
        self.spin = spin
        self.pole_charges = (-spin, spin)
        self.bound_sigma = float(spin) * profile.bound_omega
        self.sigma_max = abs(float(spin)) * profile.omega_max

    def on_grid(self, kind: str, nq: int, t: np.ndarray, om: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """σ and W (None: no scalar term) at the quadrature nodes t of grid (kind, nq)."""
        return float(self.spin) * om, None


# ---------------------------------------------------------------------------- bases
def _jacobi_orthonormal(n: int, alpha: float | np.ndarray, beta: float | np.ndarray,
                        x: np.ndarray, derivative: bool = True
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """p_j(x), j < n, orthonormal for the weight (1 − x)^α (1 + x)^β on [−1, 1], and p_j'.

    Three-term recurrence of the Jacobi matrix (stable upward in j), differentiated for p_j';
    shape (n, len(x)). α and β may be arrays (one value per member of a batch): the shape is
    then (batch, n, len(x)) and the batch shares each step's vector operations, which is what
    the cost is at these sizes (a few μs per operation, whatever the length).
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


class _PoleBasis:
    """f_j = (1 − x)^a (1 + x)^b p_j^{(2a+1, 2b+1)}(x), x = 2(t − t_0)/L − 1 (module doc)."""

    def __init__(self, profile: _Profile, spin: Fraction, n: int,
                 coupling: _Coupling | None = None) -> None:
        self.profile, self.spin, self.n = profile, spin, n
        self.coupling = _Coupling(profile, spin) if coupling is None else coupling

    def exponents(self, m: Fraction) -> tuple[int, int]:
        """(a, b) = (|m − σ(t_1)|, |m − σ(t_0)|): the regularity at the last / first pole
        (|m − s|, |m + s| for the spin alone; a field adds its pole values of qA_φ/ħ)."""
        first, last = self.coupling.pole_charges
        a, b = abs(m - last), abs(m - first)
        if a.denominator != 1 or b.denominator != 1:
            raise AxisymError(f"m = {m} is not in s + ℤ (s = {self.spin})")
        return int(a), int(b)

    def quadrature_size(self, m: Fraction) -> int:
        a, b = self.exponents(m)
        nq = 2 * self.n + a + b + 32
        return -(-nq // 32) * 32  # rounded up: neighbouring m share one geometry evaluation

    def values(self, m: Fraction, x: np.ndarray, derivative: bool = False
               ) -> tuple[np.ndarray, np.ndarray | None]:
        """Basis values (and d/dt) at x ∈ [−1, 1]; shape (len(x), n)."""
        return self.values_many([m], x, derivative)[0]

    def values_many(self, ms: list[Fraction], x: np.ndarray, derivative: bool = False
                    ) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """``values`` of several blocks at the same points, in one batched recurrence."""
        exps = np.array([self.exponents(m) for m in ms], dtype=float).reshape(-1, 2)
        a, b = exps[:, :1], exps[:, 1:]                          # (blocks, 1)
        x = np.asarray(x, dtype=float).ravel()
        P, D = _jacobi_orthonormal(self.n, 2 * a[:, 0] + 1, 2 * b[:, 0] + 1, x, derivative)
        with np.errstate(divide="ignore", invalid="ignore"):
            # a = 0 or b = 0: no factor (also at x = ±1, where 0·log 0 would be NaN)
            logw = (np.where(a > 0, a * np.log1p(-x), 0.0)
                    + np.where(b > 0, b * np.log1p(x), 0.0))
            w = np.exp(logw)[:, None, :]                         # (blocks, 1, len(x))
            F = (P * w).transpose(0, 2, 1)
            if not derivative:
                return [(f, None) for f in F]
            # (w p)' = w (p' + (b/(1+x) − a/(1−x)) p), dx/dt = 2/L; only at interior nodes
            dlog = (b / (1 + x) - a / (1 - x))[:, None, :]
            dF = ((D + dlog * P) * (w * (2 / self.profile.L))).transpose(0, 2, 1)
        return list(zip(F, dF, strict=True))

    def matrices(self, m: Fraction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(kinetic, potential, mass) matrices of block m, without the factor ħ²/2m."""
        return self.matrices_many([m])[0]

    def matrices_many(self, ms: list[Fraction]
                      ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``matrices`` of several blocks: one quadrature grid (the largest they need; more
        Gauss nodes only integrate more accurately) and one batched basis evaluation."""
        nq = max(self.quadrature_size(m) for m in ms)
        x, t, wt, rho, sg, om = self.profile.grid("legendre", nq)
        sig, w = self.coupling.on_grid("legendre", nq, t, om)
        return [_assemble(F, dF, wt, rho, sg, sig, float(m), w)
                for m, (F, dF) in zip(ms, self.values_many(ms, x, derivative=True),
                                      strict=True)]

    def to_x(self, t: np.ndarray) -> np.ndarray:
        p = self.profile
        x = 2 * (np.asarray(t, dtype=float) - p.t0) / p.L - 1
        if np.any(np.abs(x) > 1 + 1e-12):
            raise AxisymError(f"t outside the chart [{p.t0:.6g}, {p.t1:.6g}]")
        return np.clip(x, -1.0, 1.0)


class _FourierBasis:
    """Real Fourier modes in τ = 2π(t − t_0)/L: integer ('p') or half-integer ('a') k."""

    def __init__(self, profile: _Profile, spin: Fraction, antiperiodic: bool, n: int,
                 coupling: _Coupling | None = None) -> None:
        self.profile, self.spin = profile, spin
        self.coupling = _Coupling(profile, spin) if coupling is None else coupling
        L = profile.L
        if antiperiodic:
            kmax = max(1, n // 2)
            ks = np.repeat(np.arange(kmax) + 0.5, 2)
            kinds = np.tile([0, 1], kmax)          # 0: cos, 1: sin
            norm = np.full(2 * kmax, math.sqrt(2 / L))
        else:
            kmax = n // 2
            ks = np.concatenate([[0.0], np.repeat(np.arange(1, kmax + 1), 2)])
            kinds = np.concatenate([[0], np.tile([0, 1], kmax)])
            norm = np.concatenate([[math.sqrt(1 / L)], np.full(2 * kmax, math.sqrt(2 / L))])
        # ordered by |k|: the last coefficients are the highest wavenumbers (for the tail test)
        self.k, self.kind, self.norm = ks, kinds, norm
        self.n = len(ks)

    def quadrature_size(self, m: Fraction) -> int:
        return -(-(2 * self.n + 64) // 32) * 32

    def values(self, m: Fraction, tau: np.ndarray, derivative: bool = False
               ) -> tuple[np.ndarray, np.ndarray | None]:
        arg = np.asarray(tau, dtype=float)[..., None] * self.k
        c, s = np.cos(arg), np.sin(arg)
        F = np.where(self.kind == 0, c, s) * self.norm
        if not derivative:
            return F, None
        dF = np.where(self.kind == 0, -s, c) * (self.k * self.norm * 2 * math.pi
                                                / self.profile.L)
        return F, dF

    def values_many(self, ms: list[Fraction], tau: np.ndarray, derivative: bool = False
                    ) -> list[tuple[np.ndarray, np.ndarray | None]]:
        """The Fourier modes do not depend on m: one evaluation serves every block."""
        return [self.values(ms[0], tau, derivative)] * len(ms) if ms else []

    def matrices(self, m: Fraction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.matrices_many([m])[0]

    def matrices_many(self, ms: list[Fraction]
                      ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        nq = self.quadrature_size(ms[0])
        x, t, wt, rho, sg, om = self.profile.grid("uniform", nq)
        sig, w = self.coupling.on_grid("uniform", nq, t, om)
        F, dF = self.values(ms[0], x, derivative=True)
        return [_assemble(F, dF, wt, rho, sg, sig, float(m), w) for m in ms]

    def to_x(self, t: np.ndarray) -> np.ndarray:
        p = self.profile
        return 2 * math.pi * (np.asarray(t, dtype=float) - p.t0) / p.L


def _assemble(F: np.ndarray, dF: np.ndarray, wt: np.ndarray, rho: np.ndarray, sg: np.ndarray,
              sig: np.ndarray, m: float, w: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """∫ f_i' f_j' ρ/√g_tt, ∫ f_i f_j [(m − σ)² √g_tt/ρ + W ρ√g_tt], ∫ f_i f_j ρ√g_tt (all
    dt), σ = sω_φ (+ qA_φ/ħ) the azimuthal charge and W the scalar term (if any), both at
    the nodes."""
    K = (dF * (wt * rho / sg)[:, None]).T @ dF
    V = (F * (wt * (m - sig) ** 2 * sg / rho)[:, None]).T @ F
    if w is not None:
        V = V + (F * (wt * w * rho * sg)[:, None]).T @ F
    M = (F * (wt * rho * sg)[:, None]).T @ F
    return 0.5 * (K + K.T), 0.5 * (V + V.T), 0.5 * (M + M.T)


# ---------------------------------------------------------------------------- lattice
def _check_spin_structure(profile: _Profile, spin: Fraction, spin_structure: str) -> None:
    if spin_structure not in SPIN_STRUCTURES:
        raise AxisymError(f"unknown spin structure {spin_structure!r} "
                          f"(known: {', '.join(SPIN_STRUCTURES)})")
    if spin_structure != "pp":
        if not profile.periodic:
            raise AxisymError("a surface with poles has a unique spin structure: use 'pp' "
                              "(the default)")
        if not is_half_integer(spin):
            raise AxisymError(f"a spin structure only applies to half-integer spin "
                              f"(s = {spin}): use 'pp'")


def _m_offset(profile: _Profile, spin: Fraction, spin_structure: str) -> Fraction:
    """m ∈ offset + ℤ: s + ℤ with poles, ℤ or ℤ + ½ (φ-letter) on a torus."""
    if not profile.periodic:
        return spin - math.floor(spin)
    return Fraction(1, 2) if spin_structure[1] == "a" else Fraction(0)


def allowed_m(manifold: Surface, spin: str | float | Fraction, m_max: float,
              spin_structure: str = "pp") -> list[Fraction]:
    """The azimuthal numbers |m| ≤ m_max allowed for this surface, spin and spin structure."""
    s = parse_spin(spin)
    profile = _Profile(manifold)
    _check_spin_structure(profile, s, spin_structure)
    return _lattice(_m_offset(profile, s, spin_structure), m_max)


def _lattice(offset: Fraction, m_max: float) -> list[Fraction]:
    lo = math.ceil(-m_max - offset)
    hi = math.floor(m_max - offset)
    return [offset + j for j in range(lo, hi + 1)]


def _lower_bound(profile: _Profile, coupling: _Coupling, m: Fraction) -> float:
    """min_t [(m − σ)²/ρ² + W − w_low] over the samples (without ħ²/2m; σ = sω_φ and W = 0
    for the spin alone): E_min(m) ≥ this + ``coupling.w_low``, the lower bound of W."""
    if coupling.bound_w is None:
        return float(np.min((float(m) - coupling.bound_sigma) ** 2 / profile.bound_rho2))
    return float(np.min((float(m) - coupling.bound_sigma) ** 2 / profile.bound_rho2
                        + coupling.bound_w))


def block_lower_bound(manifold: Surface, spin: str | float | Fraction, m: float, *,
                      hbar: float = 1.0, mass: float = 1.0) -> float:
    """B(m) = (ħ²/2m) min_t (m − sω_φ)²/ρ²: no eigenvalue of block m lies below it."""
    s = parse_spin(spin)
    profile = _Profile(manifold)
    return hbar**2 / (2 * mass) * _lower_bound(profile, _Coupling(profile, s), Fraction(m))


# ---------------------------------------------------------------------------- blocks
def _make_basis(profile: _Profile, spin: Fraction, spin_structure: str, n: int,
                coupling: _Coupling | None = None) -> _PoleBasis | _FourierBasis:
    if profile.periodic:
        return _FourierBasis(profile, spin, spin_structure[0] == "a", n, coupling)
    return _PoleBasis(profile, spin, n, coupling)


def block_matrices(manifold: Surface, spin: str | float | Fraction, m: float, n: int, *,
                   spin_structure: str = "pp", hbar: float = 1.0, mass: float = 1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(H, M) of azimuthal block m with n basis functions: H c = E M c (real symmetric).

    H = (ħ²/2m)(∫ f_i' f_j'/g_tt + (m − sω_φ)² f_i f_j/ρ²) and M = ∫ f_i f_j, both with
    the measure ρ√g_tt dt; the basis is described in this module's docstring.
    """
    s = parse_spin(spin)
    profile = _Profile(manifold)
    _check_spin_structure(profile, s, spin_structure)
    mm = Fraction(m).limit_denominator(2)
    if (mm - _m_offset(profile, s, spin_structure)).denominator != 1:
        raise AxisymError(f"m = {m} is not an allowed azimuthal number here")
    K, V, M = _make_basis(profile, s, spin_structure, int(n)).matrices(mm)
    return hbar**2 / (2 * mass) * (K + V), M

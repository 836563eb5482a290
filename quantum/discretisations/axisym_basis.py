"""One azimuthal block of the axisymmetric solver: the profile, the bases, the block matrices.

The solver (:mod:`.axisym`, whose docstring states the method) reduces Ĥ on a surface of
revolution, metric g = g_tt(t) dt² + ρ(t)² dφ², frame e_1 = ∂_t/√g_tt, e_2 = ∂_φ/ρ and
connection ω = ω_φ(t) dφ (ω_φ = −ρ'/√g_tt), to one 1D problem per azimuthal number m,
ψ = f(t)e^{imφ}. This module holds everything about a single block: the checked profile
(:class:`_Profile`), which m exist, the Galerkin bases (the polynomial basis of
:mod:`.axisym_elements` for poles, walls and spectral elements, and :class:`_FourierBasis`),
the quadrature, the block matrices (:func:`block_matrices`) and the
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
half-integer s: integer s (a line bundle, not a spinor) requires "pp". A surface with walls
(a cap or a hemisphere cut off by a wall, an annulus, a truncated cone: ends declared by the
:class:`~curvedspin.classical.revolution.RevolutionProfile`) takes m ∈ s + ℤ too, in the frame
(e_t, e_φ): the spin structure that extends over a cap, the one of the closed surface it is cut
from (on the cone's annulus this is what makes the curvature flux of the cap felt as an
Aharonov–Bohm phase, :mod:`curvedspin.quantum.exact_boundary`).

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

**Basis (walls, elements).** A Dirichlet wall contributes the factor (1 ∓ x) with Jacobi weight
exponent 2 (the measure has no zero at a wall), a Neumann wall no factor and exponent 0; a
profile with ``breaks`` (only C¹ there) is cut into spectral elements joined C⁰ by vertex
functions (:mod:`.axisym_elements`, which derives all of this). With one element and two poles
the basis is exactly the one above.

**Basis (periodic t).** A real Fourier basis cos kτ, sin kτ, τ = 2π(t − t_0)/L, k ∈ ℤ≥0
('p') or k ∈ ℤ≥0 + ½ ('a'), with the trapezoid rule (spectral for periodic analytic data).

**Geometry.** The blocks read the surface only through a
:class:`~curvedspin.classical.revolution.RevolutionProfile` (ρ, √g_tt, ω_φ as functions of t):
given a Manifold, :func:`revolution_profile` checks that the chart is one of revolution and
evaluates the profile from its lambdified metric and connection; the catalogue's sphere,
spheroid, torus and capped cone give closed forms directly
(:func:`curvedspin.classical.surfaces.surface_profile`), which needs no sympy at all.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.revolution import RevolutionProfile

from ..spin import is_half_integer, parse_spin
from .axisym_elements import AxisymError, PolynomialBasis, assemble, jacobi_orthonormal

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    Surface = Manifold | RevolutionProfile

__all__ = ["AxisymError", "SPIN_STRUCTURES", "is_axisymmetric", "revolution_profile",
           "allowed_m", "block_lower_bound", "block_matrices", "gauss_legendre"]

SPIN_STRUCTURES = ("pp", "pa", "ap", "aa")
_BOUND_SAMPLES = 4096
_POLE_TOL = 1e-12       # g_φφ(end) / max g_φφ below this: the end is a pole (as in grid.py)
_SYMMETRY_TOL = 1e-10   # relative φ-dependence / off-diagonal metric allowed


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
        self.ends = surface.ends
        if self.periodic and any(pole):
            raise AxisymError("a periodic profile cannot have a pole (ρ = 0)")
        if not self.periodic and self.ends == ("pole", "pole") and not all(pole):
            where = "either end" if not any(pole) else "one end"
            raise AxisymError(f"the profile has a boundary at {where} (no pole, not periodic):"
                              " only closed surfaces are supported by the axisymmetric solver"
                              " unless the profile declares its walls (RevolutionProfile "
                              "ends)")
        for end, kind, is_pole in zip((self.t0, self.t1), self.ends, pole, strict=True):
            if kind in ("dirichlet", "neumann") and is_pole:
                raise AxisymError(f"a {kind} wall needs ρ > 0 at t = {end:.6g}, where ρ = 0 "
                                  "(a pole)")
            if kind == "pole" and not is_pole:
                raise AxisymError(f"the end t = {end:.6g} is declared a pole but ρ > 0 there")
        if not self.periodic:
            # a smooth pole has ω_φ → −1 at the first end and +1 at the last (|ρ'| = √g_tt);
            # anything else is a cone point, where f ∼ r^{|m_eff|} would not hold
            eps = 1e-7 * self.L
            _, _, w = self.at(np.array([self.t0 + eps, self.t1 - eps]))
            for end, val, want, kind in ((self.t0, w[0], -1.0, self.ends[0]),
                                         (self.t1, w[1], 1.0, self.ends[1])):
                if kind == "pole" and not abs(val - want) < 1e-4:
                    raise AxisymError(f"the pole at t = {end:.6g} is not smooth (a cone "
                                      f"point: ω_φ → {val:.6g}, not {want:+.0f})")
        if self.periodic and surface.breaks:
            raise AxisymError("breaks (spectral elements) need a non-periodic profile")
        # the element boundaries in x ∈ [−1, 1] (just the ends without breaks)
        self.x_breaks = np.array([-1.0, *(2 * (b - self.t0) / self.L - 1
                                          for b in surface.breaks), 1.0])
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
            if kind == "legendre" and len(self.x_breaks) > 2:
                # nq Gauss nodes on each spectral element (.axisym_elements)
                xg, wg = gauss_legendre(nq)
                lo, hi = self.x_breaks[:-1, None], self.x_breaks[1:, None]
                x = (lo + 0.5 * (hi - lo) * (xg + 1.0)).ravel()
                t = self.t0 + 0.5 * self.L * (x + 1.0)
                wt = (0.25 * self.L * (hi - lo) * wg).ravel()
            elif kind == "legendre":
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
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n-point Gauss–Legendre rule on [−1, 1] in O(n) (scipy's asymptotic nodes; numpy's
    Golub–Welsch is O(n³), 0.2 s at n = 544, measured), read-only; both integrate analytic
    integrands to ~1e-14 relative at n ≤ 1000 (measured). The spectral elements use it; the
    one-element grids keep numpy's rule, their results unchanged to the bit."""
    from scipy.special import roots_legendre

    x, w = roots_legendre(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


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
_PoleBasis = PolynomialBasis     # the earlier name (poles only), kept importable
_jacobi_orthonormal = jacobi_orthonormal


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
        self.n = self.size = len(ks)

    def tail_rows(self) -> np.ndarray:
        """The coefficient rows of the highest n/8 (≥ 2) wavenumbers."""
        return np.arange(self.n - max(2, self.n // 8), self.n)

    def quadrature_nodes(self, m: Fraction) -> int:
        return self.quadrature_size(m)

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
        return [assemble(F, dF, wt, rho, sg, sig, float(m), w) for m in ms]

    def to_x(self, t: np.ndarray) -> np.ndarray:
        p = self.profile
        return 2 * math.pi * (np.asarray(t, dtype=float) - p.t0) / p.L


# ---------------------------------------------------------------------------- lattice
def _check_spin_structure(profile: _Profile, spin: Fraction, spin_structure: str) -> None:
    if spin_structure not in SPIN_STRUCTURES:
        raise AxisymError(f"unknown spin structure {spin_structure!r} "
                          f"(known: {', '.join(SPIN_STRUCTURES)})")
    if spin_structure != "pp":
        if not profile.periodic and "pole" in profile.ends:
            raise AxisymError("a surface with poles has a unique spin structure: use 'pp' "
                              "(the default)")
        if not profile.periodic:
            raise AxisymError("on a surface with walls the axisymmetric solver takes the spin"
                              " structure that extends over a cap (m ∈ s + ℤ): use 'pp' "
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
                coupling: _Coupling | None = None) -> PolynomialBasis | _FourierBasis:
    if profile.periodic:
        return _FourierBasis(profile, spin, spin_structure[0] == "a", n, coupling)
    return PolynomialBasis(profile, spin, n,
                           _Coupling(profile, spin) if coupling is None else coupling)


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

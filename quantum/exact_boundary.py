"""Exact reference spectra on surfaces with boundary: the flat annulus of a cone, and the
hemisphere.

**The annulus of a cone** (:func:`curvedspin.classical.surfaces.capped_cone` with
r_inner ≥ r₀). On the cone of half-angle α, with r the distance from the apex along the
generator, the metric is dr² + r² sin²α dφ², the frame (e_r, e_φ) has ω = −sin α dφ
(ω_φ = −ρ', ρ = r sin α), and ψ = f(r)e^{imφ} reduces Ĥ = ½ D*D (ħ = m = 1) to

    −f'' − f'/r + ν² f/r² = k² f,   E = ħ²k²/(2m),   ν = |m − sω_φ|/sin α = |m + s sin α|/sin α.

The spin structure is the one that extends over the cap (the frame e_r winds once round it,
like a pole's): m ∈ s + ℤ, so m = n − s with n ∈ ℤ and m + s sin α = n − s(1 − sin α) =
n − Φ, where Φ = sδ/2π and δ = 2π(1 − sin α) is the cone's deficit angle, the curvature flux
∬K dA of the cap. Hence

    ν_n = |n − Φ|/sin α,   n ∈ ℤ:

the levels depend on s only through Φ mod 1 (the Aharonov–Bohm periodicity; for δ = π,
sin α = ½, s = 2 gives Φ = 1, the s = 0 levels). The radial functions are
f = J_ν(kr)Y_ν(kr_in) − Y_ν(kr)J_ν(kr_in); a Dirichlet wall at r_in and r_out gives

    J_ν(k r_in) Y_ν(k r_out) − J_ν(k r_out) Y_ν(k r_in) = 0,

a Neumann wall (f' = 0) the same with J_ν', Y_ν' (and, for ν = 0, the constant, k = 0). The
roots are bracketed on a k-grid of step π/(64(r_out − r_in)) (consecutive roots of one block
are ≈ π/(r_out − r_in) apart, the Sturm–Liouville spacing, and never closer than a fraction of
it) and refined by brentq to 1e-15 relative. All blocks with ν/r_out < k_max are searched:
every level of block ν has k > ν/r_out, since the kinetic term is ≥ ν²/r² ≥ ν²/r_out².

**The whole capped cone** (r_inner = 0) has no closed form; :func:`capped_cone_block_levels`
solves block m by shooting, independently of the Galerkin solver. On the cap (radius a,
u = t/a, E' = Ea²) f_uu + cot u f_u − (m + s cos u)²/sin²u f + 2E' f = 0 is integrated by
``solve_ivp`` (DOP853, rtol 1e-12) from u₀ = 10⁻³, where the regular solution is
u^b(1 + cu² + O(u⁴)), b = |m + s|, with (Frobenius, from cot u = 1/u − u/3 + …, and
(m + s cos u)²/sin²u = b²/u² + b²/3 − (m + s)s + O(u²))

    c = [b(b + 1)/3 − (m + s)s − 2E'] / (4(b + 1)),

to the joint u_c = π/2 − α. On the cone the solution obeying the outer wall is known in
closed form, g(r) = J_ν(kr)Y_ν(kR) − Y_ν(kr)J_ν(kR) (Dirichlet; with J_ν'(kR), Y_ν'(kR) for
Neumann), R = r_outer, k = √(2mE)/ħ, and the two are matched at r₀ = a cot α, where f and f'
are continuous (dt = dr): f g' − f' g = 0, a root in E found by brentq on a grid of
E-brackets. The error is that of the integration, ≲ 10⁻¹¹ relative on the levels (measured
against the spectral solver: below 10⁻¹¹).

**The hemisphere** θ < π/2 of the sphere of radius R, s = 0: the spherical harmonics Y_lm
odd under z → −z (l + m odd) vanish on the equator (Dirichlet), the even ones (l + m even)
have ∂_θY = 0 there (Neumann): E = ħ²l(l + 1)/(2mR²), one level per allowed (l, m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError

from .spin import parse_spin

__all__ = ["BoundaryLevel", "cone_annulus_levels", "cone_annulus_eigenvalues",
           "hemisphere_eigenvalues", "capped_cone_block_levels"]

_GRID_PER_SPACING = 64


@dataclass(frozen=True)
class BoundaryLevel:
    """One exact level: energy, wavenumber k, azimuthal number m, Bessel order ν."""

    energy: float
    k: float
    m: Fraction
    nu: float


def _cross(nu: float, a: float, b: float, wall: str):
    """k ↦ the wall condition's cross product for order ν, scaled to O(1) (the same sign
    and roots; the scale keeps large ν from overflowing Y_ν)."""
    from scipy import special

    if wall == "dirichlet":
        J, Y = special.jv, special.yv
    else:
        J, Y = special.jvp, special.yvp

    def f(k):
        ja, jb, ya, yb = J(nu, k * a), J(nu, k * b), Y(nu, k * a), Y(nu, k * b)
        p, q = ja * yb, jb * ya
        return (p - q) / (np.abs(p) + np.abs(q))

    return f


def _block_roots(nu: float, a: float, b: float, wall: str, k_max: float) -> list[float]:
    """The wavenumbers 0 < k ≤ k_max of the levels of block ν (module doc)."""
    from scipy.optimize import brentq

    f = _cross(nu, a, b, wall)
    h = math.pi / (b - a) / _GRID_PER_SPACING
    k_lo = max(nu / b, h) * (1 - 1e-12)
    if k_lo >= k_max:
        return []
    ks = np.arange(k_lo, k_max + h, h)
    with np.errstate(all="ignore"):
        vals = f(ks)
    ok = np.isfinite(vals)
    ks, vals = ks[ok], vals[ok]
    roots = []
    for i in np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0):
        k = brentq(f, ks[i], ks[i + 1], xtol=1e-15 * ks[i + 1], rtol=1e-15)
        if k <= k_max:
            roots.append(float(k))
    return roots


def cone_annulus_levels(spin: str | float | Fraction, count: int, *, alpha: float,
                        r_inner: float, r_outer: float, wall: str = "dirichlet",
                        hbar: float = 1.0, mass: float = 1.0) -> list[BoundaryLevel]:
    """The ``count`` lowest levels of spin s on the annulus r_inner < r < r_outer of the cone
    of half-angle α, both walls Dirichlet or both Neumann (module doc).

    Parameters
    ----------
    spin
        The spin weight s (integer or half-integer).
    count
        How many levels (with multiplicity: each (m, k) once).
    alpha
        The cone's half-angle, 0 < α < π/2 (sin α = ¾: δ = π/2).
    r_inner, r_outer
        The walls' distances from the apex, 0 < r_inner < r_outer.
    wall
        "dirichlet" (ψ = 0) or "neumann" (∂_rψ = 0).
    hbar, mass
        Units.

    Returns
    -------
    list of BoundaryLevel
        Sorted by energy.
    """
    s = parse_spin(spin)
    if not (0 < alpha < math.pi / 2 and 0 < r_inner < r_outer):
        raise InputError("the cone annulus needs 0 < alpha < π/2 and 0 < r_inner < r_outer")
    if wall not in ("dirichlet", "neumann"):
        raise InputError(f"wall must be 'dirichlet' or 'neumann', got {wall!r}")
    if isinstance(count, bool) or int(count) != count or count < 1:
        raise InputError(f"count must be a positive integer, got {count}")
    sa = math.sin(alpha)
    phi = float(s) * (1 - sa)                          # Φ = sδ/2π
    k_max = 2 * math.pi / (r_outer - r_inner)
    while True:
        found: list[BoundaryLevel] = []
        n_lo, n_hi = math.floor(phi - k_max * r_outer * sa), math.ceil(phi + k_max * r_outer * sa)
        for n in range(n_lo, n_hi + 1):
            nu = abs(n - phi) / sa
            if nu / r_outer >= k_max:
                continue
            m = n - s
            ks = _block_roots(nu, r_inner, r_outer, wall, k_max)
            if wall == "neumann" and nu == 0:
                ks = [0.0] + ks                        # the constant
            found += [BoundaryLevel(hbar**2 * k * k / (2 * mass), k, m, nu) for k in ks]
        if len(found) >= count:
            found.sort(key=lambda lv: lv.energy)
            return found[:count]
        k_max *= 2


def cone_annulus_eigenvalues(spin: str | float | Fraction, count: int, **kwargs
                             ) -> np.ndarray:
    """The energies of :func:`cone_annulus_levels` (same keywords), sorted."""
    return np.array([lv.energy for lv in cone_annulus_levels(spin, count, **kwargs)])


def hemisphere_eigenvalues(count: int, *, wall: str = "dirichlet", radius: float = 1.0,
                           hbar: float = 1.0, mass: float = 1.0) -> np.ndarray:
    """The ``count`` lowest levels of s = 0 on the hemisphere of radius R with a Dirichlet
    (l + m odd) or Neumann (l + m even) equator: ħ²l(l + 1)/(2mR²), each allowed (l, m) once.

    Parameters
    ----------
    count
        How many levels.
    wall
        "dirichlet" or "neumann".
    radius, hbar, mass
        The sphere's radius and the units.

    Returns
    -------
    numpy.ndarray
        Sorted energies.
    """
    if wall not in ("dirichlet", "neumann"):
        raise InputError(f"wall must be 'dirichlet' or 'neumann', got {wall!r}")
    parity = 1 if wall == "dirichlet" else 0
    out: list[float] = []
    l = 0
    while len(out) < count:
        # l + m ≡ parity (mod 2), |m| ≤ l: l + 1 − parity values of m when l is even, …
        n_m = sum(1 for m in range(-l, l + 1) if (l + m) % 2 == parity)
        out += [hbar**2 * l * (l + 1) / (2 * mass * radius**2)] * n_m
        l += 1
    return np.array(out[:count])


def capped_cone_block_levels(spin: str | float | Fraction, m: float, count: int, *,
                             a: float = 1.0, alpha: float = math.asin(0.75),
                             r_outer: float = 4.0, wall: str = "dirichlet",
                             hbar: float = 1.0, mass: float = 1.0) -> np.ndarray:
    """The ``count`` lowest levels of block m (ψ = f(t)e^{imφ}, m ∈ s + ℤ) on the whole
    capped cone, by shooting on the cap matched to the cone's Bessel functions (module doc).

    Parameters
    ----------
    spin
        The spin weight s.
    m
        The azimuthal number (in the frame (e_t, e_φ) = (e_r, e_φ)).
    count
        How many levels of the block.
    a, alpha, r_outer
        The cap radius, the cone's half-angle and the outer wall's apex distance.
    wall
        "dirichlet" or "neumann" at r_outer.
    hbar, mass
        Units.

    Returns
    -------
    numpy.ndarray
        The block's lowest energies, ascending.
    """
    from scipy import special
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    s = parse_spin(spin)
    mm = Fraction(m).limit_denominator(2)
    if (mm - s).denominator != 1:
        raise InputError(f"m = {m} is not in s + ℤ (s = {s})")
    sa, ca = math.sin(alpha), math.cos(alpha)
    r0, u_c = a * ca / sa, math.pi / 2 - alpha
    if not r_outer > r0:
        raise InputError(f"r_outer must exceed r0 = a·cot(alpha) = {r0:.6g}")
    if wall not in ("dirichlet", "neumann"):
        raise InputError(f"wall must be 'dirichlet' or 'neumann', got {wall!r}")
    mf, sf = float(mm), float(s)
    b = abs(mf + sf)
    nu = abs(mf + sf * sa) / sa
    u0 = 1e-3
    J, Y = (special.jv, special.yv) if wall == "dirichlet" else (special.jvp, special.yvp)

    def mismatch(E: float) -> float:
        e2 = 2 * mass * E * a * a / hbar**2                  # 2E' in the cap's units
        c = (b * (b + 1) / 3 - (mf + sf) * sf - e2) / (4 * (b + 1))
        # f/u₀^b at u₀: (u/u₀)^b (1 + cu²) keeps the values O(1) at the start
        y0 = [1 + c * u0**2, b / u0 * (1 + c * u0**2) + 2 * c * u0]

        def rhs(u, y):
            cot = math.cos(u) / math.sin(u)
            v = (mf + sf * math.cos(u)) ** 2 / math.sin(u) ** 2
            return [y[1], -cot * y[1] + (v - e2) * y[0]]

        sol = solve_ivp(rhs, (u0, u_c), y0, method="DOP853", rtol=1e-12, atol=1e-300)
        f, fu = sol.y[0, -1], sol.y[1, -1]
        ft = fu / a                                          # d/dt = (1/a) d/du
        k = math.sqrt(2 * mass * E) / hbar
        jR, yR = J(nu, k * r_outer), Y(nu, k * r_outer)
        g = special.jv(nu, k * r0) * yR - special.yv(nu, k * r0) * jR
        gp = k * (special.jvp(nu, k * r0) * yR - special.yvp(nu, k * r0) * jR)
        p, q = f * gp, ft * g
        return (p - q) / (abs(p) + abs(q))

    # the block's levels lie above ħ²ν²/(2m r_outer²) on the cone part … and are spaced by
    # about (ħ²/2m)(π/L)²(2j + 1), L the meridian's length: brackets of a tenth of the first
    L = a * u_c + r_outer - r0
    step = 0.1 * hbar**2 * (math.pi / L) ** 2 / (2 * mass)
    # a Neumann wall keeps the constant (E = 0) when nothing couples to it: s = 0, m = 0
    found: list[float] = [0.0] if wall == "neumann" and b == 0 and nu == 0 else []
    E, prev = step * 1e-3, None
    while len(found) < count:
        val = mismatch(E)
        if prev is not None and np.sign(val) * np.sign(prev[1]) < 0:
            found.append(brentq(mismatch, prev[0], E, xtol=1e-15, rtol=1e-14))
        prev = (E, val)
        E += step
    return np.array(found[:count])

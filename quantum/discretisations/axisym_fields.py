"""External fields in the axisymmetric solver (:mod:`curvedspin.quantum.fields`).

On a surface of revolution (chart (t, φ), frame e_1 = ∂_t/√g_tt, e_2 = ∂_φ/ρ, module doc of
:mod:`.axisym`) the fields that keep the φ-rotation a symmetry enter the blocks ψ = f(t)e^{imφ}
in two places:

* **Magnetic.** D = d − i(sω + qA/ħ) with the axisymmetric gauge A = A_φ(t) dφ; dA = Bθ¹∧θ²
  = B ρ√g_tt dt∧dφ gives A_φ' = Bρ√g_tt, so (q/ħ)A_φ(t) = (q/ħ)∫_{t_0}^t Bρ√g_tt dt' is the
  flux (in units of 2πħ/q) through the cap t' < t — like ω_φ' = Kρ√g_tt for the spin. The
  block's azimuthal charge becomes σ(t) = sω_φ(t) + (q/ħ)A_φ(t): (m − sω_φ)² → (m − σ)².
  On the unit sphere with a uniform flux N (q∮B dA/ħ = 2πN), (q/ħ)A_φ = N(1 − cosθ)/2 and
  σ = N/2 + Qω_φ with Q = s + N/2: block m is the spin-Q block of m − N/2, hence Haldane's
  levels l(l + 1) − Q², l = |Q|, |Q| + 1, …; s > 0 and N > 0 add, because dω = Kθ¹∧θ² and
  dA = Bθ¹∧θ² carry the same orientation (the total "field" is sK + qB/ħ).
* **Scalar.** W(t) = (2m/ħ²)V + 2ξK − [da Costa](H² − K), in the blocks' units of ħ²/2m,
  added as ∫ f_i f_j W ρ√g_tt dt (Gauss quadrature at the block's nodes, spectral).

**Poles.** At a pole f ∼ r^{|m − σ(pole)|}: the pole charges are σ(t_0) = −s + (q/ħ)A_φ(t_0)
and σ(t_1) = s + (q/ħ)A_φ(t_1) (ω_φ → ∓1). Both must be integers off m ∈ s + ℤ, so the
total flux q∮B dA/(2πħ) = (q/ħ)(A_φ(t_1) − A_φ(t_0)) must be an integer (Dirac), refused
otherwise beyond 10⁻⁸ (the flux integral is exact to ~10⁻¹⁴; a flux meant to be quantised
but given to fewer digits is refused rather than silently rounded). The two gauges:
``north`` A_φ(t_0) = 0 (regular at the first pole, θ = 0 on the sphere) and ``south``
A_φ(t_1) = 0; they differ by the integer constant N, i.e. the gauge transformation e^{iNφ},
which relabels m → m − N and leaves the spectrum unchanged. On a torus-like profile a net
flux would need a φ-dependent A_t (the blocks couple): it is refused, pointing to grid or
mesh; a field of zero net flux is accepted, with A_φ(t_0) = 0 (no Aharonov–Bohm flux through
the hole: a constant in A_φ is physical there, not a gauge).

**Curvatures.** K and the mean curvature H come from the symbolic embedding (the
Manifold's, or the catalogue factory's for its closed-form profiles): with F = M = 0 on a
chart of revolution the principal curvatures are the meridian's κ_t = X_tt·n/|X_t|² and the
parallel's κ_φ = X_φφ·n/|X_φ|², K = κ_tκ_φ, H = (κ_t + κ_φ)/2, and H² − K = (κ_t − κ_φ)²/4
exactly (no cancellation: 0 to rounding on the sphere).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
from numpy.polynomial import chebyshev as C

from curvedspin.classical.errors import InputError
from curvedspin.classical.revolution import RevolutionProfile

from ..fields import Fields
from .axisym_basis import _BOUND_SAMPLES, AxisymError, _Coupling, revolution_profile

if TYPE_CHECKING:
    from .axisym_basis import _Profile

__all__ = ["GAUGES", "FieldCoupling", "make_coupling", "principal_curvatures",
           "surface_formula"]

GAUGES = ("north", "south")
FLUX_TOL = 1e-8            # |q∮B dA/2πħ − integer| allowed on a closed surface (module doc)
_SYMMETRY_RTOL = 1e-9      # relative φ-dependence of a formula allowed (rounding of x, y)
_T_CHECK = 513             # t samples (ends included) of the formula checks
_PHI_CHECK = 7             # φ samples of the formula checks
_CHEB_DEGREES = (64, 128, 256, 512, 1024, 2048, 4096)
_CHEB_CHECK = 4096         # Chebyshev degree of the resolvability check of a formula
_RESOLVABLE = 1e-6         # its last tenth relative to its largest coefficient (doc there)
_CHEB_TAIL = 1e-14         # relative size of the last coefficients: converged
# of the range of W: the sampled minimum's error, ≲ (h/L)²/4 ≈ 1.5e-8 of it for a smooth W
# and ≲ h/2L ≈ 1.2e-4 at a kink (abs) with h = L/4096: 8× that
_W_MARGIN = 1e-3


# ---------------------------------------------------------------------------- formulas
def surface_formula(text: str, surface: RevolutionProfile, what: str
                    ) -> Callable[[np.ndarray], np.ndarray]:
    """t ↦ the formula at (t, φ_0): a safe formula in the surface's coordinates and x, y, z
    of the embedding, checked to be finite on the surface (the poles included) and
    independent of φ (7 values of φ at 513 values of t); InputError (one line) otherwise."""
    import sympy as sp

    from ..fields import parse_field_formula

    u, v = surface.coords
    names = [u, v] + [c for c in ("x", "y", "z") if c not in (u, v)]
    symbols = [sp.Symbol(c, real=True) for c in names]
    expr = parse_field_formula(text, symbols, what)
    xyz_used = bool({str(x) for x in expr.free_symbols} & {"x", "y", "z"} - {u, v})
    if xyz_used:
        try:
            surface.embed(np.array([surface.domain[0][0]]), np.array([surface.domain[1][0]]))
        except InputError:
            raise AxisymError(f"the {what} uses x, y, z but this surface has no "
                              "embedding") from None
    fn = sp.lambdify(symbols, expr, "numpy")

    def at(t: np.ndarray, phi: np.ndarray) -> np.ndarray:
        t, phi = np.broadcast_arrays(np.asarray(t, float), np.asarray(phi, float))
        X = surface.embed(t, phi) if xyz_used else np.zeros(t.shape + (3,))
        coords = {u: t, v: phi, "x": X[..., 0], "y": X[..., 1], "z": X[..., 2]}
        with np.errstate(all="ignore"):
            out = fn(*(coords[n] for n in names))
        return np.broadcast_to(np.asarray(out, dtype=float), t.shape)

    (t0, t1), (p0, _) = surface.domain
    tt = np.linspace(t0, t1, _T_CHECK)
    pp = p0 + 2 * math.pi * np.arange(_PHI_CHECK) / _PHI_CHECK
    T, P = np.meshgrid(tt, pp, indexing="ij")
    try:
        vals = at(T, P)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError) as exc:
        raise AxisymError(f"the {what} {text!r} cannot be evaluated on the surface "
                          f"({exc})") from None
    bad = ~np.isfinite(vals)
    if bad.any():
        i, j = np.unravel_index(np.argmax(bad), bad.shape)
        raise AxisymError(f"the {what} {text!r} is not finite on the surface at "
                          f"{u} = {tt[i]:.6g}, {v} = {pp[j]:.6g}")
    scale = float(np.max(np.abs(vals))) or 1.0
    if np.max(np.abs(vals - vals[:, :1])) > _SYMMETRY_RTOL * scale:
        raise AxisymError(f"the {what} {text!r} depends on {v}: the axisymmetric solver "
                          "needs it to depend on " + u + " only; use --method grid or mesh")
    _check_resolvable(lambda t: at(t, np.full(np.shape(t), p0)), surface, text, what, u)
    return lambda t: at(np.asarray(t, float), np.full(np.shape(t), p0))


def _check_resolvable(f: Callable[[np.ndarray], np.ndarray], surface: RevolutionProfile,
                      text: str, what: str, u: str) -> None:
    """Refuse a formula that no polynomial basis resolves: its Chebyshev series on each
    smooth piece of the t-range must decay. The last tenth of _CHEB_CHECK coefficients are
    below _RESOLVABLE of the largest for anything with a bounded derivative (a kink: ~n⁻²,
    ≈ 1e-7 here), not for a singularity inside the range (1/z at the sphere's equator: O(1)),
    where the solver would double its basis and its quadrature for minutes."""
    (t0, t1), _ = surface.domain
    cuts = [t0, *sorted(b for b in getattr(surface, "breaks", ()) if t0 < b < t1), t1]
    n = _CHEB_CHECK
    x = np.cos(np.pi * np.arange(n + 1) / n)
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        vals = np.asarray(f(a + 0.5 * (b - a) * (x + 1)), float)
        if not np.all(np.isfinite(vals)):
            bad = a + 0.5 * (b - a) * (x[~np.isfinite(vals)][0] + 1)
            raise AxisymError(f"the {what} {text!r} is not finite on the surface at "
                              f"{u} = {bad:.6g}")
        c = np.abs(np.fft.rfft(np.concatenate([vals, vals[-2:0:-1]])).real) / n
        top = float(np.max(c)) or 1.0
        tail = float(np.max(c[int(0.9 * n):]))
        if tail > _RESOLVABLE * top:
            raise AxisymError(f"the {what} {text!r} is singular or too rough on the surface "
                              f"for the spectral method (its Chebyshev series in {u} does not "
                              f"decay: {tail / top:.1g} of its largest term at degree {n}); "
                              "use --method grid or mesh")


# ---------------------------------------------------------------------------- curvature
def _symbolic_manifold(surface: RevolutionProfile):
    """The Manifold with the symbolic embedding of this profile (its own, or the catalogue
    factory's for a closed-form profile), or None."""
    if surface.manifold is not None:
        return surface.manifold
    from curvedspin.classical.surfaces import SURFACES, make_surface

    spec = SURFACES.get(surface.name)
    if spec is None or spec.profile is None:
        return None
    return make_surface(surface.name, surface.params)


def principal_curvatures(manifold, t: np.ndarray | None = None):
    """The principal curvatures (κ_t, κ_φ) of a surface of revolution: the meridian's and
    the parallel's, from the symbolic embedding (module doc); with ``t`` their values there,
    else the function t ↦ (κ_t, κ_φ). The common sign follows the frame's normal
    e_1 × e_2 (irrelevant for K = κ_tκ_φ and H² − K = (κ_t − κ_φ)²/4)."""
    import sympy as sp

    from curvedspin.classical.symbolic import _diff

    surface = revolution_profile(manifold)
    m = _symbolic_manifold(surface)
    if m is None or m.embedding is None:
        raise AxisymError("the curvature terms (xi, da Costa) need the surface's symbolic "
                          "embedding: give a catalogue surface or a Manifold")
    u, v = m.coords
    X = m.embedding
    Xu = X.applyfunc(lambda e: _diff(e, u))
    Xv = X.applyfunc(lambda e: _diff(e, v))
    Xuu = Xu.applyfunc(lambda e: _diff(e, u))
    Xvv = Xv.applyfunc(lambda e: _diff(e, v))
    nrm = Xu.cross(Xv)
    size = sp.sqrt(nrm.dot(nrm))
    f = sp.lambdify((u, v), [Xuu.dot(nrm) / (size * Xu.dot(Xu)),
                             Xvv.dot(nrm) / (size * Xv.dot(Xv))], "numpy", cse=True)
    phi0 = surface.domain[1][0]

    def kappas(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tt = np.asarray(tt, dtype=float)
        with np.errstate(all="ignore"):
            a, b = f(tt, np.full_like(tt, phi0))
        return (np.broadcast_to(np.asarray(a, float), tt.shape),
                np.broadcast_to(np.asarray(b, float), tt.shape))

    return kappas if t is None else kappas(t)


# ---------------------------------------------------------------------------- flux
def _antiderivative(g: Callable[[np.ndarray], np.ndarray], t0: float, t1: float
                    ) -> tuple[Callable[[np.ndarray], np.ndarray], int]:
    """t ↦ ∫_{t_0}^t g, by the Chebyshev interpolant of g at first-kind points (interior:
    a pole's 0/0 is never evaluated), its degree doubled until the last coefficients fall
    below 10⁻¹⁴ of the largest (spectral for analytic g; integration is well conditioned)."""
    L = t1 - t0
    for deg in _CHEB_DEGREES:
        c = C.chebinterpolate(lambda x: g(t0 + 0.5 * L * (x + 1.0)), deg)
        scale = float(np.max(np.abs(c)))
        if scale == 0 or float(np.max(np.abs(c[-8:]))) <= _CHEB_TAIL * scale:
            break
    ci = C.chebint(c, lbnd=-1) * (0.5 * L)
    return (lambda t: C.chebval(2.0 * (np.asarray(t, float) - t0) / L - 1.0, ci)), deg


class FieldCoupling(_Coupling):
    """σ(t) = sω_φ + (q/ħ)A_φ and W(t) of :class:`~curvedspin.quantum.fields.Fields` on a
    profile (module doc); the attributes of :class:`.axisym_basis._Coupling`, plus
    ``info`` (what was used: flux quanta, gauge, the flux integral's degree)."""

    def __init__(self, profile: _Profile, spin: Fraction, fields: Fields, *, gauge: str,
                 hbar: float, mass: float) -> None:
        surface = profile.surface
        self.spin, self.fields, self.gauge = spin, fields, gauge
        self._cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray | None]] = {}
        self.info: dict = {"gauge": gauge}
        self._a: Callable[[np.ndarray], np.ndarray] | None = None
        first, last = Fraction(0), Fraction(0)
        if fields.magnetic:
            first, last = self._magnetic(profile, fields, hbar)
        self.pole_charges = (-spin + first, spin + last)
        self._w: Callable[[np.ndarray], np.ndarray] | None = None
        self.scalar = fields.scalar
        if self.scalar:
            self._w = self._scalar_term(surface, fields, hbar, mass)
        # the profile's bound samples (as _Profile's), and the ends (σ's limits there)
        ts = profile.t0 + profile.L * (np.arange(_BOUND_SAMPLES) + 0.5) / _BOUND_SAMPLES
        self.bound_sigma = float(spin) * profile.bound_omega + self.charge_potential(ts)
        ends = [abs(float(c)) for c in self.pole_charges] if not profile.periodic else []
        self.sigma_max = float(max([np.max(np.abs(self.bound_sigma)), *ends]))
        self.w_low, self.bound_w = 0.0, None
        if self._w is not None:
            w = self._w(ts)
            ends = self._w(np.array([profile.t0, profile.t1]))    # a pole may be the minimum
            lo = float(min(np.min(w), np.min(ends[np.isfinite(ends)], initial=np.inf)))
            hi = float(np.max(w))
            self.w_low = min(0.0, lo - _W_MARGIN * (hi - lo))
            self.bound_w = w - self.w_low

    def charge_potential(self, t: np.ndarray) -> np.ndarray:
        """(q/ħ)A_φ(t) in the chosen gauge (0 without a field)."""
        t = np.asarray(t, dtype=float)
        return np.zeros_like(t) if self._a is None else self._a(t)

    def _magnetic(self, profile: _Profile, fields: Fields, hbar: float
                  ) -> tuple[Fraction, Fraction]:
        """Set the gauge potential; return (q/ħ)A_φ at the first and the last end."""
        surface = profile.surface
        t0, t1 = profile.t0, profile.t1
        area, deg = _antiderivative(surface.volume_element_at, t0, t1)
        if fields.flux is not None:
            # uniform B = 2πħN/(q·area): (q/ħ)A_φ = N · (cap area)/(total area)
            n_total = float(fields.flux)
            total = float(area(t1))
            cap = lambda t: n_total * area(t) / total                       # noqa: E731
            self.info["field_B"] = 2 * math.pi * hbar * n_total / (fields.charge * total)
        else:
            B = surface_formula(fields.field, surface, "field")
            q = fields.charge / hbar
            cap, deg = _antiderivative(lambda t: q * B(t) * surface.volume_element_at(t),
                                       t0, t1)
            n_total = float(cap(t1))
        self.info.update(flux_quanta=n_total, flux_integral_degree=deg)
        label = f"q∮B dA/ħ/2π = {n_total:.12g}"
        if profile.periodic:
            if abs(n_total) > FLUX_TOL:
                raise AxisymError(f"a net flux through a torus-like surface ({label}) breaks "
                                  "the azimuthal separation: use --method grid or mesh")
            n_int = 0
        else:
            n_int = round(n_total)
            if abs(n_total - n_int) > FLUX_TOL:
                raise AxisymError(f"the total flux through a closed surface must be quantised:"
                                  f" {label}, not an integer (tolerance {FLUX_TOL:g})")
        # north: A_φ(t_0) = 0; south: A_φ(t_1) = 0, shifted by the integer N (module doc)
        shift = 0.0 if self.gauge == "north" else float(n_int)
        self._a = (lambda t: cap(t)) if shift == 0.0 else (lambda t: cap(t) - shift)
        n = Fraction(n_int)
        return (Fraction(0), n) if self.gauge == "north" else (-n, Fraction(0))

    def _scalar_term(self, surface: RevolutionProfile, fields: Fields, hbar: float,
                     mass: float) -> Callable[[np.ndarray], np.ndarray]:
        """t ↦ W = (2m/ħ²)V + 2ξK − [da Costa](κ_t − κ_φ)²/4 (units of ħ²/2m)."""
        V = None if fields.potential is None else surface_formula(fields.potential, surface,
                                                                  "potential")
        kappas = (principal_curvatures(surface)
                  if fields.xi != 0 or fields.ordering == "dacosta" else None)
        scale, xi, dacosta = 2 * mass / hbar**2, fields.xi, fields.ordering == "dacosta"

        def w(t: np.ndarray) -> np.ndarray:
            t = np.asarray(t, dtype=float)
            out = np.zeros_like(t) if V is None else scale * V(t)
            if kappas is not None:
                kt, kp = kappas(t)
                if xi != 0:
                    out = out + 2 * xi * kt * kp
                if dacosta:
                    out = out - 0.25 * (kt - kp) ** 2
            return out

        return w

    def on_grid(self, kind: str, nq: int, t: np.ndarray, om: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray | None]:
        key = (kind, nq)
        if key not in self._cache:
            sig = float(self.spin) * om + self.charge_potential(t)
            w = None if self._w is None else self._w(t)
            if w is not None and not np.all(np.isfinite(w)):
                raise AxisymError("the scalar terms are not finite at the quadrature nodes")
            self._cache[key] = (sig, w)
        return self._cache[key]


def make_coupling(profile: _Profile, spin: Fraction, fields: Fields | None, *,
                  gauge: str = "north", hbar: float = 1.0, mass: float = 1.0
                  ) -> FieldCoupling | None:
    """The coupling of ``fields`` on the profile, or None for the plain Ĥ (no fields, or
    trivial ones: the solver then runs exactly its field-free code)."""
    if gauge not in GAUGES:
        raise AxisymError(f"unknown gauge {gauge!r} (known: {', '.join(GAUGES)})")
    if fields is None or fields.trivial:
        return None
    return FieldCoupling(profile, spin, fields, gauge=gauge, hbar=hbar, mass=mass)

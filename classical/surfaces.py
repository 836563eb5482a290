"""The catalogue of surfaces: each entry builds a :class:`~curvedspin.classical.geometry.Manifold`.

Every entry documents its coordinates (in the order that fixes the frame e_1 = ∂_1/|∂_1|,
e_2 = the Gram–Schmidt completion) and its parameters with their defaults. ``SURFACES`` maps
the command-line names to a :class:`SurfaceSpec`; :func:`make_surface` validates user
parameters (numbers or safe formulas, see :mod:`curvedspin.classical.formula`) and builds the
manifold.

The surfaces of revolution with closed forms (sphere, spheroid, torus, capped cone — the last
in :mod:`.capped_cone`, with its walls) also have a numeric
:class:`~curvedspin.classical.revolution.RevolutionProfile` (``SurfaceSpec.profile``,
:func:`surface_profile`): the same ρ(t), √g_tt(t), ω_φ(t) as their Manifold, written out in
numpy, which is all the spectral axisymmetric solver needs. Importing this module, resolving
numeric parameters and building those profiles do not import sympy (the start-up of
``curvedspin eigs --method axisym``); the symbolic factories import it when called.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .capped_cone import CappedCone, capped_cone, capped_cone_profile
from .revolution import RevolutionProfile
from .surface_checks import SurfaceError
from .surface_checks import positive as _positive

if TYPE_CHECKING:
    import sympy as sp

    from .geometry import Manifold

__all__ = ["sphere", "spheroid", "torus", "revolution", "graph", "capped_cone", "SurfaceSpec",
           "SURFACES", "make_surface", "resolve_params", "surface_profile", "sphere_profile",
           "spheroid_profile", "torus_profile", "capped_cone_profile", "CappedCone",
           "SurfaceError"]


def _number(x: float) -> sp.Expr:
    """An exact sympy number where x is an integer (keeps the symbolic results tidy)."""
    import sympy as sp

    x = float(x)
    return sp.Integer(int(x)) if x.is_integer() else sp.Float(x)


def _check_torus(R: float, r: float) -> None:
    _positive("R", R)
    _positive("r", r)
    if not r < R:
        raise SurfaceError(f"the torus needs R > r > 0, got R={R}, r={r}")


def sphere(radius: float = 1.0) -> Manifold:
    """The round sphere of radius R.

    Coordinates (θ, φ) ∈ (0, π) × [0, 2π), X = R (sinθ cosφ, sinθ sinφ, cosθ).
    Frame e_1 = ∂_θ/R, e_2 = ∂_φ/(R sinθ); e_1 × e_2 is the outward normal.
    Coframe θ^1 = R dθ, θ^2 = R sinθ dφ, connection ω = −cosθ dφ, K = 1/R².
    """
    import sympy as sp

    from .geometry import Manifold

    _positive("radius", radius)
    th, ph = sp.symbols("theta phi", real=True)
    R = _number(radius)
    X = [R * sp.sin(th) * sp.cos(ph), R * sp.sin(th) * sp.sin(ph), R * sp.cos(th)]
    return Manifold([th, ph], embedding=X, domain=[(0.0, math.pi), (0.0, 2 * math.pi)],
                    periodic=[False, True], name="sphere", params={"radius": float(radius)})


def spheroid(a: float = 1.0, c: float = 0.5) -> Manifold:
    """The spheroid with equatorial radius a and polar semi-axis c (oblate c < a, prolate c > a).

    Coordinates (θ, φ) ∈ (0, π) × [0, 2π), X = (a sinθ cosφ, a sinθ sinφ, c cosθ);
    e_1 ∥ ∂_θ (along the meridian, southward), e_2 ∥ ∂_φ; e_1 × e_2 is the outward normal.
    """
    import sympy as sp

    from .geometry import Manifold

    _positive("a", a)
    _positive("c", c)
    th, ph = sp.symbols("theta phi", real=True)
    A, C = _number(a), _number(c)
    X = [A * sp.sin(th) * sp.cos(ph), A * sp.sin(th) * sp.sin(ph), C * sp.cos(th)]
    return Manifold([th, ph], embedding=X, domain=[(0.0, math.pi), (0.0, 2 * math.pi)],
                    periodic=[False, True], name="spheroid",
                    params={"a": float(a), "c": float(c)})


def torus(R: float = 2.0, r: float = 1.0) -> Manifold:
    """The torus of revolution with tube radius r round a circle of radius R > r > 0.

    Coordinates (θ, φ) ∈ [0, 2π)², θ poloidal (θ = 0 on the outer equator), φ toroidal;
    X = ((R + r cosθ) cosφ, (R + r cosθ) sinφ, r sinθ). e_1 ∥ ∂_θ, e_2 ∥ ∂_φ; e_1 × e_2 is
    the inward normal (toward the tube's core circle). K = cosθ / (r (R + r cosθ)).
    """
    import sympy as sp

    from .geometry import Manifold

    _check_torus(R, r)
    th, ph = sp.symbols("theta phi", real=True)
    RR, rr = _number(R), _number(r)
    rho = RR + rr * sp.cos(th)
    X = [rho * sp.cos(ph), rho * sp.sin(ph), rr * sp.sin(th)]
    return Manifold([th, ph], embedding=X, domain=[(0.0, 2 * math.pi), (0.0, 2 * math.pi)],
                    periodic=[True, True], name="torus", params={"R": float(R), "r": float(r)})


_PROFILE_TOL = 1e-9


def revolution(rho: str = "sin(t)", z: str = "cos(t)", tmin: float = 0.0,
               tmax: float = math.pi) -> Manifold:
    """A surface of revolution X = (ρ(t) cosφ, ρ(t) sinφ, z(t)), t ∈ (tmin, tmax).

    ``rho`` and ``z`` are formulas in t (parsed safely). An end where ρ vanishes is a pole
    (ρ must be positive inside). The profile is periodic in t when it closes up smoothly
    (ρ, z and their first derivatives equal at both ends): a torus-like surface.
    Coordinates (t, φ); e_1 ∥ ∂_t, e_2 ∥ ∂_φ; the normal e_1 × e_2 is ∝ (−ż cosφ, −ż sinφ, ρ̇):
    outward when the profile runs from the north pole to the south pole (z decreasing, as
    in the default ρ = sin t, z = cos t, which is the unit sphere in (θ, φ)), inward when it
    runs south to north; on a closed profile traversed counter-clockwise in the (ρ, z)
    half-plane it points inward (like the torus).

    A piecewise profile is written with abs, min and max: the unit sphere's cap t < t0,
    t0 = acos(3/4), joined to its tangent cone is ρ = sin M + (3/4) P, z = cos M − (√7/4) P
    with M = min(t, t0), P = max(t − t0, 0). The pieces must join with a continuous tangent
    (the curvature may jump; it may not be concentrated on a circle): a corner is refused
    with one line, and the geometry of every piece is verified against finite differences of
    the embedding (:class:`~curvedspin.classical.geometry.Manifold`, ``check``).
    """
    import sympy as sp

    from .formula import FormulaError, parse_formula
    from .geometry import Manifold

    t, ph = sp.symbols("t phi", real=True)
    try:
        rho_e, z_e = parse_formula(rho, [t]), parse_formula(z, [t])
    except FormulaError as exc:
        raise SurfaceError(f"profile: {exc}") from None
    if not (math.isfinite(tmin) and math.isfinite(tmax) and tmin < tmax):
        raise SurfaceError(f"the profile needs tmin < tmax, got tmin={tmin}, tmax={tmax}")
    _check_profile(t, rho_e, z_e, tmin, tmax)
    f = sp.lambdify(t, [rho_e, z_e, sp.diff(rho_e, t), sp.diff(z_e, t)], "math")
    a, b = f(tmin), f(tmax)
    closed = all(abs(x - y) <= _PROFILE_TOL * (1 + abs(x)) for x, y in zip(a, b, strict=True))
    X = [rho_e * sp.cos(ph), rho_e * sp.sin(ph), z_e]
    return Manifold([t, ph], embedding=X, domain=[(tmin, tmax), (0.0, 2 * math.pi)],
                    periodic=[closed, True], name="revolution",
                    params={"rho": rho, "z": z, "tmin": tmin, "tmax": tmax})


def _check_profile(t: sp.Symbol, rho: sp.Expr, z: sp.Expr, tmin: float, tmax: float,
                   samples: int = 2001) -> None:
    """Refuse profiles that are not finite, not positive inside, or not regular (speed 0)."""
    import sympy as sp

    tt = np.linspace(tmin, tmax, samples)
    f = sp.lambdify(t, [rho, z, sp.diff(rho, t), sp.diff(z, t)], "numpy")
    with np.errstate(all="ignore"):
        vals = [np.broadcast_to(np.asarray(v, dtype=float), tt.shape) for v in f(tt)]
    for name, v in zip(("rho", "z", "rho'", "z'"), vals, strict=True):
        bad = ~np.isfinite(v)
        if bad.any():
            raise SurfaceError(f"{name}(t) is not finite at t = {tt[np.argmax(bad)]:.6g}")
    r, _, dr, dz = vals
    inner = r[1:-1]
    if np.any(inner <= 0):
        raise SurfaceError(f"rho(t) must be positive inside the profile; rho = "
                           f"{inner.min():.3g} at t = {tt[1:-1][np.argmin(inner)]:.6g}")
    speed = np.hypot(dr, dz)
    if np.any(speed <= 1e-12):
        raise SurfaceError(f"the profile is degenerate (zero speed) at t = "
                           f"{tt[np.argmin(speed)]:.6g}")
    for end, rv in ((tmin, r[0]), (tmax, r[-1])):
        if rv < -1e-12:
            raise SurfaceError(f"rho(t) is negative at t = {end:.6g}")


def graph(h: str = "0.2*sin(x)*cos(y)", Lx: float = 2 * math.pi,
          Ly: float = 2 * math.pi) -> Manifold:
    """A periodic height field z = h(x, y) over [0, Lx) × [0, Ly): a bumpy flat torus.

    Coordinates (x, y), X = (x, y, h(x, y)); the chart is not orthogonal (g_xy = h_x h_y).
    e_1 ∥ ∂_x, e_2 the Gram–Schmidt completion of ∂_y; e_1 × e_2 is the upward normal.
    h must be periodic with periods Lx, Ly (checked numerically). Total curvature is zero.
    """
    import sympy as sp

    from .formula import FormulaError, parse_formula
    from .geometry import Manifold

    _positive("Lx", Lx)
    _positive("Ly", Ly)
    x, y = sp.symbols("x y", real=True)
    try:
        h_e = parse_formula(h, [x, y])
    except FormulaError as exc:
        raise SurfaceError(f"height: {exc}") from None

    f = sp.lambdify((x, y), [h_e, sp.diff(h_e, x), sp.diff(h_e, y)], "numpy")
    xs, ys = np.meshgrid(np.linspace(0, Lx, 65), np.linspace(0, Ly, 65), indexing="ij")
    with np.errstate(all="ignore"):
        vals = [np.broadcast_to(np.asarray(v, float), xs.shape) for v in f(xs, ys)]
    for name, v in zip(("h", "h_x", "h_y"), vals, strict=True):
        bad = ~np.isfinite(v)
        if bad.any():
            i = np.argmax(bad.ravel())
            raise SurfaceError(f"{name} is not finite at (x, y) = "
                               f"({xs.ravel()[i]:.6g}, {ys.ravel()[i]:.6g})")
    hv = vals[0]
    scale = 1 + np.max(np.abs(hv))
    if np.max(np.abs(hv[0] - hv[-1])) > 1e-9 * scale or \
            np.max(np.abs(hv[:, 0] - hv[:, -1])) > 1e-9 * scale:
        raise SurfaceError(f"h(x, y) is not periodic with periods Lx={Lx:g}, Ly={Ly:g}")
    return Manifold([x, y], embedding=[x, y, h_e], domain=[(0.0, Lx), (0.0, Ly)],
                    periodic=[True, True], name="graph", params={"h": h, "Lx": Lx, "Ly": Ly})


# ---------------------------------------------------------------------------- closed forms
# The numeric profiles of the surfaces of revolution above: (ρ, √g_tt, ω_φ) and the meridian
# height z in the same chart, written out from their embeddings (ω_φ = −ρ'/√g_tt; the module
# doc of curvedspin.classical.revolution). They validate their parameters with the same checks and
# messages as the symbolic factories, and agree with them to rounding (tests).
def sphere_profile(radius: float = 1.0) -> RevolutionProfile:
    """The sphere of radius R, numerically: ρ = R sinθ, √g_tt = R, ω_φ = −cosθ, z = R cosθ."""
    _positive("radius", radius)
    R = float(radius)

    def geometry(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return R * np.sin(t), np.full_like(t, R), -np.cos(t)

    return RevolutionProfile.from_closed_form(
        geometry, lambda t: R * np.cos(t), t_range=(0.0, math.pi),
        periodic=False, name="sphere", params={"radius": R}, coords=("theta", "phi"))


def spheroid_profile(a: float = 1.0, c: float = 0.5) -> RevolutionProfile:
    """The spheroid, numerically: ρ = a sinθ, z = c cosθ, √g_tt = √(a²cos²θ + c²sin²θ),
    ω_φ = −a cosθ/√g_tt."""
    _positive("a", a)
    _positive("c", c)
    A, C = float(a), float(c)

    def geometry(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cos, sin = np.cos(t), np.sin(t)
        sg = np.hypot(A * cos, C * sin)
        return A * sin, sg, -A * cos / sg

    return RevolutionProfile.from_closed_form(
        geometry, lambda t: C * np.cos(t), t_range=(0.0, math.pi),
        periodic=False, name="spheroid", params={"a": A, "c": C}, coords=("theta", "phi"))


def torus_profile(R: float = 2.0, r: float = 1.0) -> RevolutionProfile:
    """The torus, numerically: ρ = R + r cosθ, z = r sinθ, √g_tt = r, ω_φ = sinθ
    (θ periodic)."""
    _check_torus(R, r)
    RR, rr = float(R), float(r)

    def geometry(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return RR + rr * np.cos(t), np.full_like(t, rr), np.sin(t)

    return RevolutionProfile.from_closed_form(
        geometry, lambda t: rr * np.sin(t),
        t_range=(0.0, 2 * math.pi), periodic=True, name="torus", params={"R": RR, "r": rr},
        coords=("theta", "phi"))


@dataclass(frozen=True)
class SurfaceSpec:
    """A catalogue entry: the factory, its coordinates and its parameters with defaults.

    A parameter whose default is a string is a formula (kept as text, parsed by the
    factory); the others are numbers (``"2*pi"`` is accepted). ``profile``, for surfaces of
    revolution with closed forms, builds the numeric profile from the same parameters.
    """

    factory: Callable[..., Manifold]
    coords: tuple[str, ...]
    params: Mapping[str, float | str] = field(default_factory=dict)
    summary: str = ""
    profile: Callable[..., RevolutionProfile] | None = None


SURFACES: dict[str, SurfaceSpec] = {
    "sphere": SurfaceSpec(sphere, ("theta", "phi"), {"radius": 1.0},
                          "round sphere, X = radius (sinθ cosφ, sinθ sinφ, cosθ)",
                          sphere_profile),
    "spheroid": SurfaceSpec(spheroid, ("theta", "phi"), {"a": 1.0, "c": 0.5},
                            "X = (a sinθ cosφ, a sinθ sinφ, c cosθ); oblate c < a, prolate c > a",
                            spheroid_profile),
    "torus": SurfaceSpec(torus, ("theta", "phi"), {"R": 2.0, "r": 1.0},
                         "X = ((R + r cosθ) cosφ, (R + r cosθ) sinφ, r sinθ), θ poloidal",
                         torus_profile),
    "revolution": SurfaceSpec(revolution, ("t", "phi"),
                              {"rho": "sin(t)", "z": "cos(t)", "tmin": 0.0, "tmax": math.pi},
                              "X = (rho(t) cosφ, rho(t) sinφ, z(t)), t in (tmin, tmax)"),
    "capped_cone": SurfaceSpec(capped_cone, ("t", "phi"),
                               {"a": 1.0, "alpha": math.asin(0.75), "r_outer": 4.0,
                                "r_inner": 0.0},
                               "spherical cap (radius a) joined C¹ to a cone of half-angle "
                               "alpha, walls at apex distances r_inner (0: none) and r_outer",
                               capped_cone_profile),
    "graph": SurfaceSpec(graph, ("x", "y"), {"h": "0.2*sin(x)*cos(y)", "Lx": 2 * math.pi,
                                             "Ly": 2 * math.pi},
                         "periodic height field z = h(x, y) over [0, Lx) x [0, Ly)"),
}


def resolve_params(name: str, params: Mapping[str, str | float] | None = None
                   ) -> dict[str, float | str]:
    """The full parameter set of surface ``name``: defaults overridden by ``params``."""
    if name not in SURFACES:
        raise SurfaceError(f"unknown surface {name!r} (known: {', '.join(sorted(SURFACES))})")
    spec = SURFACES[name]
    values = dict(spec.params)
    for key, raw in (params or {}).items():
        if key not in spec.params:
            known = ", ".join(spec.params) or "none"
            raise SurfaceError(f"unknown parameter {key!r} for surface {name!r} "
                               f"(parameters: {known})")
        if isinstance(spec.params[key], str):
            values[key] = str(raw)
            continue
        values[key] = _parse_number(raw, key)
    return values


def _parse_number(raw: str | float, key: str) -> float:
    """A numeric parameter: plain finite numbers directly, the rest (``2*pi``, bad input)
    by :func:`curvedspin.classical.formula.parse_number`, which imports sympy."""
    if not isinstance(raw, bool):
        try:
            value = float(raw)
        except (TypeError, ValueError):
            value = math.nan
        if math.isfinite(value):
            return value
    from .formula_syntax import FormulaError, parse_number

    try:
        return parse_number(raw, key)
    except FormulaError as exc:
        raise SurfaceError(f"parameter {key}: {exc}") from None


def make_surface(name: str = "sphere", params: Mapping[str, str | float] | None = None
                 ) -> Manifold:
    """Build catalogue surface ``name`` with ``params`` (strings are parsed safely)."""
    from .geometry import GeometryError

    values = resolve_params(name, params)
    try:
        return SURFACES[name].factory(**values)
    except GeometryError as exc:
        raise SurfaceError(str(exc)) from None


def surface_profile(name: str = "sphere", params: Mapping[str, str | float] | None = None
                    ) -> RevolutionProfile | None:
    """The closed-form numeric profile of catalogue surface ``name`` (no sympy), or None if
    it has none (``revolution``, ``graph``: build the Manifold, :func:`make_surface`)."""
    values = resolve_params(name, params)
    factory = SURFACES[name].profile
    return None if factory is None else factory(**values)

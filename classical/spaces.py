"""The catalogue of three-dimensional spaces, each a :class:`~.geometry.Manifold` with a metric.

The counterpart of :mod:`curvedspin.classical.surfaces`: each entry documents its
coordinates (in the order that fixes the frame: e_1 ∥ ∂_1, then Gram–Schmidt) and its
parameters with defaults; ``SPACES`` maps the command-line names to a :class:`SpaceSpec`,
:func:`make_space` validates parameters (numbers, or formulas in x, y, z parsed by
:func:`~curvedspin.classical.formula.parse_formula`, never evaluated) and builds the
manifold. Numbers enter the metric as the exact rationals of their shortest decimal form
(0.5 → 1/2): sympy then simplifies exactly (a float ε left 1e-16 residues in the Berger
coframe and took twice as long).

A formula metric must be finite and positive definite at interior points of the box (a
tensor grid of 9 points per axis and the Manifold's 256 Halton probe points); it may
degenerate only on a face of a non-periodic coordinate (an axis such as η = 0 on S³). On a
periodic coordinate the metric and its normal derivative must agree at both ends (relative
1e-9, on points of the face): a seam would be a wall of concentrated curvature.

Spin structures: one letter, ``p`` or ``a``, per periodic coordinate in coordinate order
(spinors periodic or antiperiodic round that loop in the coordinate frame). A contractible
loop — a circle that collapses on an axis, φ on S² × S¹, ξ1 and ξ2 on S³ — has only ``p``,
"the unique one" (the frame's winding round the axis fixes its lift; the discretisation
finds it). Importing this module and resolving parameters do not import sympy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import TYPE_CHECKING

import numpy as np

from .errors import InputError

if TYPE_CHECKING:
    import sympy as sp

    from .geometry import Manifold

__all__ = ["s3", "berger", "s2xs1", "t3", "conformal", "metric", "SpaceSpec", "SPACES",
           "SpaceError", "resolve_space_params", "make_space", "space_spin_structures",
           "resolve_spin_structure", "space_points"]

_TWO_PI = 2 * math.pi
_PERIODIC_RTOL = 1e-9   # the metric at both ends of a periodic coordinate, relative
_GRID = 9               # interior points per axis of the formula metrics' tensor grid
_XYZ = ("x", "y", "z")


class SpaceError(InputError):
    """An unknown space, an invalid parameter or spin structure (one-line message)."""


# ------------------------------------------------------------------------------ helpers
def _exact(value: float) -> sp.Expr:
    """``value`` as the exact rational of its shortest decimal form (2.0 → 2, 0.8 → 4/5)."""
    import sympy as sp

    return sp.Rational(repr(float(value)))


def _positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
        raise SpaceError(f"{name} must be a positive finite number, got {value}")


def _interval(lo_name: str, hi_name: str, lo: float, hi: float) -> tuple[float, float]:
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise SpaceError(f"the box needs finite {lo_name} < {hi_name}, got {lo_name}={lo:g}, "
                         f"{hi_name}={hi:g}")
    return float(lo), float(hi)


def _check_sides(sides: object) -> str:
    if not (isinstance(sides, str) and len(sides) == 3 and set(sides) <= set("pd")):
        raise SpaceError(f"sides must be three letters p (periodic) or d (closed), one per "
                         f"axis x, y, z, got {sides!r}")
    return sides


def _formula(key: str, text: str) -> sp.Expr:
    """A formula in x, y, z with its numbers made exact (:func:`_exact`)."""
    import sympy as sp

    from .formula import FormulaError, parse_formula

    try:
        expr = parse_formula(text, [sp.Symbol(c, real=True) for c in _XYZ])
    except FormulaError as exc:
        raise SpaceError(f"{key}: {exc}") from None
    return expr.xreplace({f: _exact(f) for f in expr.atoms(sp.Float)})


def _hopf(name: str, radius: float, eps: float, params: dict[str, float]) -> Manifold:
    """R²[dη² + cos²η dξ1² + sin²η dξ2² + (ε² − 1)σ3²], σ3 = cos²η dξ1 + sin²η dξ2."""
    import sympy as sp

    from .geometry import Manifold

    _positive("radius", radius)
    _positive("eps", eps)
    eta = sp.Symbol("eta", real=True)
    c2, s2, k = sp.cos(eta) ** 2, sp.sin(eta) ** 2, _exact(eps) ** 2 - 1
    g = _exact(radius) ** 2 * sp.Matrix([[1, 0, 0], [0, c2 + k * c2**2, k * c2 * s2],
                                         [0, k * c2 * s2, s2 + k * s2**2]])
    return Manifold([eta, "xi1", "xi2"], metric=g, periodic=[False, True, True], name=name,
                    domain=[(0.0, math.pi / 2), (0.0, _TWO_PI), (0.0, _TWO_PI)], params=params)


def _box(Lx: float, Ly: float, Lz: float) -> list[tuple[float, float]]:
    for name, v in (("Lx", Lx), ("Ly", Ly), ("Lz", Lz)):
        _positive(name, v)
    return [(0.0, float(Lx)), (0.0, float(Ly)), (0.0, float(Lz))]


# ---------------------------------------------------------------------------- factories
def s3(radius: float = 1.0) -> Manifold:
    """The round three-sphere of radius R in Hopf coordinates.

    Coordinates (η, ξ1, ξ2) ∈ [0, π/2] × [0, 2π)², the point (R cosη e^{iξ1}, R sinη e^{iξ2})
    ∈ C² = R⁴ (:func:`space_points`); g = R²(dη² + cos²η dξ1² + sin²η dξ2²). The ξ1 circle
    collapses at η = π/2 and the ξ2 circle at η = 0 (axes, not boundaries); the Hopf fibres
    are the orbits of ∂ξ1 + ∂ξ2. Frame e_1 = ∂_η/R, e_2 = ∂_ξ1/(R cosη), e_3 = ∂_ξ2/(R sinη).
    Sectional curvature 1/R², scalar curvature 6/R², volume 2π²R³.
    """
    return _hopf("s3", radius, 1.0, {"radius": float(radius)})


def berger(radius: float = 1.0, eps: float = 0.5) -> Manifold:
    """The Berger sphere: S³ of radius R with its Hopf fibres scaled by ε.

    Coordinates (η, ξ1, ξ2) and points in R⁴ as for :func:`s3`;
    g = R²[dη² + cos²η dξ1² + sin²η dξ2² + (ε² − 1)(cos²η dξ1 + sin²η dξ2)²]
    = R²(σ1² + σ2² + ε²σ3²) with σ3 = cos²η dξ1 + sin²η dξ2 dual to the fibre ∂ξ1 + ∂ξ2
    (length 2πRε). Not orthogonal: g_ξ1ξ2 = R²(ε² − 1)cos²η sin²η. ε = 1 is :func:`s3`.
    Scalar curvature (8 − 2ε²)/R², volume 2π²R³ε. The fibres are the orbits of left
    multiplication by e^{it} on q = z1 + z2 j ∈ SU(2), so these σ_a are right-invariant;
    q ↦ q⁻¹, then a rotation taking i to k, is an isometry onto the left-invariant Berger
    metric of :mod:`curvedspin.quantum.peter_weyl` (fibres along X_3 = q k): its Peter–Weyl
    blocks give the exact spectra.
    """
    return _hopf("berger", radius, eps, {"radius": float(radius), "eps": float(eps)})


def s2xs1(radius: float = 1.0, length: float = _TWO_PI) -> Manifold:
    """The product S² × S¹ of a round sphere of radius R and a circle of length L.

    Coordinates (θ, φ, z) ∈ [0, π] × [0, 2π) × [0, L), g = R²dθ² + R² sin²θ dφ² + dz²;
    the φ circle collapses at the poles θ = 0, π (axes), z is a non-contractible loop.
    Frame e_1 = ∂_θ/R, e_2 = ∂_φ/(R sinθ), e_3 = ∂_z; scalar curvature 2/R², volume 4πR²L.
    Points (:func:`space_points`): (R sinθ cosφ, R sinθ sinφ, R cosθ, z) ∈ R³ × [0, L).
    """
    import sympy as sp

    from .geometry import Manifold

    _positive("radius", radius)
    _positive("length", length)
    R = _exact(radius)
    th = sp.Symbol("theta", real=True)
    return Manifold(["theta", "phi", "z"], metric=sp.diag(R**2, R**2 * sp.sin(th) ** 2, 1),
                    domain=[(0.0, math.pi), (0.0, _TWO_PI), (0.0, float(length))],
                    periodic=[False, True, True], name="s2xs1",
                    params={"radius": float(radius), "length": float(length)})


def t3(Lx: float = _TWO_PI, Ly: float = _TWO_PI, Lz: float = _TWO_PI) -> Manifold:
    """The flat three-torus [0, Lx) × [0, Ly) × [0, Lz), g = dx² + dy² + dz².

    Coordinates (x, y, z), all periodic; frame e_i = ∂_i, connection and curvature zero.
    Points (:func:`space_points`): the coordinates themselves.
    """
    import sympy as sp

    from .geometry import Manifold

    box = _box(Lx, Ly, Lz)
    return Manifold(list(_XYZ), metric=sp.eye(3), domain=box, periodic=[True] * 3, name="t3",
                    params={"Lx": box[0][1], "Ly": box[1][1], "Lz": box[2][1]})


def conformal(phi: str = "0.2*cos(x)*cos(y)*cos(z)", Lx: float = _TWO_PI,
              Ly: float = _TWO_PI, Lz: float = _TWO_PI) -> Manifold:
    """A conformally flat three-torus: g = e^{2φ(x, y, z)}(dx² + dy² + dz²).

    Coordinates (x, y, z) on [0, Lx) × [0, Ly) × [0, Lz), all periodic; ``phi`` is a formula
    in x, y, z, which must be finite and periodic (value and derivative) with these periods.
    Frame e_i = e^{−φ}∂_i; scalar curvature −e^{−2φ}(4Δφ + 2|∇φ|²) (flat Δ and ∇).
    Points (:func:`space_points`): the coordinates themselves.
    """
    import sympy as sp

    from .geometry import Manifold

    box = _box(Lx, Ly, Lz)
    f = sp.exp(2 * _formula("phi", phi))
    m = Manifold(list(_XYZ), metric=sp.diag(f, f, f), domain=box, periodic=[True] * 3,
                 name="conformal",
                 params={"phi": phi, "Lx": box[0][1], "Ly": box[1][1], "Lz": box[2][1]})
    _check_metric(m, [["phi"] * 3] * 3, "phi: the metric e^(2 phi)")
    return m


_G_NAMES = [["gxx", "gxy", "gxz"], ["gxy", "gyy", "gyz"], ["gxz", "gyz", "gzz"]]


def metric(gxx: str = "1", gxy: str = "0.3*cos(z)", gxz: str = "0", gyy: str = "1",
           gyz: str = "0", gzz: str = "1", xmin: float = 0.0, xmax: float = _TWO_PI,
           ymin: float = 0.0, ymax: float = _TWO_PI, zmin: float = 0.0,
           zmax: float = _TWO_PI, sides: str = "ppp") -> Manifold:
    """A metric given by its six components g_ij(x, y, z) on a coordinate box.

    Coordinates (x, y, z) ∈ [xmin, xmax] × [ymin, ymax] × [zmin, zmax]; ``sides`` has one
    letter per axis, ``p`` periodic (period max − min) or ``d`` closed (a Dirichlet face, or
    an axis where a coordinate circle collapses: the discretisation tells them apart). The
    metric must be finite and positive definite inside the box and periodic across the
    faces of periodic axes; it may degenerate only on the faces of closed ones. Frame: the
    Gram–Schmidt completion of ∂_x, ∂_y, ∂_z. Points (:func:`space_points`): the coordinates.
    """
    import sympy as sp

    from .geometry import Manifold

    box = [_interval(f"{c}min", f"{c}max", lo, hi)
           for c, lo, hi in zip(_XYZ, (xmin, ymin, zmin), (xmax, ymax, zmax), strict=True)]
    sides = _check_sides(sides)
    texts = {"gxx": gxx, "gxy": gxy, "gxz": gxz, "gyy": gyy, "gyz": gyz, "gzz": gzz}
    exprs = {k: _formula(k, v) for k, v in texts.items()}
    g = sp.Matrix(3, 3, lambda i, j: exprs[_G_NAMES[i][j]])
    m = Manifold(list(_XYZ), metric=g, domain=box, periodic=[c == "p" for c in sides],
                 name="metric", params={**texts, "xmin": box[0][0], "xmax": box[0][1],
                                        "ymin": box[1][0], "ymax": box[1][1],
                                        "zmin": box[2][0], "zmax": box[2][1], "sides": sides})
    _check_metric(m, _G_NAMES, "the metric (gxx, ..., gzz)")
    return m


# ------------------------------------------------------------------------ numeric checks
def _interior_points(m: Manifold) -> np.ndarray:
    """A 9³ tensor grid inside the box (a periodic axis from its lo end, a closed one at
    (k + 1)/10 of its range) and the Manifold's Halton probe points: shape (P, 3)."""
    axes = []
    for (lo, hi), per in zip(m.domain, m.periodic, strict=True):
        k = np.arange(_GRID)
        axes.append(lo + (hi - lo) * (k / _GRID if per else (k + 1) / (_GRID + 1)))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.concatenate([grid, m._probe_points()])


def _where(pts: np.ndarray) -> str:
    return "(x, y, z) = (" + ", ".join(f"{v:.6g}" for v in pts) + ")"


def _refuse_non_finite(g: np.ndarray, pts: np.ndarray, names: list[list[str]]) -> None:
    bad = ~np.isfinite(g)
    if bad.any():
        p, i, j = np.argwhere(bad)[0]
        raise SpaceError(f"{names[i][j]} is not finite at {_where(pts[p])}")


def _check_metric(m: Manifold, names: list[list[str]], label: str) -> None:
    """Refuse a metric that is not finite and positive definite inside the box, or not
    periodic (value and normal derivative, relative 1e-9) across a periodic axis's faces."""
    pts = _interior_points(m)
    with np.errstate(all="ignore"):
        g = m.metric_at(*pts.T)
    _refuse_non_finite(g, pts, names)
    lam = np.linalg.eigvalsh(g)
    bad = lam[:, 0] <= 1e-12 * np.abs(lam).max(axis=1)
    if bad.any():
        p = int(np.argmax(bad))
        raise SpaceError(f"{label} is not positive definite at {_where(pts[p])} "
                         f"(eigenvalues {', '.join(f'{v:.3g}' for v in lam[p])})")
    for d, per in enumerate(m.periodic):
        if per:
            _check_periodic(m, d, np.unique(np.delete(pts, d, axis=1), axis=0), names)


def _check_periodic(m: Manifold, d: int, face: np.ndarray, names: list[list[str]]) -> None:
    """The metric and its d-derivative at both ends of periodic coordinate d agree at the
    face points ``face`` (the other two coordinates), relative 1e-9."""
    import sympy as sp

    lo, hi = m.domain[d]
    dg = sp.lambdify(m.coords, list(sp.diff(m.metric, m.coords[d])), "numpy")
    ends = []
    for end in (lo, hi):
        u = np.insert(face, d, end, axis=1)
        with np.errstate(all="ignore"):
            vals = m.metric_at(*u.T)
            der = np.stack([np.broadcast_to(np.asarray(v, float), len(u))
                            for v in dg(*u.T)], axis=-1).reshape(vals.shape)
        _refuse_non_finite(vals, u, names)
        _refuse_non_finite(der, u, names)
        ends.append((vals, der))
    (g0, d0), (g1, d1) = ends
    scale = max(np.abs(g0).max(), np.abs(g1).max())
    dscale = max(np.abs(d0).max(), np.abs(d1).max(), scale / (hi - lo))
    for a, b, s, what in ((g0, g1, scale, ""), (d0, d1, dscale, " (its derivative)")):
        off = np.abs(a - b) > _PERIODIC_RTOL * s
        if off.any():
            _, i, j = np.argwhere(off)[0]
            raise SpaceError(f"{names[i][j]} is not periodic in {m.coords[d]} over "
                             f"[{lo:g}, {hi:g}]{what}")


# ----------------------------------------------------------------------------- points
def _hopf_points(*u: np.ndarray, radius: float = 1.0, **_: object) -> np.ndarray:
    """(R cosη e^{iξ1}, R sinη e^{iξ2}) ∈ C² as R⁴ points, shape ``u.shape + (4,)``."""
    eta, xi1, xi2 = np.broadcast_arrays(*(np.asarray(v, float) for v in u))
    c, s = radius * np.cos(eta), radius * np.sin(eta)
    return np.stack([c * np.cos(xi1), c * np.sin(xi1), s * np.cos(xi2), s * np.sin(xi2)], -1)


def _s2xs1_points(*u: np.ndarray, radius: float = 1.0, **_: object) -> np.ndarray:
    """(R sinθ cosφ, R sinθ sinφ, R cosθ, z): the sphere in R³ and the circle's coordinate."""
    theta, phi, z = np.broadcast_arrays(*(np.asarray(v, float) for v in u))
    r = radius * np.sin(theta)
    return np.stack([r * np.cos(phi), r * np.sin(phi), radius * np.cos(theta), z], -1)


def _coordinate_points(*u: np.ndarray, **_: object) -> np.ndarray:
    """The coordinates themselves, shape ``u.shape + (3,)``."""
    return np.stack(np.broadcast_arrays(*(np.asarray(v, float) for v in u)), -1)


# ---------------------------------------------------------------------------- catalogue
def _letters(*per_loop: str) -> tuple[str, ...]:
    """Every spin structure: one letter from each periodic coordinate's choices."""
    return tuple("".join(c) for c in product(*per_loop))


@dataclass(frozen=True)
class SpaceSpec:
    """A catalogue entry. A string default is kept as text (a formula, or ``sides``) for
    the factory; the others are numbers (``"2*pi"`` is accepted). ``spin_structures``: the
    allowed strings at the default parameters, the default first (any parameters:
    :func:`space_spin_structures`); ``embed(*u, **params)``: points (:func:`space_points`).
    """

    factory: Callable[..., Manifold]
    coords: tuple[str, ...]
    params: Mapping[str, float | str] = field(default_factory=dict)
    summary: str = ""
    spin_structures: tuple[str, ...] = ("",)
    embed: Callable[..., np.ndarray] | None = None
    dimension: int = 3


_PA = "pa"
_BOX = {"Lx": _TWO_PI, "Ly": _TWO_PI, "Lz": _TWO_PI}
SPACES: dict[str, SpaceSpec] = {
    "s3": SpaceSpec(s3, ("eta", "xi1", "xi2"), {"radius": 1.0},
                    "round S³ of radius R, Hopf coordinates: (R cosη e^{iξ1}, R sinη e^{iξ2})",
                    ("pp",), _hopf_points),
    "berger": SpaceSpec(berger, ("eta", "xi1", "xi2"), {"radius": 1.0, "eps": 0.5},
                        "Berger sphere R²(σ1² + σ2² + eps²σ3²): the Hopf fibres of S³ scaled "
                        "by eps", ("pp",), _hopf_points),
    "s2xs1": SpaceSpec(s2xs1, ("theta", "phi", "z"), {"radius": 1.0, "length": _TWO_PI},
                       "S² of radius R times a circle of length L: R²(dθ² + sin²θ dφ²) + dz²",
                       _letters("p", _PA), _s2xs1_points),
    "t3": SpaceSpec(t3, _XYZ, dict(_BOX), "flat torus [0, Lx) x [0, Ly) x [0, Lz)",
                    _letters(_PA, _PA, _PA), _coordinate_points),
    "conformal": SpaceSpec(conformal, _XYZ, {"phi": "0.2*cos(x)*cos(y)*cos(z)", **_BOX},
                           "conformally flat torus e^{2 phi(x, y, z)}(dx² + dy² + dz²)",
                           _letters(_PA, _PA, _PA), _coordinate_points),
    "metric": SpaceSpec(metric, _XYZ,
                        {"gxx": "1", "gxy": "0.3*cos(z)", "gxz": "0", "gyy": "1", "gyz": "0",
                         "gzz": "1", "xmin": 0.0, "xmax": _TWO_PI, "ymin": 0.0,
                         "ymax": _TWO_PI, "zmin": 0.0, "zmax": _TWO_PI, "sides": "ppp"},
                        "g_ij(x, y, z) on a box; sides: p (periodic) or d (closed) per axis",
                        _letters(_PA, _PA, _PA), _coordinate_points),
}


def resolve_space_params(name: str, params: Mapping[str, str | float] | None = None
                         ) -> dict[str, float | str]:
    """The full parameter set of space ``name``: defaults overridden by ``params``.

    Parameters
    ----------
    name
        A key of :data:`SPACES`.
    params
        Overrides: numbers or numeric text (``"2*pi"``) for numeric parameters, text for
        formulas and ``sides`` (kept as text; the factory parses and checks them).

    Raises
    ------
    SpaceError
        An unknown space or parameter, or a number that does not parse (one line).
    """
    from .surfaces import SurfaceError, _parse_number

    if name not in SPACES:
        raise SpaceError(f"unknown space {name!r} (known: {', '.join(SPACES)})")
    spec = SPACES[name]
    values = dict(spec.params)
    for key, raw in (params or {}).items():
        if key not in spec.params:
            raise SpaceError(f"unknown parameter {key!r} for space {name!r} "
                             f"(parameters: {', '.join(spec.params)})")
        if isinstance(spec.params[key], str):
            values[key] = str(raw)
            continue
        try:
            values[key] = _parse_number(raw, key)
        except SurfaceError as exc:
            raise SpaceError(str(exc)) from None
    return values


def make_space(name: str = "s3", params: Mapping[str, str | float] | None = None
               ) -> Manifold:
    """Build catalogue space ``name`` with ``params`` (strings are parsed safely).

    Parameters
    ----------
    name, params
        As for :func:`resolve_space_params`.

    Returns
    -------
    Manifold
        The three-dimensional chart, its metric, domain and periodicity.

    Raises
    ------
    SpaceError
        A bad parameter or formula metric (module doc), in one line naming it.
    """
    from .geometry import GeometryError

    values = resolve_space_params(name, params)
    try:
        return SPACES[name].factory(**values)
    except GeometryError as exc:
        raise SpaceError(str(exc)) from None


def space_spin_structures(name: str, params: Mapping[str, str | float] | None = None
                          ) -> tuple[str, ...]:
    """The allowed ``spin_structure`` strings of space ``name``, the default first.

    One letter per periodic coordinate, in coordinate order; a contractible loop has only
    ``p`` (its structure is unique). ``metric`` has both letters for each periodic axis of
    its ``sides`` (the discretisation detects circles that collapse on an axis itself).
    """
    values = resolve_space_params(name, params)
    if name == "metric":
        return _letters(*[_PA for c in _check_sides(values["sides"]) if c == "p"])
    return SPACES[name].spin_structures


def resolve_spin_structure(name: str, spin_structure: str | None = None,
                           params: Mapping[str, str | float] | None = None) -> str:
    """``spin_structure`` checked against :func:`space_spin_structures`.

    Parameters
    ----------
    name, params
        As for :func:`resolve_space_params`.
    spin_structure
        One letter p/a per periodic coordinate, or None for the default (all 'p').

    Returns
    -------
    str
        The spin structure.

    Raises
    ------
    SpaceError
        One not allowed on this space (``params=("spin_structure",)`` for the CLI's flag).
    """
    allowed = space_spin_structures(name, params)
    if spin_structure is None:
        return allowed[0]
    if spin_structure not in allowed:
        coords = ", ".join(SPACES[name].coords)
        raise SpaceError(f"spin_structure {spin_structure!r} is not allowed on {name}: choose "
                         f"from {', '.join(map(repr, allowed))} (one letter p/a per periodic "
                         f"coordinate of ({coords}); a contractible loop has only p)",
                         params=("spin_structure",))
    return spin_structure


def space_points(name: str, u: Sequence[np.ndarray],
                 params: Mapping[str, str | float] | None = None) -> np.ndarray:
    """The points of coordinates ``u`` (three arrays) in the space's embedding, shape
    ``u.shape + (N,)``: R⁴ for s3 and berger, R³ × [0, L) for s2xs1, the coordinates for
    the flat-box spaces (see each factory)."""
    values = resolve_space_params(name, params)
    if len(u) != 3:
        raise SpaceError(f"space_points needs three coordinate arrays, got {len(u)}")
    return SPACES[name].embed(*u, **values)

"""External fields and the ordering of the quantum Hamiltonian: one specification for all.

The Hamiltonian of every discretisation becomes

    Ĥ = (1/2m) (−iħD)*(−iħD) + V + V_order,    D = d − i(sω + qA/ħ),

* **Magnetic field.** A charge q in a field B given as a density on the surface (the flux
  2-form is B θ¹∧θ², the orientation of the frame), dA = B θ¹∧θ². Since dω = K θ¹∧θ²
  (docs/physics.md), the spin's curvature charge and the electric charge add in one U(1)
  bundle: the total "field" is sK + qB/ħ. On a closed surface the bundle exists only when
  q∮B dA/ħ ∈ 2πℤ (Dirac's condition), refused otherwise with the numbers. ``flux = N`` is the
  uniform field with q∮B dA/ħ = 2πN: Haldane's sphere has monopole strength Q = s + N/2 and
  levels ħ²[l(l+1) − Q²]/(2mR²), l = |Q|, |Q| + 1, …
* **Potential** V: a safe formula (:func:`curvedspin.classical.formula.parse_formula`) in the
  surface's coordinates or in x, y, z of the embedding.
* **Ordering.** ``laplace`` (Ĥ = (ħ²/2m)D*D, the default), plus ``xi`` ξ adding (ħ²/2m)ξR
  with R = 2K the scalar curvature of a surface (ξ = 1/4, s = ½: the square of the Dirac
  operator, Lichnerowicz), or ``dacosta`` adding the thin-layer potential −(ħ²/2m)(H² − K)
  with H the mean curvature (the mean of the principal curvatures) of the embedding.

Discretisations read a :class:`Fields` and fill the bundle's ``phases`` (the charge's transport
phases qA/ħ along edges) and ``potential`` (V + V_order at the nodes); the axisymmetric solver
adds qA_φ/ħ to the azimuthal charge and V + V_order to its blocks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from curvedspin.classical.errors import InputError, finite_number

_finite = finite_number

__all__ = ["Fields", "ORDERINGS", "make_fields", "NO_FIELDS", "evaluate_formula",
           "parse_field_formula", "discretisation_args", "field_flux_estimate",
           "check_field_flux", "check_mesh_field_flux", "MAX_FLUX_QUANTA"]

ORDERINGS = ("laplace", "dacosta")


@dataclass(frozen=True)
class Fields:
    """Charge, magnetic field, potential and ordering (module docstring).

    Attributes
    ----------
    charge : q (default 1 when a field is given).
    flux : N, flux quanta of a uniform field (q∮B dA/ħ = 2πN), or None.
    field : B as a formula in the surface's coordinates (or x, y, z), or None.
    potential : V as a formula in the surface's coordinates (or x, y, z), or None.
    ordering : ``laplace`` or ``dacosta``.
    xi : ξ of the (ħ²/2m)ξR term.
    """

    charge: float = 1.0
    flux: float | None = None
    field: str | None = None
    potential: str | None = None
    ordering: str = "laplace"
    xi: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "charge", _finite("charge", self.charge))
        object.__setattr__(self, "flux", _finite("flux", self.flux))
        object.__setattr__(self, "xi", _finite("xi", self.xi))
        if self.ordering not in ORDERINGS:
            raise InputError(f"unknown ordering {self.ordering!r}: choose one of "
                             f"{', '.join(ORDERINGS)}", params=("ordering",))
        if self.flux is not None and self.field is not None:
            raise InputError("give either a uniform flux or a field formula, not both",
                             params=("flux", "field"))
        for name in ("field", "potential"):
            text = getattr(self, name)
            if text is not None and (not isinstance(text, str) or not text.strip()):
                raise InputError(f"the {name} formula must be a non-empty string",
                                 params=(name,))

    @property
    def magnetic(self) -> bool:
        """Whether a magnetic field acts (a nonzero charge in a flux or a field)."""
        return self.charge != 0 and (self.flux not in (None, 0.0) or self.field is not None)

    @property
    def scalar(self) -> bool:
        """Whether a scalar term acts (a potential, ξR or the da Costa term)."""
        return self.potential is not None or self.xi != 0 or self.ordering == "dacosta"

    @property
    def trivial(self) -> bool:
        """True for the plain Ĥ = (ħ²/2m)D*D."""
        return not (self.magnetic or self.scalar)

    def to_dict(self) -> dict:
        """The JSON record (keys: charge, flux, field, potential, ordering, xi)."""
        return {"charge": self.charge, "flux": self.flux, "field": self.field,
                "potential": self.potential, "ordering": self.ordering, "xi": self.xi}


NO_FIELDS = Fields()


def make_fields(fields: Fields | Mapping | None = None, **kwargs) -> Fields:
    """A :class:`Fields` from an instance, a mapping of its attributes, or keywords
    (None values are dropped, so CLI defaults pass through)."""
    if isinstance(fields, Fields) and not kwargs:
        return fields
    data = {} if fields is None else (dict(fields.to_dict()) if isinstance(fields, Fields)
                                      else dict(fields))
    data.update({k: v for k, v in kwargs.items() if v is not None})
    unknown = set(data) - {"charge", "flux", "field", "potential", "ordering", "xi"}
    if unknown:
        raise InputError(f"unknown field setting(s): {', '.join(sorted(unknown))}")
    data = {k: v for k, v in data.items() if v is not None}
    return Fields(**data)


def discretisation_args(fields: Fields | None, hbar: float, mass: float) -> dict:
    """The keywords of the discretisations (``discretise``, ``mesh_bundle``) for ``fields``:
    none for the plain Hamiltonian (so its bundles stay exactly as they were)."""
    if fields is None or fields.trivial:
        return {}
    return {"fields": fields, "hbar": hbar, "mass": mass}


def parse_field_formula(text: str, variables, what: str):
    """:func:`~curvedspin.classical.formula.parse_formula` with the refusal naming the
    setting (``what``: field, potential): ``potential: unknown name 'q' …``."""
    from curvedspin.classical.formula import FormulaError, parse_formula

    try:
        return parse_formula(text, variables)
    except FormulaError as exc:
        raise InputError(f"{what}: {exc}", params=(what,)) from None


def evaluate_formula(text: str, values: Mapping[str, np.ndarray], what: str = "potential"
                     ) -> np.ndarray:
    """The safe formula ``text`` at points: ``values`` maps each allowed variable name
    (coordinates, x, y, z, …) to an array of the points' values. Refuses (InputError, one
    line) an unknown name and a value that is not finite at some point, naming the point."""
    import sympy as sp

    names = list(values)
    symbols = [sp.Symbol(n, real=True) for n in names]
    expr = parse_field_formula(text, symbols, what)
    f = sp.lambdify(symbols, expr, modules="numpy")
    arrays = [np.asarray(values[n], dtype=float) for n in names]
    shape = np.broadcast_shapes(*(a.shape for a in arrays)) if arrays else ()
    with np.errstate(all="ignore"):
        try:
            out = np.asarray(f(*arrays), dtype=complex)
        except (OverflowError, ZeroDivisionError, ValueError, TypeError) as exc:
            raise InputError(f"the {what} {text!r} cannot be evaluated ({exc})",
                             params=(what,)) from None
    out = np.broadcast_to(out, shape).copy()
    bad = ~np.isfinite(out) | (np.abs(out.imag) > 1e-12 * np.maximum(1.0, np.abs(out.real)))
    if np.any(bad):
        k = int(np.flatnonzero(bad.ravel())[0])
        at = ", ".join(f"{n}={np.broadcast_to(a, shape).ravel()[k]:.6g}"
                       for n, a in zip(names, arrays, strict=True))
        raise InputError(f"the {what} {text!r} is not a finite real number at {at}",
                         params=(what,))
    return np.ascontiguousarray(out.real, dtype=float)


# The largest magnetic flux, in quanta, a solve is asked to resolve: the CLI's bound of --flux
# and of a uniform --field density (curvedspin.commands.common.MAGNITUDES). A flux of N quanta
# has N-fold Landau levels and a magnetic length of about √(A/2πN): beyond this no resolution
# that fits in memory resolves it, and the axisym blocks and the mesh solves run for minutes.
MAX_FLUX_QUANTA = 500.0
_FLUX_SAMPLES = 96


def field_flux_estimate(fields: Fields, surface: object, *, hbar: float = 1.0,
                        points: np.ndarray | None = None, areas: np.ndarray | None = None
                        ) -> tuple[float, float, float]:
    """(max |qB/ħ|, net flux, absolute flux) of a field formula, the fluxes in quanta
    (q∫B dA/2πħ, q∫|B| dA/2πħ), by the midpoint rule on a 96 × 96 grid of the surface's chart
    (``surface`` a Manifold or a RevolutionProfile: its domain, coordinates, area element
    and embedding), or at ``points`` (xyz, a mesh's triangle centroids) with ``areas``.
    A uniform ``flux`` N gives (nan, N, |N|); no magnetic field gives zeros."""
    if not fields.magnetic:
        return 0.0, 0.0, 0.0
    if fields.field is None:
        return math.nan, float(fields.flux), abs(float(fields.flux))
    if points is not None:
        xyz = np.asarray(points, dtype=float)
        values = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
        dA = np.asarray(areas, dtype=float)
    else:
        (a, b), (c, d) = surface.domain
        n = _FLUX_SAMPLES
        u = a + (b - a) * (np.arange(n) + 0.5) / n
        v = c + (d - c) * (np.arange(n) + 0.5) / n
        U, V = (w.ravel() for w in np.meshgrid(u, v, indexing="ij"))
        with np.errstate(all="ignore"):
            dA = np.abs(np.asarray(_volume(surface, U, V), dtype=float)) * (
                (b - a) * (d - c) / n**2)
            xyz = _embedding(surface, U, V)
        names = [str(x) for x in surface.coords]
        values = dict(zip(names, (U, V), strict=True))
        if xyz is not None:
            for k, axis in enumerate("xyz"):
                values.setdefault(axis, xyz[:, k])
    B = evaluate_formula(fields.field, values, "field")
    ok = np.isfinite(dA)
    qb = fields.charge * B[ok] / hbar
    return (float(np.max(np.abs(qb), initial=0.0)),
            float(np.sum(qb * dA[ok]) / (2 * math.pi)),
            float(np.sum(np.abs(qb) * dA[ok]) / (2 * math.pi)))


def _volume(surface: object, U: np.ndarray, V: np.ndarray) -> np.ndarray:
    """The area element at chart points (a RevolutionProfile's depends on t only)."""
    from curvedspin.classical.revolution import RevolutionProfile

    if isinstance(surface, RevolutionProfile):
        return surface.volume_element_at(U)
    return np.broadcast_to(surface.volume_element_at(U, V), U.shape)


def _embedding(surface: object, U: np.ndarray, V: np.ndarray) -> np.ndarray | None:
    """Points in R³ of chart points, or None where the surface has no embedding there."""
    try:
        X = np.asarray(surface.embed(U, V), dtype=float)
    except (InputError, TypeError, ValueError, AttributeError):
        return None
    if X.shape == (3, len(U)):
        X = X.T
    return X if X.shape == (len(U), 3) else None


def check_mesh_field_flux(fields: Fields | None, mesh, *, hbar: float = 1.0) -> float:
    """:func:`check_field_flux` of a field formula on a triangle mesh (its faces' centroids
    and areas); 0 without one."""
    if fields is None or fields.field is None:
        return 0.0
    corners = mesh.vertices[mesh.faces]
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                          corners[:, 2] - corners[:, 0]), axis=1)
    return check_field_flux(fields, None, hbar=hbar, points=corners.mean(axis=1), areas=areas)


def check_field_flux(fields: Fields, surface: object, *, hbar: float = 1.0,
                     points: np.ndarray | None = None, areas: np.ndarray | None = None
                     ) -> float:
    """Refuse, with the numbers, a field formula whose flux (of |B|, in quanta) exceeds
    :data:`MAX_FLUX_QUANTA`, the bound of a uniform flux; returns that absolute flux
    (:func:`field_flux_estimate`; 0 without a field formula)."""
    if fields.field is None or not fields.magnetic:
        return 0.0
    domain = getattr(surface, "domain", None)
    if points is None and (domain is None
                           or not np.all(np.isfinite(np.asarray(domain, dtype=float)))):
        return 0.0          # no finite chart to sample: the discretisation's own checks
    peak, net, total = field_flux_estimate(fields, surface, hbar=hbar, points=points,
                                           areas=areas)
    if not total <= MAX_FLUX_QUANTA:
        raise InputError(f"field {fields.field[:40]!r}: a flux of about {total:.3g} quanta "
                         f"(q∫|B| dA/2πħ; net {net:.3g}, max |qB/ħ| {peak:.3g}), more than "
                         f"the {MAX_FLUX_QUANTA:g} a solve can resolve: a weaker field",
                         params=("field",))
    return total

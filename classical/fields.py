"""External fields of the classical motion on a surface: a charge q in a magnetic field B and a
scalar potential V.

Conventions (those of :mod:`curvedspin.quantum.fields` and docs/physics.md)
---------------------------------------------------------------------------
The quantum covariant derivative is D = d − i(sω + qA/ħ) with dω = K θ¹∧θ² and
dA = B θ¹∧θ² (θ¹∧θ² the orientation of the chart's frame: B > 0 points along e_1 × e_2,
outward on the sphere). Its classical limit is the kinetic momentum

    m v = p − s ω − q A,        H = |p − sω − qA|²/2m + V,

and, in the Papapetrou form, the force

    m Dv/dt = −(s K + q B) J v − ∇V,        J the +90° rotation e_1 → e_2,

so the spin's curvature charge and the electric charge add, and for the same sign of sK and
qB the two forces turn the path the same way (:func:`~curvedspin.classical.papapetrou.
rotation_sense`): κ_g = −(sK + qB)/(m|v|). The energy is m|v|²/2 + V.

*Units.* The classical spin s is an angular momentum, ħ times the quantum spin number (the
existing code's force is sK, and :mod:`curvedspin.quantum.semiclassical` passes ħ·s), so qB has
the units of sK and no ħ enters the force. Only ``flux`` needs ħ: N quanta of a uniform field
are q∮B dA = 2πħN, i.e. qB = 2πħN/Area (``hbar``, default 1). On a closed surface N must be an
integer (Dirac's condition, as on the quantum side); a field formula is not checked for it,
since the classical motion exists for any B.

*The Hamilton form* needs a gauge: A = A_2 du² with A_2(u¹, u²) = ∫_c^{u¹} B √g du¹ (c the
middle of the first coordinate's range), so that dA = B √g du¹∧du² = B θ¹∧θ² (the frame is
Gram–Schmidt of ∂_1, ∂_2, hence positively oriented with the coordinates). The integral is
Gauss–Legendre quadrature on four panels of 20 nodes (exact to rounding for the smooth
integrands of the catalogue); along a periodic first coordinate whole periods are counted
separately, so the multivalued gauge of a flux through a torus stays accurate after many
windings. The Papapetrou form needs no gauge; the two forms are checked against each other.

*Charts.* Formulas are written in the surface's own coordinates (and x, y, z of the
embedding). In the second polar chart of a sphere or spheroid they are evaluated through
the first chart's coordinates of the same point (so a formula is as smooth at the first
chart's poles as it is there: write fields near the poles in x, y, z), and B takes the sign
of the two charts' relative orientation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .cache import per_manifold
from .charts import Atlas, _transfer, atlas
from .errors import finite_number
from .forms import TrajectoryError, system_for
from .formula import FormulaError, parse_formula
from .geometry import Manifold
from .mechanics import _VectorFunction

__all__ = ["FieldSpec", "field_spec", "SurfaceFields", "surface_fields", "chart_system",
           "NO_FIELDS"]

# the quantum-only settings of curvedspin.quantum.fields.Fields: O(ħ²) terms of the
# ordering of Ĥ, with no classical counterpart; accepted and ignored so that one
# specification serves both sides
_QUANTUM_ONLY = ("ordering", "xi")
_KEYS = ("charge", "flux", "field", "potential", "hbar")


def _finite(name: str, value: object) -> float | None:
    return finite_number(name, value, TrajectoryError)


@dataclass(frozen=True)
class FieldSpec:
    """Charge, magnetic field and potential of the classical motion (module docstring).

    Attributes
    ----------
    charge : q (default 1, as on the quantum side; it acts only with a flux or a field).
    flux : N flux quanta of a uniform field, q∮B dA = 2πħN, or None.
    field : B as a formula in the surface's coordinates (or x, y, z), or None.
    potential : V as a formula in the surface's coordinates (or x, y, z), or None.
    hbar : ħ, used only to turn ``flux`` into qB = 2πħN/Area.
    """

    charge: float = 1.0
    flux: float | None = None
    field: str | None = None
    potential: str | None = None
    hbar: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "charge", _finite("charge", self.charge))
        object.__setattr__(self, "flux", _finite("flux", self.flux))
        object.__setattr__(self, "hbar", _finite("hbar", self.hbar))
        if not self.hbar > 0:
            raise TrajectoryError(f"hbar must be positive, got {self.hbar:g}", params=("hbar",))
        if self.flux is not None and self.field is not None:
            raise TrajectoryError("give either a uniform flux or a field formula, not both",
                                  params=("flux", "field"))
        for name in ("field", "potential"):
            text = getattr(self, name)
            if text is not None and (not isinstance(text, str) or not text.strip()):
                raise TrajectoryError(f"{name}: the formula must be a non-empty string",
                                      params=(name,))

    @property
    def magnetic(self) -> bool:
        """Whether a magnetic force acts (a nonzero charge in a nonzero flux or a field)."""
        return self.charge != 0 and (self.flux not in (None, 0.0) or self.field is not None)

    @property
    def trivial(self) -> bool:
        """True when neither a magnetic field nor a potential acts."""
        return not self.magnetic and self.potential is None

    def to_dict(self) -> dict:
        """The JSON record (keys charge, flux, field, potential)."""
        return {"charge": self.charge, "flux": self.flux, "field": self.field,
                "potential": self.potential}


NO_FIELDS = FieldSpec()


def field_spec(fields: FieldSpec | Mapping | object | None = None, **kwargs: object
               ) -> FieldSpec:
    """A :class:`FieldSpec` from an instance, a mapping, any object with ``to_dict()`` (such as
    the quantum side's ``Fields``: its ``ordering`` and ``xi`` are quantum-only and ignored), or
    keywords (None values are dropped, so command-line defaults pass through)."""
    if isinstance(fields, FieldSpec) and not any(v is not None for v in kwargs.values()):
        return fields
    if fields is None:
        data: dict = {}
    elif isinstance(fields, FieldSpec):
        data = {**fields.to_dict(), "hbar": fields.hbar}
    elif isinstance(fields, Mapping):
        data = dict(fields)
    elif callable(getattr(fields, "to_dict", None)):
        data = dict(fields.to_dict())
    else:
        raise TrajectoryError(f"fields must be a FieldSpec or a mapping, got "
                              f"{type(fields).__name__}")
    data.update({k: v for k, v in kwargs.items() if v is not None})
    for key in _QUANTUM_ONLY:
        data.pop(key, None)
    unknown = set(data) - set(_KEYS)
    if unknown:
        raise TrajectoryError(f"unknown field setting(s): {', '.join(sorted(unknown))}")
    return FieldSpec(**{k: v for k, v in data.items() if v is not None})


# ------------------------------------------------------------------------- on a surface
_GL_X, _GL_W = np.polynomial.legendre.leggauss(20)
_PANELS = 4
# the composite rule on [0, 1]: four panels of 20 Gauss–Legendre nodes
_UNIT = ((np.arange(_PANELS)[:, None] + 0.5 * (_GL_X + 1)) / _PANELS).ravel()
_UNIT_W = np.tile(_GL_W, _PANELS) / (2 * _PANELS)


def _exact(x: float) -> sp.Expr:
    """A rotation entry as a sympy number (the catalogue's are 0 and ±1)."""
    r = round(x)
    return sp.Integer(r) if abs(x - r) < 1e-14 else sp.Float(x)


def _closed(manifold: Manifold, at: Atlas) -> bool:
    """Whether the surface has no edge: every end of a non-periodic range is a pole."""
    if manifold.domain is None:
        return False
    if len(at) > 1:
        return True
    ends = set(at.singular_boundary)
    return all(per or {(i, lo), (i, hi)} <= ends
               for i, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic,
                                                       strict=True)))


class _ChartField:
    """The fields on one chart: qB, V, ∂_iV, e_a(V) at a point, and the gauge qA."""

    def __init__(self, coords: Sequence[sp.Symbol], qB: sp.Expr, V: sp.Expr,
                 frame: sp.Matrix, volume: sp.Expr, domain: tuple | None,
                 periodic: tuple[bool, ...], magnetic: bool) -> None:
        u = tuple(coords)
        dV = [sp.diff(V, c) for c in u]
        eV = [sum((frame[i, a] * dV[i] for i in range(2)), sp.S.Zero) for a in range(2)]
        self._local = _VectorFunction(u, [qB, V, *dV, *eV])
        self.magnetic = magnetic
        if magnetic:
            f = qB * volume
            self._density_np = sp.lambdify(u, [f, sp.diff(f, u[1])], modules="numpy",
                                           cse=True)
            lo, hi = domain[0] if domain is not None else (-1.0, 1.0)
            self._mid = 0.5 * (lo + hi)
            self._period = (hi - lo) if periodic[0] else None

    def local(self, u: np.ndarray) -> np.ndarray:
        """(qB, V, ∂_1V, ∂_2V, e_1V, e_2V) at u (shape (2,) or (2, k))."""
        return self._local(*u)

    def gauge(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """qA_2, ∂_1 qA_2 = qB√g and ∂_2 qA_2 at u (shape (2,) or (2, k); A_1 = 0).

        One evaluation of (f, ∂_2 f), f = qB√g, on all the quadrature nodes at once (the
        Hamilton form's right-hand side calls this at every stage).
        """
        u = np.asarray(u, dtype=float)
        u1, u2 = np.atleast_1d(u[0]), np.atleast_1d(u[1])
        d = u1 - self._mid
        m = _UNIT.size
        cols = [self._mid + d[:, None] * _UNIT, u1[:, None]]
        if self._period is not None:
            turns = np.floor(d / self._period)
            d = d - turns * self._period
            cols[0] = self._mid + d[:, None] * _UNIT
            cols.append(np.broadcast_to(self._mid + self._period * _UNIT, (d.size, m)))
        t = np.concatenate(cols, axis=1)
        with np.errstate(all="ignore"):
            f, g = (np.broadcast_to(np.asarray(x, dtype=float), t.shape)
                    for x in self._density_np(t, np.broadcast_to(u2[:, None], t.shape)))
        A2, dA2 = d * (f[:, :m] @ _UNIT_W), d * (g[:, :m] @ _UNIT_W)
        if self._period is not None:
            A2 = A2 + turns * self._period * (f[:, m + 1:] @ _UNIT_W)
            dA2 = dA2 + turns * self._period * (g[:, m + 1:] @ _UNIT_W)
        f0 = f[:, m]
        if u.ndim == 1:
            return A2[0], f0[0], dA2[0]
        return A2, f0, dA2


class SurfaceFields:
    """A :class:`FieldSpec` compiled on one surface, chart by chart of its atlas.

    Raises :class:`~curvedspin.classical.forms.TrajectoryError` (one line) for a formula that
    is not in the language, not finite on the surface, or an unquantised flux on a closed
    surface.
    """

    def __init__(self, manifold: Manifold, spec: FieldSpec) -> None:
        if manifold.dim != 2:
            raise TrajectoryError("magnetic fields and potentials are for surfaces")
        self.manifold, self.spec = manifold, spec
        self.at = atlas(manifold)
        names = {str(c) for c in manifold.coords}
        emb = manifold.embedding
        self._xyz = ([sp.Symbol(n, real=True) for n in "xyz"]
                     if emb is not None and emb.shape[0] == 3 else [])
        variables = list(manifold.coords) + [s for s in self._xyz if str(s) not in names]
        self._B = self._parse("field", spec.field, variables) if spec.magnetic else None
        self._V = self._parse("potential", spec.potential, variables)
        self.uniform_qB: float | None = None
        if spec.magnetic and spec.flux is not None:
            self.uniform_qB = self._flux_to_qB(spec.flux)
        self._charts: dict[int, _ChartField] = {}
        self._check_finite()

    @staticmethod
    def _parse(name: str, text: str | None, variables: list) -> sp.Expr:
        if text is None:
            return sp.S.Zero
        try:
            return parse_formula(text, variables)
        except FormulaError as exc:
            raise TrajectoryError(f"{name}: {exc}", params=(name,)) from None

    def _flux_to_qB(self, N: float) -> float:
        M = self.manifold
        if M.domain is None:
            raise TrajectoryError("flux: a uniform flux needs the surface's coordinate domain "
                                  "(its area)", params=("flux",))
        if _closed(M, self.at) and abs(N - round(N)) > 1e-9:
            raise TrajectoryError(f"flux: N = {N:g} is not quantised: on the closed surface "
                                  f"{M.name or 'given'} q∮B dA = 2πħN needs an integer N",
                                  params=("flux",))
        return 2 * math.pi * self.spec.hbar * N / M.integrate()

    @property
    def magnetic(self) -> bool:
        return self.spec.magnetic

    def chart(self, ci: int) -> _ChartField:
        """The compiled fields of chart ``ci`` (built on first use)."""
        if ci not in self._charts:
            self._charts[ci] = self._build(ci)
        return self._charts[ci]

    def _build(self, ci: int) -> _ChartField:
        M0, ch = self.manifold, self.at.chart(ci)
        Mc = ch.manifold
        X = (sp.Matrix(3, 3, [_exact(x) for x in ch.rotation.ravel()]) * Mc.embedding
             if self._xyz else None)
        if ci == 0:
            u0 = list(M0.coords)
        else:
            # the first chart's (θ, φ) of the same point: spherical angles of A⁻¹X
            n = sp.Matrix(np.linalg.inv(self.at.chart(0).sphere_map)) * X
            u0 = [sp.atan2(sp.sqrt(n[0]**2 + n[1]**2), n[2]), sp.atan2(n[1], n[0])]
        rep = dict(zip(M0.coords, u0, strict=True))
        if X is not None:
            rep.update({s: X[k] for k, s in enumerate(self._xyz)
                        if str(s) not in {str(c) for c in M0.coords}})
        sign = self._orientation(ci)
        if self.uniform_qB is not None:
            qB = sp.Float(sign * self.uniform_qB)
        elif self._B is not None:
            qB = sign * self.spec.charge * self._B.xreplace(rep)
        else:
            qB = sp.S.Zero
        return _ChartField(Mc.coords, qB, self._V.xreplace(rep), Mc.frame,
                           Mc.volume_element, Mc.domain, Mc.periodic, self.magnetic)

    def _orientation(self, ci: int) -> int:
        """+1 if chart ``ci``'s frame has the orientation of the first chart's, else −1."""
        if ci == 0:
            return 1
        c0, ch = self.at.chart(0), self.at.chart(ci)
        best, sign = -1.0, 1
        for th in (0.7, 1.2, 1.9):
            for ph in (0.3, 2.0, 4.1):
                u = np.array([th, ph])
                X = ch.embed(u)
                u0 = c0.coords_of(X)
                q = c0.quality(u0)
                if q > best:
                    R = np.linalg.lstsq(c0.frame_vectors(u0), ch.frame_vectors(u), rcond=None)[0]
                    best, sign = q, int(np.sign(np.linalg.det(R)))
        return sign

    def _check_finite(self) -> None:
        """Refuse a field or potential that is not finite on the surface (probe grid)."""
        M = self.manifold
        if M.domain is None:
            return
        axes = [np.linspace(lo, hi, 41) if per else np.linspace(lo, hi, 43)[1:-1]
                for (lo, hi), per in zip(M.domain, M.periodic, strict=True)]
        U = np.array([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
        vals = self.chart(0).local(U)
        for name, rows in (("field", [0]), ("potential", [1, 4, 5])):
            bad = ~np.all(np.isfinite(vals[rows]), axis=0)
            if bad.any():
                k = int(np.argmax(bad))
                where = ", ".join(f"{c} = {x:.6g}" for c, x in zip(M.coords, U[:, k],
                                                                   strict=True))
                raise TrajectoryError(f"{name}: the formula is not finite on the surface at "
                                      f"({where})", params=(name,))
        self._scale = vals

    def rate(self, mass: float, speed: float) -> float:
        """An angular rate of the field's forces (for the Gauss–Legendre step): the cyclotron
        rate max|qB|/m and the turning rate max|∇V|/(m|v|), from the probe grid."""
        vals = getattr(self, "_scale", None)
        if vals is None:
            return 0.0
        with np.errstate(all="ignore"):
            qb = float(np.nanmax(np.abs(vals[0]), initial=0.0))
            force = float(np.nanmax(np.hypot(vals[4], vals[5]), initial=0.0))
        return qb / mass + force / (mass * speed)

    def system(self, ci: int, form: str) -> _FieldSystem:
        """The equations of ``form`` with the fields, in chart ``ci``."""
        base = system_for(self.at.chart(ci).manifold, form)
        return _FieldSystem(base, self.chart(ci), form)

    def transfer(self, z: np.ndarray, form: str, mass: float, ci: int, cj: int) -> np.ndarray:
        """The state z of chart ``ci`` in chart ``cj``: the Hamilton form's canonical momentum
        loses chart ci's gauge qA before the frame change and gains chart cj's after it."""
        n = 2
        z = np.array(z, dtype=float)
        hamilton = form == "hamilton" and self.magnetic
        if hamilton:
            z[n + 1] -= self.chart(ci).gauge(z[:n])[0]
        out = _transfer(z, form, mass, self.at.chart(ci), self.at.chart(cj))
        if hamilton:
            out[n + 1] += self.chart(cj).gauge(out[:n])[0]
        return out

    def canonical_shift(self, coords: np.ndarray) -> np.ndarray:
        """qA_i in the first chart at the points ``coords`` (shape (N, 2)): added to
        m v_i + s ω_i it gives the canonical momenta of the Hamilton form's gauge."""
        coords = np.asarray(coords, dtype=float)
        out = np.zeros_like(coords)
        if self.magnetic:
            out[:, 1] = self.chart(0).gauge(coords.T)[0]
        return out


class _FieldSystem:
    """A form's equations (``PhaseSpace`` or ``PapapetrouSystem``) with the field's terms.

    Same interface and state layout as the wrapped system: ``rhs``/``energy`` take z of shape
    (size,) or (size, k), ``velocity`` (size,) or (k, size). Hamilton: z holds the canonical p,
    and the wrapped equations are evaluated at p − qA (module docstring); Papapetrou: the
    force −qB J v − ∇V is added to m v̇.
    """

    def __init__(self, base: object, field: _ChartField, form: str) -> None:
        self.base, self.field, self.form = base, field, form
        self.hamilton = form == "hamilton"
        self.manifold = base.manifold
        self.dim, self.state_size = base.dim, base.state_size

    def _strip(self, z: np.ndarray, axis_first: bool, A2: np.ndarray | None = None
               ) -> np.ndarray:
        """z with p − qA (Hamilton form with a field; A2 = qA_2 if known), else z itself."""
        if not (self.hamilton and self.field.magnetic):
            return z
        z = np.array(z, dtype=float)
        if axis_first:
            z[3] = z[3] - (self.field.gauge(z[:2])[0] if A2 is None else A2)
        else:
            z[..., 3] = z[..., 3] - self.field.gauge(np.moveaxis(z[..., :2], -1, 0))[0]
        return z

    def rhs(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        loc = self.field.local(z[:2])
        if self.hamilton:
            if not self.field.magnetic:
                out = np.array(self.base.rhs(z, mass), dtype=float)
            else:
                A2, f, dA2 = self.field.gauge(z[:2])
                out = np.array(self.base.rhs(self._strip(z, True, A2), mass), dtype=float)
                out[2] += f * out[1]          # ṗ_i += q ∂_iA_j ẋ^j, A = A_2 du²
                out[3] += dA2 * out[1]
            out[2] -= loc[2]
            out[3] -= loc[3]
            return out
        out = np.array(self.base.rhs(z, mass), dtype=float)
        v1, v2 = z[2], z[3]
        out[2] += (loc[0] * v2 - loc[4]) / mass    # m v̇ += −qB J v − ∇V, J v = (−v2, v1)
        out[3] += (-loc[0] * v1 - loc[5]) / mass
        return out

    def energy(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        z = np.asarray(z, dtype=float)
        return self.base.energy(self._strip(z, True), mass) + self.field.local(z[:2])[1]

    def state(self, coords: Sequence[float], velocity: Sequence[float], spin: object,
              mass: float = 1.0) -> np.ndarray:
        z = np.array(self.base.state(coords, velocity, spin, mass), dtype=float)
        if self.hamilton and self.field.magnetic:
            z[3] += self.field.gauge(z[:2])[0]
        return z

    def velocity(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        return self.base.velocity(self._strip(z, False), mass)


def chart_system(manifold: Manifold, ci: int, form: str, fields: SurfaceFields | None
                 ) -> object:
    """The equations of ``form`` in chart ``ci`` of ``manifold``'s atlas, with the fields'
    terms if any (the plain cached system otherwise)."""
    if fields is None:
        return system_for(atlas(manifold).chart(ci).manifold, form)
    return fields.system(ci, form)


@per_manifold
def _compiled(manifold: Manifold) -> dict:
    return {}


def surface_fields(manifold: Manifold, spec: FieldSpec) -> SurfaceFields | None:
    """The (cached) :class:`SurfaceFields` of ``spec`` on ``manifold``; None for no fields."""
    if spec.trivial:
        return None
    cache = _compiled(manifold)
    if spec not in cache:
        cache[spec] = SurfaceFields(manifold, spec)
    return cache[spec]

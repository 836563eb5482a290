"""Classical trajectories of the spinning particle: :func:`integrate` and its result.

:func:`integrate` follows a start point, frame velocity and spin for a time ``t_end`` in either
form of the motion — ``"hamilton"`` (the Hamilton equations of (17) with the brackets (13)-(14),
:mod:`curvedspin.classical.mechanics`) or ``"papapetrou"`` (m Dv/dt = R(v, S), DS/dt = 0,
:mod:`curvedspin.classical.papapetrou`) — and returns a :class:`Trajectory` sampled at equally
spaced times; :func:`measure_period` finds its first return to the start, and
:func:`plot_trajectory` draws it.

The work is split by job:

* :mod:`curvedspin.classical.forms` — the forms of the motion (:func:`system_for`) and
  :class:`TrajectoryError`;
* :mod:`curvedspin.classical.charts` — the :class:`Atlas` of charts that avoids the poles of
  polar charts (:func:`sphere_map`, :func:`frame_quality`, the state carried between charts);
* :mod:`curvedspin.classical.integrators` — the integrators ``"dop853"`` (adaptive, default)
  and ``"gauss"`` (Gauss–Legendre, symplectic, fixed step) and the loop that steps them and
  changes charts;
* this module — the input checks, the :class:`Trajectory` assembled from the raw samples,
  and its analysis.

Every name of those modules that was public here stays importable from here.

Output
    Everything in the :class:`Trajectory` is expressed in the surface's own (first) chart:
    coordinates (periodic ones unwrapped, so a winding shows; a pole passage jumps φ by π),
    the frame velocity v^a and the physical spin Σ_ab = 2 S_ab (Σ_12 = s) in its frame, the
    embedding xyz, and the energy (the Hamiltonian for the Hamilton form, m|v|²/2 for the
    Papapetrou form; plus the potential V with fields), and the field specification.

Fields
    A charge in a magnetic field and a potential (``fields=`` or the keywords ``charge``,
    ``flux``, ``field``, ``potential``, ``hbar``; :mod:`curvedspin.classical.fields`) add
    −qB J v − ∇V to m Dv/dt on a surface, in either form.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .charts import (
    SINGULAR_QUALITY,
    SWITCH_QUALITY,
    Atlas,
    Chart,
    _transfer,
    atlas,
    frame_quality,
    sphere_map,
)
from .errors import CurvedspinError
from .fields import FieldSpec, SurfaceFields, chart_system, field_spec, surface_fields
from .forms import FORMS, TrajectoryError, system_for
from .geometry import Manifold
from .integrators import METHODS, _run
from .mechanics import physical_spin, spin_tensor

__all__ = ["Trajectory", "TrajectoryError", "Chart", "Atlas", "atlas", "integrate", "system_for",
           "initial_velocity", "check_start", "measure_period", "canonical_momenta",
           "plot_trajectory", "sphere_map", "frame_quality", "FORMS", "METHODS"]


@dataclass
class Trajectory:
    """A sampled trajectory, in the surface's own chart (see the module docstring).

    Attributes: ``t`` (N,), ``coords`` (N, n), ``velocity`` (N, n) frame components v^a,
    ``spin`` (N, n, n) the physical Σ_ab (Σ_12 = s; the paper's S is half of it),
    ``energy`` (N,), ``xyz`` and ``velocity_xyz`` (N, 3) in the embedding (None without
    one), ``chart`` (N,) the chart each sample was integrated in, and ``states`` the raw
    (chart, phase-space state) of each sample, from which :meth:`space_state` restarts;
    ``fields`` the :class:`~curvedspin.classical.fields.FieldSpec` it ran with.
    """

    t: np.ndarray
    coords: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    energy: np.ndarray
    xyz: np.ndarray | None
    velocity_xyz: np.ndarray | None
    chart: np.ndarray
    manifold: Manifold
    form: str
    method: str
    mass: float
    nfev: int = 0
    chart_switches: int = 0
    options: dict = field(default_factory=dict)
    states: list = field(default_factory=list, repr=False)
    fields: FieldSpec = field(default_factory=FieldSpec)
    compiled: SurfaceFields | None = field(default=None, repr=False)

    @property
    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity, axis=-1)

    @property
    def energy_drift(self) -> float:
        """max |E(t) − E(0)| / |E(0)| over the samples."""
        E0 = self.energy[0]
        return float(np.max(np.abs(self.energy - E0)) / abs(E0)) if E0 else 0.0

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays for an ``.npz`` file (keys t, coords, xyz, velocity, velocity_xyz,
        spin, energy, chart; xyz entries are NaN without an embedding)."""
        nan3 = np.full((len(self.t), 3), np.nan)
        return {"t": self.t, "coords": self.coords,
                "xyz": self.xyz if self.xyz is not None else nan3,
                "velocity": self.velocity,
                "velocity_xyz": self.velocity_xyz if self.velocity_xyz is not None else nan3,
                "spin": self.spin, "energy": self.energy, "chart": self.chart}

    def save(self, path: str | Path) -> None:
        """Write :meth:`arrays` to ``path`` (.npz), atomically (a failure leaves no file)."""
        from curvedspin.files import save_npz

        save_npz(Path(path), self.arrays())

    def to_dict(self, period: float | None | str = "measure") -> dict:
        """A JSON-ready summary: the keys of ``curvedspin classical --json`` (a contract),
        the start taken from the first sample (heading and speed of the frame velocity);
        ``period`` the return time if already measured (None: not closed), else measured
        here (:func:`measure_period`); on a surface also charge, flux, field, potential."""
        M = self.manifold
        v0 = np.asarray(self.velocity[0], float)
        period = measure_period(self) if period == "measure" else period
        spin = np.asarray(self.spin, float)
        if spin.ndim == 2 and spin.shape == (2, 2):
            spin = spin[0, 1]          # a surface: Σ_12 = s
        xyz = self.xyz if self.xyz is not None else np.full((len(self.t), 3), np.nan)
        return {
            "surface": M.name, "params": M.params, "coords": [str(c) for c in M.coords],
            "spin": float(spin) if spin.ndim == 0 else spin.tolist(), "mass": float(self.mass),
            "form": self.form, "integrator": self.method,
            "start": {"coords": [float(x) for x in self.coords[0]],
                      "heading": float(math.atan2(v0[1], v0[0])) if len(v0) == 2 else None,
                      "speed": float(np.linalg.norm(v0)), "xyz": [float(x) for x in xyz[0]]},
            "t_end": float(self.t[-1]), "samples": len(self.t),
            "energy": float(self.energy[0]), "energy_drift": self.energy_drift,
            "final": {"t": float(self.t[-1]), "coords": [float(x) for x in self.coords[-1]],
                      "xyz": [float(x) for x in xyz[-1]],
                      "velocity": [float(x) for x in self.velocity[-1]]},
            "period": period, "closed": period is not None,
            "chart_switches": self.chart_switches, "evaluations": self.nfev,
            # the external fields of a surface run (classical.fields)
            **(self.fields.to_dict() if M.dim == 2 else
               {"potential": self.fields.potential}),
        }

    def space_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity in space at any time t ∈ [0, t_end]: integrated afresh
        (same form and integrator) from the last sample at or before t."""
        if self.xyz is None:
            raise TrajectoryError("positions in space need an embedded manifold")
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))
        ci, z = self.states[k]
        if t > self.t[k]:
            opts = self.options
            res = _run(self.manifold, ci, z, float(self.t[k]), np.array([self.t[k], t]),
                       self.form, self.mass, opts["method"], opts["rtol"], opts["atol"],
                       opts["step"], None, self.compiled)
            ci, z = res["states"][-1]
        ch = atlas(self.manifold).chart(ci)
        n = self.manifold.dim
        v = chart_system(self.manifold, ci, self.form, self.compiled).velocity(z, self.mass)
        return ch.embed(z[:n]), ch.frame_vectors(z[:n]) @ v


# --------------------------------------------------------------------------- integration
def initial_velocity(heading: float, speed: float) -> np.ndarray:
    """Frame components v = |v| (cos α, sin α), α the angle from e_1 toward e_2."""
    return speed * np.array([math.cos(heading), math.sin(heading)])


def check_start(manifold: Manifold, coords: Sequence[float]) -> np.ndarray:
    """The start point as an array, or a :class:`TrajectoryError` if it is outside the chart.

    Non-periodic coordinates must lie strictly inside their range (the ends of a polar chart
    are poles, where the frame, hence the heading, is undefined).
    """
    u = np.asarray(coords, dtype=float)
    if u.shape != (manifold.dim,):
        raise TrajectoryError(f"the start needs {manifold.dim} coordinates "
                              f"({', '.join(map(str, manifold.coords))}), got {u.size}")
    if not np.all(np.isfinite(u)):
        raise TrajectoryError("the start coordinates must be finite")
    if manifold.domain is not None:
        for name, x, (lo, hi), per in zip(manifold.coords, u, manifold.domain,
                                          manifold.periodic, strict=True):
            if not per and not lo < x < hi:
                raise TrajectoryError(f"the start {name} = {x:g} is outside the chart's "
                                      f"domain ({lo:g}, {hi:g})")
    if frame_quality(manifold, u) < SINGULAR_QUALITY:
        raise TrajectoryError(f"the start {tuple(float(x) for x in u)} is at (or too close to) "
                              "a singular point of the chart")
    return u


def _time_scale(manifold: Manifold, spin: np.ndarray, speed: float, mass: float,
                fields: SurfaceFields | None = None) -> float:
    """A characteristic angular rate of the motion (sets the Gauss–Legendre step).

    |v|/ℓ with ℓ the smaller of the curvature radius 1/√max|R| and the chart's size/2π,
    plus the spin's gyration rate |Σ| max|R| / m and the fields' rate
    (:meth:`~curvedspin.classical.fields.SurfaceFields.rate`).
    """
    curv, size = 1.0, 2 * math.pi
    if manifold.domain is not None:
        grids = np.meshgrid(*[np.linspace(lo, hi, 17)[1:-1] for lo, hi in manifold.domain],
                            indexing="ij")
        with np.errstate(all="ignore"):
            R = np.asarray(manifold.riemann_at(*grids), dtype=float)
            e = np.asarray(manifold.coframe_at(*grids), dtype=float)
        if np.any(np.isfinite(R)):
            curv = float(np.nanmax(np.abs(R)))
        if np.any(np.isfinite(e)):
            size = float(np.nanmax(np.abs(e))) * max(hi - lo for lo, hi in manifold.domain)
    sig = float(np.max(np.abs(spin), initial=0.0))
    rate = fields.rate(mass, speed) if fields is not None else 0.0
    return speed * max(math.sqrt(curv), 2 * math.pi / size) + sig * curv / mass + rate


def integrate(manifold: Manifold, start: Sequence[float], velocity: Sequence[float],
              spin: float | np.ndarray, t_end: float, *, samples: int = 1001,
              form: str = "hamilton", mass: float = 1.0, method: str = "dop853",
              rtol: float = 1e-12, atol: float = 1e-12, step: float | None = None,
              steps_per_turn: int = 200,
              callback: Callable[[float], None] | None = None,
              fields: FieldSpec | Mapping | None = None, charge: float | None = None,
              flux: float | None = None, field: str | None = None,
              potential: str | None = None, hbar: float | None = None) -> Trajectory:
    """Integrate the motion from ``start`` with frame velocity ``velocity`` and spin ``spin``.

    Parameters
    ----------
    manifold
        Any :class:`~curvedspin.classical.geometry.Manifold` (a catalogue surface, or e.g. a 3D
    metric). start, velocity
        Coordinates in the manifold's chart and the frame components v^a (use
        :func:`initial_velocity` for a heading and speed on a surface).
    spin
        The physical spin: s on a surface, or an antisymmetric n×n Σ_ab (Σ = 2S).
    t_end, samples
        Output at ``samples`` equally spaced times from 0 to t_end inclusive.
    form
        ``"hamilton"`` or ``"papapetrou"``.
    method, rtol, atol, step, steps_per_turn
        ``"dop853"`` with the tolerances, or ``"gauss"`` with a fixed step (default: a
        characteristic period of the motion over ``steps_per_turn``), shortened so that the
        samples fall on steps.
    callback
        Called with the fraction of t_end done (for progress bars).
    fields, charge, flux, field, potential, hbar
        External fields on a surface (:mod:`curvedspin.classical.fields`): a
        :class:`~curvedspin.classical.fields.FieldSpec` or a mapping of its attributes (the
        quantum side's ``Fields`` too), the keywords overriding it. A charge q (default 1) in
        a uniform flux of N quanta (qB = 2πħN/Area, N an integer on a closed surface) or a
        field density B (a formula; B > 0 along e_1 × e_2), and a potential V (a formula in
        the coordinates or x, y, z): m Dv/dt = −(sK + qB) J v − ∇V, energy m|v|²/2 + V.
    """
    if form not in FORMS:
        raise TrajectoryError(f"unknown form {form!r} (use {' or '.join(FORMS)})")
    if method not in METHODS:
        raise TrajectoryError(f"unknown integrator {method!r} (use {' or '.join(METHODS)})")
    if not (math.isfinite(t_end) and t_end > 0):
        raise TrajectoryError(f"t-end must be a positive time, got {t_end:g}")
    if not (math.isfinite(mass) and mass > 0):
        raise TrajectoryError(f"the mass must be positive, got {mass:g}")
    if int(samples) != samples or samples < 2:
        raise TrajectoryError(f"samples must be an integer >= 2, got {samples}")
    u0 = check_start(manifold, start)
    v0 = np.asarray(velocity, dtype=float)
    if v0.shape != (manifold.dim,) or not np.all(np.isfinite(v0)):
        raise TrajectoryError(f"the velocity needs {manifold.dim} finite frame components")
    speed = float(np.linalg.norm(v0))
    if not speed > 0:
        raise TrajectoryError("the speed must be positive")
    try:
        sig = spin_tensor(spin, manifold.dim)
    except CurvedspinError as exc:
        raise TrajectoryError(str(exc)) from None
    spec = field_spec(fields, charge=charge, flux=flux, field=field, potential=potential,
                      hbar=hbar)
    if manifold.dim == 2:
        compiled = surface_fields(manifold, spec)
    else:
        from .potential3d import space_potential

        compiled = space_potential(manifold, spec)
    times = np.linspace(0.0, float(t_end), int(samples))
    if method == "gauss":
        if step is None:
            step = 2 * math.pi / (_time_scale(manifold, sig, speed, mass, compiled)
                                  * steps_per_turn)
        if not (math.isfinite(step) and step > 0):
            raise TrajectoryError(f"the step must be positive, got {step:g}")
        dt = times[1] - times[0]
        step = dt / math.ceil(dt / step * (1 - 1e-12))

    at = atlas(manifold)
    z0 = chart_system(manifold, 0, form, compiled).state(u0, v0, sig, mass)
    ci = 0
    if len(at) > 1 and at.chart(0).quality(u0) < SWITCH_QUALITY:
        ci = at.best(at.chart(0).embed(u0))
        z0 = (_transfer(z0, form, mass, at.chart(0), at.chart(ci)) if compiled is None
              else compiled.transfer(z0, form, mass, 0, ci))
    res = _run(manifold, ci, z0, 0.0, times, form, mass, method, rtol, atol, step, callback,
               compiled)
    traj = _assemble(manifold, times, res, form, method, mass, compiled)
    traj.options = {"method": method, "rtol": rtol, "atol": atol, "step": step}
    traj.fields, traj.compiled = spec, compiled
    return traj



def _assemble(manifold: Manifold, times: np.ndarray, res: dict, form: str, method: str,
              mass: float, fields: SurfaceFields | None = None) -> Trajectory:
    """Express every sample in the first chart (vectorised per chart)."""
    at = atlas(manifold)
    n = manifold.dim
    states, segment = res["states"], np.array(res["segment"])
    N = len(states)
    charts = np.array([c for c, _ in states])
    Z = np.array([z for _, z in states])
    coords, vel = np.empty((N, n)), np.empty((N, n))
    spin, energy = np.empty((N, n, n)), np.empty(N)
    c0 = at.chart(0)
    # positions in space: the embedding of a surface, or the R⁴ of a 3D atlas (S³, S² × S¹)
    embedded = manifold.embedding is not None or len(at) > 1
    ambient = len(c0.embed(Z[0, :n])) if embedded else 3
    xyz = np.empty((N, ambient)) if embedded else None
    vxyz = np.empty((N, ambient)) if embedded else None
    for ci in np.unique(charts):
        idx = np.flatnonzero(charts == ci)
        ch = at.chart(int(ci))
        sysm = chart_system(manifold, int(ci), form, fields)
        Zc = Z[idx]
        U = Zc[:, :n]
        v = sysm.velocity(Zc, mass)
        sig = physical_spin(Zc[:, 2 * n:], n)
        energy[idx] = sysm.energy(Zc.T, mass)
        if embedded:
            E = ch.frame_vectors(U)
            X = ch.embed(U)
            xyz[idx], vxyz[idx] = X, np.einsum("kia,ka->ki", E, v)
        if ci == 0:
            coords[idx], vel[idx], spin[idx] = U, v, sig
            continue
        U0 = np.array([c0.coords_of(x) for x in X])
        E0 = np.asarray(c0.frame_vectors(U0))
        R = np.einsum("kai,kib->kab", np.linalg.pinv(E0), E)
        coords[idx] = U0
        vel[idx] = np.einsum("kab,kb->ka", R, v)
        spin[idx] = np.einsum("kab,kbc,kdc->kad", R, sig, R)
    _unwrap(manifold, coords, charts, segment)
    return Trajectory(t=times.copy(), coords=coords, velocity=vel, spin=spin, energy=energy,
                      xyz=xyz, velocity_xyz=vxyz, chart=charts, manifold=manifold, form=form,
                      method=method, mass=mass, nfev=res["nfev"],
                      chart_switches=res["switches"], states=states)


def _unwrap(manifold: Manifold, coords: np.ndarray, charts: np.ndarray, segment: np.ndarray
            ) -> None:
    """Make periodic coordinates continuous across chart changes (in place).

    Inside a stretch integrated in the first chart the integrated values are already
    continuous (windings included); elsewhere each value is moved by whole periods to the
    one nearest the previous sample.
    """
    if manifold.domain is None:
        return
    for j, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic, strict=True)):
        if not per:
            continue
        P = hi - lo
        shift = 0.0
        for k in range(1, len(coords)):
            same = charts[k] == 0 and charts[k - 1] == 0 and segment[k] == segment[k - 1]
            if not same:
                shift = P * round((coords[k - 1, j] - coords[k, j]) / P)
            coords[k, j] += shift


# ----------------------------------------------------------------------------- analysis
def canonical_momenta(traj: Trajectory) -> np.ndarray:
    """p_i = e^a_i (m v_a + γ_acd S^cd) at every sample, in the first chart (shape (N, n)).

    On a surface p_i = m v_i + s ω_i (+ qA_i with a magnetic field, in the gauge
    A = A_2 du² of :mod:`curvedspin.classical.fields`); for a surface of revolution p_φ is the
    conserved azimuthal momentum (the classical counterpart of the quantum azimuthal number;
    with an axisymmetric field too).
    """
    M = traj.manifold
    U = traj.coords.T
    e = np.asarray(M.coframe_at(*U))               # [k, a, i]
    gam = np.asarray(M.connection_at(*U))          # [k, a, c, d]
    p_frame = traj.mass * traj.velocity + np.einsum("kacd,kcd->ka", gam, traj.spin / 2)
    p = np.einsum("kai,ka->ki", e, p_frame)
    return p if traj.compiled is None else p + traj.compiled.canonical_shift(traj.coords)


def _hermite(x: float, Xa: np.ndarray, Va: np.ndarray, Xb: np.ndarray, Vb: np.ndarray,
             dt: float) -> np.ndarray:
    """The cubic through (Xa, Va) at x = 0 and (Xb, Vb) at x = 1 (x = (t − t_a)/dt)."""
    return ((2 * x**3 - 3 * x**2 + 1) * Xa + (x**3 - 2 * x**2 + x) * dt * Va
            + (-2 * x**3 + 3 * x**2) * Xb + (x**3 - x**2) * dt * Vb)


def measure_period(traj: Trajectory, tol: float = 1e-7, max_refinements: int = 10
                   ) -> float | None:
    """The first return time to the initial state in space, or None if there is none.

    Candidates are the sample intervals where (X − X_0)·V_0 turns from negative to
    non-negative; a cubic Hermite estimate (from X and V at the two samples) must put the
    crossing within 10⁻³ of the orbit's size of X_0 and V_0. Each candidate is then refined
    by Brent's method on freshly integrated states and accepted when |X − X_0| and |V − V_0|
    are below ``tol`` (relative to the orbit's size and speed). At most ``max_refinements``
    near misses are refined (a slowly drifting orbit comes close every turn).
    """
    if traj.xyz is None or len(traj.t) < 3:
        return None
    from scipy.optimize import brentq

    X0, V0 = traj.xyz[0], traj.velocity_xyz[0]
    size = max(float(np.max(np.ptp(traj.xyz, axis=0))), 1e-300)
    speed = float(np.linalg.norm(V0))
    g = (traj.xyz - X0) @ V0
    # a return exactly on a sample (a period that divides t_end) may round to g = −1e-16
    slack = 8 * np.finfo(float).eps * size * speed
    refined = 0
    for k in np.flatnonzero((g[:-1] < 0) & (g[1:] >= -slack)):
        t0, t1 = float(traj.t[k]), float(traj.t[k + 1])
        dt = t1 - t0
        Xa, Xb = traj.xyz[k], traj.xyz[k + 1]
        Va, Vb = traj.velocity_xyz[k], traj.velocity_xyz[k + 1]
        ends = (Xa, Va, Xb, Vb, dt)
        gb = float((Xb - X0) @ V0)
        x = brentq(lambda y, _e=ends: float((_hermite(y, *_e) - X0) @ V0), 0.0, 1.0) \
            if gb > 0 else 1.0
        V_est = (1 - x) * Va + x * Vb
        if (np.linalg.norm(_hermite(x, *ends) - X0) > 1e-3 * size
                or np.linalg.norm(V_est - V0) > 1e-3 * speed + np.linalg.norm(Vb - Va)):
            continue
        if refined == max_refinements:
            break
        refined += 1
        def f(t: float) -> float:
            return float((traj.space_state(t)[0] - X0) @ V0)

        t_star = t1 if f(t1) < 0 else brentq(f, t0, t1, xtol=1e-15,
                                             rtol=4 * np.finfo(float).eps)
        X, V = traj.space_state(t_star)
        if np.linalg.norm(X - X0) <= tol * size and np.linalg.norm(V - V0) <= tol * speed:
            return float(t_star)
    return None


def plot_trajectory(traj: Trajectory, path: str | Path) -> None:
    """Draw the orbit on the surface in 3D (format from the file suffix; Agg backend)."""
    if traj.xyz is None:
        raise TrajectoryError("plotting needs an embedded surface")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    M = traj.manifold
    (a0, a1), (b0, b1) = M.domain
    uu, vv = np.meshgrid(np.linspace(a0, a1, 61), np.linspace(b0, b1, 121), indexing="ij")
    with np.errstate(all="ignore"):
        S = np.asarray(M.embed(uu, vv))
    fig = plt.figure(figsize=(7, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(S[..., 0], S[..., 1], S[..., 2], color="0.85", alpha=0.35, linewidth=0,
                    rstride=2, cstride=2, shade=True)
    x, y, z = traj.xyz.T
    ax.plot(x, y, z, color="C3", lw=1.2, label=f"{traj.form}, {traj.method}")
    ax.scatter([x[0]], [y[0]], [z[0]], color="k", s=18, label="start")
    s = traj.spin[0, 0, 1] if M.dim == 2 else float("nan")
    pars = ", ".join(f"{k}={v:g}" if not isinstance(v, str) else f"{k}={v}"
                     for k, v in M.params.items())
    ax.set_title(f"{M.name} ({pars}): s = {s:g}, |v| = {traj.speed[0]:.4g}, "
                 f"t = {traj.t[-1]:.4g}", fontsize=9)
    ext = np.ptp(S.reshape(-1, 3), axis=0)
    ax.set_box_aspect(np.where(ext > 0, ext, 1.0))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, format=Path(path).suffix.lstrip(".").lower() or "png", dpi=120)
    plt.close(fig)

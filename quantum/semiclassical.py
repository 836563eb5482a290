"""Quantum against classical: a wave packet, the classical spinning particle, and its ensemble.

:func:`compare` launches the Gaussian packet of :func:`curvedspin.quantum.packets.gaussian_packet`
and the classical tangent rigid body of :func:`curvedspin.classical.trajectory.integrate`
(Papapetrou form, m Dv/dt = −sKJv) from the same point, heading and spin, with the speed v = ħk/m,
and returns a :class:`Comparison`:

* ``quantum_xyz`` — the centroid ⟨x⟩ ∈ R³ projected onto the (smooth) surface
  (:func:`project_onto_surface`: the nearest surface point);
* ``classical_xyz`` — the single classical orbit;
* ``ensemble_xyz`` — the mean embedded position of a classical ensemble drawn from the packet's
  Wigner function, projected like the quantum centroid (:mod:`curvedspin.quantum.ensembles`);
* ``distance`` = |quantum_xyz − classical_xyz| and ``distance_ensemble`` =
  |quantum_xyz − ensemble_xyz|: chordal distances in R³ (for d ≪ the curvature radius R_c they
  equal the geodesic ones to a relative d²/(24R_c²): 3e-4 at d = 0.08 on the unit sphere);
* ``spread`` — √⟨|x − ⟨x⟩|²⟩ of the packet in R³ (and ``spread_ensemble`` of the ensemble);
* ``period_quantum`` / ``period_classical`` — return times (:func:`return_time`) of the projected
  centroid and of the orbit: the first local minimum of |X(t) − X(0)| after the path has moved
  away, refined by Brent's method on the exact propagators (and on the classical integrator);
* ``ehrenfest_time`` — the stated criterion: the first time the distance between the quantum
  centroid and the single orbit exceeds the packet's spread at that time (linear interpolation
  between samples; None if it does not happen by t_end). Up to it the packet is still "a
  particle on the classical orbit"; beyond it the centroid is no longer inside the packet's
  own uncertainty of the orbit. The ensemble comparison stays close much longer
  (Emerson & Ballentine): expectation values follow the Liouville flow, not a single orbit.

The job is split by module: the ensemble (its Wigner sampling, the geodesic shooting and the
batched propagation) is in :mod:`curvedspin.quantum.ensembles`, the projection onto the
surface and the path diagnostics (return time, Ehrenfest time, drift rate) in
:mod:`curvedspin.quantum.paths`, and the spectrum side — :func:`ebk_sphere_levels` and
:func:`bohr_sommerfeld_levels` — in :mod:`curvedspin.quantum.quantisation`. This module keeps
the :class:`Comparison` and :func:`compare` (with the quantum propagation of the packet) and
re-exports the others' public names, so they stay importable from here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.geometry import Manifold

if TYPE_CHECKING:
    from curvedspin.progress import ProgressCallback

from .ensembles import Ensemble as Ensemble
from .ensembles import (
    SemiclassicalError,
    _packet_state,
    propagate_ensemble,
    wigner_ensemble,
)
from .paths import drift_rate, ehrenfest_time, project_onto_surface, return_time
from .quantisation import (
    EBK_SPHERE_SHIFT,
    bohr_sommerfeld_levels,
    compare_levels,
    ebk_sphere_levels,
)

__all__ = ["SemiclassicalError", "Comparison", "compare", "wigner_ensemble",
           "propagate_ensemble", "project_onto_surface", "return_time", "ehrenfest_time",
           "drift_rate", "ebk_sphere_levels", "bohr_sommerfeld_levels", "compare_levels",
           "EBK_SPHERE_SHIFT", "QUANTUM_METHODS"]

QUANTUM_METHODS = ("axisym", "grid", "mesh")
#: the axisym projection must capture the packet to 1 − this (else the resolution is raised)
PROJECTION_TOLERANCE = 1e-6


# ----------------------------------------------------------------------------- result
@dataclass
class Comparison:
    """A quantum packet against the classical orbit and ensemble (module doc).

    Arrays are sampled at ``t`` (N,): positions (N, 3) in the embedding R³, distances and
    spreads (N,). ``density`` (n_snap, P) holds |ψ|² snapshots at ``snapshot_t`` on the
    points ``density_xyz`` (P, 3) (the last sample is always one).
    """

    t: np.ndarray
    quantum_xyz: np.ndarray
    quantum_centroid: np.ndarray
    classical_xyz: np.ndarray
    ensemble_xyz: np.ndarray
    ensemble_centroid: np.ndarray
    distance: np.ndarray
    distance_ensemble: np.ndarray
    distance_classical_ensemble: np.ndarray
    spread: np.ndarray
    spread_ensemble: np.ndarray
    period_quantum: float | None
    period_classical: float | None
    ehrenfest_time: float | None
    ensemble_size: int
    density: np.ndarray
    density_xyz: np.ndarray
    snapshot_t: np.ndarray
    info: dict = field(default_factory=dict)

    def _first_period(self) -> np.ndarray:
        """Samples with t ≤ the classical period (all of them if it is unknown or longer)."""
        T = self.period_classical
        if T is None or T >= self.t[-1]:
            return np.ones(len(self.t), bool)
        # half a sample of slack: a sample at T itself must count whatever the rounding of T
        return self.t <= T + 0.5 * (self.t[1] - self.t[0])

    @property
    def max_distance_first_period(self) -> float:
        return float(np.max(self.distance[self._first_period()]))

    @property
    def max_distance_ensemble_first_period(self) -> float:
        return float(np.max(self.distance_ensemble[self._first_period()]))

    def summary(self) -> dict:
        """The JSON summary (the first five keys are a contract for scripts)."""
        fp = self._first_period()
        return {
            "max_distance_first_period": self.max_distance_first_period,
            "max_distance_ensemble_first_period": self.max_distance_ensemble_first_period,
            "period_quantum": self.period_quantum,
            "period_classical": self.period_classical,
            "ehrenfest_time": self.ehrenfest_time,
            "ehrenfest_criterion": "first t with distance(t) > spread(t)",
            "first_period_covered": bool(self.period_classical is not None
                                         and self.period_classical <= self.t[-1]),
            "first_period_samples": int(np.count_nonzero(fp)),
            "max_distance": float(np.max(self.distance)),
            "max_distance_ensemble": float(np.max(self.distance_ensemble)),
            "final_distance": float(self.distance[-1]),
            "final_distance_ensemble": float(self.distance_ensemble[-1]),
            "spread_initial": float(self.spread[0]),
            "spread_final": float(self.spread[-1]),
            "ensemble_size": int(self.ensemble_size),
            "distance_kind": "chordal (R³)",
            **{k: v for k, v in self.info.items() if isinstance(v, (int, float, str, bool,
                                                                     type(None)))},
        }

    def to_dict(self) -> dict:
        """The JSON summary (:meth:`summary`; ``curvedspin compare --json`` adds the surface,
        its parameters, the method and the wall time)."""
        return self.summary()

    def save(self, path: str | Path) -> None:
        """Write :meth:`arrays` to ``path`` (.npz), atomically."""
        from curvedspin.files import save_npz

        save_npz(Path(path), self.arrays())

    def arrays(self) -> dict:
        """npz-ready arrays (t, quantum_xyz, classical_xyz, distance, spread are a contract)."""
        return {"t": self.t, "quantum_xyz": self.quantum_xyz, "classical_xyz": self.classical_xyz,
                "distance": self.distance, "spread": self.spread,
                "quantum_centroid": self.quantum_centroid, "ensemble_xyz": self.ensemble_xyz,
                "ensemble_centroid": self.ensemble_centroid,
                "distance_ensemble": self.distance_ensemble,
                "distance_classical_ensemble": self.distance_classical_ensemble,
                "spread_ensemble": self.spread_ensemble, "density": self.density,
                "density_xyz": self.density_xyz, "snapshot_t": self.snapshot_t}


# ------------------------------------------------------------------------------ quantum
def axisym_m_max(manifold: Manifold, spin, at, wavenumber: float, width: float) -> int:
    """A safe |m| bound for the packet: |p_φ| = |ρπ_φ + sω_φ| ≤ ρ_max(|k| + 4/Δ) + |s|
    (|ω_φ| = |ρ'|/√g_tt ≤ 1; momenta to 8 standard deviations ħ/(2Δ)), plus a margin;
    blocks that carry nothing are pruned after the projection."""
    (lo, hi), _ = manifold.domain
    ts = np.linspace(lo, hi, 513)
    g = manifold.metric_at(ts, np.zeros_like(ts))
    rho_max = float(np.max(np.sqrt(np.abs(g[..., 1, 1]))))
    from .spin import parse_spin

    s = abs(float(parse_spin(spin)))
    return int(math.ceil((abs(wavenumber) + 4 / width) * rho_max + s) + 8)


def axisym_resolution(manifold: Manifold, wavenumber: float, width: float) -> int:
    """Basis functions per block for the packet: its wavenumbers reach |k| + 4/Δ, i.e.
    meridian quantum numbers up to (|k| + 4/Δ)·ρ_max on a surface with poles (Jacobi basis,
    20 % margin) and ±(|k| + 4/Δ)·L_meridian/2π Fourier modes on a periodic profile."""
    (lo, hi), _ = manifold.domain
    ts = np.linspace(lo, hi, 513)
    g = manifold.metric_at(ts, np.zeros_like(ts))
    kmax = abs(wavenumber) + 4 / width
    if manifold.periodic[0]:
        length = float(np.mean(np.sqrt(np.abs(g[..., 0, 0])))) * (hi - lo)
        n = 2 * kmax * length / (2 * math.pi) + 16
    else:
        n = 1.2 * kmax * float(np.max(np.sqrt(np.abs(g[..., 1, 1])))) + 16
    return int(max(64, 16 * math.ceil(n / 16)))


def _quantum_axisym(manifold, spin, at, heading, wavenumber, width, times, *, hbar, mass,
                    resolution, spin_structure, snap_idx, quiet, progress=None,
                    fields=None) -> dict:
    from curvedspin.progress import steps

    from .axisym_exact import AxisymExact

    m_max = axisym_m_max(manifold, spin, at, wavenumber, width)
    if m_max > 1200:
        raise SemiclassicalError(f"the packet needs azimuthal numbers up to {m_max}: too many "
                                 "for the axisym propagator; widen the packet or use grid")
    res = resolution or axisym_resolution(manifold, wavenumber, width)
    state = _packet_state(manifold, spin, at, heading, wavenumber, width)
    for attempt in range(3):
        # a periodic profile: uniform t samples, twice the basis size resolves the packet
        n_t = int(2 * res + 64) if manifold.periodic[0] else None
        ex = AxisymExact(manifold, spin, state, m_max=m_max, hbar=hbar, mass=mass,
                         resolution=res, n_t=n_t, spin_structure=spin_structure,
                         phi_center=float(at[1]),
                         t_center=float(at[0]) if manifold.periodic[0] else None,
                         prune=1e-15, fields=None if fields is None or fields.trivial
                         else fields, packet_centre=tuple(at))
        loss = ex.projection_loss + ex.pruned_weight
        if loss <= PROJECTION_TOLERANCE or resolution is not None or attempt == 2:
            break
        res = int(math.ceil(1.5 * res))
    if loss > PROJECTION_TOLERANCE:
        raise SemiclassicalError(f"the axisym basis captures the packet only to 1 − {loss:.2g} "
                                 f"(resolution {res}): raise the resolution")
    cen, spr = [], []
    with steps(len(times), progress, quiet=quiet, desc="quantum") as bar:
        for t in times:
            c, w = ex.moments(float(t))
            cen.append(c)
            spr.append(w)
            bar.update()
    dens = np.array([np.abs(ex.evaluate(float(times[k]))).ravel() ** 2 for k in snap_idx])

    def position(t: float) -> np.ndarray:
        return project_onto_surface(manifold, ex.moments(t)[0][None, :])[0]

    return {"centroid": np.array(cen), "spread": np.array(spr), "density": dens,
            "density_xyz": ex.xyz.reshape(-1, 3), "position": position,
            "info": {"quantum_method": "axisym", "propagator": "exact", "resolution": res,
                     "m_max": m_max, "blocks": len(ex.ms),
                     "projection_loss": float(ex.projection_loss + ex.pruned_weight),
                     "energy": ex.energy()}}


def _quantum_bundle(manifold, spin, at, heading, wavenumber, width, times, *, method,
                    propagator, hbar, mass, resolution, spin_structure, snap_idx,
                    quiet, progress=None, fields=None) -> dict:
    from .bundle import assemble
    from .discretisations import discretise
    from .evolution import Chebyshev, CrankNicolson
    from .fields import discretisation_args
    from .observables import centroid, spread
    from .packet_evolution import _check_evolution_memory, evolution_resolution, spectrum_floor
    from .packets import gaussian_packet

    res = evolution_resolution(manifold, method, resolution)
    _check_evolution_memory(manifold, method, res, spin, propagator, len(snap_idx))
    bundle = discretise(manifold, method, res,
                        spin_structure=spin_structure if Fraction(spin).denominator == 2
                        else None, **discretisation_args(fields, hbar, mass))
    H, M = assemble(bundle, spin, hbar=hbar, mass=mass)
    psi = gaussian_packet(bundle, manifold, spin, tuple(at), heading, wavenumber, width,
                          fields=fields, hbar=hbar)
    E0 = float(np.real(np.vdot(psi, H @ psi)))
    # propagate with H − V_min·M (PSD: Chebyshev's interval starts at 0); only |ψ|² is used
    floor = spectrum_floor(bundle)
    Hp = H - floor * M if floor else H
    if propagator == "cn":
        interval = float(times[1] - times[0])
        dt = min(0.02 * hbar / max(E0 - floor, 1e-300), interval)
        prop = CrankNicolson(Hp, M, interval / max(1, math.ceil(interval / dt - 1e-9)),
                             hbar=hbar)
    else:
        prop = Chebyshev(Hp, M, hbar=hbar)
    cen, spr, dens = [], [], []

    def record(t: float, state: np.ndarray) -> None:
        k = len(cen)
        cen.append(centroid(bundle, state))
        spr.append(spread(bundle, state))
        if k in snap_idx:
            dens.append(np.abs(state) ** 2)

    prop.run(psi, times, record, quiet=quiet, progress=progress)
    from .observables import unknowns

    return {"centroid": np.array(cen), "spread": np.array(spr), "density": np.array(dens),
            "density_xyz": bundle.xyz[unknowns(bundle)], "position": None,
            "info": {"quantum_method": method, "propagator": prop.name, "resolution": res,
                     "dof": int(bundle.dof), "energy": E0 / 1.0}}


# ------------------------------------------------------------------------------ compare
def compare(manifold: Manifold, spin: Fraction | float | str, at: Sequence[float],
            heading: float, wavenumber: float, width: float, t_end: float, *,
            samples: int = 201, method: str | None = None, propagator: str = "chebyshev",
            resolution: int | None = None, ensemble: int = 512, seed: int = 0,
            hbar: float = 1.0, mass: float = 1.0, spin_structure: str = "pp",
            snapshots: int = 1, quiet: bool = True,
            progress: ProgressCallback | None = None, fields=None) -> Comparison:
    """The packet and the classical particle launched together (module doc).

    ``at`` (chart point), ``heading`` (radians from e_1 toward e_2) and ``width`` Δ are those
    of :func:`curvedspin.quantum.packets.gaussian_packet`; the classical speed is v = ħk/m and its
    spin Σ_12 = ħs. ``method``: "axisym" (exact propagation, surfaces of revolution; the default
    there), "grid" or "mesh" with ``propagator`` "chebyshev" (default) or "cn".
    ``ensemble``: members of the Wigner ensemble (0: none; the ensemble columns then repeat
    the single orbit). ``snapshots``: density snapshots kept, ending at t_end. ``progress``
    receives the fraction of the quantum run done (:mod:`curvedspin.progress`); without it
    a terminal bar is drawn unless ``quiet``. ``fields``
    (:class:`~curvedspin.quantum.fields.Fields`): a charge in a magnetic field and a
    potential act on the packet, the orbit and every ensemble member alike (the ordering
    terms, O(ħ²), on the packet only).
    """
    from curvedspin.classical.fields import field_spec
    from curvedspin.classical.trajectory import initial_velocity, integrate

    from .discretisations.axisym import is_axisymmetric
    from .evolution import check_times
    from .fields import make_fields
    from .spin import parse_spin

    s = parse_spin(spin)
    fields = make_fields(fields)
    classical_fields = field_spec(fields, hbar=hbar)
    times = check_times(float(t_end), None, samples)
    if not (math.isfinite(width) and width > 0):
        raise SemiclassicalError(f"the width must be positive, got {width:g}")
    if not (math.isfinite(wavenumber) and wavenumber != 0):
        raise SemiclassicalError("the wavenumber must be non-zero: the classical particle "
                                 "needs a speed v = ħk/m > 0")
    if isinstance(ensemble, bool) or int(ensemble) != ensemble or ensemble < 0 or \
            ensemble == 1:
        raise SemiclassicalError(f"the ensemble size must be 0 or ≥ 2, got {ensemble}")
    if method is None:
        method = "axisym" if is_axisymmetric(manifold) else "grid"
    if method not in QUANTUM_METHODS:
        raise SemiclassicalError(f"unknown method {method!r} (use {', '.join(QUANTUM_METHODS)})")
    if propagator not in ("chebyshev", "cn"):
        raise SemiclassicalError(f"unknown propagator {propagator!r} (use chebyshev or cn)")
    if method == "axisym" and not is_axisymmetric(manifold):
        raise SemiclassicalError(f"method axisym needs a surface of revolution; "
                                 f"{manifold.name or 'this surface'} is not one: use grid or "
                                 "mesh")
    if isinstance(snapshots, bool) or int(snapshots) != snapshots or snapshots < 1:
        raise SemiclassicalError(f"snapshots must be ≥ 1, got {snapshots}")
    snap_idx = tuple(sorted(set(np.rint(np.linspace(0, len(times) - 1, int(snapshots) + 1)[1:])
                                .astype(int).tolist())))
    kw = dict(hbar=hbar, mass=mass, resolution=resolution, spin_structure=spin_structure,
              snap_idx=snap_idx, quiet=quiet, progress=progress, fields=fields)
    if method == "axisym":
        q = _quantum_axisym(manifold, s, at, heading, wavenumber, width, times, **kw)
    else:
        q = _quantum_bundle(manifold, s, at, heading, wavenumber, width, times, method=method,
                            propagator=propagator, **kw)
    speed = hbar * abs(wavenumber) / mass
    hd = heading if wavenumber > 0 else heading + math.pi
    tr = integrate(manifold, list(at), initial_velocity(hd, speed), float(s) * hbar,
                   float(t_end), samples=len(times), form="papapetrou", mass=mass,
                   rtol=1e-11, atol=1e-11, fields=classical_fields)
    qxyz = project_onto_surface(manifold, q["centroid"])
    cxyz = np.asarray(tr.xyz, float)
    if ensemble:
        ens = wigner_ensemble(manifold, s, at, heading, wavenumber, width, int(ensemble),
                              seed=seed, hbar=hbar, mass=mass, fields=classical_fields)
        X = propagate_ensemble(manifold, s, ens, times, hbar=hbar, mass=mass,
                               fields=classical_fields)
        ecen = np.einsum("p,tpk->tk", ens.weights, X)
        espr = np.sqrt(np.einsum("p,tp->t", ens.weights,
                                 np.sum((X - ecen[:, None, :]) ** 2, axis=2)))
        exyz = project_onto_surface(manifold, ecen)
    else:
        ecen, espr, exyz = cxyz.copy(), np.zeros(len(times)), cxyz.copy()
    distance = np.linalg.norm(qxyz - cxyz, axis=1)
    dist_ens = np.linalg.norm(qxyz - exyz, axis=1)
    period_c = return_time(times, cxyz, lambda t: tr.space_state(t)[0])
    period_q = return_time(times, qxyz, q["position"])
    info = {"surface": manifold.name, "spin": str(s), "wavenumber": float(wavenumber),
            "width": float(width), "heading": float(heading), "t_end": float(t_end),
            "samples": len(times), "hbar": float(hbar), "mass": float(mass),
            "speed": speed, **fields.to_dict(), **q["info"]}
    return Comparison(
        t=times, quantum_xyz=qxyz, quantum_centroid=q["centroid"], classical_xyz=cxyz,
        ensemble_xyz=exyz, ensemble_centroid=ecen, distance=distance,
        distance_ensemble=dist_ens,
        distance_classical_ensemble=np.linalg.norm(cxyz - exyz, axis=1),
        spread=q["spread"], spread_ensemble=espr, period_quantum=period_q,
        period_classical=period_c, ehrenfest_time=ehrenfest_time(times, distance, q["spread"]),
        ensemble_size=int(ensemble), density=q["density"], density_xyz=q["density_xyz"],
        snapshot_t=times[list(snap_idx)], info=info)

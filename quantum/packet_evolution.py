"""A Gaussian wave packet evolved by iħMψ̇ = Hψ: the library's one call for it.

:func:`evolve_packet` builds the discretisation (grid or mesh bundle, or the exact azimuthal
eigenbasis of a surface of revolution), launches the packet of
:func:`curvedspin.quantum.packets.gaussian_packet`, runs the propagator and records the
observables; :class:`EvolutionResult` holds them, with :meth:`~EvolutionResult.to_dict`
(what ``curvedspin evolve --json`` prints) and :meth:`~EvolutionResult.save` (its npz).

numpy is imported inside the functions: the command line reads PROPAGATORS when it builds
its parser, before any numerical work, and starts without numpy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold
    from curvedspin.progress import ProgressCallback

__all__ = ["RecordedRun", "EvolutionResult", "evolve_packet", "PROPAGATORS", "KRYLOV_TOL",
           "DEFAULT_PROPAGATOR"]

PROPAGATORS = ("auto", "cn", "chebyshev", "krylov", "exact")
DEFAULT_PROPAGATOR = "auto"   # the cheapest at the target accuracy (quantum.propagators)
KRYLOV_TOL = 1e-6   # on the state, relative, block to block (evolution.Krylov)
# work vectors of Chebyshev's blocked outputs, for the memory estimate: 16 outputs, their
# update's temporary and the ring of 8 terms (quantum.chebyshev_kernel)
CHEBYSHEV_BLOCK = 2 * 16 + 8


class RecordedRun:
    """What every recorded packet evolution shares (:class:`EvolutionResult`, its 3D sibling
    :class:`~curvedspin.quantum.evolution3d.SpaceEvolutionResult`): the npz arrays are
    ``data``, and the run's common JSON keys."""

    data: dict

    def arrays(self) -> dict:
        """The npz arrays (their keys are a contract for scripts)."""
        return self.data

    def save(self, path: str | Path) -> None:
        """Write :meth:`arrays` to ``path`` (.npz), atomically."""
        from curvedspin.files import save_npz

        save_npz(Path(path), self.data)

    def _run_keys(self) -> dict:
        """``method, propagator, resolution, dof, t_end, samples, dt, norm_drift,
        energy_drift, energy`` (drifts: max over the samples, the energy's relative)."""
        norm, energy = self.data["norm"], self.data["energy"]
        return {
            "method": self.method, "propagator": self.propagator,
            "resolution": self.resolution, "dof": int(self.dof),
            "t_end": float(self.t_end), "samples": int(self.samples), "dt": self.dt,
            "norm_drift": float(abs(norm - norm[0]).max()),
            "energy_drift": float(abs(energy - energy[0]).max()
                                  / max(abs(energy[0]), 1e-300)),
            "energy": float(energy[0]),
        }


@dataclass
class EvolutionResult(RecordedRun):
    """The recorded evolution of a packet.

    ``data`` holds the arrays (``t, centroid_xyz, norm, energy`` and ``centroid_surface,
    spread, momentum, density, snapshot_t, xyz, spin, dof``, and ``states`` when asked, as
    the npz of ``curvedspin evolve --out``); the other fields describe the run:
    ``propagator`` the one used, ``propagator_requested`` the one asked for (``auto``
    picks), ``tolerance`` its target, ``error_estimate`` its estimate of the state's error
    at the last sample (relative, M norm) and ``work`` the predicted operations.
    """

    surface: str
    params: dict
    spin: Fraction
    method: str
    propagator: str
    resolution: int | None
    dof: int
    t_end: float
    samples: int
    dt: float | None
    data: dict
    title: str = ""
    timings: dict[str, float] = field(default_factory=dict)
    fields: dict = field(default_factory=dict)
    propagator_requested: str | None = None
    tolerance: float | None = None
    error_estimate: float | None = None
    work: dict = field(default_factory=dict)
    packets: dict | None = None

    def to_dict(self) -> dict:
        """The JSON summary ``curvedspin evolve --json`` prints (its keys are a contract;
        ``charge, flux, field, potential, ordering, xi`` record the fields)."""
        d = self.data
        return {
            "surface": self.surface, "params": self.params, "spin": str(self.spin),
            **self._run_keys(), **self.fields,
            "propagator_requested": self.propagator_requested or self.propagator,
            "tolerance": self.tolerance, "error_estimate": self.error_estimate,
            "work": dict(self.work),
            "final_centroid": [float(x) for x in d["centroid_xyz"][-1]],
            "final_centroid_surface": [float(x) for x in d["centroid_surface"][-1]],
            "timings": {k: round(v, 6) for k, v in self.timings.items()},
            **({} if self.packets is None else self.packets),
        }


def snapshot_indices(samples: int, count: int) -> tuple[int, ...]:
    """``count`` sample indices, equally spaced from the first to the last."""
    import numpy as np

    if count == 0:
        return ()
    return tuple(sorted(set(np.rint(np.linspace(0, samples - 1, min(count, samples)))
                            .astype(int).tolist())))


def evolve_packet(space: str | Manifold = "sphere", *, params: Mapping | None = None,
                  mesh: str | Path | None = None, spin: str | float | Fraction = 0,
                  at: Sequence[float] | None = None, heading: float = 0.0,
                  wavenumber: float = 0.0, width: float | None = None, t_end: float,
                  dt: float | None = None, samples: int = 101,
                  snapshots: int = 5, method: str = "auto", resolution: int | None = None,
                  propagator: str = DEFAULT_PROPAGATOR, spin_structure: str | None = None,
                  hbar: float = 1.0, mass: float = 1.0, quiet: bool = True,
                  progress: ProgressCallback | None = None,
                  fields=None, mesh_operator: str = "intrinsic",
                  tolerance: float | None = None,
                  save_states: bool = False, packets=None,
                  reference: Sequence[float] | None = None) -> EvolutionResult:
    """Evolve a Gaussian packet |ψ|² ∝ exp(−d²/(2Δ²)) with kinetic momentum ħk.

    Parameters
    ----------
    space, params, mesh
        A catalogue surface name with its parameters, or a Manifold; or a triangle mesh
        file (``mesh``), where ``at`` is a point in R³ projected onto the mesh.
    spin
        The spin weight s.
    at, heading, wavenumber, width
        The centre (surface coordinates), the direction of motion (radians from e_1 toward
        e_2), k and Δ.
    t_end, dt, samples, snapshots
        Output at ``samples`` equal times from 0 to ``t_end``; ``dt`` the Crank–Nicolson
        step (default ⟨E⟩dt/ħ = 0.02, at most t_end/100); ``snapshots`` densities kept.
    method, resolution, propagator, spin_structure
        ``auto`` (grid where the chart allows, else mesh), ``grid`` or ``mesh``; the
        resolution as for the spectrum (default 64 for grid, level 5 for icospheres);
        ``auto`` (default: the cheapest of chebyshev and the dense eigenbasis at the
        tolerance by :mod:`~curvedspin.quantum.propagators`' cost model, cn when dt is
        given), ``cn``, ``chebyshev``, ``krylov`` or ``exact`` (surfaces of revolution).
    hbar, mass, quiet, progress
        Units; ``progress`` receives the fraction done (:mod:`curvedspin.progress`), and
        without it a terminal bar is drawn unless ``quiet``.
    fields
        :class:`~curvedspin.quantum.fields.Fields` (or a mapping): a charge in a magnetic
        field, a potential, the ordering terms. The packet is built in the radial gauge of
        the charge's connection, so its kinetic momentum is ħk in any field.
    mesh_operator
        A mesh file's operator: ``intrinsic`` (intrinsic Delaunay, default) or ``given``.
    tolerance
        The propagator's target accuracy: the state's relative error in the mass norm at
        every sample (auto's default 1e-8; chebyshev's default 1e-12 per expansion; krylov
        1e-6 block to block); not for cn (dt sets its accuracy) or exact.
    save_states
        Keep ψ at every sample (``data["states"]``, one row per sample, the unknowns' order
        of ``xyz`` and ``density``, normalised as they are, the potential floor's phase
        e^{−iV_min t/ħ} included); refused beforehand if they would not fit in memory.
    packets, reference
        A coherent superposition instead of one packet: a
        :class:`~curvedspin.quantum.superposition.PacketSuperposition`, or PacketSpecs (or
        mappings) anchored at ``reference`` (:mod:`~curvedspin.quantum.superposition`); ``at``,
        ``heading``, ``wavenumber``, ``width`` are then not given. Packets must start six
        widths from walls and Dirichlet nodes; the JSON adds ``packets``, ``reference`` and
        ``anchor_phases``, the npz the ``packet_*`` arrays.
    """
    import numpy as np

    from .evolution import check_times
    from .propagators import check_tolerance
    from .spin import parse_spin

    if propagator not in PROPAGATORS:
        raise InputError(f"unknown propagator {propagator!r} (known: {', '.join(PROPAGATORS)})")
    check_tolerance(tolerance)
    if tolerance is not None and propagator in ("cn", "exact"):
        raise InputError(f"tolerance is not used by propagator {propagator!r} (cn: dt sets "
                         "its accuracy; exact: rounding only)", params=("tolerance",))
    if tolerance is not None and dt is not None:
        raise InputError("give tolerance or dt, not both: dt is the Crank–Nicolson step",
                         params=("tolerance", "dt"))
    if save_states and propagator == "exact":
        raise InputError("save_states applies to the bundle propagators; the exact "
                         "propagator evaluates on its own grid", params=("save_states",))
    from .packet_launch import packet_centres, superposition_asked

    sup = superposition_asked(packets, reference, at, width)
    if sup is not None:
        first = sup.packets[0]
        at, heading, wavenumber, width = first.at, first.heading, first.wavenumber, first.width
    if at is None or width is None:
        raise InputError("give the packet's at and width (or packets)", params=("at", "width"))
    if not (math.isfinite(width) and width > 0):
        raise InputError(f"width must be positive, got {width:g}")
    if snapshots < 0:
        raise InputError(f"snapshots must be ≥ 0, got {snapshots}")
    from .fields import make_fields

    check_times(t_end, dt, samples)
    s = parse_spin(spin)
    fields = make_fields(fields)
    if mesh is not None:
        manifold, name, values = None, Path(mesh).name, {}
        if any(len(p) != 3 for p in packet_centres(sup, at)):
            raise InputError("on a mesh, at is a point (x, y, z) in R³, got "
                             f"{len(next(p for p in packet_centres(sup, at) if len(p) != 3))} "
                             "numbers")
        if propagator == "exact":
            raise InputError("propagator 'exact' needs a surface of revolution, not a mesh")
    else:
        if isinstance(space, str):
            # imported here: a mesh file's run needs no symbolic geometry (sympy: ~0.5 s)
            from curvedspin.classical.surfaces import make_surface

            manifold, name, values = make_surface(space, params), space, dict(params or {})
        else:
            manifold, name, values = space, space.name, dict(space.params)
        if any(len(p) != 2 for p in packet_centres(sup, at)):
            raise InputError("at takes the two surface coordinates, got "
                             f"{len(next(p for p in packet_centres(sup, at) if len(p) != 2))} "
                             "numbers")
    if manifold is not None:
        from .fields import check_field_flux

        check_field_flux(fields, manifold, hbar=hbar)   # a varying field's, before any work
    times = np.linspace(0.0, t_end, samples)
    snaps = snapshot_indices(samples, snapshots)
    t0 = time.perf_counter()
    if propagator == "exact":
        from .packet_evolution_exact import run_exact as run
    else:
        run = _run_bundle
    extra = {"tolerance": tolerance, "save_states": save_states} if propagator != "exact" \
        else {}
    out = run(manifold, mesh, s, tuple(at), heading, wavenumber, width, times, snaps,
              method=method, resolution=resolution, propagator=propagator, dt=dt,
              spin_structure=spin_structure, hbar=hbar, mass=mass, quiet=quiet, name=name,
              progress=progress, fields=fields, packets=sup, **extra,
              **({"mesh_operator": mesh_operator} if mesh is not None else {}))
    out["timings"]["total_s"] = time.perf_counter() - t0
    return EvolutionResult(surface=name, params=values, spin=s, method=out["method"],
                           propagator=out.get("propagator", propagator),
                           resolution=out["resolution"],
                           dof=int(out["dof"]), t_end=float(t_end), samples=int(samples),
                           dt=out["dt"], data=out["data"], title=out["title"],
                           timings=out["timings"], fields=fields.to_dict(),
                           propagator_requested=propagator,
                           tolerance=out.get("tolerance"),
                           error_estimate=out.get("error_estimate", 1e-12 if propagator ==
                                                  "exact" else None),
                           work=out.get("work", {}), packets=out.get("packets"))


def _run_bundle(manifold, mesh, spin, at, heading, wavenumber, width, times, snaps, *,
                method, resolution, propagator, dt, spin_structure, hbar, mass, quiet,
                name, progress=None, fields=None, mesh_operator="intrinsic",
                tolerance=None, save_states=False, packets=None) -> dict:
    import numpy as np

    from .bundle import assemble
    from .fields import discretisation_args
    from .observables import nearest_nodes, unknowns
    from .packet_launch import launch, superposition_records
    from .propagators import plan_propagator

    t0 = time.perf_counter()
    states = len(times) if save_states else 0
    field_args = discretisation_args(fields, hbar, mass)

    def build(meth: str):
        res = evolution_resolution(manifold, meth, resolution)
        _check_evolution_memory(manifold, meth, res, spin, propagator, len(snaps),
                                states=states)
        return discretise(manifold, meth, res, spin_structure, **field_args)

    if manifold is None:
        from .discretisations.mesh import mesh_bundle
        from .discretisations.meshfiles import read_mesh

        if method == "grid":
            raise InputError("a mesh file is evolved by the mesh method, not grid")
        if resolution is not None:
            raise InputError("resolution does not apply to a mesh file")
        if spin_structure not in (None, "pp"):
            raise InputError("spin_structure applies to catalogue surfaces; a mesh file "
                             "gets the spin structure of its dual spanning tree")
        meth = "mesh"
        surface_mesh = read_mesh(mesh)
        from .fields import check_mesh_field_flux

        check_mesh_field_flux(fields, surface_mesh, hbar=hbar)
        _check_evolution_memory(None, "mesh", None, spin, propagator, len(snaps),
                                surface_mesh.n_vertices, states=states)
        bundle = mesh_bundle(surface_mesh, **field_args,
                             intrinsic=mesh_operator == "intrinsic")
    else:
        # the grid and catalogue discretisations need sympy: imported only for a manifold
        from .discretisations import discretise
        from .discretisations.grid import GridError

        meth = "grid" if method == "auto" else method
        try:
            bundle = build(meth)
        except GridError:
            if method != "auto":
                raise
            meth = "mesh"
            bundle = build(meth)
    H, M = assemble(bundle, spin, hbar=hbar, mass=mass)
    psi, records = launch(bundle, manifold, spin, at, heading, wavenumber, width,
                          fields=fields, hbar=hbar, packets=packets)
    E0 = float(np.real(np.vdot(psi, H @ psi)))
    # the propagators assume a spectrum from 0 (Chebyshev's interval, Krylov's shift): a
    # potential's minimum is taken out, e^{−iV_min t/ħ} put back on the recorded states
    floor = spectrum_floor(bundle)
    Hp = H - floor * M if floor else H
    coords = bundle.xyz[unknowns(bundle)]       # nested-dissection orderings of the LU
    # the cost model picks (auto) and refuses a run beyond the work limit before any
    # propagation; cn's default step turns its phase at (E − V_min)/ħ by 0.02 per step
    plan = plan_propagator(Hp, M, psi, times, propagator, tolerance=tolerance, dt=dt,
                           hbar=hbar, energy=E0 - floor, coords=coords)
    prop, dt = plan.propagator, plan.dt
    setup = time.perf_counter() - t0
    rec = _recorder(bundle, H, M, spin, hbar, snaps, save_states)
    t1 = time.perf_counter()
    record = rec.record if not floor else \
        (lambda t, state: rec.record(t, state * np.exp(-1j * floor * t / hbar)))
    prop.run(psi, times, record, quiet=quiet, progress=progress)
    data = rec.arrays()
    check_norm_drift(data["norm"], plan.error_estimate(), plan.name)
    data["centroid_surface"] = bundle.xyz[nearest_nodes(bundle, data["centroid_xyz"])]
    data["spin"] = float(spin)
    data["dof"] = bundle.dof
    faces = bundle.info.get("faces")
    if faces is not None and bundle.dirichlet is None:
        data["faces"] = faces
    work = {"kind": plan.kind, "predicted": int(plan.operations),
            "flops": None if math.isnan(plan.work) else float(plan.work)}
    if plan.name == "chebyshev":
        work.update(done=int(prop.terms), lam_max=float(prop.lam_max))
    return {"data": data, "dof": bundle.dof, "method": meth,
            "resolution": bundle.info.get("resolution"), "dt": dt,
            "timings": {"setup_s": setup, "evolve_s": time.perf_counter() - t1},
            "title": f"{name}, s = {spin}, {meth}, {plan.name}", "propagator": plan.name,
            "tolerance": plan.tolerance, "error_estimate": plan.error_estimate(),
            "work": work, **superposition_records(data, records)}


def check_norm_drift(norm, estimate: float | None, propagator: str) -> float:
    """Warn when the recorded norms ‖ψ‖²_M drift by more than the propagator's error estimate
    allows. An error ε in ψ moves ‖ψ‖² by at most 2ε + ε² (the propagators are unitary up to
    ε), so a drift past 4ε + 1e-9 (a factor 2 for safety, and rounding over ~10⁴ products)
    means the estimate is wrong — e.g. a spectral bound below the top of the spectrum, where
    a Chebyshev series grows without bound — and the states are not to be trusted. Returns
    the drift."""
    import warnings

    import numpy as np

    norm = np.asarray(norm, dtype=float)
    drift = float(np.max(np.abs(norm - norm[0]))) if len(norm) else 0.0
    eps = 0.0 if estimate is None or not np.isfinite(estimate) else float(estimate)
    allowed = 4.0 * eps + 2.0 * eps * eps + 1e-9
    if not np.isfinite(drift) or drift > allowed * max(1.0, float(norm[0])):
        warnings.warn(f"evolve: the norm drifted by {drift:.2g}, more than the {propagator} "
                      f"propagator's error estimate {eps:.2g} allows: the states are not "
                      "reliable (try --propagator cn or exact, or report it)", UserWarning,
                      stacklevel=2)
    return drift


def _recorder(bundle, H, M, spin, hbar, snaps, keep_states):
    """:class:`~.observables.Recorder` with its momentum from one sparse matrix built once,
    the three K_d stacked: ⟨π⟩_d = ħ Im(f* K_d f)/‖ψ‖²,
    K_d = Σ_edges w_ij U_ij (x_j − x_i)_d e_i e_jᵀ, the
    same sum as :func:`~.observables.kinetic_momentum`, which rebuilds the transports at
    every sample (21 ms a sample under the profiler on 40,962 vertices: most of recording
    101 samples); the rest of the record is :meth:`Recorder.record`'s."""
    import numpy as np
    import scipy.sparse as sps

    from . import observables as obs
    from .observables import Recorder

    class PacketRecorder(Recorder):
        _K = None

        def _momentum(self, psi: np.ndarray) -> np.ndarray:
            if self._K is None:
                # the three components' edge-current operators stacked: one product a sample
                i, j = self.bundle.edges.T
                wu = self.bundle.weights * self.bundle.transports(self.spin)
                dx = self.bundle.xyz[j] - self.bundle.xyz[i]
                n = self.bundle.n_nodes
                self._K = sps.csr_matrix(
                    (np.concatenate([wu * dx[:, d] for d in range(3)]),
                     (np.concatenate([i, i + n, i + 2 * n]), np.concatenate([j, j, j]))),
                    shape=(3 * n, n))
            f = obs.full_vector(self.bundle, psi)
            Kf = (self._K @ f).reshape(3, -1)
            return self.hbar * np.imag(Kf @ np.conj(f)) / self.norm[-1]

    if bundle.quaternions is not None:      # a 3D fibre: the base class's general sum
        return Recorder(bundle, H, M, spin, hbar=hbar, snapshot_indices=snaps,
                        keep_states=keep_states)
    return PacketRecorder(bundle, H, M, spin, hbar=hbar, snapshot_indices=snaps,
                          keep_states=keep_states)


def evolution_resolution(manifold, method: str, resolution: int | None) -> int:
    """The resolution of an evolution's bundle: as given, else 5 (icosphere level) for the
    mesh of a sphere or spheroid and 64 otherwise (cheaper than the spectra's defaults)."""
    if resolution is not None:
        return resolution
    return 5 if method == "mesh" and manifold.name in ("sphere", "spheroid") else 64


def _check_evolution_memory(manifold, method: str, resolution: int | None, spin,
                            propagator: str, snapshots: int, dof: int | None = None,
                            states: int = 0) -> None:
    """Refuse, with the numbers and before any work, an evolution that would not fit: the
    factorisation of Crank–Nicolson and Krylov (the eigen-solver's estimate with a few
    vectors, :func:`~.memory.check_fits`) and the recorded density snapshots, the saved
    ``states`` (one per sample with save_states: states × dof × 16 bytes) and the
    propagators' work vectors (Chebyshev's blocked outputs among them) by
    :func:`~.memory.check_states_fit`."""
    from curvedspin.classical.errors import MemoryLimitError

    from .discretisations import estimate_dof
    from .memory import check_fits, check_states_fit

    if propagator in ("cn", "krylov"):
        try:
            dof = check_fits(manifold, method, resolution, 4, dof=dof, spin=spin) or dof
        except MemoryLimitError as exc:      # the eigen-solver's advice names k: not here
            text = str(exc).replace("lower resolution or k, or use", "lower resolution or use")
            raise MemoryLimitError(f"the packet's propagation ({propagator}): {text}",
                                   params=("resolution",)) from None
    elif dof is None and resolution is not None:
        dof = estimate_dof(manifold, method, resolution)
    if dof:
        if states:
            check_states_fit(int(states) + int(snapshots) + 8 + CHEBYSHEV_BLOCK, int(dof),
                             f"evolve: the {int(states):,} saved states (one per sample), "
                             "the density snapshots and the propagator's work vectors",
                             params=("samples", "resolution"))
        check_states_fit(int(snapshots) + 8 + CHEBYSHEV_BLOCK, int(dof),
                         "evolve: the density snapshots and the propagator's work vectors",
                         params=("snapshots", "resolution"))


def spectrum_floor(bundle) -> float:
    """min(0, V_min) over the unknowns: H − floor·M is positive semi-definite."""
    import numpy as np

    if bundle.potential is None:
        return 0.0
    V = bundle.potential if bundle.dirichlet is None else bundle.potential[~bundle.dirichlet]
    return min(0.0, float(np.min(V)))

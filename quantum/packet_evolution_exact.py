"""The exact propagation of a packet (or a superposition) on a surface of revolution, for
:func:`~curvedspin.quantum.packet_evolution.evolve_packet`: the azimuthal-block eigenbasis of
:class:`~curvedspin.quantum.axisym_exact.AxisymExact`, sampled on its own (t, φ) grid."""

from __future__ import annotations

import math
import time
import warnings

from curvedspin.classical.errors import InputError

__all__ = ["run_exact"]


def run_exact(manifold, mesh, spin, at, heading, wavenumber, width, times, snaps, *,
               method, resolution, propagator, dt, spin_structure, hbar, mass, quiet,
               name, progress=None, fields=None, packets=None) -> dict:
    import numpy as np

    from curvedspin.progress import steps

    from .axisym_exact import AxisymExact
    from .discretisations.axisym import is_axisymmetric
    from .ensembles import _packet_state
    from .packets import check_centre

    if not is_axisymmetric(manifold):
        raise InputError(f"propagator 'exact' needs a surface of revolution; {name} is not "
                         "one: use cn or chebyshev")

    centres = [at] if packets is None else [p.at for p in packets.packets]
    for c in centres:
        check_centre(manifold, c)
    if packets is not None:
        from .packet_specs import check_packet_clearance
        from .superposition import wall_distances

        if fields is not None and not fields.trivial:
            raise InputError("a superposition with fields is propagated on a bundle (cn or "
                             "chebyshev), not by the exact propagator", params=("packets",))
        check_packet_clearance(packets.packets, wall_distances(manifold, packets.packets))
    t0 = time.perf_counter()
    (lo, hi), _ = manifold.domain
    ts = np.linspace(lo, hi, 257)
    rho_max = float(np.max(np.sqrt(manifold.metric_at(ts, np.zeros_like(ts))[..., 1, 1])))
    specs = [(wavenumber, width)] if packets is None else \
        [(p.wavenumber, p.width) for p in packets.packets]
    m_max = max(math.ceil((abs(k) + 8 / w) * rho_max + abs(float(spin))) + 4
                for k, w in specs)
    if m_max > 400:
        raise InputError(f"the packet needs azimuthal numbers up to {m_max}: too many for "
                         "the exact propagator; widen the packet or use cn")

    if packets is None:
        state, anchors = _packet_state(manifold, spin, at, heading, wavenumber, width), None
    else:
        anchors = packets.anchors(manifold, spin)        # one geodesic per packet: once
        state = packets.state(manifold, spin, anchors=anchors)
        ref = packets.reference or at
    centre = at if packets is None else ref
    # sample windows centred on the packet: a half-integer packet's sign jump at the seam
    # then falls where it vanishes
    ex = AxisymExact(manifold, spin, state, m_max=m_max, hbar=hbar, mass=mass,
                     resolution=resolution or 64, spin_structure=spin_structure or "pp",
                     phi_center=float(centre[1]),
                     t_center=float(centre[0]) if manifold.periodic[0] else None,
                     fields=None if fields is None or fields.trivial else fields,
                     packet_centre=tuple(at) if packets is None else None)
    if ex.projection_loss > 1e-8:
        warnings.warn(f"the azimuthal blocks capture the packet only to "
                      f"{ex.projection_loss:.2g} (|m| ≤ {m_max})", stacklevel=3)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    rec = {"t": [], "norm": [], "energy": [], "centroid_xyz": [], "density": []}
    E = ex.energy()
    with steps(len(times), progress, quiet=quiet, desc="exact") as bar:
        for k, t in enumerate(times):
            psi = ex.evaluate(float(t))
            dens = np.abs(psi) ** 2
            rec["t"].append(float(t))
            rec["norm"].append(float(np.sum(ex.weights * dens)))
            rec["energy"].append(E)
            rec["centroid_xyz"].append(ex.centroid(psi))
            if k in snaps:
                rec["density"].append(dens.ravel())
            bar.update()
    xyz = ex.xyz.reshape(-1, 3)
    cen = np.array(rec["centroid_xyz"])
    near = [xyz[int(np.argmin(np.sum((xyz - c) ** 2, axis=1)))] for c in cen]
    data = {"t": np.array(rec["t"]), "norm": np.array(rec["norm"]),
            "energy": np.array(rec["energy"]), "centroid_xyz": cen,
            "centroid_surface": np.array(near), "snapshot_t": times[list(snaps)],
            "density": np.array(rec["density"]) if snaps else np.zeros((0, len(xyz))),
            "xyz": xyz, "spin": float(spin), "dof": sum(len(c) for c in ex.a.values()),
            "projection_loss": ex.projection_loss}
    return {"data": data, "dof": int(data["dof"]), "method": "axisym",
            "resolution": resolution or 64,
            "dt": None, "timings": {"setup_s": setup, "evolve_s": time.perf_counter() - t1},
            "title": f"{name}, s = {spin}, exact",
            **_records(data, packets, anchors)}


def _records(data: dict, packets, anchors) -> dict:
    if packets is None:
        return {}
    from .packet_launch import superposition_records

    return superposition_records(data, (packets.to_dict(anchors), packets.arrays(anchors)))

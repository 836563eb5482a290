"""``curvedspin classical --space``: the spinning top on a three-dimensional space.

    curvedspin classical --space s3 --param radius=2 --at X1 X2 X3 --velocity V1 V2 V3
                         --spin-vector S1 S2 S3 --t-end T [--samples N]
                         [--form hamilton|papapetrou] [--integrator dop853|gauss] [--mass M]
                         [--json] [--out FILE.npz] [--plot FILE.png] [--quiet]

--at is in the space's coordinates; --velocity and --spin-vector are frame components at
the start (the chart's Gram–Schmidt frame), the spin vector s with Σ_ab = ε_abc s_c (the
paper's S = Σ/2; {s_a, s_b} = −ε_abc s_c, so s is minus the body's angular momentum, as the
spin s is on surfaces). --json: the surface keys of ``classical`` plus ``dimension``,
``space``, ``invariants`` ({energy, casimir, killing, killing_fields, drift}) and their
largest relative drift ``max_drift``; --out: ``t, coords, xyz`` ((T, 4) in R⁴ for s3, berger
and s2xs1; the coordinates for the box spaces), ``velocity`` and ``spin`` (frame
components, (T, 3)), ``energy, casimir`` (T,) and ``killing`` (T, fields).
"""

from __future__ import annotations

import argparse

from .common import UsageError, atomic_write, format_params, json_text, save_npz


def run_space(args: argparse.Namespace) -> int:
    import numpy as np

    from curvedspin.classical.killing import (
        casimir,
        killing_charges,
        spin_from_vector,
        spin_vector,
        trajectory_invariants,
    )
    from curvedspin.classical.trajectory import check_start, integrate, measure_period
    from curvedspin.progress import terminal_progress

    for flag, value in (("--spin", args.spin), ("--heading", args.heading),
                        ("--speed", args.speed)):
        if value is not None:
            raise UsageError(f"{flag} is for a surface; a 3D --space takes --velocity and "
                             "--spin-vector")
    if args.surface != "sphere":
        raise UsageError("give only one of --space or --surface")
    if args.velocity is None:
        raise UsageError("the following arguments are required: --velocity")
    if len(args.at) != 3:
        raise UsageError(f"--at: a point of a 3D space has three coordinates, got "
                         f"{len(args.at)}")
    v = np.array(args.velocity, dtype=float)
    if not np.all(np.isfinite(v)) or not np.linalg.norm(v) > 0:
        raise UsageError("--velocity: the velocity must be finite and not zero")
    s = np.zeros(3) if args.spin_vector is None else np.array(args.spin_vector, dtype=float)
    if not np.all(np.isfinite(s)):
        raise UsageError("--spin-vector: the components must be finite")
    M = _space(args.space, tuple(sorted(dict(args.param).items())))
    start = check_start(M, args.at)
    from curvedspin.quantum.work import check_trajectory_work

    check_trajectory_work(M, v, spin_from_vector(s), args.t_end, args.samples,
                          args.integrator, args.mass, fields={"potential": args.potential})
    with terminal_progress(f"{args.space}: trajectory", args.quiet) as report:
        traj = integrate(M, start, v, spin_from_vector(s), args.t_end, samples=args.samples,
                         form=args.form, mass=args.mass, method=args.integrator,
                         callback=report, potential=args.potential)
    period = measure_period(traj)
    inv = trajectory_invariants(traj)
    if args.out is not None:
        xyz = traj.xyz if traj.xyz is not None else traj.coords
        save_npz(args.out, {
            "t": traj.t, "coords": traj.coords, "xyz": xyz, "velocity": traj.velocity,
            "spin": spin_vector(traj.spin), "energy": traj.energy,
            "casimir": casimir(traj.spin),
            "killing": killing_charges(M, traj.coords, traj.velocity, traj.spin, traj.mass),
            "chart": traj.chart, "space": np.array(args.space), "mass": np.array(args.mass),
            "form": np.array(args.form),
            "period": np.array(period if period is not None else np.nan)})
    if args.plot is not None:
        from curvedspin.plotting import plot_space_trajectory

        atomic_write(args.plot, lambda tmp: plot_space_trajectory(traj, tmp))
    info = traj.to_dict(period)
    info.update(surface=args.space, space=args.space, dimension=3,
                spin=[float(x) for x in s], invariants=inv, max_drift=inv["max_drift"])
    info["start"].update(coords=[float(x) for x in args.at], velocity=[float(x) for x in v])
    info["final"]["spin"] = [float(x) for x in spin_vector(traj.spin[-1])]
    print(json_text(info) if args.json else format_space_summary(info))
    return 0


def _space(name: str, items: tuple):
    from curvedspin.quantum.space_cache import cached_space as cached

    return cached(name, items)


def format_space_summary(info: dict) -> str:
    """The human-readable report of a 3D trajectory."""
    pars = format_params(info["params"])
    names = info["coords"]
    inv = info["invariants"]

    def point(values: list[float]) -> str:
        return ", ".join(f"{n} = {x:.10g}" for n, x in zip(names, values, strict=True))

    lines = [f"{info['space']} ({pars}): spin vector {info['spin']}, m = {info['mass']:g}, "
             f"|v| = {info['start']['speed']:g}, form {info['form']}, integrator "
             f"{info['integrator']}",
             f"start  {point(info['start']['coords'])}",
             f"t = 0 .. {info['t_end']:g} ({info['samples']} samples), "
             f"{info['chart_switches']} chart switches, {info['evaluations']} evaluations",
             f"energy {inv['energy']:.12g}, Casimir S_ab S^ab {inv['casimir']:.12g}"]
    for label, value, d in zip(inv["killing_fields"], inv["killing"], inv["drift"]["killing"],
                               strict=True):
        lines.append(f"  Killing charge ({label}): {value:+.12g}  drift {d:.1e}")
    lines.append(f"largest relative drift of the invariants: {info['max_drift']:.2e}")
    lines.append(f"final  {point(info['final']['coords'])}")
    lines.append(f"closed orbit: period {info['period']:.12g}" if info["period"] is not None
                 else "no return to the starting state within t-end")
    return "\n".join(lines)

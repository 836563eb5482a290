"""``curvedspin classical``: a classical trajectory of the spinning particle.

    curvedspin classical [--surface NAME --param KEY=VALUE ...] --spin S --at U V
                         --heading ANGLE --speed V --t-end T [--samples N]
                         [--form hamilton|papapetrou] [--integrator dop853|gauss] [--mass M]
                         [--charge Q] [--flux N | --field FORMULA] [--potential FORMULA]
                         [--json] [--out FILE.npz] [--plot FILE.png] [--quiet]

The motion is that of :mod:`curvedspin.classical.trajectory` (Hamilton's equations of the paper's
(17), or the Papapetrou form m Dv/dt = −sKJv); --at is the start in the surface's coordinates
(catalogue order), --heading the angle in radians from e_1 toward e_2, --speed |v|, and the
output holds --samples equally spaced times from 0 to --t-end inclusive.

External fields (:mod:`curvedspin.classical.fields`): a charge --charge Q (default 1) in a
uniform field of --flux N quanta (qB = 2πN/Area with ħ = 1, the classical command's unit of
action; N an integer on a closed surface) or a field density --field B (a formula in the
coordinates or x, y, z; B > 0 along e_1 × e_2), and a potential --potential V: m Dv/dt =
−(sK + qB) J v − ∇V, the energy m|v|²/2 + V. The JSON records charge, flux, field, potential.

    curvedspin classical --space NAME [--param ...] --at X1 X2 X3 --velocity V1 V2 V3
                         [--spin-vector S1 S2 S3] --t-end T [...]

on a 3D space (:mod:`curvedspin.commands.classical3d`): velocity and spin vector in the
orthonormal frame at the start, the invariants (energy, Casimir, Killing charges) reported.
"""

from __future__ import annotations

import argparse
from functools import lru_cache
from pathlib import Path

from .common import (
    PLOT_FORMATS,
    UsageError,
    add_field_arguments,
    add_surface_arguments,
    atomic_write,
    check_output,
    format_params,
    json_text,
    positive_float,
    real_number,
    save_npz,
)

FORMS = ("hamilton", "papapetrou")
INTEGRATORS = ("dop853", "gauss")



def _samples(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"must be at least 2, got {n}")
    return n


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("classical", help="a classical trajectory (Hamilton or Papapetrou form)")
    add_surface_arguments(p)
    p.add_argument("--space", default=None, help="a 3D space (curvedspin spaces) instead of "
                   "--surface: then --velocity and --spin-vector replace --heading, --speed "
                   "and --spin")
    p.add_argument("--spin", type=real_number, default=None,
                   help="surface: spin s (any real number; m Dv/dt = -s K J v); required")
    p.add_argument("--at", nargs="+", type=real_number, required=True, metavar="U",
                   help="start point in the coordinates (catalogue order): two on a "
                   "surface, three on a space")
    p.add_argument("--heading", type=real_number, default=None,
                   help="surface: direction, radians from e_1 toward e_2 (use "
                   "--heading=-pi/2 for negative formulas); required")
    p.add_argument("--speed", type=positive_float, default=None,
                   help="surface: |v| (> 0); required")
    p.add_argument("--velocity", nargs=3, type=real_number, default=None,
                   metavar=("V1", "V2", "V3"), help="space: the frame components of the "
                   "velocity at the start (not all zero)")
    p.add_argument("--spin-vector", nargs=3, type=real_number, default=None,
                   metavar=("S1", "S2", "S3"), help="space: the spin vector s in the frame at "
                   "the start, Sigma_ab = eps_abc s_c (default 0: a geodesic)")
    p.add_argument("--t-end", type=positive_float, required=True, help="final time (> 0)")
    p.add_argument("--samples", type=_samples, default=1001,
                   help="equally spaced output times from 0 to t-end inclusive (default 1001)")
    p.add_argument("--form", choices=FORMS, default="hamilton",
                   help="equations of motion (default hamilton)")
    p.add_argument("--integrator", choices=INTEGRATORS, default="dop853",
                   help="dop853: adaptive, rtol 1e-12 (default); gauss: fixed-step "
                   "Gauss-Legendre, symplectic, for long runs")
    p.add_argument("--mass", type=positive_float, default=1.0, help="m (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", type=Path, help="write t, coords, xyz, velocity, energy, ... (.npz)")
    p.add_argument("--plot", type=Path, help="draw the orbit on the surface (.png, .pdf, .svg)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_field_arguments(p, ordering=False)
    p.set_defaults(func=run)


@lru_cache(maxsize=8)
def _surface(name: str, params: tuple[tuple[str, str], ...]):
    """The catalogue surface, built once per (name, parameters) in a process: its symbolic
    derivation and lambdified equations are cached on the Manifold."""
    from curvedspin.classical.surfaces import make_surface

    return make_surface(name, dict(params))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from curvedspin.classical.trajectory import (
        check_start,
        initial_velocity,
        integrate,
        measure_period,
        plot_trajectory,
    )
    from curvedspin.progress import terminal_progress

    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    field_flags = [flag for flag, value in (("--charge", args.charge), ("--flux", args.flux),
                                            ("--field", args.field))
                   if value is not None]
    if args.space is not None:
        if field_flags:
            raise UsageError(f"{', '.join(field_flags)}: a magnetic field is a surface's; a "
                             "3D --space takes --potential")
        from .classical3d import run_space

        return run_space(args)
    for flag, value in (("--spin", args.spin), ("--heading", args.heading),
                        ("--speed", args.speed)):
        if value is None:
            raise UsageError(f"the following arguments are required: {flag} (or give "
                             "--space for a 3D space)")
    if args.velocity is not None or args.spin_vector is not None:
        raise UsageError("--velocity and --spin-vector are for a 3D --space; a surface "
                         "takes --heading, --speed and --spin")
    if len(args.at) != 2:
        raise UsageError(f"--at: a surface point has two coordinates, got {len(args.at)}")
    params = dict(args.param)
    if len(params) != len(args.param):
        raise UsageError("--param: a parameter is given twice")
    M = _surface(args.surface, tuple(sorted(params.items())))
    if M.dim != 2:
        raise UsageError(f"surface {args.surface!r} is not two-dimensional")
    start = check_start(M, args.at)
    from curvedspin.quantum.work import check_trajectory_work

    check_trajectory_work(M, initial_velocity(args.heading, args.speed), args.spin,
                          args.t_end, args.samples, args.integrator, args.mass,
                          fields={"charge": args.charge, "flux": args.flux,
                                  "field": args.field, "potential": args.potential})
    with terminal_progress(f"{args.surface}: trajectory", args.quiet) as report:
        traj = integrate(M, start, initial_velocity(args.heading, args.speed), args.spin,
                         args.t_end, samples=args.samples, form=args.form, mass=args.mass,
                         method=args.integrator, callback=report, charge=args.charge,
                         flux=args.flux, field=args.field, potential=args.potential)
    period = measure_period(traj)
    if args.out is not None:
        payload = dict(traj.arrays())
        payload.update(surface=np.array(args.surface), spin=np.array(float(args.spin)),
                       mass=np.array(float(args.mass)), form=np.array(args.form),
                       period=np.array(period if period is not None else np.nan))

        save_npz(args.out, payload)
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: plot_trajectory(traj, tmp))
    info = summary(traj, args, period)
    print(json_text(info) if args.json else format_summary(info))
    return 0


def summary(traj, args: argparse.Namespace, period: float | None) -> dict:
    """The --json object (its keys are a contract for scripts)."""
    info = traj.to_dict(period)
    # the start as the user gave it (the trajectory's own would wrap the heading)
    info.update(surface=args.surface, spin=float(args.spin))
    info["start"].update(coords=[float(x) for x in args.at], heading=float(args.heading),
                         speed=float(args.speed))
    return info


def format_summary(info: dict) -> str:
    """The human-readable report."""
    pars = format_params(info["params"])
    names = info["coords"]

    def point(values: list[float]) -> str:
        return ", ".join(f"{n} = {x:.10g}" for n, x in zip(names, values, strict=True))

    lines = [f"{info['surface']} ({pars}): s = {info['spin']:g}, m = {info['mass']:g}, "
             f"|v| = {info['start']['speed']:g}, form {info['form']}, "
             f"integrator {info['integrator']}",
             f"start  {point(info['start']['coords'])}, heading {info['start']['heading']:g}",
             f"t = 0 .. {info['t_end']:g} ({info['samples']} samples), "
             f"{info['chart_switches']} chart switches, {info['evaluations']} evaluations",
             f"energy {info['energy']:.12g}, max relative drift {info['energy_drift']:.2e}",
             f"final  {point(info['final']['coords'])}; xyz = ("
             + ", ".join(f"{x:.10g}" for x in info["final"]["xyz"]) + ")"]
    if info.get("flux") is not None or info.get("field") is not None:
        what = (f"flux N = {info['flux']:g}" if info["flux"] is not None
                else f"field B = {info['field']}")
        lines.append(f"charge q = {info['charge']:g} in the {what}")
    if info.get("potential") is not None:
        lines.append(f"potential V = {info['potential']}")
    if info["period"] is not None:
        lines.append(f"closed orbit: period {info['period']:.12g}")
    else:
        lines.append("no return to the starting state within t-end")
    return "\n".join(lines)


"""``curvedspin compare``: a wave packet against the classical spinning particle.

    curvedspin compare [--surface NAME --param KEY=VALUE ...] --spin S --at U V --heading A
                       --wavenumber K --width W --t-end T [--samples N]
                       [--method auto|axisym|grid|mesh] [--propagator chebyshev|cn]
                       [--resolution N] [--ensemble N] [--seed N] [--spin-structure pp|pa|ap|aa]
                       [--hbar H] [--mass M] [--json] [--out FILE.npz] [--plot FILE.png]
                       [--movie FILE.gif] [--quiet]

One call of :func:`curvedspin.quantum.semiclassical.compare`: the packet (as for ``evolve``) and the
classical particle (as for ``classical``, Papapetrou form, speed ħk/m) from the same point,
heading and spin, and a Wigner ensemble of classical particles. ``--mesh`` is refused: the
classical side needs the smooth surface.

On the round three-sphere (the flags of ``evolve --space``):

    curvedspin compare --space s3 [--param radius=R] --spin J --at U1 U2 U3
                       --wavevector K1 K2 K3 [--spin-direction N1 N2 N3] --width W --t-end T
                       [--samples N] [--ensemble N] [--seed N] [--hbar H] [--mass M]
                       [--spin-distribution twa|husimi]
                       [--json] [--out FILE.npz] [--plot FILE.png] [--quiet]

runs :func:`curvedspin.quantum.compare3d.compare_space`: the spin-j coherent packet (exact
Peter–Weyl propagation) against the spinning top of Papapetrou's equations (spin −jħn̂) and a
Wigner ensemble of tops (spins from the coherent state's truncated-Wigner Gaussian, or its
Husimi function with --spin-distribution husimi), positions in R⁴ and spins in the invariant
frame.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from .common import (
    PLOT_FORMATS,
    UsageError,
    add_field_arguments,
    add_spin_structure_argument,
    add_surface_arguments,
    add_units_arguments,
    atomic_write,
    check_movie_output,
    check_output,
    fields_from_args,
    json_text,
    note_default_spin,
    one_line_warnings,
    positive_float,
    real_number,
    save_npz,
    space_packet_vectors,
    take_default_spin,
)

DEFAULT_SPIN = "0"   # as evolve's (eigs's is 1): a defaulted spin is named on stderr
METHODS = ("auto", "axisym", "grid", "mesh")



def _count(minimum: int):
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {n}")
        return n

    return parse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="a wave packet against the classical particle and "
                       "its ensemble")
    add_surface_arguments(p)
    p.add_argument("--space", default=None, help="the round three-sphere s3 (then --at U1 U2 "
                   "U3, --wavevector, --spin-direction); see `curvedspin spaces`")
    p.add_argument("--mesh", type=Path, help="not supported: the classical side needs the "
                   "smooth surface")
    p.add_argument("--spin", default=None, help="spin weight s (integer or half-integer; "
                   "default 0)")
    p.add_argument("--at", nargs="+", type=real_number, required=True, metavar="U",
                   help="start (packet centre): U V in the surface's coordinates, U1 U2 U3 "
                   "(chart coordinates) with --space")
    p.add_argument("--heading", type=real_number, default=0.0,
                   help="direction: radians from e_1 toward e_2 (default 0)")
    p.add_argument("--wavenumber", type=real_number, default=None,
                   help="k: momentum ħk, classical speed v = ħk/m (required on a surface)")
    p.add_argument("--wavevector", nargs="+", type=real_number, default=None,
                   metavar="K", help="--space: K1 K2 K3, the wave vector in the orthonormal "
                   "chart frame at the centre (speed ħ|k|/m)")
    p.add_argument("--spin-direction", nargs="+", type=real_number, default=None,
                   metavar="N", help="--space: N1 N2 N3, the coherent spin state's axis in "
                   "that frame (normalised; default 0 0 1)")
    p.add_argument("--width", type=positive_float, required=True,
                   help="Δ (geodesic): |ψ|² ∝ exp(−d²/(2Δ²))")
    p.add_argument("--t-end", type=positive_float, required=True, help="final time")
    p.add_argument("--samples", type=_count(5), default=201,
                   help="equally spaced times from 0 to t-end inclusive (default 201)")
    p.add_argument("--method", choices=METHODS, default="auto",
                   help="quantum discretisation: axisym (exact propagation; the auto choice "
                   "on surfaces of revolution), grid or mesh (auto elsewhere: grid)")
    p.add_argument("--propagator", choices=("chebyshev", "cn"), default="chebyshev",
                   help="for grid/mesh (default chebyshev)")
    p.add_argument("--resolution", type=_count(1), default=None,
                   help="axisym: basis functions per block (default: from k and Δ, at "
                   "least 64, raised until the packet is captured to 1e-6); grid/mesh as "
                   "for evolve")
    p.add_argument("--ensemble", type=_count(0), default=512,
                   help="classical Wigner-ensemble members (default 512; 0: none)")
    p.add_argument("--seed", type=_count(0), default=0, help="ensemble seed (default 0)")
    p.add_argument("--spin-distribution", default=None, choices=("twa", "husimi"),
                   help="--space: the ensemble's spins: twa (the coherent state's truncated "
                   "Wigner Gaussian, default) or husimi (its Q function, length (j+1)ħ)")
    add_spin_structure_argument(p)
    add_units_arguments(p)
    add_field_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", type=Path, help="write t, quantum_xyz, classical_xyz, distance, "
                   "spread, ... (.npz)")
    p.add_argument("--plot", type=Path, help="surface with density, centroid and classical "
                   "paths, and distance/spread against time (.png, .pdf, .svg)")
    p.add_argument("--movie", type=Path, help="animate |ψ|² with both paths (.gif; .mp4 "
                   "needs ffmpeg)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    if args.wavevector is not None or args.spin_direction is not None:
        raise UsageError("--wavevector and --spin-direction are for 3D spaces (--space); on "
                         "a surface give --heading and --wavenumber")
    if len(args.at) != 2:
        raise UsageError(f"on a surface --at takes two numbers, U V; got {len(args.at)}")
    if args.wavenumber is None:
        raise UsageError("a surface packet needs --wavenumber K")
    if args.mesh is not None:
        raise UsageError("compare needs the smooth surface for the classical side: use "
                         "--surface (mesh files are not supported)")
    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    check_movie_output(args.movie)
    if not math.isfinite(args.wavenumber) or args.wavenumber == 0:
        raise UsageError("--wavenumber must be non-zero: the classical particle needs a "
                         "speed v = ħk/m > 0")
    if args.ensemble == 1:
        raise UsageError("--ensemble must be 0 or at least 2")


def run(args: argparse.Namespace) -> int:
    from curvedspin.classical.surfaces import make_surface
    from curvedspin.progress import terminal_progress
    from curvedspin.quantum.discretisations.axisym import is_axisymmetric
    from curvedspin.quantum.semiclassical import compare

    if args.space is not None:
        return run_space(args)
    _check_args(args)
    if args.spin_distribution is not None:
        raise UsageError("--spin-distribution is for 3D spaces (--space s3)")
    fields = fields_from_args(args)
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    manifold = make_surface(args.surface, dict(args.param))
    method = args.method
    if method == "auto":
        method = "axisym" if is_axisymmetric(manifold) else "grid"
    elif method == "axisym" and not is_axisymmetric(manifold):
        raise UsageError(f"--method axisym needs a surface of revolution; {args.surface} is "
                         "not one: use grid or mesh")
    _check_work(args, manifold, fields)
    t0 = time.perf_counter()
    snapshots = 8 if args.movie is not None else 1
    # the grid/mesh packet is gaussian_packet's: an under-resolved one warns (one line)
    with one_line_warnings(args.quiet), terminal_progress("compare", args.quiet) as report:
        cmp = compare(manifold, args.spin, tuple(args.at), args.heading, args.wavenumber,
                      args.width, args.t_end, samples=args.samples, method=method,
                      propagator=args.propagator, resolution=args.resolution,
                      ensemble=args.ensemble, seed=args.seed, hbar=args.hbar, mass=args.mass,
                      spin_structure=args.spin_structure or "pp", snapshots=snapshots,
                      progress=report, fields=fields)
    elapsed = time.perf_counter() - t0
    if args.out is not None:
        save_npz(args.out, cmp.arrays())
    title = f"{args.surface}, s = {args.spin}, k = {args.wavenumber:g}, Δ = {args.width:g}"
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: plot_comparison(cmp, tmp, title))
    if args.movie is not None:
        atomic_write(args.movie, lambda tmp: movie_comparison(cmp, tmp, title))
    summary = cmp.summary()
    summary.update({"surface": args.surface, "params": dict(args.param),
                    "method": method, "total_s": round(elapsed, 6)})
    note_default_spin(args, spin_defaulted, summary["spin"])
    if args.json:
        print(json_text(summary))
    else:
        print(_table(summary))
    return 0


def _check_work(args: argparse.Namespace, manifold, fields) -> None:
    """Before the run: a varying field's flux (bounded as a uniform one's), and the work of
    the classical orbit with its ensemble (one batched system of --ensemble members, at the
    speed ħk/m) and of the ensemble's recorded paths (--samples positions each)."""
    from curvedspin.quantum.fields import check_field_flux
    from curvedspin.quantum.spin import parse_spin
    from curvedspin.quantum.work import check_trajectory_work, check_work, ensemble_operations

    check_field_flux(fields, manifold, hbar=args.hbar)
    speed = args.hbar * abs(args.wavenumber) / args.mass
    classical = {"charge": fields.charge if fields.magnetic else None, "flux": fields.flux,
                 "field": fields.field, "potential": fields.potential, "hbar": args.hbar}
    ops = check_trajectory_work(manifold, (speed, 0.0), float(parse_spin(args.spin)),
                                args.t_end, args.samples, "dop853", args.mass,
                                fields=classical, members=args.ensemble,
                                what=f"the classical orbit and its {args.ensemble:,} "
                                "ensemble members")
    check_work(ops + ensemble_operations(args.ensemble, args.samples),
               f"the classical ensemble ({args.ensemble:,} members x {args.samples:,} "
               "samples)", params=("ensemble", "samples"), advice="fewer members or samples")


def run_space(args: argparse.Namespace) -> int:
    """``compare --space s3``: checks first, then the run, then the outputs (bad input
    writes nothing)."""
    from curvedspin.progress import terminal_progress
    from curvedspin.quantum.compare3d import COMPARE_SPACES, compare_space
    from curvedspin.quantum.evolution import check_times

    if not fields_from_args(args).trivial:
        raise UsageError("compare --space takes no fields or orderings yet")
    if args.space not in COMPARE_SPACES:
        raise UsageError(f"compare --space supports {', '.join(COMPARE_SPACES)} (the round "
                         f"three-sphere), not {args.space!r}")
    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    if args.mesh is not None:
        raise UsageError("give one of --space or --mesh")
    if args.movie is not None:
        raise UsageError("--movie is for surfaces; on a 3D space use --out or --plot")
    if args.heading != 0.0 or args.wavenumber is not None:
        raise UsageError("on a 3D space the packet's motion is --wavevector K1 K2 K3, not "
                         "--heading/--wavenumber")
    if args.method not in ("auto",) or args.propagator != "chebyshev" \
            or args.resolution is not None or args.spin_structure is not None:
        raise UsageError("--method, --propagator, --resolution and --spin-structure are for "
                         "surfaces; on s3 the packet is propagated exactly (Peter–Weyl)")
    direction = space_packet_vectors(args)
    if not any(x != 0 for x in args.wavevector):
        raise UsageError("--wavevector must be non-zero: the classical top needs a speed")
    if args.ensemble == 1:
        raise UsageError("--ensemble must be 0 or at least 2")
    check_times(args.t_end, None, args.samples)
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    t0 = time.perf_counter()
    with one_line_warnings(args.quiet), terminal_progress("compare", args.quiet) as report:
        cmp = compare_space(args.space, dict(args.param), spin=args.spin, at=tuple(args.at),
                            wavenumber=tuple(args.wavevector), spin_direction=tuple(direction),
                            width=args.width, t_end=args.t_end, samples=args.samples,
                            ensemble=args.ensemble, seed=args.seed, hbar=args.hbar,
                            mass=args.mass, progress=report,
                            spin_distribution=args.spin_distribution or "twa")
    elapsed = time.perf_counter() - t0
    if args.out is not None:
        save_npz(args.out, cmp.arrays())
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: plot_space_comparison(cmp, tmp))
    summary = cmp.to_dict()
    summary.update({"surface": args.space, "total_s": round(elapsed, 6)})
    note_default_spin(args, spin_defaulted, summary["spin"])
    print(json_text(summary) if args.json else _table_space(summary))
    return 0


def _table_space(s: dict) -> str:
    ens = s["ensemble_size"]
    return "\n".join([
        f"{s['space']}, spin j = {s['spin']}, |k| = {math.hypot(*s['wavevector']):g}, "
        f"w = {s['width']:g}, {s['quantum_method']} ({s['dof']} functions), ensemble {ens}",
        f"classical period {_fmt(s['period_classical'])}",
        f"max over the first period: distance to the orbit "
        f"{s['max_distance_first_period']:.4g}"
        + (f", to the ensemble mean {s['max_distance_ensemble_first_period']:.4g}" if ens
           else ""),
        f"spin angle (rad) to the orbit's {s['max_spin_angle_first_period']:.4g}"
        + (f", to the ensemble's {s['max_spin_angle_ensemble_first_period']:.4g}" if ens
           else "")
        + ("" if s["first_period_covered"] else " (t-end is shorter than one period)"),
        f"total {s['total_s']:.2f} s"])


def plot_space_comparison(cmp, path: Path) -> None:
    """Distances and spin angles against time (quantum − orbit, quantum − ensemble)."""
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    ax1.plot(cmp.t, cmp.distance, "r-", label="quantum − classical orbit")
    ax2.plot(cmp.t, cmp.spin_angle, "r-", label="quantum − classical orbit")
    if cmp.ensemble_size:
        ax1.plot(cmp.t, cmp.distance_ensemble, "b-", label="quantum − ensemble mean")
        ax2.plot(cmp.t, cmp.spin_angle_ensemble, "b-", label="quantum − ensemble mean")
    ax1.set(xlabel="t", ylabel="chordal distance in R⁴", title="centroid")
    ax2.set(xlabel="t", ylabel="angle (rad)", title="spin direction (invariant frame)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)


def _fmt(x) -> str:
    return "—" if x is None else f"{x:.6g}"


def _table(s: dict) -> str:
    return "\n".join([
        f"{s['surface']}, spin s = {s['spin']}, k = {s['wavenumber']:g}, Δ = {s['width']:g}, "
        f"{s['quantum_method']} ({s['propagator']}), ensemble {s['ensemble_size']}",
        f"period: quantum {_fmt(s['period_quantum'])}   classical "
        f"{_fmt(s['period_classical'])}",
        f"max distance over the first period: to the orbit "
        f"{s['max_distance_first_period']:.4g}, to the ensemble mean "
        f"{s['max_distance_ensemble_first_period']:.4g}"
        + ("" if s["first_period_covered"] else " (t-end is shorter than one period)"),
        f"spread {s['spread_initial']:.4g} → {s['spread_final']:.4g}   Ehrenfest time "
        f"(distance > spread) {_fmt(s['ehrenfest_time'])}",
        f"total {s['total_s']:.2f} s"])


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_surface(ax, cmp, k: int) -> None:
    import numpy as np

    xyz = cmp.density_xyz
    dens = cmp.density[k]
    top = float(np.max(dens)) or 1.0
    # thin both clouds to a few thousand points: the sample grids crowd near poles
    sel = dens > 2e-2 * top
    rest = np.flatnonzero(~sel)
    rest = rest[::max(1, len(rest) // 3000)]
    hot = np.flatnonzero(sel)
    hot = hot[::max(1, len(hot) // 6000)]
    ax.scatter(xyz[rest, 0], xyz[rest, 1], xyz[rest, 2], s=0.3, c="0.85", alpha=0.3)
    ax.scatter(xyz[hot, 0], xyz[hot, 1], xyz[hot, 2], c=dens[hot], s=2, cmap="viridis",
               alpha=0.6)
    q, c, e = cmp.quantum_xyz, cmp.classical_xyz, cmp.ensemble_xyz
    ax.plot(c[:, 0], c[:, 1], c[:, 2], "k-", lw=1.2, label="classical orbit")
    ax.plot(e[:, 0], e[:, 1], e[:, 2], "b--", lw=1.0, label="ensemble mean")
    ax.plot(q[:, 0], q[:, 1], q[:, 2], "r-", lw=1.5, label="quantum centroid")
    ax.set_box_aspect(np.ptp(xyz, axis=0) + 1e-12)


def plot_comparison(cmp, path: Path, title: str = "") -> None:
    """The surface with |ψ|² at the last snapshot, the centroid, orbit and ensemble paths,
    and a panel of the distances and the spread against time."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    _draw_surface(ax, cmp, -1)
    ax.set_title(f"|ψ|² at t = {cmp.snapshot_t[-1]:.4g}", fontsize=9)
    ax.legend(loc="upper left", fontsize=7)
    bx = fig.add_subplot(1, 2, 2)
    bx.plot(cmp.t, cmp.distance, "r-", label="quantum − classical orbit")
    bx.plot(cmp.t, cmp.distance_ensemble, "b-", label="quantum − ensemble mean")
    bx.plot(cmp.t, cmp.spread, "k:", label="packet spread")
    if cmp.period_classical is not None and cmp.period_classical <= cmp.t[-1]:
        bx.axvline(cmp.period_classical, color="0.6", lw=0.8, label="classical period")
    if cmp.ehrenfest_time is not None:
        bx.axvline(cmp.ehrenfest_time, color="m", lw=0.8, ls="--", label="Ehrenfest time")
    bx.set_xlabel("t")
    bx.set_ylabel("distance in R³")
    bx.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)


def movie_comparison(cmp, path: Path, title: str = "") -> None:
    """|ψ|² snapshots with the paths up to each snapshot (GIF through pillow)."""
    from matplotlib import animation

    plt = _pyplot()
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")

    def frame(k: int) -> None:
        ax.clear()
        _draw_surface(ax, cmp, k)
        ax.set_title(f"{title}\nt = {cmp.snapshot_t[k]:.4g}", fontsize=8)

    anim = animation.FuncAnimation(fig, frame, frames=len(cmp.density))
    writer = animation.PillowWriter(fps=4) if path.suffix.lower() == ".gif" else \
        animation.FFMpegWriter(fps=4)
    anim.save(str(path), writer=writer)
    plt.close(fig)

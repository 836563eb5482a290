"""``curvedspin evolve``: a Gaussian wave packet evolved by iħMψ̇ = Hψ.

    curvedspin evolve [--surface NAME --param KEY=VALUE ...] --spin S --at U V --heading A
                      --wavenumber K --width W --t-end T [--dt DT] [--samples N]
                      [--method auto|grid|mesh] [--resolution N]
                      [--propagator auto|cn|chebyshev|krylov|exact] [--tolerance TOL]
                      [--snapshots K] [--hbar H] [--mass M] [--json] [--out FILE.npz]
                      [--save-states] [--plot FILE.png] [--movie FILE.gif|FILE.mp4] [--quiet]

The default propagator ``auto`` takes the cheapest at the target accuracy (--tolerance,
default 1e-8: the state's relative error in the mass norm at every sample) by the cost
model of :mod:`curvedspin.quantum.propagators` — Chebyshev, or the dense eigenbasis for long
runs on small bundles — and Crank–Nicolson when --dt is given; the JSON records the one used
(``propagator``), the one asked for (``propagator_requested``), its ``error_estimate`` and
its predicted ``work``. A run whose predicted work exceeds CURVEDSPIN_WORK_LIMIT (default
1e13 flops-equivalent) is refused before it starts. --save-states keeps ψ at every sample in
the npz (key ``states``).

With --mesh FILE (a triangle mesh: OBJ, OFF, PLY, STL) the centre is a point --at X Y Z in
R³, projected onto the mesh, and the heading is measured from the tangent projection of −ẑ
(e_θ on a sphere about the origin, so headings agree with --surface sphere).

A three-dimensional space (``curvedspin spaces``):

    curvedspin evolve --space NAME [--param KEY=VALUE ...] --spin J --at U1 U2 U3
                      --wavevector K1 K2 K3 [--spin-direction N1 N2 N3] --width W --t-end T
                      [--samples N] [--method auto|spectral|grid] [--resolution N]
                      [--propagator auto|bloch|cn|chebyshev|krylov] [--dt DT]
                      [--spin-structure ...] [--hbar H] [--mass M] [--json]
                      [--out FILE.npz] [--plot FILE.png] [--quiet]

evolves the spin-coherent Gaussian packet of :mod:`curvedspin.quantum.packets3d` with
:func:`curvedspin.quantum.evolution3d.evolve_space_packet` (k and n̂ in the orthonormal chart
frame at the centre; spectral on S³ and the Berger spheres, the 3D grid elsewhere).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from curvedspin.quantum.packet_evolution import (  # noqa: F401
    DEFAULT_PROPAGATOR,
    KRYLOV_TOL,
    PROPAGATORS,
)

from .common import (
    PLOT_FORMATS,
    UsageError,
    add_field_arguments,
    add_spin_structure_argument,
    add_surface_arguments,
    add_units_arguments,
    atomic_write,
    check_mesh_or_surface,
    check_movie_output,
    check_output,
    fields_from_args,
    json_text,
    note_default_spin,
    one_line_warnings,
    real_number,
    space_packet_vectors,
    take_default_spin,
)

DEFAULT_SPIN = "0"   # eigs's is 1: a defaulted spin is named on stderr
SPACE_ONLY_PROPAGATORS = ("bloch",)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evolve", help="evolve a Gaussian wave packet in time")
    add_surface_arguments(p)
    p.add_argument("--space", default=None, help="a 3D space (s3, berger, s2xs1, t3, "
                   "conformal, metric; then --at U1 U2 U3, --wavevector, --spin-direction) "
                   "or a surface; see `curvedspin spaces`")
    p.add_argument("--mesh", type=Path, help="a triangle mesh file instead of --surface "
                   "(then --at X Y Z)")
    p.add_argument("--spin", default=None, help="spin weight s (default 0)")
    p.add_argument("--at", nargs="+", type=real_number, default=None, metavar="U",
                   help="packet centre: U V in the surface's coordinates, X Y Z (a point "
                   "projected onto the mesh) with --mesh, U1 U2 U3 (chart coordinates) with "
                   "--space")
    p.add_argument("--heading", type=real_number, default=0.0,
                   help="direction of motion: radians from e_1 toward e_2 (default 0; "
                   "with --mesh from the tangent projection of −z)")
    p.add_argument("--wavenumber", type=real_number, default=0.0,
                   help="k: the packet's kinetic momentum is ħk (default 0)")
    p.add_argument("--wavevector", nargs="+", type=real_number, default=None,
                   metavar="K", help="3D space: K1 K2 K3, the wave vector in the orthonormal "
                   "chart frame at the centre (the packet moves along it at ħk/m)")
    p.add_argument("--spin-direction", nargs="+", type=real_number, default=None,
                   metavar="N", help="3D space: N1 N2 N3, the coherent spin state's axis in "
                   "that frame (normalised; default 0 0 1)")
    p.add_argument("--width", type=real_number, default=None,
                   help="Δ (geodesic distance): |ψ|² ∝ exp(−d²/(2Δ²))")
    p.add_argument("--packet", action="append", nargs="+", metavar="KEY=VALUE",
                   help="one packet of a coherent superposition (repeat the flag): "
                   "at=U1,U2 [heading=H wavenumber=K width=W amplitude=A phase=P]; "
                   "the other keys default to --heading, --wavenumber, --width")
    p.add_argument("--packet-file", type=Path, default=None,
                   help="the superposition's packets as JSON: a list of packet objects, or "
                   '{"reference": [U1, U2], "packets": [...]}')
    p.add_argument("--reference", nargs="+", type=real_number, default=None, metavar="U",
                   help="the superposition's phase reference point: each packet's phase is "
                   "that of a plane wave vanishing there (default: each at its own centre)")
    p.add_argument("--t-end", type=real_number, required=True, help="final time")
    p.add_argument("--dt", type=real_number, default=None,
                   help="Crank–Nicolson step (default: ⟨E⟩dt/ħ = 0.02, at most t-end/100)")
    p.add_argument("--samples", type=int, default=101,
                   help="N equally spaced output times from 0 to t-end inclusive (default 101)")
    p.add_argument("--snapshots", type=int, default=5,
                   help="density snapshots kept (equally spaced among the samples; default 5)")
    p.add_argument("--method", default="auto", choices=("auto", "grid", "mesh", "spectral"),
                   help="discretisation for cn/chebyshev (auto: grid where the chart allows); "
                   "3D space: spectral (exact: s3, berger) or grid, auto = spectral where "
                   "it exists")
    p.add_argument("--resolution", type=int, default=None, help="grid/mesh resolution (as "
                   "for eigs; default 64 for grid, 5 for icosphere meshes; 3D grid: cells "
                   "across the first coordinate, default 12)")
    p.add_argument("--propagator", default=None, choices=(*PROPAGATORS,
                                                          *SPACE_ONLY_PROPAGATORS),
                   help="auto (the default: the cheapest at --tolerance by a cost model, "
                   "cn when --dt is given), cn (Crank–Nicolson, accuracy set by --dt), "
                   "chebyshev (error 1e-12 per expansion), krylov (shift-invert Krylov space "
                   "of the packet, state converged to 1e-6), exact (surfaces of "
                   "revolution: azimuthal-block eigenbasis); 3D grid: auto (the default: "
                   "bloch where the grid is translation invariant, else cn), bloch (exact "
                   "in time, block by block), cn, chebyshev, krylov")
    p.add_argument("--tolerance", type=real_number, default=None,
                   help="the propagator's target accuracy: the state's relative error in "
                   "the mass norm at every sample (auto, chebyshev, krylov; default 1e-8 "
                   "for auto; from 1e-14 to below 1)")
    add_spin_structure_argument(p)
    add_units_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    p.add_argument("--out", type=Path, help="write t, centroid_xyz, norm, energy, snapshots "
                   "(.npz)")
    p.add_argument("--save-states", action="store_true",
                   help="with --out: keep ψ at every sample (npz key states, one row per "
                   "sample, the node order and normalisation of density and xyz)")
    p.add_argument("--plot", type=Path, help="density on the surface with the centroid path")
    p.add_argument("--movie", type=Path, help="animate |ψ|² (.gif, or .mp4 with ffmpeg)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--mesh-operator", default="intrinsic", choices=("intrinsic", "given"),
                   help="--mesh: intrinsic (intrinsic Delaunay, default) or given")
    add_field_arguments(p)
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    from curvedspin.quantum.evolution import check_times

    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    check_movie_output(args.movie)
    check_mesh_or_surface(args)
    _check_packet_flags(args)
    if args.mesh is not None:
        if not args.mesh.is_file():
            raise UsageError(f"--mesh {args.mesh}: no such file")
        if args.at is not None and len(args.at) != 3:
            raise UsageError(f"with --mesh, --at takes a point X Y Z in R³, got {len(args.at)} "
                             "numbers")
        if args.propagator == "exact":
            raise UsageError("--propagator exact needs a surface of revolution, not a mesh "
                             "file: use cn or chebyshev")
        if args.resolution is not None:
            raise UsageError("--resolution does not apply to a mesh file")
        if args.spin_structure not in (None, "pp"):
            raise UsageError("--spin-structure applies to catalogue surfaces; a mesh file "
                             "gets the spin structure of its dual spanning tree")
        if args.method == "grid":
            raise UsageError("a mesh file is evolved by the mesh method, not grid")
    elif args.at is not None and len(args.at) != 2:
        raise UsageError(f"--at takes the two surface coordinates U V, got {len(args.at)} "
                         "numbers")
    if args.width is not None and not (math.isfinite(args.width) and args.width > 0):
        raise UsageError(f"--width must be positive, got {args.width:g}")
    if args.snapshots < 0:
        raise UsageError(f"--snapshots must be ≥ 0, got {args.snapshots}")
    # refused now, not after the evolution has run (_plot and _movie check it again)
    if args.plot is not None and args.snapshots < 1:
        raise UsageError("--plot needs at least one density snapshot (--snapshots ≥ 1)")
    if args.movie is not None and args.snapshots < 2:
        raise UsageError("--movie needs at least two density snapshots (--snapshots ≥ 2)")
    if args.resolution is not None and args.resolution < 1:
        raise UsageError(f"--resolution must be positive, got {args.resolution}")
    check_times(args.t_end, args.dt, args.samples)
    _check_tolerance_flags(args)


def _check_packet_flags(args: argparse.Namespace) -> None:
    """One packet (--at, --width) or a superposition (--packet ... or --packet-file)."""
    many = bool(args.packet) or args.packet_file is not None
    if not many:
        missing = [f for f, v in (("--at", args.at), ("--width", args.width)) if v is None]
        if missing:
            raise UsageError(f"the following arguments are required: {', '.join(missing)} "
                             "(or --packet / --packet-file for a superposition)")
        if args.reference is not None:
            raise UsageError("--reference anchors a superposition: give --packet or "
                             "--packet-file")
    elif args.at is not None:
        raise UsageError("give --at for one packet or --packet/--packet-file for a "
                         "superposition, not both")
    if args.packet_file is not None and not args.packet_file.is_file():
        raise UsageError(f"--packet-file {args.packet_file}: no such file")


def _superposition(args: argparse.Namespace):
    """The PacketSuperposition of --packet/--packet-file (None for one packet)."""
    if not args.packet and args.packet_file is None:
        return None
    from curvedspin.quantum.superposition import superposition_from_options

    defaults = {"heading": args.heading, "wavenumber": args.wavenumber}
    if args.width is not None:
        defaults["width"] = args.width
    return superposition_from_options(args.packet, args.packet_file, defaults=defaults,
                                      reference=args.reference)


def _check_tolerance_flags(args: argparse.Namespace) -> None:
    """--tolerance: a usable number, and for a propagator that takes one; --save-states
    needs --out."""
    from curvedspin.classical.errors import InputError
    from curvedspin.quantum.propagators import check_tolerance

    if args.save_states and args.out is None:
        raise UsageError("--save-states keeps the states in the --out file: give --out")
    if args.tolerance is None:
        return
    try:
        check_tolerance(args.tolerance)
    except InputError:
        raise UsageError(f"--tolerance {args.tolerance:g}: must be from 1e-14 to below 1 "
                         "(the state's relative error in the mass norm)") from None
    if args.propagator in ("cn", "exact"):
        raise UsageError(f"--tolerance is not used by --propagator {args.propagator} "
                         + ("(its accuracy follows --dt)" if args.propagator == "cn" else
                            "(exact to rounding)"))
    if args.dt is not None:
        raise UsageError("give --tolerance or --dt, not both: --dt is the Crank–Nicolson "
                         "step")


def run(args: argparse.Namespace) -> int:
    from curvedspin.progress import terminal_progress
    from curvedspin.quantum.packet_evolution import evolve_packet

    if args.space is not None:
        from curvedspin.classical.surfaces import SURFACES

        if args.surface != "sphere" or args.mesh is not None:
            raise UsageError("give one of --space, --surface or --mesh")
        if args.space not in SURFACES:
            return run_space(args)
        args.surface = args.space
    for flag, value in (("--wavevector", args.wavevector),
                        ("--spin-direction", args.spin_direction)):
        if value is not None:
            raise UsageError(f"{flag} is for 3D spaces (--space); on a surface give "
                             "--heading and --wavenumber")
    if args.method == "spectral":
        raise UsageError("--method spectral is for 3D spaces (--space); a surface's exact "
                         "propagator is --propagator exact")
    if args.propagator in SPACE_ONLY_PROPAGATORS:
        raise UsageError(f"--propagator {args.propagator} is for 3D spaces (--space)")
    if args.propagator is None:
        args.propagator = DEFAULT_PROPAGATOR
    _check_args(args)
    packets = _superposition(args)
    fields = fields_from_args(args)
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    # printed as they come (an under-resolved packet is reported before the evolution runs)
    with one_line_warnings(args.quiet), terminal_progress("evolve", args.quiet) as report:
        result = evolve_packet(args.surface, params=dict(args.param), mesh=args.mesh,
                               spin=args.spin, at=None if packets else tuple(args.at),
                               heading=args.heading, wavenumber=args.wavenumber,
                               width=None if packets else args.width, packets=packets,
                               t_end=args.t_end, dt=args.dt, samples=args.samples,
                               snapshots=args.snapshots, method=args.method,
                               resolution=args.resolution, propagator=args.propagator,
                               spin_structure=args.spin_structure, hbar=args.hbar,
                               mass=args.mass, progress=report, fields=fields,
                               mesh_operator=args.mesh_operator, tolerance=args.tolerance,
                               save_states=args.save_states)
    data = result.arrays()
    if args.out is not None:
        result.save(args.out)
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: _plot(data, tmp, result.title))
    if args.movie is not None:
        atomic_write(args.movie, lambda tmp: _movie(data, tmp, result.title))
    note_default_spin(args, spin_defaulted, result.spin)
    summary = result.to_dict()
    if args.json:
        print(json_text(summary))
    else:
        print(_table(summary))
    return 0


def run_space(args: argparse.Namespace) -> int:
    """``evolve --space NAME`` for a three-dimensional space (checks first, then the run,
    then the outputs: bad input writes nothing)."""
    from curvedspin.progress import terminal_progress
    from curvedspin.quantum.evolution import check_times
    from curvedspin.quantum.evolution3d import evolve_space_packet

    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    if args.method == "mesh":
        raise UsageError("--method mesh is for surfaces; a 3D space takes spectral or grid")
    if args.propagator == "exact":
        raise UsageError("--propagator exact is for surfaces of revolution; on a 3D space "
                         "use --method spectral (exact), or --propagator bloch on the grid")
    if args.movie is not None:
        raise UsageError("--movie is for surfaces; on a 3D space use --out or --plot")
    for flag, value in (("--tolerance", args.tolerance), ("--save-states", args.save_states)):
        if value not in (None, False):
            raise UsageError(f"{flag} is for surfaces; not yet for a 3D space (--space)")
    if args.heading != 0.0 or args.wavenumber != 0.0:
        raise UsageError("on a 3D space the packet's motion is --wavevector K1 K2 K3, not "
                         "--heading/--wavenumber")
    if args.packet or args.packet_file is not None or args.reference is not None:
        raise UsageError("--packet, --packet-file and --reference are for surfaces; on a 3D "
                         "space give one packet (--at, --wavevector, --width)")
    for flag, value in (("--at", args.at), ("--width", args.width)):
        if value is None:
            raise UsageError(f"the following arguments are required: {flag}")
    direction = space_packet_vectors(args)
    if not (math.isfinite(args.width) and args.width > 0):
        raise UsageError(f"--width must be positive, got {args.width:g}")
    if args.resolution is not None and args.resolution < 3:
        raise UsageError(f"--resolution must be an integer ≥ 3, got {args.resolution}")
    check_times(args.t_end, args.dt, args.samples)
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    with one_line_warnings(args.quiet), terminal_progress("evolve", args.quiet) as report:
        result = evolve_space_packet(
            args.space, dict(args.param), spin=args.spin, at=tuple(args.at),
            wavenumber=tuple(args.wavevector), spin_direction=tuple(direction),
            width=args.width, t_end=args.t_end, samples=args.samples, method=args.method,
            resolution=args.resolution, propagator=args.propagator or "auto", dt=args.dt,
            fields=fields_from_args(args),
            spin_structure=args.spin_structure, hbar=args.hbar, mass=args.mass,
            progress=report)
    if args.out is not None:
        result.save(args.out)
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: _plot_space(result, tmp))
    note_default_spin(args, spin_defaulted, result.spin)
    summary = result.to_dict()
    print(json_text(summary) if args.json else _table_space(summary))
    return 0


def _table_space(s: dict) -> str:
    vec = ", ".join
    extra = (f"Peter–Weyl blocks a ≤ {s['a_max']} ({s['basis_size']} functions), captured "
             f"norm {s['captured_norm']:.10f}" if s["method"] == "spectral" else
             "grid {} cells".format("x".join(map(str, s["shape"]))))
    return "\n".join([
        f"{s['space']}, spin j = {s['spin']}, {s['method']} ({s['dof']} unknowns), "
        f"propagator {s['propagator']}" + (f", dt = {s['dt']:.3g}" if s["dt"] else ""), extra,
        f"t = 0 … {s['t_end']:g} ({s['samples']} samples)   ⟨H⟩ = {s['energy']:.8g}",
        f"norm drift {s['norm_drift']:.2e}   energy drift (relative) {s['energy_drift']:.2e}",
        f"final centroid ({vec(f'{x:.6f}' for x in s['final_centroid'])})",
        f"⟨S⟩ ({s['spin_frame']} frame): start ({vec(f'{x:.6f}' for x in s['initial_spin'])})"
        f", end ({vec(f'{x:.6f}' for x in s['final_spin'])})",
        f"setup {s['timings']['setup_s']:.2f} s   evolve {s['timings']['evolve_s']:.2f} s"])


def _plot_space(result, path: Path) -> None:
    """The centroid's components and ⟨S⟩ against time."""
    plt = _pyplot()
    d = result.arrays()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for k in range(d["centroid"].shape[1]):
        ax1.plot(d["t"], d["centroid"][:, k], label=f"x{k + 1}")
    for k in range(3):
        ax2.plot(d["t"], d["spin_expectation"][:, k], label=f"S{k + 1}")
    ax1.set(xlabel="t", title=f"{result.space}: centroid")
    ax2.set(xlabel="t", title=f"⟨S⟩ ({result.info['spin_frame']} frame), j = {result.spin}")
    ax1.legend()
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)


def _table(s: dict) -> str:
    c = ", ".join(f"{x:.6f}" for x in s["final_centroid"])
    return "\n".join([
        f"{s['surface']}, spin s = {s['spin']}, {s['method']} ({s['dof']} unknowns), "
        f"propagator {s['propagator']}" + (f", dt = {s['dt']:.3g}" if s["dt"] else ""),
        f"t = 0 … {s['t_end']:g} ({s['samples']} samples)   ⟨H⟩ = {s['energy']:.8g}",
        f"norm drift {s['norm_drift']:.2e}   energy drift (relative) {s['energy_drift']:.2e}"
        + (f"   error estimate {s['error_estimate']:.1e}"
           if s.get("error_estimate") is not None else ""),
        f"final centroid ({c})",
        f"setup {s['timings']['setup_s']:.2f} s   evolve {s['timings']['evolve_s']:.2f} s"])


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw(ax, data, k):
    import numpy as np

    xyz = data["xyz"]
    dens = data["density"][k]
    top = np.max(dens) or 1.0
    sel = dens > 1e-4 * top
    ax.scatter(xyz[~sel, 0], xyz[~sel, 1], xyz[~sel, 2], s=0.3, c="0.85", alpha=0.3)
    ax.scatter(xyz[sel, 0], xyz[sel, 1], xyz[sel, 2], c=dens[sel], s=4, cmap="viridis")
    c = data["centroid_xyz"]
    ax.plot(c[:, 0], c[:, 1], c[:, 2], "r-", lw=1.5)
    ax.set_box_aspect(np.ptp(xyz, axis=0) + 1e-12)


def _plot(data, path: Path, title: str) -> None:
    plt = _pyplot()
    if len(data["density"]) == 0:
        raise UsageError("--plot needs at least one density snapshot (--snapshots ≥ 1)")
    fig = plt.figure(figsize=(6, 5.5))
    ax = fig.add_subplot(projection="3d")
    _draw(ax, data, -1)
    ax.set_title(f"{title}: |ψ|² at t = {data['snapshot_t'][-1]:.4g}, centroid path (red)")
    fmt = path.suffix.lstrip(".") or "png"
    fig.savefig(path, format=fmt, dpi=110)
    plt.close(fig)


def _movie(data, path: Path, title: str) -> None:
    from matplotlib import animation

    plt = _pyplot()
    if len(data["density"]) < 2:
        raise UsageError("--movie needs at least two density snapshots (--snapshots ≥ 2)")
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="3d")

    def frame(k):
        ax.clear()
        _draw(ax, data, k)
        ax.set_title(f"{title}, t = {data['snapshot_t'][k]:.4g}")

    anim = animation.FuncAnimation(fig, frame, frames=len(data["density"]))
    suffix = path.suffix.lower()
    writer = animation.PillowWriter(fps=5) if suffix == ".gif" else \
        animation.FFMpegWriter(fps=5)
    anim.save(str(path), writer=writer)
    plt.close(fig)

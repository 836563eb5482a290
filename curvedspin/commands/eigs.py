"""``curvedspin eigs`` (the default command): the k lowest levels of Hψ = E Mψ.

    curvedspin [eigs] [--surface sphere | --space s3] [--param radius=1] [--spin S]
               [--method auto|axisym|grid|mesh|spectral] [--resolution N] [--k K]
               [--hbar H] [--mass M] [--json] [--out FILE.npz] [--plot FILE.png] [--quiet]

``--space`` names a surface or a three-dimensional space (``curvedspin spaces``); a 3D space
is solved by :func:`curvedspin.quantum.solve3d.solve_space` (spin j ≥ 0, methods spectral
and grid), with the same --json keys plus ``dimension`` (and ``space``).

Start-up: this module imports only argparse/json and the shared command helpers; the library
(numpy, scipy; sympy only where a symbolic Manifold is built, matplotlib only for --plot) is
imported inside ``run``, so ``--method axisym`` on a catalogue sphere, spheroid or torus runs
without sympy or matplotlib (tests/unit/test_axisym_fast.py checks it).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import (
    PLOT_FORMATS,
    UsageError,
    add_field_arguments,
    add_spin_structure_argument,
    add_surface_arguments,
    add_units_arguments,
    atomic_write,
    check_mesh_or_surface,
    check_output,
    fields_from_args,
    format_params,
    json_text,
    note_default_spin,
    one_line_warnings,
    progress,
    take_default_spin,
)

DEFAULT_SPIN = "1"   # evolve's and compare's is 0: a defaulted spin is named on stderr


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("eigs", help="the k lowest levels (the default command)")
    add_surface_arguments(p)
    p.add_argument("--space", default=None, help="a 3D space (s3, berger, s2xs1, t3, "
                   "conformal, metric) or a surface; see `curvedspin spaces`")
    p.add_argument("--mesh", type=Path, help="a triangle mesh file (OBJ, OFF, PLY, STL) "
                   "instead of --surface; boundary vertices are Dirichlet (psi = 0)")
    p.add_argument("--spin", default=None, help="spin weight s: integer or half-integer "
                   "(1, -2, 1/2, 0.5); default 1")
    p.add_argument("--method", default="auto",
                   choices=("auto", "grid", "mesh", "axisym", "spectral"),
                   help="discretisation: auto = axisym on surfaces of revolution, else mesh; "
                   "3D spaces: spectral (exact: s3, berger, s2xs1, t3) or grid, auto = "
                   "spectral where it exists")
    p.add_argument("--resolution", type=int, default=None,
                   help="grid: cells across the first coordinate (default 128); mesh: "
                   "icosphere level on sphere/spheroid (default 6), else cells across the "
                   "first coordinate (default 96); axisym: basis functions per azimuthal "
                   "block (default automatic); 3D grid: cells across the first "
                   "coordinate (default 48)")
    add_spin_structure_argument(p)
    p.add_argument("--k", type=int, default=20, help="number of eigenpairs (default 20)")
    add_units_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", type=Path, help="write eigenvalues, eigenvectors, xyz (.npz)")
    p.add_argument("--plot", type=Path, help="write a figure (.png, .pdf, .svg)")
    p.add_argument("--quiet", action="store_true", help="no progress output (and no memory "
                   "estimate line)")
    p.add_argument("--solver", default="auto",
                   choices=("auto", "lanczos", "arpack", "dense", "slepc"),
                   help="sparse eigen-solver of grid and mesh: auto = dense up to 1500 "
                   "unknowns, else lanczos (block Lanczos, nested-dissection LU); arpack = "
                   "scipy eigsh; slepc = PETSc/SLEPc (see README)")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="threads of the block Lanczos solver (default: CURVEDSPIN_THREADS, "
                   "else OMP_NUM_THREADS or OPENBLAS_NUM_THREADS if set, else every core)")
    p.add_argument("--extrapolate", type=int, nargs="?", const=3, default=None,
                   metavar="RUNGS", help="Richardson-extrapolate the multiplets over RUNGS "
                   "resolutions ending at --resolution, each halving h (default 3)")
    p.add_argument("--mesh-operator", default="intrinsic", choices=("intrinsic", "given"),
                   help="--mesh: intrinsic (the intrinsic Delaunay triangulation of the same "
                   "vertices: non-negative cotan weights, default) or given (the file's own "
                   "triangles)")
    add_field_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:

    from curvedspin.quantum.solve import solve_spectrum

    check_output(args.out, (".npz",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    if args.space is not None:
        from curvedspin.classical.surfaces import SURFACES

        if args.surface != "sphere" or args.mesh is not None:
            raise UsageError("give only one of --space, --surface or --mesh")
        if args.space not in SURFACES:
            return run_space(args)
        args.surface = args.space
    check_mesh_or_surface(args)
    if args.method == "spectral":
        raise UsageError("--method spectral is for 3D spaces (--space); a surface's exact "
                         "spectral method is axisym")
    if args.spin_structure is not None and len(args.spin_structure) != 2:
        raise UsageError(f"--spin-structure {args.spin_structure}: a surface takes two "
                         "letters (pp, pa, ap, aa)")
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    label = args.mesh.name if args.mesh is not None else args.surface
    fields = fields_from_args(args)
    if args.extrapolate is not None:
        if not fields.trivial:
            raise UsageError("--extrapolate does not take fields or orderings yet")
        from .extrapolate import run_extrapolation

        return run_extrapolation(args, spin_defaulted)
    with one_line_warnings(args.quiet), progress(1, args.quiet, f"{label}: eigenpairs") as bar:
        res = solve_spectrum(args.surface, params=dict(args.param), spin=args.spin,
                             method=args.method, resolution=args.resolution, k=args.k,
                             hbar=args.hbar, mass=args.mass,
                             spin_structure=args.spin_structure, mesh=args.mesh,
                             solver=args.solver, threads=args.threads,
                             memory_report=None if args.quiet else _report, fields=fields,
                             mesh_operator=args.mesh_operator)
        bar.update()
    from curvedspin.plotting import plot_spectrum

    return _report_result(args, res, spin_defaulted, plot_spectrum)


def run_space(args: argparse.Namespace) -> int:
    """``eigs --space NAME`` for a three-dimensional space."""
    from curvedspin.quantum.solve3d import solve_space

    if args.method in ("mesh", "axisym"):
        raise UsageError(f"--method {args.method} is for surfaces; a 3D space takes "
                         "spectral or grid")
    if args.extrapolate is not None:
        from .extrapolate import run_extrapolation

        if not fields_from_args(args).trivial:
            raise UsageError("--extrapolate does not take fields or orderings yet")
        args.surface = args.space
        return run_extrapolation(args, take_default_spin(args, DEFAULT_SPIN))
    spin_defaulted = take_default_spin(args, DEFAULT_SPIN)
    with progress(1, args.quiet, f"{args.space}: eigenpairs") as bar:
        res = solve_space(args.space, params=dict(args.param), spin=args.spin,
                          method=args.method, resolution=args.resolution, k=args.k,
                          hbar=args.hbar, mass=args.mass, spin_structure=args.spin_structure,
                          solver=args.solver, threads=args.threads,
                          memory_report=None if args.quiet else _report,
                          fields=fields_from_args(args))
        bar.update()
    if args.out is not None:
        _check_output_size(res, args.quiet)
    from curvedspin.plotting import plot_space_spectrum

    return _report_result(args, res, spin_defaulted, plot_space_spectrum)


def _report_result(args: argparse.Namespace, res, spin_defaulted: bool, plot) -> int:
    """The outputs of a solved spectrum: --out, --plot (drawn by ``plot``), the note of a
    defaulted spin, then the --json object or the table."""
    if args.out is not None:
        res.save(args.out)
    if args.plot is not None:
        atomic_write(args.plot, lambda tmp: plot(res, tmp))
    note_default_spin(args, spin_defaulted, res.spin)
    print(json_text(summary(res)) if args.json else format_table(res))
    return 0


def _check_output_size(res, quiet: bool) -> None:
    """The eigenvectors of a Bloch-reduced grid are expanded onto the whole grid for --out:
    refuse, with the numbers, an array that would not fit in memory; name a large one."""
    from curvedspin.classical.errors import MemoryLimitError
    from curvedspin.quantum.memory import available_memory

    rows, cols = res.eigenvectors.shape
    need = 16 * rows * cols
    limit = int(0.5 * available_memory())
    if need > limit:
        raise MemoryLimitError(f"--out would hold {rows:,} x {cols} complex eigenvector "
                               f"entries ({need / 2**30:.1f} GiB), more than the "
                               f"{limit / 2**30:.1f} GiB that fit: lower --resolution or --k",
                               params=("resolution", "k"))
    if not quiet and need > 2**30:
        _report(f"--out: {need / 2**30:.1f} GiB of eigenvectors")


def _report(line: str) -> None:
    import sys

    print(f"curvedspin: {line}", file=sys.stderr, flush=True)


def summary(res) -> dict:
    """The --json object: :meth:`SpectrumResult.to_dict` (its keys are a contract)."""
    return res.to_dict()


def format_table(res) -> str:
    """The human-readable report: one row per eigenvalue, then unknowns and timings."""
    pars = format_params(res.params)
    if res.info.get("dimension", 2) == 3:
        shape = res.info.get("shape")
        lines = [f"{res.surface} ({pars}), spin j = {res.spin} ({2 * res.spin + 1} "
                 f"components), method {res.method}"
                 + ("" if shape is None else f", resolution {res.resolution} "
                    f"({shape[0]}x{shape[1]}x{shape[2]} cells)")]
    else:
        lines = [f"{res.surface} ({pars}), spin s = {res.spin}, method {res.method}, "
                 f"resolution {res.resolution}"]
    if "euler_characteristic" in res.info:
        lines.append(f"Euler characteristic {res.info['euler_characteristic']}, total "
                     f"holonomy {res.info['total_holonomy'] / (2 * 3.141592653589793):.10f}·2π"
                     + ("" if res.info["closed"] else "  (boundary: Dirichlet)"))
    # the top multiplet may continue past the k-th eigenvalue: marked "+" unless the exact
    # degeneracy shows it is complete
    mult = {}
    for m in res.multiplets:
        text = str(m.multiplicity)
        if m.start + m.multiplicity == len(res.eigenvalues):
            complete = res.exact_l is not None and 2 * res.exact_l[m.start] + 1 == m.multiplicity
            text += "" if complete else "+"
        for i in range(m.start, m.start + m.multiplicity):
            mult[i] = text
    if res.exact is not None:
        lines.append(f"{'n':>4} {'E':>14} {'exact E':>14} {'rel. error':>11} {'l':>5} "
                     f"{'mult':>5}")
        rel = res.relative_error
        for i, E in enumerate(res.eigenvalues):
            if res.exact_l is None:     # exact levels without an angular number
                l_text = "-"
            else:
                l = res.exact_l[i]
                l_text = f"{int(l)}" if float(l).is_integer() else f"{int(2 * l)}/2"
            lines.append(f"{i:>4} {E:>14.8f} {res.exact[i]:>14.8f} {rel[i]:>11.2e} "
                         f"{l_text:>5} {mult[i]:>5}")
    else:
        lines.append(f"{'n':>4} {'E':>14} {'mult':>5}")
        for i, E in enumerate(res.eigenvalues):
            lines.append(f"{i:>4} {E:>14.8f} {mult[i]:>5}")
    t = res.timings
    lines.append(f"unknowns: {res.dof}   assemble: {t['assemble_s']:.2f} s   "
                 f"solve: {t['solve_s']:.2f} s")
    return "\n".join(lines)

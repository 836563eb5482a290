"""``curvedspin eigs --extrapolate [RUNGS]``: Richardson-extrapolated multiplets.

The ladder ends at ``--resolution`` (default: the method's) and halves h on each coarser rung:
icosphere levels N−RUNGS+1 … N on the sphere and spheroids, N/2^(RUNGS−1) … N cells
otherwise (see :mod:`curvedspin.quantum.extrapolate`). ``--json`` prints the finest rung's usual
object with an ``extrapolation`` object added: ``levels, dof, multiplicities, energies,
error_estimate, raw, raw_error_estimate, observed_order, exact, l, relative_error,
raw_relative_error``.
"""

from __future__ import annotations

import argparse

import numpy as np

from .common import (
    UsageError,
    atomic_write,
    json_text,
    note_default_spin,
    progress,
    save_npz,
)


def run_extrapolation(args: argparse.Namespace, spin_defaulted: bool = False) -> int:
    """The --extrapolate branch of ``curvedspin eigs`` (outputs checked, and a defaulted
    --spin filled in, by the caller; ``spin_defaulted`` asks for the note of it)."""
    from curvedspin.classical.surfaces import make_surface
    from curvedspin.quantum.discretisations import default_resolution
    from curvedspin.quantum.extrapolate import ladder, richardson_spectrum

    if args.mesh is not None:
        raise UsageError("--extrapolate needs a catalogue surface (a refinement ladder), "
                         "not a mesh file")
    from curvedspin.classical.spaces import SPACES as _SPACES

    default_method = "grid" if args.surface in _SPACES else "mesh"
    method = default_method if args.method == "auto" else args.method
    if method not in ("mesh", "grid"):
        raise UsageError(f"--extrapolate needs --method mesh or grid, not {method}")
    if args.extrapolate < 2:
        raise UsageError(f"--extrapolate needs at least 2 rungs, got {args.extrapolate}")
    from curvedspin.classical.spaces import SPACES

    if args.surface in SPACES:          # a 3D space: its grid, h ∝ 1/resolution
        from curvedspin.quantum.solve3d import default_resolution_3d

        if method != "grid":
            raise UsageError("--extrapolate on a 3D space needs --method grid")
        finest = (default_resolution_3d(args.surface, dict(args.param))
                  if args.resolution is None else args.resolution)
        levels = ladder("grid", finest, args.extrapolate, icosphere=False)
    else:
        manifold = make_surface(args.surface, dict(args.param))
        finest = (default_resolution(manifold, method) if args.resolution is None
                  else args.resolution)
        levels = ladder(method, finest, args.extrapolate,
                        icosphere=manifold.name in ("sphere", "spheroid"))
    with progress(len(levels), args.quiet, f"{args.surface}: ladder {list(levels)}") as bar:
        res = richardson_spectrum(args.surface, params=dict(args.param), spin=args.spin,
                                  method=method, levels=levels, k=args.k, hbar=args.hbar,
                                  mass=args.mass, spin_structure=args.spin_structure,
                                  on_level=lambda i: bar.update())
    top = res.finest
    if args.out is not None:
        # the finest rung's own arrays (eigs --out's keys), then the extrapolation's
        payload = {**top.arrays(),
                   "extrapolated_energies": res.energies, "error_estimate": res.error_estimate,
                   "multiplicities": res.multiplicity, "levels": np.array(res.levels),
                   "raw": res.raw}
        save_npz(args.out, payload)
    if args.plot is not None:
        from curvedspin.plotting import plot_spectrum

        atomic_write(args.plot, lambda tmp: plot_spectrum(top, tmp))
    note_default_spin(args, spin_defaulted, top.spin)
    if args.json:
        print(json_text({**top.to_dict(), "extrapolation": res.summary()}))
    else:
        print(format_extrapolation(res))
    return 0


def format_extrapolation(res) -> str:
    """One row per multiplet: extrapolated energy, its estimated and (sphere) true error."""
    from curvedspin.classical.spaces import SPACES

    label = "j" if res.surface in SPACES else "s"
    lines = [f"{res.surface}, spin {label} = {res.spin}, method {res.method}: Richardson over "
             f"resolutions {list(res.levels)} ({', '.join(f'{d:,}' for d in res.dof)} "
             "unknowns)"]
    head = (f"{'mult':>4} {'E (extrapolated)':>18} {'est. error':>10} {'finest raw':>14} "
            f"{'order':>6}")
    if res.exact is not None:
        head = f"{'l':>5} " + head + f" {'exact E':>14} {'rel. error':>10} {'raw rel.':>9}"
    lines.append(head)
    rel, raw = res.relative_error, res.raw_relative_error
    for j, E in enumerate(res.energies):
        row = (f"{res.multiplicity[j]:>4} {E:>18.12f} {res.error_estimate[j]:>10.2e} "
               f"{res.raw[-1, j]:>14.8f} {res.observed_order[j]:>6.2f}")
        if res.exact is not None:
            l = None if res.l is None else res.l[j]
            l_text = ("-" if l is None else f"{int(l)}" if float(l).is_integer()
                      else f"{int(2 * l)}/2")
            row = (f"{l_text:>5} " + row + f" {res.exact[j]:>14.8f} {rel[j]:>10.2e} "
                   f"{raw[-1, j]:>9.2e}")
        lines.append(row)
    lines.append(f"total: {res.timings['total_s']:.2f} s")
    return "\n".join(lines)

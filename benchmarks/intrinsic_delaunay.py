"""Intrinsic Delaunay operators on a poor mesh: curvedspin against potpourri3d (issue 23).

    python benchmarks/intrinsic_delaunay.py --peer-python /path/to/bench/bin/python
    python benchmarks/intrinsic_delaunay.py            # curvedspin only (no peer)

The mesh is the issue's jittered icosphere: level 5 (10,242 vertices), every vertex moved
along the sphere by a Gaussian tangent vector of standard deviation 0.18 of the mean edge
length per component (seed 1: 5 folded and 4,463 obtuse triangles), projected back onto the
unit sphere and written to an OBJ file with every digit. s = 1, 50 eigenpairs: curvedspin's
D*D (twice Ĥ at ħ = m = 1) on the intrinsic Delaunay triangulation and on the mesh as given,
and potpourri3d's ``MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=True / False)
.get_connection_laplacian()`` with ``vertex_areas`` as the mass, as benchmarks/peers.py runs
it. Exact levels l(l+1) − 1, (2l+1)-fold. Recorded per operator: the largest relative error of
any eigenvalue (the issue's 8.2% as given, 0.44% for potpourri3d), the relative error of each
complete level's mean, and the lowest eigenvalue.

The peer runs in a child process of ``--peer-python`` (an interpreter with numpy, scipy and
potpourri3d 1.4, the benchmark environment of benchmarks/README.md), so this file needs only
curvedspin's own environment. Output: JSON on stdout and in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PEER = r"""
import json, sys, time
import numpy as np, scipy.sparse as sps, scipy.sparse.linalg as spla
import potpourri3d as pp3d
path, k, intrinsic = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "1"
V, F = pp3d.read_mesh(path)
t0 = time.perf_counter()
L = pp3d.MeshVectorHeatSolver(V, F, use_intrinsic_delaunay=intrinsic).get_connection_laplacian()
M = sps.diags(pp3d.vertex_areas(V, F)).tocsc()
t1 = time.perf_counter()
rng = np.random.default_rng(0)
v0 = rng.standard_normal(L.shape[0]) + 1j * rng.standard_normal(L.shape[0])
w = spla.eigsh(L, k, M=M, sigma=-0.01, v0=v0, return_eigenvectors=False)
print(json.dumps({"operator_s": t1 - t0, "eigs_s": time.perf_counter() - t1,
                  "eigenvalues": sorted(float(x) for x in np.real(w))}))
"""


def errors(eigenvalues: list[float]) -> dict:
    """Max relative eigenvalue error, per-level mean errors and the minimum, s = 1 on the
    unit sphere (levels l(l+1) − 1, l ≥ 1, each 2l + 1 times)."""
    E = sorted(eigenvalues)
    exact, levels, i, l = [], {}, 0, 1
    while len(exact) < len(E):
        exact += [l * (l + 1) - 1] * (2 * l + 1)
        if i + 2 * l + 1 <= len(E):
            block = E[i:i + 2 * l + 1]
            levels[l] = abs(sum(block) / len(block) - (l * (l + 1) - 1)) / (l * (l + 1) - 1)
        i += 2 * l + 1
        l += 1
    return {"max_rel_error": max(abs(a - b) / b for a, b in zip(E, exact, strict=False)),
            "level_rel_errors": levels, "min_eigenvalue": E[0]}


def curvedspin_run(mesh, k: int, intrinsic: bool) -> dict:
    from curvedspin.quantum.bundle import assemble
    from curvedspin.quantum.discretisations.mesh import mesh_bundle
    from curvedspin.quantum.spectrum import lowest_eigenpairs

    t0 = time.perf_counter()
    b = mesh_bundle(mesh, intrinsic=intrinsic)
    H, M = assemble(b, 1)
    t1 = time.perf_counter()
    w = lowest_eigenpairs(2 * H, M, k, solver="arpack")[0]
    out = {"operator_s": t1 - t0, "eigs_s": time.perf_counter() - t1,
           "report": b.info["mesh_report"].to_dict()}
    return out | errors([float(x) for x in w])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-python", help="interpreter with potpourri3d (else no peer)")
    ap.add_argument("--k", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parent / "results" / "intrinsic_delaunay.json")
    args = ap.parse_args(argv)
    from curvedspin.quantum.discretisations.mesh import jittered_icosphere
    from curvedspin.quantum.discretisations.meshfiles import write_mesh

    mesh = jittered_icosphere(seed=args.seed)
    rows = {"curvedspin intrinsic": curvedspin_run(mesh, args.k, True),
            "curvedspin as given": curvedspin_run(mesh, args.k, False)}
    if args.peer_python:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "jittered.obj"
            write_mesh(path, mesh)
            for name, flag in (("potpourri3d intrinsic", "1"), ("potpourri3d as given", "0")):
                res = subprocess.run([args.peer_python, "-c", PEER, str(path), str(args.k), flag],
                                     capture_output=True, text=True, check=True)
                d = json.loads(res.stdout.strip().splitlines()[-1])
                rows[name] = {k: d[k] for k in ("operator_s", "eigs_s")} | errors(d["eigenvalues"])
    if "potpourri3d intrinsic" in rows:
        rows["ratio intrinsic max error (curvedspin / potpourri3d)"] = (
            rows["curvedspin intrinsic"]["max_rel_error"]
            / rows["potpourri3d intrinsic"]["max_rel_error"])
    text = json.dumps(rows, indent=1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

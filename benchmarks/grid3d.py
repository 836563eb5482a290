"""The three-dimensional grid method: Bloch-reduced Richardson ladders, the general sparse
route and its memory estimate, and a space without symmetry (issue 20's acceptance).

    python benchmarks/grid3d.py             # the full run, ~30 minutes (see benchmarks/README.md)
    python benchmarks/grid3d.py --quick     # small sizes, one repetition, ~3 minutes
    python benchmarks/grid3d.py --amg-python /tmp/bench-grid3d-venv/bin/python

Three parts, every configuration in a fresh subprocess (its peak RSS from os.wait4, a
timeout and a 16 GiB RSS watchdog):

1. **Berger target**: ``richardson_spectrum("berger", params={"eps": 0.5}, spin=1,
   method="grid", levels=L, k=K)`` for the ladders (16, 32, 64) and (32, 64, 128), k = 30
   (the brief) and k = 37 (every multiplet of the 30 lowest eigenvalues complete: the 29th
   and 30th belong to an 8-fold level), with one BLAS thread and with the library default.
   Wall time, peak RSS, the extrapolated multiplets' largest relative error against the
   exact (Peter–Weyl) levels, the finest rung's raw error, blocks solved.
2. **The same operator as one sparse problem**: ``grid3d_bundle`` + ``assemble(bundle, 1,
   mass=0.5)`` (H = L) at N = 6 … 16, solved by ``lowest_eigenpairs(H, M, 30)`` with
   ``solver="lanczos"`` (METIS nested dissection, ``coords``), ``solver="arpack"`` (COLAMD),
   and scipy's lobpcg with a pyamg smoothed-aggregation preconditioner (if pyamg is in this
   Python or ``--amg-python``); each checked against the Bloch-reduced ``solve_space``
   eigenvalues at the same N (= ½ λ: solve_space returns ħ²/2m·λ, ħ = m = 1). The child
   prints ``estimate_grid3d_memory`` before assembling and refuses past the budget.
3. **A space without symmetry**: ``solve_space("conformal", spin="1/2", method="grid",
   resolution=N, k=30)`` (the sparse route: no invariant axis), N = 8, 12, 16, 20; the
   convergence from Richardson differences of the multiplet means.

A run shorter than 60 s is repeated (3 runs, median); longer runs once. The parent imports
no numpy until every child has run (a child's ru_maxrss starts from its parent's high-water
mark, see peers.py). Output: benchmarks/results/grid3d[-TAG].json and .md (quick:
benchmarks/results/quick/).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from peers import _uptime, curvedspin_commit, thread_env  # noqa: E402

GIB = 2 ** 30
REPEAT_BELOW_S = 60.0
BERGER = {"eps": 0.5}


# ----------------------------------------------------------------------------- children
# Each child prints one JSON object as its last stdout line; heavy imports happen inside.

def _rss_mib() -> float:
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _child_berger(levels: list[int], k: int, t0: float) -> dict:
    import numpy as np

    from curvedspin.quantum.extrapolate import richardson_spectrum
    t1 = time.perf_counter()
    res = richardson_spectrum("berger", params=BERGER, spin=1, method="grid",
                              levels=tuple(levels), k=k)
    t2 = time.perf_counter()
    fin = res.finest
    E, ex = np.asarray(fin.eigenvalues), np.asarray(fin.exact)
    kept = int(np.sum(res.multiplicity))
    return {
        "import_s": t1 - t0, "solve_s": t2 - t1, "timings": res.timings,
        "dof": [int(d) for d in res.dof], "shape_finest": list(fin.info["shape"]),
        "multiplicity": [int(m) for m in res.multiplicity], "eigenvalues_covered": kept,
        "energies": res.energies.tolist(), "exact": res.exact.tolist(),
        "max_rel_error": float(np.max(res.relative_error)),
        "max_rel_error_30": float(np.max(res.relative_error[np.cumsum(res.multiplicity)
                                                            - res.multiplicity < 30])),
        "max_rel_error_estimate": float(np.max(res.error_estimate / np.abs(res.energies))),
        "raw_finest_max_rel_error": float(np.max(res.raw_relative_error[-1])),
        # every raw eigenvalue of the finest rung against its exact level
        "raw_finest_max_rel_error_eigs": float(np.max(np.abs(E - ex) / ex)),
        "once_extrapolated_max_rel_error": float(np.max(res.column_relative_error(1)[-1])),
        "observed_order": [float(x) for x in res.observed_order],
        "blocks_solved": int(fin.info["blocks_solved"]), "blocks": int(fin.info["blocks"]),
        "rss_after_mib": _rss_mib()}


def _berger_operator(n: int):
    from curvedspin.classical.spaces import make_space, resolve_space_params
    from curvedspin.quantum.solve3d import grid3d_shape

    m = make_space("berger", resolve_space_params("berger", BERGER))
    return m, grid3d_shape(m, n)


def _child_sparse(route: str, n: int, k: int, budget: float, t0: float) -> dict:
    import numpy as np

    from curvedspin.quantum.memory import available_memory
    from curvedspin.quantum.solve3d import estimate_grid3d_memory
    if route == "bloch":
        from curvedspin import solve_space
        t1 = time.perf_counter()
        res = solve_space("berger", params=BERGER, spin=1, method="grid", resolution=n, k=k)
        t2 = time.perf_counter()
        return {"import_s": t1 - t0, "solve_s": t2 - t1, "timings": res.timings,
                "unknowns": int(res.dof), "shape": list(res.info["shape"]),
                "blocks_solved": int(res.info["blocks_solved"]),
                "blocks": int(res.info["blocks"]),
                "eigenvalues": [float(x) for x in res.eigenvalues]}
    from curvedspin.quantum.bundle import assemble
    from curvedspin.quantum.discretisations.grid3d import chart_axes
    from curvedspin.quantum.discretisations.grid3d_bloch import grid3d_bundle
    from curvedspin.quantum.spectrum import lowest_eigenpairs
    t1 = time.perf_counter()
    m, shape = _berger_operator(n)
    nodes, dim = int(np.prod(shape)), 3
    est = estimate_grid3d_memory(nodes, dim, k)
    limit = min(budget, 0.8 * available_memory())
    out = {"unknowns": nodes * dim, "shape": list(shape), "estimate_bytes": est,
           "limit_bytes": limit}
    what = (f"grid {shape[0]}x{shape[1]}x{shape[2]} ({nodes * dim:,} unknowns), k = {k}, "
            f"{route}")
    print(f"memory estimate: {what}: about {est / GIB:.2f} GiB of {limit / GIB:.1f} GiB "
          "allowed", file=sys.stderr, flush=True)
    if est > limit:
        out.update(refused=f"{what} needs about {est / GIB:.1f} GiB, more than the "
                   f"{limit / GIB:.1f} GiB allowed")
        return out
    axes = chart_axes(m, shape, None)
    bundle = grid3d_bundle(m, axes)
    H, M = assemble(bundle, 1, mass=0.5)          # ħ²/2m = 1: H = L
    t2 = time.perf_counter()
    out.update(nnz=int(H.nnz), assemble_s=t2 - t1, rss_assembled_mib=_rss_mib())
    info: dict = {}
    if route in ("lanczos", "arpack"):
        coords = np.repeat(bundle.xyz, dim, axis=0) if route == "lanczos" else None
        w, _ = lowest_eigenpairs(H, M, k, solver=route, coords=coords, info=info)
        keep = ("solver", "fill", "ordering", "solves", "factor_s", "iterate_s",
                "rayleigh_ritz_s", "triangular", "sigma", "fallback", "restarts")
        out["info"] = {key: (val if isinstance(val, int | float | str | bool | None)
                             else str(val)) for key, val in info.items() if key in keep}
    elif route == "lobpcg-amg":
        import pyamg
        import scipy.sparse as sps
        import scipy.sparse.linalg as spla
        # the standard problem D^{-1/2} H D^{-1/2} (M = D diagonal): unit-norm vectors, so
        # lobpcg's absolute residual tolerance is relative to λ ~ 1 … 15
        d = 1.0 / np.sqrt(M.diagonal().real)
        Hs = sps.csr_matrix(sps.diags(d) @ H @ sps.diags(d))
        ta = time.perf_counter()
        ml = pyamg.smoothed_aggregation_solver(Hs, symmetry="hermitian")
        P = ml.aspreconditioner()
        tb = time.perf_counter()
        block = k + 10
        rng = np.random.default_rng(20261221)
        X = rng.standard_normal((Hs.shape[0], block)) + 1j * rng.standard_normal(
            (Hs.shape[0], block))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            w, _, hist = spla.lobpcg(Hs, X, M=P, tol=1e-7, maxiter=400, largest=False,
                                     retResidualNormsHistory=True)
        tc = time.perf_counter()
        order = np.argsort(w)
        h = np.abs(np.asarray(hist))[:, order[:k]]
        done = np.flatnonzero(np.all(h < 1e-7, axis=1))
        w = w[order][:k]
        out["info"] = {"solver": "lobpcg + pyamg SA", "pyamg": pyamg.__version__,
                       "amg_setup_s": tb - ta, "iterate_s": tc - tb, "block": block,
                       "iterations": len(hist), "levels": len(ml.levels),
                       "operator_complexity": float(ml.operator_complexity()),
                       "max_residual": float(np.max(np.abs(hist[-1]))), "tol": 1e-7,
                       # lobpcg stops only when the whole block (k + 10) has converged
                       "iterations_wanted_converged": int(done[0]) + 1 if len(done) else None,
                       "warnings": sorted({str(c.message)[:120] for c in caught})}
    else:
        raise SystemExit(f"unknown route {route}")
    t3 = time.perf_counter()
    out.update(import_s=t1 - t0, solve_s=t3 - t2, eigenvalues=[0.5 * float(x) for x in w])
    return out


def _child_conformal(n: int, k: int, t0: float) -> dict:
    from curvedspin import solve_space
    from curvedspin.quantum.solve3d import estimate_grid3d_memory
    t1 = time.perf_counter()
    res = solve_space("conformal", spin="1/2", method="grid", resolution=n, k=k,
                      memory_report=lambda s: print(s, file=sys.stderr, flush=True))
    t2 = time.perf_counter()
    nodes = res.dof // 2
    return {"import_s": t1 - t0, "solve_s": t2 - t1, "timings": res.timings,
            "unknowns": int(res.dof), "shape": list(res.info["shape"]),
            "reduced_axes": res.info["reduced_axes"],
            "solver": {key: (val if isinstance(val, int | float | str | bool | None)
                             else str(val)) for key, val in res.info["solver"].items()},
            "estimate_bytes": estimate_grid3d_memory(nodes, 2, k),
            "eigenvalues": [float(x) for x in res.eigenvalues]}


def child_main(argv: list[str]) -> int:
    t0 = time.perf_counter()
    p = argparse.ArgumentParser()
    p.add_argument("--child", required=True, choices=("berger", "sparse", "conformal"))
    p.add_argument("--levels", type=int, nargs="+")
    p.add_argument("--route")
    p.add_argument("--n", type=int)
    p.add_argument("--bloch-large", type=int, nargs="+", default=None,
                   help="single Bloch-reduced solves, the largest that fit (default 128 256)")
    p.add_argument("--routes", nargs="+", default=["bloch", "lanczos", "arpack", "lobpcg-amg"],
                   choices=("bloch", "lanczos", "arpack", "lobpcg-amg"),
                   help="part 2 routes (default all; lobpcg-amg needs pyamg)")
    p.add_argument("--k", type=int, default=30)
    p.add_argument("--budget", type=float, default=16 * GIB)
    a = p.parse_args(argv)
    if a.child == "berger":
        out = _child_berger(a.levels, a.k, t0)
    elif a.child == "sparse":
        out = _child_sparse(a.route, a.n, a.k, a.budget, t0)
    else:
        out = _child_conformal(a.n, a.k, t0)
    print(json.dumps(out))
    return 0


# ----------------------------------------------------------------------------- parent

def run_child(cmd: list[str], env: dict, timeout: float, rss_limit: float) -> dict:
    """Run cmd: wall time, status, its last stdout line as JSON, its own peak RSS (wait4).
    Killed past ``timeout`` seconds or when its resident set passes ``rss_limit`` bytes;
    its stderr is relayed as it comes (the memory estimate before a large solve)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            text=True)
    tail: list[str] = []
    out: list[str] = []

    def relay() -> None:
        for line in proc.stderr:
            tail.append(line)
            del tail[:-20]
            if line.startswith("memory estimate") or "Error" in line:
                print("    " + line.rstrip(), flush=True)

    threads = [threading.Thread(target=relay, daemon=True),
               threading.Thread(target=lambda: out.extend(proc.stdout), daemon=True)]
    for th in threads:
        th.start()
    t0 = time.perf_counter()
    status, killed = None, ""
    while True:
        pid, st, ru = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            status, usage = st, ru
            break
        if time.perf_counter() - t0 > timeout:
            killed = f"timeout > {timeout:g} s"
        elif _rss_bytes(proc.pid) > rss_limit:
            killed = f"RSS > {rss_limit / GIB:.0f} GiB"
        if killed:
            proc.kill()
            _, status, usage = os.wait4(proc.pid, 0)
            break
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    for th in threads:
        th.join(timeout=5)
    code = os.waitstatus_to_exitcode(status)
    row = {"wall_s": wall, "maxrss_mib": usage.ru_maxrss / 1024,
           "cpu_s": usage.ru_utime + usage.ru_stime, "load1": os.getloadavg()[0]}
    if killed:
        row["status"] = killed
    elif code != 0:
        row["status"] = f"exit {code}"
        row["error"] = "".join(tail).strip().splitlines()[-1] if "".join(tail).strip() else ""
    else:
        row["status"] = "ok"
        row.update(json.loads(out[-1]))
        if "refused" in row:
            row["status"] = "refused"
    return row


def _rss_bytes(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def measured(cmd: list[str], env: dict, a, label: str, reps: int | None = None) -> dict:
    """One configuration: a first run, and two more if it took less than 60 s; the row
    holds the runs and the medians of their wall time and peak RSS."""
    runs = []
    reps = a.reps if reps is None else reps
    while True:
        r = run_child(cmd, env, a.timeout, a.rss_limit)
        runs.append(r)
        print(f"  {label:44s} {r['status']:10s} wall {r['wall_s']:7.1f} s  rss "
              f"{r['maxrss_mib']:7.0f} MiB  load {r['load1']:.1f}", flush=True)
        if r["status"] != "ok" or r["wall_s"] >= REPEAT_BELOW_S or len(runs) >= reps:
            break
    row = dict(runs[0])
    row["runs"] = [{key: r.get(key) for key in ("wall_s", "maxrss_mib", "cpu_s", "load1",
                                                  "solve_s", "status")} for r in runs]
    for key in ("wall_s", "maxrss_mib", "solve_s"):
        vals = [r[key] for r in runs if r.get(key) is not None and r["status"] == "ok"]
        if vals:
            row[key] = statistics.median(vals)
            row[key + "_range"] = [min(vals), max(vals)]
    return row


def part_berger(a, py: str) -> list[dict]:
    print("1. Berger eps = 0.5, j = 1: Richardson over the grid ladder (Bloch blocks)",
          flush=True)
    rows = []
    for levels, k, modes in a.berger:
        for threads in modes:
            cmd = [py, __file__, "--child", "berger", "--levels", *map(str, levels),
                   "--k", str(k)]
            row = measured(cmd, thread_env(threads), a,
                           f"levels {levels} k={k} threads={threads}")
            row.update(levels=list(levels), k=k, threads=threads)
            rows.append(row)
    return rows


def part_bloch_large(a, py: str) -> list[dict]:
    """The largest Bloch-reduced solves (solve_space, k lowest, one BLAS thread)."""
    if a.bloch_large:
        print("1b. The largest Bloch-reduced grids (solve_space, one BLAS thread)", flush=True)
    rows = []
    for n in a.bloch_large:
        cmd = [py, __file__, "--child", "sparse", "--route", "bloch", "--n", str(n),
               "--k", str(a.k)]
        row = measured(cmd, thread_env("1"), a, f"bloch N={n}")
        row.update(route="bloch", N=n, k=a.k)
        row.pop("eigenvalues", None)
        rows.append(row)
        if row["status"] != "ok":
            break
    return rows


def part_sparse(a, py: str) -> list[dict]:
    print("2. The same operator as one sparse problem (and the Bloch route at the same N)",
          flush=True)
    rows, stopped = [], {}
    routes = [r for r in a.routes if r != "lobpcg-amg" or a.amg_python]
    last: dict[str, tuple[int, float]] = {}
    for n in a.sizes:
        for route in routes:
            if route in stopped:
                rows.append({"route": route, "N": n, "status": f"skipped ({stopped[route]})"})
                print(f"  {route:12s} N={n:<3d} skipped ({stopped[route]})", flush=True)
                continue
            if route in last:        # factor work ∝ unknowns² in 3D: predict, skip if hopeless
                n0, t0 = last[route]
                predicted = t0 * (n / n0) ** 6
                if predicted > 3 * a.timeout:
                    stopped[route] = f"predicted {predicted:.0f} s from N = {n0}"
                    rows.append({"route": route, "N": n, "status": f"skipped ({stopped[route]})"})
                    print(f"  {route:12s} N={n:<3d} skipped ({stopped[route]})", flush=True)
                    continue
            exe = a.amg_python if route == "lobpcg-amg" else py
            cmd = [exe, __file__, "--child", "sparse", "--route", route, "--n", str(n),
                   "--k", str(a.k), "--budget", str(a.budget)]
            row = measured(cmd, thread_env(a.sparse_threads), a, f"{route} N={n}")
            row.update(route=route, N=n, k=a.k)
            rows.append(row)
            if row["status"] != "ok":
                stopped[route] = f"{row['status']} at N = {n}"
            else:
                last[route] = (n, row["wall_s"])
    return rows


def part_conformal(a, py: str) -> list[dict]:
    print("3. conformal (default phi), j = 1/2: the general sparse route", flush=True)
    rows = []
    for n in a.conformal:
        cmd = [py, __file__, "--child", "conformal", "--n", str(n), "--k", str(a.k)]
        row = measured(cmd, thread_env(a.sparse_threads), a, f"conformal N={n}")
        row.update(N=n)
        rows.append(row)
        if row["status"] != "ok":
            break
    return rows


# ----------------------------------------------------------------------------- analysis
# (numpy and curvedspin imported only here, after the last child)

def check_sparse(rows: list[dict]) -> None:
    """Every sparse route's eigenvalues against the Bloch route's at the same N."""
    ref = {r["N"]: r["eigenvalues"] for r in rows
           if r.get("route") == "bloch" and r.get("status") == "ok"}
    for r in rows:
        if r.get("status") == "ok" and r.get("route") not in (None, "bloch") and r["N"] in ref:
            b = ref[r["N"]]
            r["max_rel_diff_vs_bloch"] = max(abs(x - y) / abs(y)
                                             for x, y in zip(r["eigenvalues"], b, strict=True))
        if r.get("estimate_bytes") and r.get("status") == "ok":
            r["measured_over_estimate"] = r["maxrss_mib"] * 2**20 / r["estimate_bytes"]


def _order(d1: float, d2: float, h: list[float]) -> float:
    """p with (h1^p − h2^p)/(h2^p − h3^p) = d1/d2 (any rung ratios), by bisection."""
    target = d1 / d2
    if not target > 0:
        return float("nan")

    def f(p: float) -> float:
        return (h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p) - target
    lo, hi = 0.1, 12.0
    if f(lo) * f(hi) > 0:
        return float("nan")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if f(lo) * f(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def analyse_conformal(rows: list[dict]) -> dict:
    import numpy as np

    from curvedspin.quantum.extrapolate import richardson_tableau
    from curvedspin.quantum.solve3d import GROUP_RTOL_3D
    from curvedspin.quantum.spectrum import group_multiplets
    ok = [r for r in rows if r.get("status") == "ok"]
    if len(ok) < 2:
        return {}
    finest = np.asarray(ok[-1]["eigenvalues"])
    mult = [g.multiplicity for g in group_multiplets(finest, GROUP_RTOL_3D["grid"])][:-1]
    bounds = np.cumsum([0, *mult])
    raw = np.array([[np.mean(r["eigenvalues"][bounds[j]:bounds[j + 1]])
                     for j in range(len(mult))] for r in ok])
    h = np.array([1.0 / r["N"] for r in ok])      # cells per axis ∝ N (integer ratios)
    tab = richardson_tableau(raw, h)
    best = tab[-1][-1]
    scale = np.maximum(np.abs(best), np.min(np.abs(best[np.abs(best) > 1e-6])))
    out = {"levels": [r["N"] for r in ok], "multiplicity": [int(m) for m in mult],
           "raw": raw.tolist(), "extrapolated": best.tolist(),
           "error_estimate_rel": (np.abs(best - tab[-2][-1]) / scale).tolist(),
           "raw_minus_extrapolated_rel": (np.abs(raw - best) / scale).tolist(),
           "diff_consecutive_rel": (np.abs(np.diff(raw, axis=0)) / scale).tolist()}
    if len(ok) >= 3:
        d1, d2 = raw[-2] - raw[-3], raw[-1] - raw[-2]
        out["observed_order"] = [_order(x, y, list(h[-3:])) for x, y in zip(d1, d2,
                                                                           strict=True)]
    return out


# ----------------------------------------------------------------------------- report

def _f(x, fmt="{:.3g}") -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else fmt.format(x)


def _med(row: dict, key: str, fmt: str = "{:.1f}") -> str:
    if row.get(key) is None:
        return ""
    s = fmt.format(row[key])
    rng = row.get(key + "_range")
    if rng and len(row.get("runs", [])) > 1:
        s += f" ({fmt.format(rng[0])}–{fmt.format(rng[1])})"
    return s


def _detail(r: dict) -> str:
    info = r.get("info", {})
    if r.get("route") == "bloch" and "blocks_solved" in r:
        return f"{r['blocks_solved']} of {r['blocks']} blocks"
    if "solves" in info:
        return (f"{info['ordering']}, factor {info['factor_s']:.1f} s, "
                f"{info['solves']} solves {info['iterate_s']:.1f} s")
    if "iterations" in info:
        return (f"{info['iterations']} iterations (lowest {r.get('k', 30)} converged at "
                f"{info['iterations_wanted_converged']}), AMG {info['levels']} levels, "
                f"max residual {info['max_residual']:.1e}")
    return ""


def markdown(res: dict) -> str:
    lines = [f"# 3D grid benchmark, {res['machine']['date_utc']}", "",
             f"{res['machine'].get('caption', '')}", "",
             "## 1. Berger ε = 0.5, j = 1: Richardson over the Bloch-reduced grid", "",
             "| ladder | k | BLAS threads | wall s | peak RSS MiB | eigenvalues covered | "
             "max rel. error | (of the lowest 30) | finest raw | blocks solved / blocks | "
             "status |", "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in res["berger"]:
        lines.append(
            f"| {'/'.join(map(str, r['levels']))} | {r['k']} | {r['threads']} | "
            f"{_med(r, 'wall_s')} | {_med(r, 'maxrss_mib', '{:.0f}')} | "
            f"{r.get('eigenvalues_covered', '')} | {_f(r.get('max_rel_error'), '{:.1e}')} | "
            f"{_f(r.get('max_rel_error_30'), '{:.1e}')} | "
            f"{_f(r.get('raw_finest_max_rel_error_eigs'), '{:.1e}')} | "
            f"{r.get('blocks_solved', '')} / {r.get('blocks', '')} | {r['status']} |")
    if res.get("bloch_large"):
        lines += ["", "Single Bloch-reduced solves (`solve_space`, k = 30, one BLAS thread):", "",
                  "| N | shape | unknowns | wall s | assemble s | solve s | peak RSS MiB | "
                  "blocks solved / blocks | status |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in res["bloch_large"]:
            t = r.get("timings", {})
            lines.append(
                f"| {r['N']} | {'×'.join(map(str, r.get('shape', [])))} | "
                f"{_f(r.get('unknowns'), '{:,}')} | {_med(r, 'wall_s')} | "
                f"{_f(t.get('assemble_s'), '{:.1f}')} | {_f(t.get('solve_s'), '{:.1f}')} | "
                f"{_med(r, 'maxrss_mib', '{:.0f}')} | {r.get('blocks_solved', '')} / "
                f"{r.get('blocks', '')} | {r['status']} |")
    lines += ["", "## 2. The same operator as one sparse problem", "",
              "| route | N | unknowns | nnz(H) | fill | wall s | solve s | peak RSS MiB | "
              "estimate GiB | measured / estimate | max rel. diff vs Bloch | detail | status |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in res["sparse"]:
        info = r.get("info", {})
        est = r.get("estimate_bytes")
        lines.append(
            f"| {r['route']} | {r['N']} | {_f(r.get('unknowns'), '{:,}')} | "
            f"{_f(r.get('nnz'), '{:,}')} | {_f(info.get('fill'), '{:.3g}')} | "
            f"{_med(r, 'wall_s')} | {_med(r, 'solve_s')} | {_med(r, 'maxrss_mib', '{:.0f}')} | "
            f"{_f(est / GIB if est else None, '{:.2f}')} | "
            f"{_f(r.get('measured_over_estimate'), '{:.2f}')} | "
            f"{_f(r.get('max_rel_diff_vs_bloch'), '{:.1e}')} | {_detail(r)} | {r['status']} |")
    lines += ["", "## 3. conformal (default φ), j = 1/2: the general sparse route", "",
              "| N | unknowns | wall s | solve s | peak RSS MiB | estimate GiB | "
              "measured / estimate | solver, fill | status |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in res["conformal"]:
        est = r.get("estimate_bytes")
        lines.append(
            f"| {r['N']} | {_f(r.get('unknowns'), '{:,}')} | {_med(r, 'wall_s')} | "
            f"{_med(r, 'solve_s')} | {_med(r, 'maxrss_mib', '{:.0f}')} | "
            f"{_f(est / GIB if est else None, '{:.2f}')} | "
            f"{_f(r.get('measured_over_estimate'), '{:.2f}')} | "
            f"{r.get('solver', {}).get('solver', '')} "
            f"{_f(r.get('solver', {}).get('fill'), '{:.3g}')} | {r['status']} |")
    c = res.get("conformal_convergence") or {}
    if c:
        lines += ["", f"Multiplets {c['multiplicity']} (grouped on N = {c['levels'][-1]}); "
                  "relative to the extrapolated value, largest over the multiplets:", ""]
        for i, n in enumerate(c["levels"]):
            lines.append(f"* raw N = {n}: {max(c['raw_minus_extrapolated_rel'][i]):.1e}")
        lines.append(f"* extrapolation's own estimate: {max(c['error_estimate_rel']):.1e}")
        if "observed_order" in c:
            o = [x for x in c["observed_order"] if x == x]
            if o:
                lines.append(f"* observed order (three finest): median "
                             f"{statistics.median(o):.2f}, range {min(o):.2f}–{max(o):.2f}")
    return "\n".join(lines) + "\n"


def machine(a) -> dict:
    info: dict = {"date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                  "python": platform.python_version(), "platform": platform.platform()}
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpuinfo_model"] = line.split(":", 1)[1].strip()
                    break
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        for line in lscpu.splitlines():
            key, _, val = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core",
                               "Core(s) per socket", "Socket(s)", "L3 cache"):
                info[key.strip()] = val.strip()
    except OSError:
        pass
    with open("/proc/meminfo") as fh:
        info["MemTotal_GiB"] = round(int(fh.readline().split()[1]) / 2**20, 1)
    code = ("import json, numpy, scipy; c = numpy.show_config(mode='dicts'); "
            "b = c.get('Build Dependencies', {}).get('blas', {}); "
            "print(json.dumps({'numpy': numpy.__version__, 'scipy': scipy.__version__, "
            "'blas': b.get('name', '') + ' ' + str(b.get('version', ''))}))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if r.returncode == 0:
        info.update(json.loads(r.stdout))
    vers = {}
    for dist, py in (("curvedspin", sys.executable), ("pymetis", sys.executable),
                     ("pyamg", a.amg_python)):
        if py:
            r = subprocess.run([py, "-c", f"import importlib.metadata as m; "
                                f"print(m.version('{dist}'))"], capture_output=True, text=True)
            vers[dist] = r.stdout.strip() if r.returncode == 0 else None
    info["versions"] = vers
    info["curvedspin_commit"] = curvedspin_commit()
    info["curvedspin_head"] = subprocess.run(
        ["git", "-C", str(HERE.parent), "log", "-1", "--format=%h %cI"],
        capture_output=True, text=True).stdout.strip()
    info["nproc"] = os.cpu_count()
    info["env"] = {key: os.environ.get(key) for key in (
        "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMPY_MADVISE_HUGEPAGE")}
    info["caption"] = (f"{info.get('cpuinfo_model', platform.processor())}, "
                       f"{info.get('CPU(s)', os.cpu_count())} CPUs, {info['MemTotal_GiB']} GiB, "
                       f"Python {info['python']}, numpy {info.get('numpy')}, scipy "
                       f"{info.get('scipy')}; {info['date_utc']}")
    return info


def _has_pyamg(py: str) -> bool:
    return subprocess.run([py, "-c", "import pyamg"], capture_output=True).returncode == 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--child" in argv:
        return child_main(argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true",
                   help="ladder 16/32/64 (one thread), N = 6, 8, conformal 8, 12, one "
                   "repetition; writes to benchmarks/results/quick")
    p.add_argument("--sizes", type=int, nargs="+", default=None,
                   help="part 2 resolutions (default 6 8 10 12 16)")
    p.add_argument("--conformal", type=int, nargs="+", default=None,
                   help="part 3 resolutions (default 8 12 16 20)")
    p.add_argument("--bloch-large", type=int, nargs="+", default=None,
                   help="single Bloch-reduced solves, the largest that fit (default 128 256)")
    p.add_argument("--routes", nargs="+", default=["bloch", "lanczos", "arpack", "lobpcg-amg"],
                   choices=("bloch", "lanczos", "arpack", "lobpcg-amg"),
                   help="part 2 routes (default all; lobpcg-amg needs pyamg)")
    p.add_argument("--k", type=int, default=30)
    p.add_argument("--reps", type=int, default=None, help="runs of a short configuration (3)")
    p.add_argument("--threads", nargs="+", choices=("1", "default"), default=None,
                   help="BLAS threading of part 1 (default: 1 and default)")
    p.add_argument("--sparse-threads", choices=("1", "default"), default="1",
                   help="BLAS threading of parts 2 and 3 (default 1: lobpcg ran 7x and the "
                   "Bloch blocks 4-18x slower on two threads of this shared machine)")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds per run (300)")
    p.add_argument("--budget-gib", type=float, default=16.0,
                   help="memory budget: the estimate's refusal and the RSS watchdog (16)")
    p.add_argument("--amg-python", default=None,
                   help="a Python with pyamg for the lobpcg route (default: this one if it "
                   "has pyamg, else the route is skipped)")
    p.add_argument("--skip", nargs="+", default=(), choices=("berger", "sparse", "conformal"))
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--tag", default="")
    p.add_argument("--summarise-only", action="store_true",
                   help="only rewrite the .md table from the JSON of --out/--tag")
    a = p.parse_args(argv)
    out = a.out or (HERE / "results" / ("quick" if a.quick else ""))
    name = f"grid3d{'-' + a.tag if a.tag else ''}"
    if a.summarise_only:
        res = json.loads((out / f"{name}.json").read_text())
        check_sparse(res["sparse"])
        check_sparse(res["conformal"])
        (out / f"{name}.md").write_text(markdown(res))
        print(markdown(res))
        return 0
    a.sizes = a.sizes or ([6, 8] if a.quick else [6, 8, 10, 12, 16])
    a.conformal = a.conformal or ([8, 12] if a.quick else [8, 12, 16, 20])
    a.reps = a.reps or (1 if a.quick else 3)
    a.threads = a.threads or (["1"] if a.quick else ["1", "default"])
    # k = 37: the 8-fold level holding the 29th and 30th eigenvalues complete (one thread
    # only: the threading is compared at k = 30)
    a.berger = ([((16, 32, 64), 30, a.threads)] if a.quick else
                [((16, 32, 64), 30, a.threads), ((32, 64, 128), 30, a.threads),
                 ((16, 32, 64), 37, ["1"]), ((32, 64, 128), 37, ["1"])])
    a.bloch_large = a.bloch_large or ([] if a.quick else [128, 256])
    a.budget = a.budget_gib * GIB
    a.rss_limit = a.budget
    py = sys.executable
    if a.amg_python is None and _has_pyamg(py):
        a.amg_python = py
    elif a.amg_python is not None and not _has_pyamg(a.amg_python):
        raise SystemExit(f"{a.amg_python} has no pyamg")
    out.mkdir(parents=True, exist_ok=True)
    meta = machine(a)
    meta.update(load_start=os.getloadavg(), uptime_start=_uptime(), timeout_s=a.timeout,
                budget_gib=a.budget_gib, reps=a.reps, quick=a.quick,
                berger_threads=a.threads, sparse_threads=a.sparse_threads)
    print(meta["caption"], flush=True)
    if not a.amg_python:
        print("pyamg not found: the lobpcg + AMG route is skipped (see benchmarks/README.md "
              "for its venv, then pass --amg-python)", flush=True)
    t0 = time.perf_counter()
    res = {"machine": meta, "berger": [], "bloch_large": [], "sparse": [], "conformal": []}
    if "berger" not in a.skip:
        res["berger"] = part_berger(a, py)
    if "berger" not in a.skip:
        res["bloch_large"] = part_bloch_large(a, py)
    if "sparse" not in a.skip:
        res["sparse"] = part_sparse(a, py)
    if "conformal" not in a.skip:
        res["conformal"] = part_conformal(a, py)
    check_sparse(res["sparse"])
    check_sparse(res["conformal"])
    res["conformal_convergence"] = analyse_conformal(res["conformal"])
    meta.update(load_end=os.getloadavg(), uptime_end=_uptime(),
                duration_s=time.perf_counter() - t0,
                notes=[] if a.amg_python else ["lobpcg + pyamg skipped: no pyamg"])
    (out / f"{name}.json").write_text(json.dumps(res, indent=1) + "\n")
    md = markdown(res)
    (out / f"{name}.md").write_text(md)
    print(md)
    print(f"written: {out / name}.json, .md ({meta['duration_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

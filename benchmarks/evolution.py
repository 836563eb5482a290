"""Wave-packet evolution against QuTiP 5 and scipy, at equal accuracy (issue 24).

The problem, the same for every tool: spin s = 1 on the unit icosphere read from an OBJ file
(40,962 vertices; 163,842 for the long run), the Gaussian packet of ``curvedspin evolve``
(centre (1, 0, 0), heading 0, wavenumber k = 10, width 0.3) and 101 output times over one
classical orbit period T = 2πm/√(m²v² + s²) with v = ħk/m (DESIGN.md, the orbit on the unit
sphere; 0.62520 for k = 10, s = 1).

* curvedspin: the whole process ``curvedspin evolve --mesh FILE ... --tolerance TOL
  --save-states --out X.npz --quiet`` (mesh file in, states out), at several tolerances;
* QuTiP 5 ``sesolve`` with the adams and krylov methods, on the operator a QuTiP user has to
  form, A = M^{−1/2} H M^{−1/2} (H and M exported from curvedspin, so the discrete problem is
  identical), and φ₀ = M^{1/2}ψ₀; at its defaults and with tolerances tightened;
* ``scipy.sparse.linalg.expm_multiply(−iA, φ₀, 0, T, 101)`` (no tolerance to set).

The peers are timed around their solve only (their import and the loading of A are left out,
in their favour); their whole-process time is recorded too. The accuracy of every tool is
max over the 101 times of ‖φ(t) − φ_ref(t)‖ (the M norm of ψ − ψ_ref; the packet has norm
1), against one reference: curvedspin's Chebyshev propagator restarted at every sample
interval with the series cut at 1e-15 (summed truncation bound ≈ 1e-13), cross-checked
against expm_multiply (its difference is recorded). Tools alternate within a repetition;
medians and spreads of the repetitions, with one BLAS thread and with the default threads.
The long run is the revival on the 163,842-vertex sphere (T = 2π: ψ(2π) = −ψ(0) in the
continuum for s = 1), with its time, peak memory, norm and energy drifts and fidelity.

    python benchmarks/evolution.py                      # ~40 min on 2 cores
    python benchmarks/evolution.py --quick              # 10,242 vertices, 1 repetition

Writes ``runs.json``, ``summary.md`` and ``evolution.png`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from peers import curvedspin_cmd, run_child, thread_env, write_icospheres  # noqa: E402

K, WIDTH, SPIN, AT, SAMPLES = 10.0, 0.3, 1, (1.0, 0.0, 0.0), 101


def period(k: float = K, s: float = SPIN) -> float:
    """The classical orbit's period on the unit sphere at v = ħk/m (ħ = m = 1)."""
    return 2 * math.pi / math.sqrt(k * k + s * s)


# ----------------------------------------------------------------------------- children

def _problem(mesh: str):
    """H, M, ψ₀ exactly as ``curvedspin evolve --mesh`` builds them (no fields)."""
    from curvedspin.quantum.bundle import assemble
    from curvedspin.quantum.discretisations.mesh import mesh_bundle
    from curvedspin.quantum.discretisations.meshfiles import read_mesh
    from curvedspin.quantum.packets import gaussian_packet

    bundle = mesh_bundle(read_mesh(mesh), intrinsic=True)
    H, M = assemble(bundle, SPIN)
    psi = gaussian_packet(bundle, None, SPIN, AT, 0.0, K, WIDTH)
    return bundle, H, M, psi


def child_export(mesh: str, out: str, t_end: float) -> dict:
    import numpy as np
    import scipy.sparse as sps

    from curvedspin.quantum.evolution import Chebyshev

    _, H, M, psi = _problem(mesh)
    m = np.real(M.diagonal())
    r = 1 / np.sqrt(m)
    A = sps.csr_matrix(sps.diags(r) @ H @ sps.diags(r))
    A = (A + A.conj().T) * 0.5          # Hermitian to rounding, as QuTiP's users would pass
    times = np.linspace(0.0, t_end, SAMPLES)
    cheb = Chebyshev(H, M, tol=1e-15)
    ref = [np.sqrt(m) * psi]
    state = psi
    h = (times[-1] - times[0]) / (SAMPLES - 1)
    for _ in range(SAMPLES - 1):        # one expansion per interval: independent of blocking
        state = cheb.propagate(state, h)
        ref.append(np.sqrt(m) * state)
    ref = np.array(ref)
    np.savez(out, data=A.data, indices=A.indices, indptr=A.indptr, shape=A.shape,
             sqrt_m=np.sqrt(m), phi0=ref[0], times=times, ref=ref)
    return {"dof": int(A.shape[0]), "nnz": int(A.nnz), "lam_max": cheb.lam_max,
            "ref_bound": cheb.error_bound + 1e-16 * cheb.terms, "ref_terms": cheb.terms,
            "norm0": float(np.linalg.norm(ref[0]))}


def _load(problem: str):
    import numpy as np
    import scipy.sparse as sps

    d = np.load(problem)
    A = sps.csr_matrix((d["data"], d["indices"], d["indptr"]), shape=tuple(d["shape"]))
    return A, d["phi0"], d["times"], d


def _error(phis, ref) -> float:
    import numpy as np

    return float(np.max(np.linalg.norm(np.asarray(phis) - ref, axis=1)))


def child_peer(tool: str, problem: str, setting: str) -> dict:
    import numpy as np

    A, phi0, times, d = _load(problem)
    opts = json.loads(setting)
    t0 = time.perf_counter()
    if tool == "expm_multiply":
        from scipy.sparse.linalg import expm_multiply

        phis = expm_multiply(-1j * A.tocsc(), phi0, start=times[0], stop=times[-1],
                             num=len(times), endpoint=True)
    else:
        import qutip

        Hq = qutip.Qobj(A, dims=[[A.shape[0]], [A.shape[0]]])
        psi0 = qutip.Qobj(phi0.reshape(-1, 1), dims=[[A.shape[0]], [1]])
        options = {"method": tool.split("-")[1], "store_states": True,
                   "progress_bar": "", "nsteps": 10**8, **opts}
        res = qutip.sesolve(Hq, psi0, times, options=options)
        phis = np.array([s.full().ravel() for s in res.states])
    solve = time.perf_counter() - t0
    return {"solve_s": solve, "error": _error(phis, d["ref"])}


def child_states_error(problem: str, npz: str) -> dict:
    import numpy as np

    _, _, _, d = _load(problem)
    states = np.load(npz)["states"]
    return {"error": _error(states * d["sqrt_m"], d["ref"])}


def child_breakdown(mesh: str, t_end: float, tol: float) -> dict:
    """Where the whole process' time goes, stage by stage (in one process)."""
    t = {}
    t0 = time.perf_counter()
    import numpy as np

    from curvedspin.cli import main  # noqa: F401  (what the command imports)
    from curvedspin.quantum.bundle import assemble
    from curvedspin.quantum.discretisations.mesh import mesh_bundle
    from curvedspin.quantum.discretisations.meshfiles import read_mesh
    from curvedspin.quantum.packet_evolution import _recorder
    from curvedspin.quantum.packets import gaussian_packet
    from curvedspin.quantum.propagators import plan_propagator

    def lap(key):
        nonlocal t0
        now = time.perf_counter()
        t[key] = now - t0
        t0 = now

    lap("import")
    surface = read_mesh(mesh)
    lap("read")
    bundle = mesh_bundle(surface, intrinsic=True)
    lap("intrinsic_delaunay_and_bundle")
    H, M = assemble(bundle, SPIN)
    lap("assembly")
    psi = gaussian_packet(bundle, None, SPIN, AT, 0.0, K, WIDTH)
    lap("packet")
    times = np.linspace(0, t_end, SAMPLES)
    plan = plan_propagator(H, M, psi, times, "auto", tolerance=tol)
    lap("plan_and_spectral_bound")
    plan.propagator.run(psi, times, lambda t, s: None)
    lap("propagation")
    rec = _recorder(bundle, H, M, SPIN, 1.0, (0, 25, 50, 75, 100), True)
    for x in times:
        rec.record(float(x), psi)
    lap("recording_101_samples")
    return {"stages_s": t, "products": plan.propagator.terms, "propagator": plan.name}


def child_main(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--child")
    p.add_argument("--mesh")
    p.add_argument("--problem")
    p.add_argument("--out")
    p.add_argument("--t-end", type=float)
    p.add_argument("--setting", default="{}")
    p.add_argument("--tol", type=float, default=1e-8)
    a = p.parse_args(argv)
    if a.child == "export":
        res = child_export(a.mesh, a.out, a.t_end)
    elif a.child == "states-error":
        res = child_states_error(a.problem, a.out)
    elif a.child == "breakdown":
        res = child_breakdown(a.mesh, a.t_end, a.tol)
    else:
        res = child_peer(a.child, a.problem, a.setting)
    print(json.dumps(res))
    return 0


# ----------------------------------------------------------------------------- parent

def _child(args: list[str], threads: str, timeout: float) -> dict:
    r = run_child([sys.executable, str(Path(__file__).resolve()), *args],
                  thread_env(threads), timeout)
    out = {"wall_s": r["wall_s"], "maxrss_mib": r["maxrss_mib"], "cpu_s": r["cpu_s"],
           "status": "ok"}
    if r["timed_out"]:
        out["status"] = "timeout"
    elif r["returncode"] != 0:
        out.update(status="error", stderr=r["stderr"][-400:])
    else:
        out.update(json.loads(r["stdout"].strip().splitlines()[-1]))
    return out


def curvedspin_run(mesh: Path, t_end: float, tol: float, threads: str, work: Path,
                   problem: Path, timeout: float) -> dict:
    out = work / f"cs-{tol:g}.npz"
    cmd = [*curvedspin_cmd(), "evolve", "--mesh", str(mesh), "--spin", str(SPIN), "--at",
           *map(str, AT), "--wavenumber", str(K), "--width", str(WIDTH), "--t-end",
           repr(t_end), "--samples", str(SAMPLES), "--tolerance", repr(tol),
           "--save-states", "--out", str(out), "--quiet", "--json"]
    r = run_child(cmd, thread_env(threads), timeout)
    row = {"wall_s": r["wall_s"], "maxrss_mib": r["maxrss_mib"], "solve_s": r["wall_s"],
           "cpu_s": r["cpu_s"],
           "status": "ok" if r["returncode"] == 0 and not r["timed_out"] else "error"}
    if row["status"] == "ok":
        summary = json.loads(r["stdout"])
        row.update(error_estimate=summary["error_estimate"],
                   propagator=summary["propagator"], products=summary["work"].get("done"),
                   timings=summary["timings"])
        row["error"] = _child(["--child", "states-error", "--problem", str(problem),
                               "--out", str(out)], "1", timeout)["error"]
        out.unlink()
    else:
        row["stderr"] = r["stderr"][-400:]
    return row


def tool_list(quick: bool, threads: str, large: bool = False
              ) -> list[tuple[str, dict | float]]:
    """The tools and settings of one repetition: curvedspin at four tolerances; QuTiP's
    krylov (it needs a dimension: 40, as the issue measured) and adams at their default
    tolerances and tightened twice; expm_multiply. With the default threads, the settings
    that reach 1e-8 or come closest."""
    cs = [("curvedspin", tol) for tol in ((1e-8,) if threads != "1" else
                                          (1e-6, 1e-8, 1e-10, 1e-12))]
    peers = [("expm_multiply", {}),
             ("qutip-krylov", {"krylov_dim": 40}),
             ("qutip-krylov", {"atol": 1e-10, "krylov_dim": 40}),
             ("qutip-krylov", {"atol": 1e-12, "krylov_dim": 40}),
             ("qutip-adams", {}),
             ("qutip-adams", {"atol": 1e-10, "rtol": 1e-10}),
             ("qutip-adams", {"atol": 1e-12, "rtol": 1e-12})]
    if threads != "1":
        peers = [peers[0], peers[3], peers[6]]
    if large:
        # 163,842 vertices: λ_max and the unknowns 4× each, so every tool costs ~16× — the
        # settings that reach 1e-8 at 40,962 (adams never did there: 4.5e-7 in 264 s, so
        # ≥ 70 min here, past any timeout)
        cs, peers = [("curvedspin", 1e-8)], [peers[0], ("qutip-krylov",
                                                       {"atol": 1e-12, "krylov_dim": 40})]
    return cs + peers


def label(tool: str, setting) -> str:
    if tool == "curvedspin":
        return f"curvedspin evolve --tolerance {setting:g}"
    return tool + ((" " + ", ".join(f"{k}={v:g}" for k, v in setting.items()))
                   if setting else " (defaults)")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--child" in argv:
        return child_main(argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--threads", nargs="+", default=["1", "default"])
    p.add_argument("--no-revival", action="store_true")
    p.add_argument("--sizes", type=int, nargs="+", default=[40962, 163842],
                   help="icosphere vertex counts (10·4^l + 2); past 100,000 one repetition, "
                   "one thread and the settings that reach 1e-8")
    p.add_argument("--timeout", type=float, default=900.0)
    p.add_argument("--out", type=Path, default=HERE / "results" /
                   time.strftime("evolution-%Y-%m-%d-%H%M", time.gmtime()))
    p.add_argument("--exclude", nargs="*", default=[], metavar="TEXT",
                   help="leave out the tools whose label contains TEXT (e.g. to repeat only "
                   "the settings near the target)")
    p.add_argument("--first-rep", type=int, default=0,
                   help="number the repetitions from this one (a run continuing another)")
    p.add_argument("--revival-only", action="store_true",
                   help="only the long run (163,842 vertices, T = 2π), into revival.json")
    p.add_argument("--summarise", type=Path, nargs="+", default=None, metavar="RUNS_JSON",
                   help="only rewrite summary.md and the figure from runs.json files (their "
                   "rows merged; a revival.json beside the first)")
    a = p.parse_args(argv)
    if a.revival_only:
        mesh = write_icospheres([163842], Path(tempfile.gettempdir()) /
                                "curvedspin-icospheres")[163842]
        a.out.mkdir(parents=True, exist_ok=True)
        res = run_revival(mesh, a.timeout, Path(tempfile.mkdtemp(prefix="cs-revival-")))
        (a.out / "revival.json").write_text(json.dumps(res, indent=1))
        print(json.dumps(res))
        return 0
    if a.summarise is not None:
        runs = [json.loads(f.read_text()) for f in a.summarise]
        d = runs[0]
        d["rows"] = [r for x in runs for r in x["rows"]]
        d["machine"] = next((x["machine"] for x in runs if x.get("machine")), None)
        a.summarise = a.summarise[0]
        rev = a.summarise.parent / "revival.json"
        revival = d.get("revival") or (json.loads(rev.read_text()) if rev.exists() else None)
        meta = d.get("machine") or machine_info()
        infos = {}
        for x in runs:
            infos.update({int(k): v for k, v in x.get("infos", {}).items()})
            infos.setdefault(int(x["rows"][0]["vertices"]), x["info"])
        text = write_summary(d["rows"], infos, revival, meta, period())
        (a.summarise.parent / "summary.md").write_text(text)
        plot(d["rows"], a.summarise.parent / "evolution.png", min(infos))
        print(text)
        return 0
    if a.quick:
        a.reps, a.no_revival, a.sizes = 1, True, [10242]
    a.out.mkdir(parents=True, exist_ok=True)
    meshes = write_icospheres(sorted(set(a.sizes) | (set() if a.no_revival else {163842})),
                              Path(tempfile.gettempdir()) / "curvedspin-icospheres")
    T = period()
    work = Path(tempfile.mkdtemp(prefix="cs-evolution-"))
    rows, infos = [], {}
    for size in a.sizes:
        problem = work / f"problem-{size}.npz"
        info = _child(["--child", "export", "--mesh", str(meshes[size]), "--out",
                       str(problem), "--t-end", repr(T)], "1", 4 * a.timeout)
        check = ({} if any(x in "expm_multiply" for x in a.exclude) else  # a re-run: skip
                 _child(["--child", "expm_multiply", "--problem", str(problem)], "1",
                        4 * a.timeout))
        info["reference_vs_expm_multiply"] = check.get("error")
        info["breakdown"] = _child(["--child", "breakdown", "--mesh", str(meshes[size]),
                                    "--t-end", repr(T)], "1", a.timeout)
        infos[size] = info
        print(json.dumps(info), flush=True)
        large = size > 100_000
        timeout = 4 * a.timeout if large else a.timeout       # ~16x the work per tool
        for threads in (["1"] if large else a.threads):
            tools = [t for t in tool_list(a.quick, threads, large)
                     if not any(x in label(*t) for x in a.exclude)]
            for rep in range(a.first_rep, a.first_rep + (1 if large else a.reps)):
                order = tools if rep % 2 == 0 else tools[::-1]   # alternate the order too
                for tool, setting in order:
                    if tool == "curvedspin":
                        row = curvedspin_run(meshes[size], T, setting, threads, work,
                                             problem, timeout)
                    else:
                        row = _child(["--child", tool, "--problem", str(problem),
                                      "--setting", json.dumps(setting)], threads, timeout)
                    row.update(tool=label(tool, setting), threads=threads, rep=rep,
                               vertices=size)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
                    (a.out / "runs.json").write_text(json.dumps(
                        {"info": infos[a.sizes[0]], "infos": infos, "rows": rows}, indent=1))
        problem.unlink()
    revival = None if a.no_revival else run_revival(meshes[163842], a.timeout, work)
    if revival:
        print(json.dumps(revival), flush=True)
    meta = machine_info()
    (a.out / "runs.json").write_text(json.dumps({"info": infos[a.sizes[0]], "infos": infos,
                                                 "rows": rows, "revival": revival,
                                                 "machine": meta}, indent=1))
    text = write_summary(rows, infos, revival, meta, T)
    (a.out / "summary.md").write_text(text)
    plot(rows, a.out / "evolution.png", a.sizes[0])
    print(text)
    return 0


def run_revival(mesh: Path, timeout: float, work: Path) -> dict:
    out = work / "revival.npz"
    cmd = [*curvedspin_cmd(), "evolve", "--mesh", str(mesh), "--spin", str(SPIN), "--at",
           *map(str, AT), "--wavenumber", str(K), "--width", str(WIDTH), "--t-end",
           repr(2 * math.pi), "--samples", str(SAMPLES), "--tolerance", "1e-6", "--out",
           str(out), "--save-states", "--quiet", "--json", "--snapshots", "2"]
    # 1.6e12 operations by the cost model, past the default budget (1e12, ~3 min):
    # CURVEDSPIN_WORK_LIMIT raised for this run, as a user of the revival would
    env = {**thread_env("1"), "CURVEDSPIN_WORK_LIMIT": "1e13"}
    r = run_child(cmd, env, 3 * timeout)
    res = {"wall_s": r["wall_s"], "maxrss_mib": r["maxrss_mib"], "cpu_s": r["cpu_s"],
           "cmd": "CURVEDSPIN_WORK_LIMIT=1e13 " + " ".join(cmd[1:]),
           "returncode": r["returncode"]}
    if r["returncode"] == 0:
        import numpy as np

        s = json.loads(r["stdout"])
        d = np.load(out)
        # the fidelity |⟨ψ(0), Mψ(2π)⟩| (1 for the continuum's ψ(2π) = −ψ(0))
        res.update({k: s[k] for k in ("norm_drift", "energy_drift", "error_estimate",
                                      "propagator", "work", "timings", "energy")})
        res["centroid_start"] = d["centroid_xyz"][0].tolist()
        res["centroid_end"] = d["centroid_xyz"][-1].tolist()
        res["centroid_return"] = float(np.linalg.norm(d["centroid_xyz"][-1]
                                                      - d["centroid_xyz"][0]))
        res["spread_start_end"] = [float(d["spread"][0]), float(d["spread"][-1])]
        res["overlap_end"] = _overlap(mesh, d["states"][0], d["states"][-1])
        out.unlink()
    else:
        res["stderr"] = r["stderr"][-400:]
    return res


def _overlap(mesh: Path, a, b) -> float:
    """|⟨ψ(0), Mψ(2π)⟩| with the mesh's mass (recomputed: the npz has no mass key)."""
    import numpy as np

    from curvedspin.quantum.discretisations.mesh import mesh_bundle
    from curvedspin.quantum.discretisations.meshfiles import read_mesh

    m = mesh_bundle(read_mesh(str(mesh)), intrinsic=True).mass
    return float(abs(np.vdot(a, m * b)))


def machine_info() -> dict:
    from peers import machine

    ns = argparse.Namespace(dedalus_python=None)
    info = machine(ns)
    import importlib.metadata as md

    try:
        info["versions"]["qutip"] = md.version("qutip")
    except md.PackageNotFoundError:
        info["versions"]["qutip"] = None
    return info


def _stats(xs: list[float]) -> tuple[float, float, float]:
    return statistics.median(xs), min(xs), max(xs)


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict = {}
    for r in rows:
        if "tool" not in r:
            continue
        groups.setdefault((r["tool"], r["threads"]), []).append(r)
    out = []
    for (tool, threads), rs in groups.items():
        ok = [r for r in rs if r["status"] == "ok" and "solve_s" in r]
        if not ok:
            out.append({"tool": tool, "threads": threads, "n": 0, "status": rs[0]["status"]})
            continue
        out.append({"tool": tool, "threads": threads, "n": len(ok),
                    "solve": _stats([r["solve_s"] for r in ok]),
                    "wall": _stats([r["wall_s"] for r in ok]),
                    "cpu": (_stats([r["cpu_s"] for r in ok if "cpu_s" in r])
                            if any("cpu_s" in r for r in ok) else None),
                    "error": max(r["error"] for r in ok),
                    "estimate": ok[0].get("error_estimate"),
                    "rss": max(r["maxrss_mib"] for r in ok), "status": "ok"})
    return out


def _size_section(rows: list[dict], info: dict, T: float, size: int) -> list[str]:
    """One size's table, with its reference and the ratios at ≤ 1e-8."""
    summ = summarise(rows)
    lines = [f"## Wave-packet evolution: {size:,} vertices, s = 1, k = 10, width 0.3, "
             f"{SAMPLES} samples over T = {T:.5f}", "",
             f"Reference: Chebyshev restarted per interval, series cut at 1e-15 (bound "
             f"{info['ref_bound']:.1e}); it differs from expm_multiply by "
             + (f"{info['reference_vs_expm_multiply']:.1e}"
                if info.get("reference_vs_expm_multiply") is not None else "(not checked)")
             + f". λ_max = {info['lam_max']:.6g}, "
             f"{info['dof']:,} unknowns, {info['nnz']:,} nonzeros.", "",
             "| tool | BLAS threads | time s: median (min–max) | CPU s: median (min–max) | "
             "whole process s | max error (M norm) | estimate | peak MiB | reps |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summ:
        if s["status"] != "ok":
            lines.append(f"| {s['tool']} | {s['threads']} | {s['status']} | | | | | | 0 |")
            continue
        med, lo, hi = s["solve"]
        est = f"{s['estimate']:.1e}" if s["estimate"] is not None else "—"
        cpu = (f"{s['cpu'][0]:.2f} ({s['cpu'][1]:.2f}–{s['cpu'][2]:.2f})" if s["cpu"]
               else "—")
        lines.append(f"| {s['tool']} | {s['threads']} | {med:.2f} ({lo:.2f}–{hi:.2f}) | "
                     f"{cpu} | {s['wall'][0]:.2f} | {s['error']:.1e} | {est} | "
                     f"{s['rss']:.0f} | {s['n']} |")
    lines += ["", "Time: wall clock; curvedspin's is its whole process (mesh file in, states "
              "out), the peers' their solve alone (import and loading of A excluded). CPU: "
              "user + system time of the whole process for every tool (robust to the load "
              "of a shared machine; equal to the wall time of a one-thread run on an idle "
              "one).", ""]
    for threads in sorted({s["threads"] for s in summ}):
        group = [s for s in summ if s["threads"] == threads]
        lines.append(f"At ≤ 1e-8, BLAS threads {threads}, CPU time of whole processes "
                     "(medians over the repetitions): " + _ratios(group, "cpu"))
        lines.append(f"Within each repetition (the tools ran minutes apart, so under a "
                     f"similar load), BLAS threads {threads}: "
                     + _rep_ratios([r for r in rows if r.get("threads") == threads], group))
    b = info.get("breakdown", {})
    if "stages_s" in b:
        lines += ["", "Whole-process stages (one process, one BLAS thread, tolerance 1e-8): "
                  + ", ".join(f"{k} {v:.2f} s" for k, v in b["stages_s"].items())
                  + f"; {b['products']} products ({b['propagator']})."]
    return lines + [""]


def write_summary(rows, infos: dict, revival, meta, T) -> str:
    lines = [f"Machine: {meta.get('Model name')}, {meta.get('CPU(s)')} CPUs "
             f"(nproc {meta.get('nproc')}), {meta.get('MemTotal_GiB')} GiB, "
             f"{meta.get('date_utc')}; numpy {meta.get('numpy')}, scipy {meta.get('scipy')}, "
             f"QuTiP {meta['versions'].get('qutip')}; curvedspin {meta.get('curvedspin_commit')}"
             ". Shared machine: compare ratios within one run.", ""]
    for size in sorted(infos):
        lines += _size_section([r for r in rows if r.get("vertices") == size], infos[size],
                               T, size)
    if revival:
        lines += ["", "Revival, 163,842 vertices, s = 1, T = 2π, tolerance 1e-6: "
                  f"whole process {revival['wall_s']:.0f} s wall, "
                  f"{revival.get('cpu_s', revival.get('cpu_s_sampled', math.nan)):.0f} s CPU, "
                  f"peak {revival['maxrss_mib']:.0f} MiB, exit {revival['returncode']}"]
        if revival["returncode"] == 0:
            lines[-1] += (f"; {revival['work'].get('done')} products, error estimate "
                          f"{revival['error_estimate']:.1e}, norm drift "
                          f"{revival['norm_drift']:.1e}, energy drift "
                          f"{revival['energy_drift']:.1e}, |⟨ψ(0), Mψ(2π)⟩| = "
                          f"{revival['overlap_end']:.4f}, centroid back within "
                          f"{revival['centroid_return']:.2e}.")
    return "\n".join(lines) + "\n"


def _rep_ratios(rows: list[dict], summ: list[dict]) -> str:
    """Per repetition, each peer setting that reached 1e-8 (the fastest by median CPU of its
    kind) against curvedspin at --tolerance 1e-8: the ratios of wall (solve) and of CPU
    time, their median and range over the repetitions."""
    cs = "curvedspin evolve --tolerance 1e-08"
    good = [s for s in summ if s["status"] == "ok" and s["error"] <= 1e-8 and s.get("cpu")]
    out = []
    for prefix in ("qutip", "expm_multiply"):
        peers = [s for s in good if s["tool"].startswith(prefix)]
        if not peers:
            out.append(f"no {prefix} setting reached 1e-8")
            continue
        peer = min(peers, key=lambda s: s["cpu"][0])["tool"]
        wall, cpu = [], []
        for rep in sorted({r["rep"] for r in rows}):
            a = [r for r in rows if r["rep"] == rep and r.get("tool") == cs and "solve_s" in r]
            b = [r for r in rows if r["rep"] == rep and r.get("tool") == peer
                 and "solve_s" in r]
            if a and b:
                wall.append(b[0]["solve_s"] / a[0]["solve_s"])
                if "cpu_s" in a[0] and "cpu_s" in b[0]:
                    cpu.append(b[0]["cpu_s"] / a[0]["cpu_s"])
        if wall:
            text = (f"{peer}: wall {statistics.median(wall):.1f}× ({min(wall):.1f}–"
                    f"{max(wall):.1f}, {len(wall)} reps)")
            if cpu:
                text += (f", CPU {statistics.median(cpu):.1f}× ({min(cpu):.1f}–"
                         f"{max(cpu):.1f}, {len(cpu)} reps)")
            out.append(text)
    return "; ".join(out) + "."


def _ratios(summ: list[dict], key: str = "solve") -> str:
    """The fastest curvedspin setting at ≤ 1e-8 against the fastest peer setting there, by
    ``key``: "solve" (wall; the peers' solve alone) or "cpu" (CPU of whole processes)."""
    good = [s for s in summ if s["status"] == "ok" and s["error"] <= 1e-8 and s.get(key)]
    cs = [s for s in good if s["tool"].startswith("curvedspin")]
    if not cs:
        return "curvedspin did not reach 1e-8"
    best = min(cs, key=lambda s: s[key][0])
    parts = [f"{best['tool']} {best[key][0]:.2f} s"]
    for prefix in ("qutip", "expm_multiply"):
        peers = [s for s in good if s["tool"].startswith(prefix)]
        if not peers:
            parts.append(f"no {prefix} setting reached 1e-8")
            continue
        p = min(peers, key=lambda s: s[key][0])
        parts.append(f"{p['tool']} {p[key][0]:.2f} s = "
                     f"{p[key][0] / best[key][0]:.1f}× (min/max "
                     f"{p[key][1] / best[key][2]:.1f}–"
                     f"{p[key][2] / best[key][1]:.1f}×)")
    return "; ".join(parts) + "."


def plot(rows: list[dict], path: Path, size: int) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for s in summarise([r for r in rows if r.get("vertices", size) == size]):
        if s["status"] != "ok":
            continue
        # CPU time where recorded (the load of a shared machine inflates the wall time
        # unevenly); hollow markers: wall time of a setting run only before CPU was recorded
        x, hollow = (s["cpu"], False) if s.get("cpu") else (s["wall"], True)
        mark = "o" if s["threads"] == "1" else "s"
        # one colour per tool (its settings share it), filled one thread, hollow default
        family = next((i for i, f in enumerate(("curvedspin", "expm", "qutip-krylov",
                                                  "qutip-adams")) if s["tool"].startswith(f)), 4)
        ax.errorbar(x[0], max(s["error"], 1e-16), xerr=[[x[0] - x[1]], [x[2] - x[0]]],
                    fmt=mark, color=f"C{family}",
                    mfc="none" if hollow or s["threads"] != "1" else None, capsize=3,
                    label=f"{s['tool']} [{s['threads']}]" + (" (wall)" if hollow else ""))
    ax.axhline(1e-8, color="0.6", ls="--", lw=0.8)
    ax.set(xscale="log", yscale="log", xlabel="CPU time of the whole process (s)",
           ylabel="max error over 101 samples (M norm)",
           title=f"Packet evolution, {size:,}-vertex sphere, s = 1")
    ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())

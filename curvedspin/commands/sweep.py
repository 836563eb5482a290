"""``curvedspin sweep``: a grid of spectrum jobs through dask.distributed, one tidy CSV.

    curvedspin sweep [--spec FILE.json|FILE.toml] [--surface NAME ...] [--param KEY=VALUE ...]
                     [--spin S ...] [--method grid|mesh|axisym ...] [--resolution N ...]
                     [--k K] --out FILE.csv [--plot FILE.png] [--scheduler ADDRESS]
                     [--workers 2] [--retry-failed] [--json] [--quiet]

The jobs are the product surface × spin × method × resolution (parameters apply to every
surface; a spec file may list several parameter sets, ``"params": [{...}, {...}]``). They run
on a LocalCluster (processes, ``--workers`` workers, one thread each: the sparse
factorisations are single-threaded and BLAS threads would only compete) or on an existing
scheduler (``--scheduler tcp://host:8786``).

The CSV is tidy: one row per eigenvalue of each job, ``key, surface, params, spin, method,
resolution, k, dof, level, energy, exact, rel_error, assemble_s, solve_s, status, error``; a
failed job is one row with ``status = error`` and its one-line message. It is rewritten
atomically after every finished job, so an interrupted sweep keeps what it did. A sweep is
resumable: jobs whose stable key (surface, canonical parameters, spin, method, resolution, k)
is already in the CSV are not recomputed — failed ones included, unless ``--retry-failed``.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import json
import signal
import threading
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from curvedspin.classical.errors import CurvedspinError

from .common import (
    PLOT_FORMATS,
    UsageError,
    atomic_write,
    check_output,
    check_ranges,
    json_text,
    note_default_spin,
    progress,
    surface_param,
)
from .sweep_cost import _manifold, check_sweep_work, job_operations  # noqa: F401 — re-exported

__all__ = ["COLUMNS", "Job", "expand_grid", "load_spec", "run_job", "run_sweep", "SweepStats",
           "read_table", "plot_convergence", "register", "run", "job_operations",
           "check_sweep_work"]

COLUMNS = ("key", "surface", "params", "spin", "method", "resolution", "k", "dof", "level",
           "energy", "exact", "rel_error", "assemble_s", "solve_s", "status", "error")
METHOD_CHOICES = ("grid", "mesh", "axisym")
MAX_JOBS = 100_000
MAX_WORKERS = 256


@dataclass(frozen=True)
class Job:
    """One spectrum computation; ``key`` identifies it across runs."""

    surface: str
    params: tuple[tuple[str, str], ...]
    spin: str
    method: str
    resolution: int | None
    k: int

    @property
    def key(self) -> str:
        params = json.dumps(dict(self.params), sort_keys=True, separators=(",", ":"))
        return (f"{self.surface}|{params}|s={self.spin}|{self.method}|"
                f"N={self.resolution if self.resolution is not None else 'auto'}|k={self.k}")


def expand_grid(surfaces: Sequence[str], params: Sequence[Mapping[str, object]],
                spins: Sequence[str], methods: Sequence[str],
                resolutions: Sequence[int | None], k: int) -> list[Job]:
    """The product of the axes, in order, without duplicates. Spins are normalised
    (``0.5`` and ``1/2`` are the same job)."""
    from curvedspin.quantum.spin import parse_spin

    jobs, seen = [], set()
    for surf, par, spin, meth, res in itertools.product(surfaces, params or [{}], spins,
                                                        methods, resolutions):
        s = str(parse_spin(spin))
        job = Job(surf, tuple(sorted((str(a), str(b)) for a, b in par.items())), s, meth,
                  None if res is None else int(res), int(k))
        if job.key not in seen:
            seen.add(job.key)
            jobs.append(job)
    return jobs


_MAX_SPEC_BYTES = 1 << 20


def load_spec(path: Path) -> dict:
    """A JSON or TOML spec: keys ``surface, params, spin, method, resolution, k`` (scalars or
    lists; ``params`` a table or a list of tables)."""
    import stat

    try:
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):      # a fifo or /dev/zero would never end
            raise UsageError(f"--spec {path}: not a regular file")
        size = info.st_size
        if size > _MAX_SPEC_BYTES:
            raise UsageError(f"--spec {path}: {size:,} bytes, more than a specification "
                             f"needs (at most {_MAX_SPEC_BYTES:,})")
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise UsageError(f"--spec {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise UsageError(f"--spec {path}: not UTF-8 text (byte {exc.start}: a binary "
                         "file?)") from None
    if "\x00" in text:
        raise UsageError(f"--spec {path}: contains NUL characters (a binary file?)")
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            spec = tomllib.loads(text)
        else:
            spec = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise UsageError(f"--spec {path}: not valid {path.suffix[1:].upper() or 'JSON'}: "
                         f"{str(exc).splitlines()[0]}") from None
    if not isinstance(spec, dict):
        raise UsageError(f"--spec {path}: expected a table of axes")
    unknown = set(spec) - {"surface", "params", "spin", "method", "resolution", "k"}
    if unknown:
        raise UsageError(f"--spec {path}: unknown key(s) {', '.join(sorted(unknown))} (known: "
                         "surface, params, spin, method, resolution, k)")
    return spec


def run_job(job: Job, hbar: float = 1.0, mass: float = 1.0) -> dict:
    """Solve one job (in a worker); never raises for bad input: the error is the result."""
    from curvedspin.quantum.solve import solve_spectrum

    t0 = time.perf_counter()
    try:
        res = solve_spectrum(_manifold(job.surface, job.params), spin=job.spin,
                             method=job.method, resolution=job.resolution, k=job.k,
                             hbar=hbar, mass=mass, threads=1)   # one thread per worker
    except CurvedspinError as exc:
        return {"status": "error", "error": str(exc), "wall_s": time.perf_counter() - t0}
    except MemoryError:
        return {"status": "error", "error": "out of memory", "wall_s": time.perf_counter() - t0}
    rel = res.relative_error
    return {"status": "ok", "error": "", "dof": res.dof, "resolution": res.resolution,
            "energy": res.eigenvalues.tolist(),
            "exact": None if res.exact is None else res.exact.tolist(),
            "rel_error": None if rel is None else rel.tolist(),
            "assemble_s": res.timings.get("assemble_s"), "solve_s": res.timings.get("solve_s")}


def _rows(job: Job, out: Mapping) -> list[dict]:
    base = {"key": job.key, "surface": job.surface,
            "params": json.dumps(dict(job.params), sort_keys=True), "spin": job.spin,
            "method": job.method, "resolution": "" if job.resolution is None else job.resolution,
            "k": job.k, "status": out["status"], "error": out.get("error", "")}
    if out["status"] != "ok":
        return [{**base, "dof": "", "level": "", "energy": "", "exact": "", "rel_error": "",
                 "assemble_s": "", "solve_s": ""}]
    rows = []
    for n, E in enumerate(out["energy"]):
        rows.append({**base, "resolution": out["resolution"] if out["resolution"] is not None
                     else "", "dof": out["dof"], "level": n, "energy": repr(E),
                     "exact": "" if out["exact"] is None else repr(out["exact"][n]),
                     "rel_error": "" if out["rel_error"] is None else repr(out["rel_error"][n]),
                     "assemble_s": f"{out['assemble_s']:.6f}", "solve_s": f"{out['solve_s']:.6f}"})
    return rows


def read_table(path: Path) -> list[dict]:
    """The rows of an existing sweep CSV (empty list if there is none)."""
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None:
            return []
        missing = set(COLUMNS) - set(reader.fieldnames)
        if missing:
            raise UsageError(f"--out {path} exists but is not a sweep table (no column "
                             f"{sorted(missing)[0]}): choose another file")
        return list(reader)


def _write_table(path: Path, rows: Iterable[dict]) -> None:
    rows = list(rows)

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=COLUMNS)
            w.writeheader()
            w.writerows(rows)

    atomic_write(path, write)


@dataclass
class SweepStats:
    """What a sweep did: jobs in the grid, computed now, reused from the CSV, failed."""

    jobs: int
    computed: int
    reused: int
    failed: int


def run_sweep(jobs: Sequence[Job], out: Path, *, client=None, scheduler: str | None = None,
              workers: int = 2, retry_failed: bool = False, quiet: bool = True,
              hbar: float = 1.0, mass: float = 1.0) -> SweepStats:
    """Run the jobs not yet in ``out`` on ``client`` (or a scheduler address, or a new
    LocalCluster of ``workers`` processes), rewriting the CSV after each finished job."""
    rows = read_table(out)
    by_key: dict[str, list[dict]] = {}
    for r in rows:
        by_key.setdefault(r["key"], []).append(r)
    done = {key for key, rs in by_key.items()
            if not (retry_failed and any(r["status"] != "ok" for r in rs))}
    todo = [j for j in jobs if j.key not in done]
    reused = len(jobs) - len(todo)
    for j in todo:
        by_key.pop(j.key, None)   # a failed job being retried: drop its old rows
    failed = 0
    if todo:
        import logging

        own = client is None
        if own:
            client, cluster = _connect(scheduler, workers)
        try:
            from distributed import as_completed

            # the cluster's shutdown after a Ctrl-C is not the user's news
            logging.getLogger("distributed").setLevel(logging.CRITICAL)

            futures = {client.submit(run_job, j, hbar, mass, pure=False): j for j in todo}
            with progress(len(todo), quiet, "sweep") as bar:
                for fut in as_completed(futures):
                    job = futures[fut]
                    try:
                        result = fut.result()
                    except Exception as exc:   # a worker died, or an unexpected bug
                        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                        result = {"status": "error", "error": f"{type(exc).__name__}: {msg}"}
                    failed += result["status"] != "ok"
                    by_key[job.key] = _rows(job, result)
                    _write_table(out, itertools.chain.from_iterable(by_key.values()))
                    bar.update()
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    elif not out.exists():
        _write_table(out, [])
    return SweepStats(jobs=len(jobs), computed=len(todo), reused=reused, failed=failed)


def _connect(scheduler: str | None, workers: int):
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("curvedspin sweep needs dask.distributed: "
                         "pip install 'curvedspin[sweep]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    import logging

    # the nanny's shutdown chatter ("still alive after 4 seconds, killing") is not news
    logging.getLogger("distributed").setLevel(logging.ERROR)
    _quiet_resource_tracker()
    # the nannies and workers start with Ctrl-C ignored (inherited): the interrupt is the
    # command's to handle, and the cluster is closed by it; workers that also took it would
    # each print a traceback
    with _interrupts_ignored():
        # CRITICAL: a worker's heartbeat failing as the cluster closes (after a Ctrl-C) is
        # logged as an ERROR with a traceback; a job's failure is its row, not a log line
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
    return Client(cluster), cluster


def _quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker with its stderr on /dev/null. It is a process
    of its own, shared by the workers, that outlives an interrupted command: after a second
    Ctrl-C (exit 130 at once, no cluster shutdown) it reported the workers' queues' semaphores
    as "leaked" (two lines on the terminal, after the command's one line); it still cleans
    them up."""
    import os
    import sys

    try:
        from multiprocessing import resource_tracker
    except ImportError:          # pragma: no cover - platforms without it
        return
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stderr.flush()
        saved = os.dup(2)
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            resource_tracker.ensure_running()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)


@contextlib.contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored inside (main thread only; child processes started here inherit it)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def plot_convergence(rows: Sequence[Mapping], path: Path) -> None:
    """Error against unknowns, log-log: the largest relative error of each job, one line per
    (surface, params, spin, method); jobs without an exact spectrum are left out."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series: dict[tuple, dict[int, float]] = {}
    for r in rows:
        if r["status"] != "ok" or not r["rel_error"]:
            continue
        label = (r["surface"], r["params"], r["spin"], r["method"])
        dof = int(r["dof"])
        err = float(r["rel_error"])
        pts = series.setdefault(label, {})
        pts[dof] = max(pts.get(dof, 0.0), err)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (surf, par, spin, meth), pts in sorted(series.items()):
        x = sorted(pts)
        # a zero error (axisym at rounding) cannot sit on a log axis: floor it at 1e-16
        y = [max(pts[d], 1e-16) for d in x]
        extra = "" if par in ("{}", "") else f" {par}"
        ax.loglog(x, y, "o-", label=f"{surf}{extra}, s = {spin}, {meth}")
    ax.set_xlabel("unknowns")
    ax.set_ylabel("max relative error of the levels")
    ax.set_title("curvedspin sweep: convergence")
    ax.grid(True, which="both", alpha=0.3)
    if series:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no job with an exact spectrum", ha="center", transform=ax.transAxes)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="a grid of spectrum jobs through dask.distributed")
    p.add_argument("--spec", type=Path, help="a JSON or TOML file with the axes (surface, "
                   "params, spin, method, resolution, k); the flags below override it")
    p.add_argument("--surface", nargs="+", default=None, help="catalogue surfaces "
                   "(default sphere)")
    p.add_argument("--param", action="append", type=surface_param, default=None,
                   metavar="KEY=VALUE", help="a surface parameter for every job (repeatable)")
    p.add_argument("--spin", nargs="+", default=None, help="spin weights (default 1)")
    p.add_argument("--method", nargs="+", default=None, choices=METHOD_CHOICES,
                   help="discretisations (default mesh)")
    p.add_argument("--resolution", nargs="+", type=int, default=None,
                   help="resolutions (default: the method's default)")
    p.add_argument("--k", type=int, default=None, help="eigenpairs per job (default 10)")
    p.add_argument("--out", type=Path, required=True, help="the tidy table (.csv); an "
                   "existing one is resumed")
    p.add_argument("--plot", type=Path, help="convergence figure (.png, .pdf, .svg)")
    p.add_argument("--scheduler", help="address of a running dask scheduler (default: a "
                   "local cluster)")
    p.add_argument("--workers", type=int, default=2, help="local cluster worker processes "
                   "(default 2)")
    p.add_argument("--retry-failed", action="store_true", help="recompute jobs recorded as "
                   "failed")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _as_list(value) -> list:
    return list(value) if isinstance(value, list | tuple) else [value]


def _check_resolutions(resolutions: Sequence, methods: Sequence[str]) -> None:
    """Every resolution an integer from 1 to the largest any of the sweep's methods takes
    (a global mistake, refused before the cluster starts, not one error row per job)."""
    from curvedspin.quantum.discretisations import _MAX_RESOLUTION

    top = max(v for key, v in _MAX_RESOLUTION.items() if key.split("-")[0] in methods)
    for res in resolutions:
        if res is None:
            continue
        if isinstance(res, bool) or not isinstance(res, int) or not 1 <= res <= top:
            raise UsageError(f"--resolution {str(res)[:40]}: an integer from 1 to {top:,} "
                             f"for method {'/'.join(methods)}")


def run(args: argparse.Namespace) -> int:
    from curvedspin.classical.surfaces import resolve_params
    from curvedspin.quantum.spin import parse_spin

    check_output(args.out, (".csv",), "--out")
    check_output(args.plot, PLOT_FORMATS, "--plot")
    spec = load_spec(args.spec) if args.spec is not None else {}
    surfaces = args.surface or _as_list(spec.get("surface", "sphere"))
    if args.param is not None:
        params = [dict(args.param)]
    else:
        raw = spec.get("params", {})
        params = [dict(p) for p in _as_list(raw)] if raw else [{}]
        if not all(isinstance(p, dict) for p in _as_list(raw or {})):
            raise UsageError("spec: params must be a table or a list of tables")
    spin_defaulted = not args.spin and "spin" not in spec
    spins = [str(s) for s in (args.spin or _as_list(spec.get("spin", "1")))]
    methods = args.method or _as_list(spec.get("method", "mesh"))
    resolutions = args.resolution or _as_list(spec.get("resolution", [None]))
    k = args.k if args.k is not None else spec.get("k", 10)
    for m in methods:
        if m not in METHOD_CHOICES:
            raise UsageError(f"unknown method {m!r} (known: {', '.join(METHOD_CHOICES)})")
    _check_resolutions(resolutions, methods)
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise UsageError(f"--k must be a positive integer, got {k}")
    if args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    for s in spins:
        parse_spin(s)
    check_ranges(spins=spins, k=k)
    if args.workers > MAX_WORKERS:
        raise UsageError(f"--workers {args.workers}: at most {MAX_WORKERS}")
    for surf in surfaces:   # global mistakes fail the command; per-job ones become rows
        for p in params:
            resolve_params(surf, p)
    size = len(surfaces) * len(params) * len(spins) * len(methods) * len(resolutions)
    if size > MAX_JOBS:         # before expanding (and normalising) a huge product
        raise UsageError(f"the sweep has up to {size:,} jobs, more than {MAX_JOBS:,}: fewer "
                         "values on its axes")
    try:
        jobs = expand_grid(surfaces, params, spins, methods, resolutions, k)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"bad sweep axis: {exc}") from None
    if len(jobs) > MAX_JOBS:
        raise UsageError(f"the sweep has {len(jobs):,} jobs, more than {MAX_JOBS:,}: fewer "
                         "values on its axes")
    check_sweep_work(jobs)
    stats = run_sweep(jobs, args.out, scheduler=args.scheduler, workers=args.workers,
                      retry_failed=args.retry_failed, quiet=args.quiet)
    if args.plot is not None:
        rows = read_table(args.out)
        atomic_write(args.plot, lambda tmp: plot_convergence(rows, tmp))
    note_default_spin(args, spin_defaulted, spins[0])
    summary = {"jobs": stats.jobs, "computed": stats.computed, "reused": stats.reused,
               "failed": stats.failed, "out": str(args.out)}
    if args.json:
        print(json_text(summary))
    else:
        print(f"sweep: {stats.jobs} jobs, {stats.computed} computed, {stats.reused} reused "
              f"from {args.out}, {stats.failed} failed")
    return 0

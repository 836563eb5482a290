"""Hostile input (issue 23, item 3): every failure class gives one line on stderr starting
``curvedspin: error:``, exit status 2, nothing written, within 10 seconds.

The classes: mesh files that hung the reader or made meshio sys.exit; formulas of unbounded
size, depth or magnitude and invalid UTF-8; absurd numbers (spins, k, masses, run lengths,
a dt that cannot be used); output targets that cannot be written, a full or closed stdout;
a non-numeric memory-limit variable; Ctrl-C (twice, and in a sweep); non-strict JSON;
library warnings on a refusal; the mode of new files. Most cases run the CLI in-process
(``main(argv)``); stdout, signals and argv bytes need a subprocess.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from curvedspin.cli import main
from curvedspin.commands.common import json_text

CLI = [sys.executable, "-m", "curvedspin.cli"]
FAST = ["--method", "axisym", "--k", "2", "--quiet"]
PACKET = ["--at", "1", "1", "--width", "0.3", "--quiet"]
MESH_FILES = {
    "ply.ply": b"ply\n", "off.off": b"OFF", "empty.ply": b"", "empty.off": b"",
    "empty.stl": b"", "tiny.stl": b"solid\n", "tiny.ply": b"ply\nformat ascii 1.0\n",
    "huge.off": b"OFF\n1000000000 1000000000 0\n0 0 0\n",
    "huge.ply": b"ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\n"
                b"property float y\nproperty float z\nend_header\n0 0 0\n",
    "huge.stl": b"\0" * 80 + (10**9).to_bytes(4, "little") + b"\0" * 50,
    "binary.obj": bytes(range(256)) * 4,
}


def refused(capsys, tmp_path: Path, argv: list[str], match: str = "") -> str:
    """Run ``argv`` in-process: one stderr line ``curvedspin: error: ...`` (containing
    ``match``), status 2, under 10 s, and nothing written in ``tmp_path/out``."""
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    start = time.perf_counter()
    status = main([a.replace("OUT", str(out)) for a in argv])
    elapsed = time.perf_counter() - start
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert status == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("curvedspin: error:"), captured.err
    assert match in lines[0]
    assert list(out.iterdir()) == []
    assert elapsed < 10, elapsed
    return lines[0]


# ------------------------------------------------------------------------- 1. mesh files

@pytest.mark.parametrize("name", sorted(MESH_FILES))
def test_mesh_files_that_hung_or_exited(capsys, tmp_path, name):
    path = tmp_path / name
    path.write_bytes(MESH_FILES[name])
    refused(capsys, tmp_path, ["--mesh", str(path), "--k", "2", "--quiet",
                               "--out", "OUT/x.npz"], name)


# -------------------------------------------------------------------------- 2. formulas

@pytest.mark.parametrize("formula", [
    "0.0/0.0", "sqrt(-1)", "1/0.0", "-" * 900 + "1", "(" * 300 + "1" + ")" * 300,
    "2**64**64", "9**9**9", "(2**60)**60", "((2**64)**64)**64", "exp(exp(exp(10)))",
    "1" + "0" * 400, "1e400", "log(0)", "acos(2)", "x" * 2000, "+".join(["1"] * 400),
    os.fsdecode(b"\xff\xfe1"),
])
def test_formulas_of_unbounded_size_depth_or_magnitude(capsys, tmp_path, formula):
    refused(capsys, tmp_path, ["--param", f"radius={formula}", *FAST, "--out", "OUT/x.npz"])


@pytest.mark.parametrize("flag, formula", [
    ("--potential", "exp(exp(exp(10)))*x"), ("--potential", "x**64**64"),
    ("--field", "(x**64)**64**2"), ("--potential", os.fsdecode(b"x+\xff")),
])
def test_field_formulas(capsys, tmp_path, flag, formula):
    refused(capsys, tmp_path, [flag, formula, *FAST, "--out", "OUT/x.npz"])


def test_invalid_utf8_argv_from_a_subprocess(tmp_path):
    """argv bytes that are not UTF-8 (a real process, not a decoded string)."""
    proc = subprocess.run([os.fsencode(a) for a in CLI] + [b"--param", b"radius=1\xff", *[
        a.encode() for a in FAST]], capture_output=True, timeout=30)
    lines = proc.stderr.decode(errors="replace").splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("curvedspin: error:")


# --------------------------------------------------------------------------- 3. numbers

@pytest.mark.parametrize("argv, match", [
    (["--spin", "1e20", *FAST], "--spin"),
    (["--spin", "1e400", *FAST], "--spin"),
    (["--k", str(10**9), "--quiet"], "--k"),
    (["--method", "axisym", "--k", str(10**8), "--quiet"], "--k"),
    (["--method", "axisym", "--resolution", str(10**8), "--k", "2", "--quiet"], "resolution"),
    (["--mass", "1e-300", *FAST], "--mass"),
    (["--hbar", "1e-60", "--mass", "1e60", *FAST], "ħ²/m"),
    (["evolve", *PACKET, "--t-end", "1e12"], "--t-end"),
    (["evolve", *PACKET, "--t-end", "1", "--mass", "1e-300"], "--mass"),
    (["evolve", *PACKET, "--t-end", "1", "--dt", "1e-300"], "dt = 1e-300"),
    (["evolve", *PACKET, "--t-end", "1", "--dt", "0.01", "--propagator", "chebyshev"],
     "--dt"),
    (["evolve", *PACKET, "--t-end", "1", "--samples", str(10**9)], "--samples"),
    (["classical", "--spin", "1", "--heading", "0", "--at", "1", "1", "--t-end", "1e12",
      "--quiet"], "--t-end"),
    (["classical", "--spin", "1e20", "--heading", "0", "--at", "1", "1", "--t-end", "1",
      "--quiet"], "--spin"),
    (["classical", "--spin", "1", "--heading", "0", "--at", "1", "1", "--t-end", "1",
      "--mass", "1e-300", "--quiet"], "--mass"),
    (["compare", "--at", "1", "1", "--width", "0.3", "--t-end", "1e12", "--quiet"],
     "--t-end"),
    # found by trying: hangs, and refusals whose message printed a 300-digit number
    (["--flux", "1e300", *FAST], "--flux"),
    (["--flux", "1000", *FAST], "--flux"),
    (["--field", "1e300", *FAST], "--field"),
    (["evolve", *PACKET, "--t-end", "1e5"], "--t-end"),
    (["--threads", "100000", *FAST], "--threads"),
    (["--space", "s3", "--method", "grid", "--resolution", "100000", "--k", "2", "--quiet"],
     "resolution"),
    (["evolve", *PACKET, "--t-end", "1", "--width", "1e300"], "--width"),
    (["compare", "--at", "1", "1", "--width", "0.3", "--t-end", "1", "--wavenumber",
      "1e300", "--quiet"], "--wavenumber"),
    (["classical", "--spin", "1", "--heading", "0", "--speed", "1e300", "--at", "1", "1",
      "--t-end", "1", "--quiet"], "--speed"),

    (["compare", "--at", "1", "1", "--width", "0.3", "--t-end", "1", "--ensemble",
      str(10**9), "--quiet"], "--ensemble"),
    # a fresh robustness run: a 3D space's radius whose square underflows (a traceback)
    (["--space", "s3", "--param", "radius=1e-300", "--k", "2", "--quiet"], "radius"),
    (["--space", "berger", "--param", "eps=1e300", "--k", "2", "--quiet"], "eps"),
    # and a heading whose direction is rounding noise (accepted before)
    (["classical", "--spin", "1", "--heading", "1e308", "--speed", "1", "--at", "1", "1",
      "--t-end", "1", "--quiet"], "--heading"),
])
def test_absurd_numbers_are_refused_before_any_work(capsys, tmp_path, argv, match):
    refused(capsys, tmp_path, [*argv, "--out", "OUT/x.npz"], match)


# ---------------------------------------------------------------------------- 4. output

def test_output_targets(capsys, tmp_path):
    (tmp_path / "dir.npz").mkdir()
    status = main([*FAST, "--out", str(tmp_path / "dir.npz")])
    err = capsys.readouterr().err.splitlines()
    assert status == 2 and len(err) == 1 and "is a directory" in err[0]
    full = tmp_path / "full.npz"
    full.symlink_to("/dev/full")
    refused(capsys, tmp_path, [*FAST, "--out", str(full)], "not a regular file")


@pytest.mark.parametrize("redirect", ["full", "closed"])
def test_a_full_or_closed_stdout(redirect):
    """``curvedspin --json > /dev/full``: one line and status 2; a closed stdout: quiet."""
    stdout = open("/dev/full", "w") if redirect == "full" else subprocess.DEVNULL  # noqa: SIM115
    try:
        if redirect == "closed":
            proc = subprocess.run(["/bin/sh", "-c", " ".join([*CLI, "--json", *FAST])
                                   + " >&-"], capture_output=True, timeout=60)
        else:
            # without --quiet: the note of the defaulted spin must not make a second line
            proc = subprocess.run([*CLI, "--json", *FAST[:-1]], stdout=stdout,
                                  stderr=subprocess.PIPE, timeout=60)
    finally:
        if redirect == "full":
            stdout.close()
    err = proc.stderr.decode()
    assert "Traceback" not in err and "Exception ignored" not in err, err
    if redirect == "full":
        assert proc.returncode == 2 and err.splitlines() == [
            "curvedspin: error: cannot write to standard output: No space left on device"]
    else:
        assert proc.returncode in (0, 2) and len(err.splitlines()) <= 1


@pytest.mark.parametrize("value", ["lots", "nan", "-1", "2GB", ""])
def test_a_non_numeric_memory_limit(capsys, tmp_path, monkeypatch, value):
    monkeypatch.setenv("CURVEDSPIN_MEMORY_LIMIT", value)
    refused(capsys, tmp_path, [*FAST, "--out", "OUT/x.npz"], "CURVEDSPIN_MEMORY_LIMIT")


def test_new_files_get_the_umask_mode(tmp_path):
    for mask, mode in ((0o022, 0o644), (0o027, 0o640)):
        old = os.umask(mask)
        try:
            assert main([*FAST, "--out", str(tmp_path / f"m{mask:o}.npz")]) == 0
        finally:
            os.umask(old)
        assert stat.S_IMODE((tmp_path / f"m{mask:o}.npz").stat().st_mode) == mode


# ------------------------------------------------------------------------ 5. interrupts

LONG = [*CLI, "--method", "mesh", "--resolution", "7", "--k", "40", "--quiet"]


def _interrupt(argv, times: int, wait: float, gap: float = 0.05, cwd=None):
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd)
    time.sleep(wait)
    assert proc.poll() is None, proc.communicate()
    for i in range(times):
        if i:
            time.sleep(gap)
        proc.send_signal(signal.SIGINT)
    start = time.perf_counter()
    out, err = proc.communicate(timeout=60)
    return proc.returncode, err.decode(), time.perf_counter() - start


@pytest.mark.parametrize("gap", [0.02, 0.5])
def test_a_second_ctrl_c_ends_cleanly(gap):
    status, err, elapsed = _interrupt(LONG, 2, wait=4, gap=gap)
    assert status == 130, (status, err)              # an exit, not death by the signal
    assert "Traceback" not in err and err.splitlines() == ["curvedspin: interrupted"]
    assert elapsed < 10


def test_ctrl_c_in_a_sweep_prints_no_worker_tracebacks(tmp_path):
    argv = [*CLI, "sweep", "--surface", "sphere", "--spin", "0", "1", "2", "--method", "mesh",
            "--resolution", "7", "--k", "30", "--out", str(tmp_path / "s.csv"), "--quiet"]
    status, err, elapsed = _interrupt(argv, 1, wait=10)
    assert status == 130, (status, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.splitlines() == ["curvedspin: interrupted"]
    assert elapsed < 20


@pytest.mark.slow
def test_a_second_ctrl_c_in_a_sweep_is_quiet_and_leaves_no_workers(tmp_path):
    """Two Ctrl-C while a dask sweep runs jobs (the second while the cluster is closing):
    exit 130, the one line, no worker traceback or distributed log line, and no worker
    process left running once the command has exited. The signals are sent once the first
    job has written the CSV, so the cluster is up (its start-up runs with Ctrl-C ignored,
    for the workers to inherit)."""
    psutil = pytest.importorskip("psutil")
    pytest.importorskip("distributed")
    table = tmp_path / "s.csv"
    argv = [*CLI, "sweep", "--surface", "sphere", "--spin", "0", "1", "2", "--method", "mesh",
            "--resolution", "7", "--k", "30", "--out", str(table), "--quiet"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    while not table.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    children = psutil.Process(proc.pid).children(recursive=True)
    assert proc.poll() is None and len(children) >= 2, proc.communicate()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    err = err.decode()
    assert proc.returncode == 130, (proc.returncode, err)
    assert err.splitlines() == ["curvedspin: interrupted"], err
    # the nannies watch their parent and stop their workers: the heartbeat's time
    _, alive = psutil.wait_procs(children, timeout=15)
    assert not alive, alive


@pytest.mark.parametrize("content", [b"\xff\xfe\x00binary", bytes(range(256)),
                                     b"[" * 100_000, b"{}" + b" " * (2 << 20)])
def test_binary_or_huge_sweep_specifications(capsys, tmp_path, content):
    spec = tmp_path / "spec.json"
    spec.write_bytes(content)
    refused(capsys, tmp_path, ["sweep", "--spec", str(spec), "--out", "OUT/s.csv"], "--spec")


def test_absurd_sweep_specifications(capsys, tmp_path):
    spec = tmp_path / "spec.json"
    for text, match in (('{"spin": ["1e20"]}', "--spin"), ('{"k": 1000000000}', "--k"),
                        ('{"resolution": [' + ",".join(map(str, range(1, 2001))) + '],'
                         ' "spin": [' + ",".join(map(str, range(60))) + ']}', "jobs")):
        spec.write_text(text)
        refused(capsys, tmp_path, ["sweep", "--spec", str(spec), "--out", "OUT/s.csv"],
                match)
    refused(capsys, tmp_path, ["sweep", "--surface", "sphere", "--workers", "100000",
                               "--out", "OUT/s.csv"], "--workers")
    # a resolution no method takes is the sweep's mistake, not one error row per job
    for text in ('{"resolution": [-5]}', '{"resolution": [1.5], "method": "grid"}',
                 '{"resolution": [1e308]}'):
        spec.write_text(text)
        refused(capsys, tmp_path, ["sweep", "--spec", str(spec), "--out", "OUT/s.csv"],
                "--resolution")


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_sweep_specifications_that_are_not_regular_files(capsys, tmp_path, kind):
    """A fifo or /dev/zero would be read for ever: refused before reading."""
    path = {"device": Path("/dev/zero"), "fifo": tmp_path / "spec.json",
            "directory": tmp_path / "d.json"}[kind]
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    refused(capsys, tmp_path, ["sweep", "--spec", str(path), "--out", "OUT/s.csv"],
            "--spec")


# ---------------------------------------------------------------------- 6. strict JSON

def test_json_text_maps_nan_and_inf_to_null():
    import numpy as np

    obj = {"a": float("nan"), "b": [1.0, float("inf"), np.float64("-inf")],
           "c": np.array([np.nan, 2.0]), "d": (np.int64(3), "x")}
    text = json_text(obj)
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": [None, 2.0],
                                "d": [3, "x"]}


def _strict_loads(text: str):
    def refuse(token):
        raise AssertionError(f"{token} in --json output")
    return json.loads(text, parse_constant=refuse)


def test_extrapolate_json_is_strict(capsys):
    argv = ["--extrapolate", "2", "--method", "grid", "--resolution", "16", "--k", "4",
            "--spin", "0", "--json", "--quiet"]
    assert main(argv) == 0
    _strict_loads(capsys.readouterr().out)


def test_every_command_routes_json_through_the_helper():
    """No --json object is printed by json.dumps directly (it allows NaN)."""
    commands = Path(__file__).parents[2] / "curvedspin" / "commands"
    for path in sorted(commands.glob("*.py")):
        for line in path.read_text().splitlines():
            assert not ("print(" in line and "json.dumps" in line), (path.name, line)


# -------------------------------------------------------------------------- 7. warnings

def test_library_warnings_do_not_lengthen_a_refusal(capsys, tmp_path, monkeypatch):
    import numpy as np

    from curvedspin.classical.errors import InputError
    from curvedspin.commands import eigs

    def run(args):
        with np.errstate(all="warn"):
            np.array([1.0]) / np.array([0.0])             # RuntimeWarning from numpy
        warnings.warn("a scipy-like warning", RuntimeWarning, stacklevel=1)
        raise InputError("refused after warnings")

    monkeypatch.setattr(eigs, "run", run)
    assert refused(capsys, tmp_path, ["--quiet"], "refused after warnings")


def test_library_warnings_of_a_successful_run_are_one_line_each(capsys, monkeypatch):
    from curvedspin.commands import eigs

    def run(args):
        warnings.warn("first\nsecond line", RuntimeWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(eigs, "run", run)
    assert main(["--quiet"]) == 0
    assert capsys.readouterr().err.splitlines() == ["curvedspin: warning: first second line"]


@pytest.mark.parametrize("argv", [
    # cn: its factorisation is the memory under test (the default propagator's work
    # estimate refuses this grid first, on its products)
    ["evolve", "--at", "1", "0.5", "--width", "0.2", "--t-end", "0.01", "--samples", "3",
     "--resolution", "2048", "--propagator", "cn"],
    ["evolve", "--at", "1", "0.5", "--width", "0.2", "--t-end", "0.01", "--samples", "3",
     "--method", "mesh", "--resolution", "12"],
    ["compare", "--at", "1", "0.5", "--width", "0.2", "--wavenumber", "5", "--t-end", "0.01",
     "--samples", "5", "--method", "grid", "--propagator", "cn", "--resolution", "2048"],
])
def test_evolution_memory_is_estimated_before_the_work(capsys, tmp_path, argv):
    """evolve and compare refuse, with the numbers, a factorisation or a set of recorded
    states that would not fit, before building anything (the eigen-solver's estimate)."""
    import time as _time

    from curvedspin.cli import main as _main

    out_file = tmp_path / "run.npz"
    t0 = _time.perf_counter()
    code = _main([*argv, "--out", str(out_file), "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and "GiB" in err, err
    assert _time.perf_counter() - t0 < 10 and not out_file.exists()

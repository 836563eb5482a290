"""``curvedspin evolve``: outputs (npz / JSON keys), propagators, bad input → one line, exit 2."""

import json
import math

import numpy as np
import pytest

from curvedspin.cli import SUBCOMMANDS, main

BASE = ["evolve", "--at", "1.2", "0.5", "--heading", "0.3", "--wavenumber", "3",
        "--width", "0.3", "--t-end", "0.5", "--samples", "6", "--quiet"]
SUMMARY_KEYS = {"surface", "params", "spin", "method", "propagator", "resolution", "dof",
                "t_end", "samples", "dt", "norm_drift", "energy_drift", "energy",
                "final_centroid", "final_centroid_surface", "timings",
                "propagator_requested", "tolerance", "error_estimate", "work"}


def test_registered_after_eigs():
    assert list(SUBCOMMANDS)[0] == "eigs" and "evolve" in SUBCOMMANDS


def test_json_and_npz(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main([*BASE, "--resolution", "32", "--spin", "1", "--json", "--out", str(out),
                 "--snapshots", "3"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert SUMMARY_KEYS <= set(summary)
    # the default: auto, which ran Chebyshev at its 1e-8 target; the norm of a state off by
    # δ is off by at most 2δ + δ², and the energy's relative drift by as much again
    assert summary["method"] == "grid" and summary["propagator"] == "chebyshev"
    assert summary["propagator_requested"] == "auto" and summary["tolerance"] == 1e-8
    est = summary["error_estimate"]
    assert 0 < est <= 1e-8
    assert summary["norm_drift"] <= 2 * est + 1e-12
    assert summary["work"]["kind"] == "products" and summary["work"]["done"] > 0
    assert {"setup_s", "evolve_s", "total_s"} <= set(summary["timings"])
    d = np.load(out)
    for key in ("t", "centroid_xyz", "norm", "energy", "density", "snapshot_t", "xyz"):
        assert key in d.files
    assert np.allclose(d["t"], np.linspace(0, 0.5, 6))
    assert d["centroid_xyz"].shape == (6, 3)
    assert d["density"].shape == (3, d["xyz"].shape[0])
    assert captured.err == ""


def test_cn_as_before(capsys):
    """--propagator cn: Crank–Nicolson at its old default step (a Cayley step: unitary and
    energy-conserving to rounding), recorded as requested and used."""
    assert main([*BASE, "--resolution", "32", "--spin", "1", "--json",
                 "--propagator", "cn"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["propagator"] == summary["propagator_requested"] == "cn"
    assert summary["norm_drift"] < 1e-12 and summary["energy_drift"] < 1e-12
    assert summary["tolerance"] is None and summary["dt"] > 0


def test_save_states_round_trip(tmp_path, capsys):
    """--save-states: one row per sample, in the node order and normalisation of density
    (|ψ|² per node) and xyz, and Σ M|ψ|² (recomputed from the bundle) is the recorded norm."""
    from curvedspin.classical.surfaces import sphere
    from curvedspin.quantum.discretisations import grid_bundle

    out = tmp_path / "s.npz"
    assert main([*BASE, "--resolution", "16", "--spin", "1", "--snapshots", "3",
                 "--save-states", "--tolerance", "1e-10", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    d = np.load(out)
    states = d["states"]
    assert states.shape == (6, d["xyz"].shape[0]) and states.dtype == complex
    snap = [int(np.argmin(abs(d["t"] - t))) for t in d["snapshot_t"]]
    assert np.array_equal(abs(states[snap]) ** 2, d["density"])
    b = grid_bundle(sphere(1.0), 16)
    mass = b.mass if b.dirichlet is None else b.mass[~b.dirichlet]
    assert np.allclose((abs(states) ** 2) @ mass, d["norm"], rtol=0, atol=1e-14)
    assert summary["error_estimate"] <= 1e-10


def test_save_states_memory_is_refused_before_work(tmp_path, capsys, monkeypatch):
    """2,000 samples × 8,192 unknowns × 16 bytes = 262 MB of states against a 100 MB limit:
    one line with the numbers, no file."""
    monkeypatch.setenv("CURVEDSPIN_MEMORY_LIMIT", "1e8")
    out = tmp_path / "never.npz"
    argv = [*BASE[:-3], "--samples", "2000", "--quiet", "--resolution", "64",
            "--save-states", "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "saved states" in err and "GiB" in err
    assert not out.exists()


def test_predicted_work_is_refused_in_under_a_second(tmp_path, capsys, monkeypatch):
    """A run whose predicted products exceed CURVEDSPIN_WORK_LIMIT: refused with the
    numbers and what to lower, before the propagation, in well under a second once the
    modules are imported (measured 0.16-0.4 s on a loaded machine; a mesh file: a catalogue
    surface spends its first seconds deriving its geometry in sympy)."""
    import time

    from curvedspin.quantum.discretisations.mesh import icosphere
    from curvedspin.quantum.discretisations.meshfiles import write_mesh

    obj, out = tmp_path / "ico.obj", tmp_path / "never.npz"
    write_mesh(obj, icosphere(3))
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", "1e9")
    argv = ["evolve", "--mesh", str(obj), "--at", "1", "0", "0", "--wavenumber", "3",
            "--width", "0.4", "--t-end", "1000", "--quiet", "--out", str(out)]
    assert main(argv) == 2       # once for the imports (sympy's alone take ~1 s)
    capsys.readouterr()
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 1.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "CURVEDSPIN_WORK_LIMIT" in err and "--t-end" in err
    assert "flops" in err and not out.exists()


def test_save_states_needs_an_output_file(capsys):
    assert main([*BASE, "--resolution", "16", "--save-states"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "give --out" in err and "Traceback" not in err


def test_chebyshev_on_a_mesh_text_report(capsys):
    assert main([*BASE, "--method", "mesh", "--resolution", "3", "--propagator",
                 "chebyshev"]) == 0
    text = capsys.readouterr().out
    assert "mesh (642 unknowns), propagator chebyshev" in text
    assert "norm drift" in text


def test_krylov_matches_chebyshev(capsys):
    """--propagator krylov (state converged to 1e-6) and chebyshev (1e-12) on one packet."""
    runs = []
    for prop in ("krylov", "chebyshev"):
        assert main([*BASE, "--resolution", "16", "--propagator", prop, "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0]["propagator"] == "krylov" and runs[0]["norm_drift"] < 1e-10
    assert np.allclose(runs[0]["final_centroid"], runs[1]["final_centroid"], atol=1e-5)


def test_exact_half_integer_packet_across_the_seam(capsys):
    """A half-integer packet centred on φ = 0 (the chart's seam): the exact propagator's
    windows are centred on the packet, so nothing is lost to the sign jump."""
    argv = ["evolve", "--at", "1.2", "0.0", "--spin", "1/2", "--wavenumber", "3",
            "--width", "0.3", "--t-end", "0.3", "--samples", "3", "--propagator", "exact",
            "--json", "--quiet"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "capture" not in captured.err
    assert json.loads(captured.out)["norm_drift"] < 1e-10


def test_exact_propagator_plot_and_movie(tmp_path, capsys):
    png, gif = tmp_path / "d.png", tmp_path / "d.gif"
    argv = ["evolve", "--at", "1.2", "0.5", "--wavenumber", "2", "--width", "0.4",
            "--t-end", "0.5", "--samples", "4", "--snapshots", "3", "--propagator", "exact",
            "--spin", "1/2", "--json", "--plot", str(png), "--movie", str(gif), "--quiet"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["method"] == "axisym" and summary["norm_drift"] < 1e-10
    assert png.stat().st_size > 1000 and gif.stat().st_size > 1000


@pytest.mark.parametrize("extra, message", [
    (["--width", "0"], "--width must be positive"),
    (["--width", "-0.1"], "--width must be positive"),
    (["--dt", "0"], "dt must be positive"),
    (["--dt", "1"], "larger than t-end"),
    (["--t-end", "-1"], "t-end must be positive"),
    (["--samples", "1"], "samples must be an integer"),
    (["--at", "4", "0.5"], "off the surface"),
    (["--wavenumber", "400"], "too large for this resolution"),
    (["--movie", "x.mp4"], "ffmpeg"),
    (["--movie", "x.avi"], "must end in"),
    (["--propagator", "exact", "--surface", "graph"], "surface of revolution"),
    (["--mesh", "x.obj"], "no such file"),
    (["--mesh", "tet.obj"], "takes a point X Y Z"),
    (["--at", "0", "0", "1"], "two surface coordinates"),
    (["--tolerance", "0"], "--tolerance 0"),
    (["--tolerance", "-1e-8"], "--tolerance"),
    (["--tolerance", "nan"], "--tolerance"),
    (["--tolerance", "1"], "--tolerance 1"),
    (["--tolerance", "1e-20"], "1e-14"),
    (["--tolerance", "1e-8", "--propagator", "cn"], "not used by --propagator cn"),
    (["--tolerance", "1e-8", "--dt", "0.01"], "not both"),
])
def test_bad_input_is_one_line(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.setattr("shutil.which", lambda name: None)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tet.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                                      "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
    out = tmp_path / "never.npz"
    assert main([*BASE, "--resolution", "16", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def test_mesh_file(tmp_path, capsys):
    """A mesh file: the centre is a point in R³ projected onto the mesh; heading and motion
    agree with the same packet on --surface sphere (its chart centre (1.2, 0.5))."""
    from curvedspin.quantum.discretisations.mesh import icosphere
    from curvedspin.quantum.discretisations.meshfiles import write_mesh

    obj, out = tmp_path / "ico.obj", tmp_path / "m.npz"
    write_mesh(obj, icosphere(4))
    t, p = 1.2, 0.5
    at = [f"{x:.12f}" for x in (math.sin(t) * math.cos(p), math.sin(t) * math.sin(p),
                                math.cos(t))]
    tail = ["--heading", "0.3", "--wavenumber", "3", "--width", "0.3", "--t-end", "0.5",
            "--samples", "6", "--quiet", "--propagator", "chebyshev", "--json"]
    assert main(["evolve", "--mesh", str(obj), "--at", *at, *tail, "--out", str(out)]) == 0
    mesh_run = json.loads(capsys.readouterr().out)
    assert mesh_run["surface"] == "ico.obj" and mesh_run["dof"] == 2562
    assert mesh_run["norm_drift"] < 1e-12
    d = np.load(out)
    assert {"t", "centroid_xyz", "norm", "energy", "density", "xyz", "faces"} <= set(d.files)
    assert main(["evolve", "--at", str(t), str(p), "--method", "mesh", "--resolution", "4",
                 *tail]) == 0
    surface_run = json.loads(capsys.readouterr().out)
    # same icosphere, centre within one edge: the final centroids agree to O(h²) of the
    # chart-vs-flat-triangle centre offset (measured 3e-4)
    assert np.allclose(mesh_run["final_centroid"], surface_run["final_centroid"], atol=3e-3)

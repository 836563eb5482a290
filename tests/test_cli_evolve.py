"""``curvedspin evolve``: outputs (npz / JSON keys), propagators, bad input → one line, exit 2."""

import json

import numpy as np
import pytest

from quantum.cli import SUBCOMMANDS, main

BASE = ["evolve", "--at", "1.2", "0.5", "--heading", "0.3", "--wavenumber", "3",
        "--width", "0.3", "--t-end", "0.5", "--samples", "6", "--quiet"]
SUMMARY_KEYS = {"surface", "params", "spin", "method", "propagator", "resolution", "dof",
                "t_end", "samples", "dt", "norm_drift", "energy_drift", "energy",
                "final_centroid", "final_centroid_surface", "timings"}


def test_registered_after_eigs():
    assert list(SUBCOMMANDS)[0] == "eigs" and "evolve" in SUBCOMMANDS


def test_json_and_npz(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main([*BASE, "--resolution", "32", "--spin", "1", "--json", "--out", str(out),
                 "--snapshots", "3"]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert SUMMARY_KEYS <= set(summary)
    assert summary["method"] == "grid" and summary["propagator"] == "cn"
    assert summary["norm_drift"] < 1e-12 and summary["energy_drift"] < 1e-12
    assert {"setup_s", "evolve_s", "total_s"} <= set(summary["timings"])
    d = np.load(out)
    for key in ("t", "centroid_xyz", "norm", "energy", "density", "snapshot_t", "xyz"):
        assert key in d.files
    assert np.allclose(d["t"], np.linspace(0, 0.5, 6))
    assert d["centroid_xyz"].shape == (6, 3)
    assert d["density"].shape == (3, d["xyz"].shape[0])
    assert captured.err == ""


def test_chebyshev_on_a_mesh_text_report(capsys):
    assert main([*BASE, "--method", "mesh", "--resolution", "3", "--propagator",
                 "chebyshev"]) == 0
    text = capsys.readouterr().out
    assert "mesh (642 unknowns), propagator chebyshev" in text
    assert "norm drift" in text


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
    (["--mesh", "x.obj"], "surface coordinates"),
])
def test_bad_input_is_one_line(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.setattr("shutil.which", lambda name: None)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "never.npz"
    assert main([*BASE, "--resolution", "16", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()

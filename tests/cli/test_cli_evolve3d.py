"""`curvedspin evolve --space`: the 3D contract (JSON and npz keys), plot, text, bad input."""

import json

import numpy as np
import pytest

from curvedspin.cli import main

S3 = ["evolve", "--space", "s3", "--spin", "1/2", "--at", "0.7", "1", "2", "--wavevector",
      "2", "0", "0", "--spin-direction", "1", "0", "1", "--width", "0.3", "--t-end", "0.2",
      "--samples", "3", "--quiet"]
SUMMARY_KEYS = {"surface", "space", "dimension", "params", "spin", "method", "propagator",
                "resolution", "dof", "t_end", "samples", "dt", "norm_drift", "energy_drift",
                "energy", "final_centroid", "initial_spin", "final_spin", "spin_frame",
                "timings"}
NPZ_KEYS = {"t", "norm", "energy", "centroid", "spin_expectation", "at", "wavevector",
            "spin_direction", "spin", "dof"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_spectral_json_and_npz(tmp_path, capsys):
    npz = tmp_path / "s3.npz"
    code, out, err = run(capsys, *S3, "--json", "--out", str(npz))
    assert code == 0 and err == ""
    obj = json.loads(out)
    assert SUMMARY_KEYS | {"captured_norm", "a_max", "basis_size", "quadrature",
                           "spin_direction_frame"} <= set(obj)
    assert obj["dimension"] == 3 and obj["space"] == "s3" and obj["method"] == "spectral"
    assert obj["propagator"] == "eigenbasis" and obj["spin"] == "1/2" and obj["dt"] is None
    assert obj["captured_norm"] >= 1 - 1e-6 and obj["norm_drift"] < 1e-13
    assert {"setup_s", "evolve_s", "total_s"} <= set(obj["timings"])
    assert len(obj["final_centroid"]) == 4 and obj["spin_frame"] == "right-invariant"
    d = np.load(npz)
    assert NPZ_KEYS <= set(d.files)
    assert np.allclose(d["t"], [0, 0.1, 0.2]) and d["centroid"].shape == (3, 4)
    assert d["spin_expectation"].shape == (3, 3) and float(d["spin"]) == 0.5
    assert np.allclose(d["spin_direction"], np.array([1, 0, 1]) / np.sqrt(2))
    assert int(d["dof"]) == obj["dof"] == obj["basis_size"]


def test_grid_npz_plot_and_text(tmp_path, capsys):
    npz, png = tmp_path / "g.npz", tmp_path / "g.png"
    argv = ["evolve", "--space", "s3", "--spin", "1", "--at", "0.7", "1", "2", "--wavevector",
            "1", "1", "0", "--width", "0.3", "--t-end", "0.1", "--samples", "2", "--method",
            "grid", "--resolution", "6", "--quiet"]
    code, out, _ = run(capsys, *argv, "--out", str(npz), "--plot", str(png))
    assert code == 0
    assert "s3, spin j = 1, grid (10368 unknowns), propagator bloch" in out
    assert "grid 6x24x24 cells" in out and "⟨S⟩ (right-invariant frame)" in out
    d = np.load(npz)
    assert NPZ_KEYS <= set(d.files) and d["centroid"].shape == (2, 4)
    assert int(d["dof"]) == 6 * 24 * 24 * 3
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, _ = run(capsys, *argv, "--propagator", "cn", "--resolution", "4", "--json")
    obj = json.loads(out)
    assert code == 0 and obj["propagator"] == "cn" and obj["dt"] > 0
    assert obj["shape"] == [4, 16, 16] and obj["reduced_axes"] == []
    assert SUMMARY_KEYS <= set(obj) and obj["energy_drift"] < 1e-12


def test_default_spin_is_named(capsys):
    argv = [a for a in S3 if a not in ("--spin", "1/2", "--quiet")]
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0 and json.loads(out)["spin"] == "0"
    assert "spin s = 0 (the default" in err


@pytest.mark.parametrize("change, message", [
    ({"--spin": ["0"], "--spin=-1/2": []}, "j ≥ 0"),
    ({"--spin": ["1/3"]}, "half-integer"),
    ({"--wavevector": ["0", "0", "0"]}, "wave vector must be nonzero"),
    ({"--wavevector": ["1", "2"]}, "--wavevector takes three numbers"),
    ({"--wavevector": ["nan", "0", "0"]}, "unknown name 'nan'"),
    ({"--spin-direction": ["0", "0", "0"]}, "spin direction must be a nonzero"),
    ({"--spin-direction": ["1", "0", "0", "1"]}, "--spin-direction takes three numbers"),
    ({"--at": ["2", "1", "2"]}, "outside the chart"),
    ({"--at": ["0", "1", "2"]}, "on an axis"),
    ({"--at": ["0.7", "1"]}, "--at takes three numbers"),
    ({"--width": ["0.5"]}, "too large"),
    ({"--width": ["0"]}, "--width must be positive"),
    ({"--method": ["mesh"]}, "spectral or grid"),
    ({"--propagator": ["exact"]}, "surfaces of revolution"),
    ({"--propagator": ["cn"]}, "does not apply"),
    ({"--resolution": ["8"]}, "does not apply to the spectral"),
    ({"--heading": ["1"]}, "not --heading"),
    ({"--movie": ["x.gif"]}, "--movie is for surfaces"),
    ({"--surface": ["torus"]}, "one of --space, --surface or --mesh"),
    ({"--space": ["t3"], "--method": ["spectral"]}, "no spectral basis for packets"),
    ({"--space": ["s2xs1"], "--at": ["0.3", "1", "2"]}, "does not fit in the chart"),
    ({"--method": ["grid"], "--resolution": ["2"]}, "--resolution must be an integer ≥ 3"),
    ({"--spin-structure": ["pa"]}, "spin structure"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, monkeypatch, change, message):
    monkeypatch.chdir(tmp_path)
    argv = list(S3)
    for flag, values in change.items():
        if flag in argv:
            i = argv.index(flag)
            n = 1
            while i + n < len(argv) and not argv[i + n].startswith("--"):
                n += 1
            argv[i + 1:i + n] = values
        else:
            argv += [flag, *values]
    code, out, err = run(capsys, *argv, "--out", "x.npz", "--plot", "x.png")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("curvedspin: error: ")
    assert message in err
    assert "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == []            # nothing written


@pytest.mark.parametrize("argv, message", [
    (["--wavevector", "1", "0", "0"], "for 3D spaces (--space)"),
    (["--spin-direction", "1", "0", "0"], "for 3D spaces (--space)"),
    (["--method", "spectral"], "for 3D spaces"),
    (["--propagator", "bloch"], "for 3D spaces"),
])
def test_3d_flags_refused_on_surfaces(capsys, argv, message):
    code, out, err = run(capsys, "evolve", "--at", "1.2", "0.5", "--width", "0.3", "--t-end",
                         "0.1", "--quiet", *argv)
    assert code == 2 and message in err and out == ""


def test_space_naming_a_surface_runs_the_surface(capsys):
    code, out, _ = run(capsys, "evolve", "--space", "sphere", "--at", "1.2", "0.5",
                       "--wavenumber", "2", "--width", "0.4", "--t-end", "0.1", "--samples",
                       "2", "--resolution", "16", "--json", "--quiet")
    obj = json.loads(out)
    assert code == 0 and obj["surface"] == "sphere"
    assert obj["propagator_requested"] == "auto" and "dimension" not in obj

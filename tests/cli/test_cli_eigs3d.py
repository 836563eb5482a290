"""`curvedspin eigs --space`: the 3D contract (JSON and npz keys), plots, bad input."""

import json

import numpy as np
import pytest

from curvedspin.cli import main

GRID = ["--method", "grid", "--resolution", "8", "--quiet"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_contract_3d(capsys):
    code, out, err = run(capsys, "eigs", "--space", "s3", "--param", "radius=2", "--spin",
                         "1/2", "--method", "spectral", "--k", "12", "--json", "--quiet")
    assert code == 0 and err == ""
    obj = json.loads(out)
    assert set(obj) >= {"surface", "params", "spin", "method", "resolution", "dof",
                        "eigenvalues", "exact", "multiplets", "timings", "spin_structure",
                        "dimension", "space"}
    assert obj["dimension"] == 3 and obj["space"] == "s3" and obj["method"] == "spectral"
    assert obj["params"] == {"radius": 2.0} and obj["spin"] == "1/2"
    # j = 1/2 on S³ of radius 2: (k + 3/2)²/R² − 6/(4R²) halved: 3/32, then 19/32
    assert obj["eigenvalues"][0] == pytest.approx(3 / 32, rel=1e-12)
    assert [m["multiplicity"] for m in obj["multiplets"]] == [4, 8]   # the 12-fold cut at 8
    code, out, _ = run(capsys, "eigs", "--space", "berger", "--spin", "1", "--k", "6",
                       "--json", *GRID)
    obj = json.loads(out)
    assert obj["method"] == "grid" and obj["resolution"] == 8 and obj["dimension"] == 3
    # ξ-lines up to 2.31 times longer than the η-lines (ε = 0.5): 3 × 8 cells across them
    assert obj["shape"] == [8, 24, 24] and obj["reduced_axes"] == [1, 2]
    assert obj["dof"] == 8 * 24 * 24 * 3 and len(obj["exact"]) == 6


def test_surfaces_keep_their_keys_and_space_accepts_them(capsys):
    code, out, _ = run(capsys, "--space", "sphere", "--k", "3", "--json", "--quiet")
    obj = json.loads(out)
    assert code == 0 and obj["surface"] == "sphere" and obj["dimension"] == 2
    assert "space" not in obj


def test_out_and_plot_3d(tmp_path, capsys):
    npz, png = tmp_path / "s.npz", tmp_path / "s.png"
    code, _, _ = run(capsys, "--space", "s2xs1", "--spin", "1/2", "--k", "4", "--out",
                     str(npz), "--plot", str(png), *GRID)
    assert code == 0
    data = np.load(npz)
    nodes = 8 * 16 * 16
    assert data["eigenvectors"].shape == (nodes * 2, 4)
    assert data["xyz"].shape == (nodes, 4) and data["coords"].shape == (nodes, 3)
    assert data["mass"].shape == (nodes,) and int(data["components"]) == 2
    assert list(data["shape"]) == [8, 16, 16] and data["bloch"].shape == (4, 2)
    # M-orthonormal on the whole grid: Σ mass |ψ|² = 1 per mode
    norms = (np.repeat(data["mass"], 2)[:, None] * np.abs(data["eigenvectors"]) ** 2).sum(0)
    assert np.allclose(norms, 1, rtol=1e-10)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, _ = run(capsys, "--space", "s3", "--spin", "1", "--k", "5", "--method",
                     "spectral", "--out", str(npz), "--quiet")
    data = np.load(npz)
    assert code == 0 and data["xyz"].shape[1] == 4          # R⁴ points of S³
    assert np.allclose(np.linalg.norm(data["xyz"], axis=1), 1.0)


@pytest.mark.parametrize("argv, message", [
    (["--space", "s3", "--spin=-1/2"], "j ≥ 0"),
    (["--space", "s3", "--spin", "1/3"], "half-integer"),
    (["--space", "berger", "--param", "eps=0"], "eps"),
    (["--space", "s2xs1", "--param", "length=-1"], "length"),
    (["--space", "t3", "--param", "Lq=1"], "unknown parameter"),
    (["--space", "conformal", "--param", "phi=0.1*x"], "periodic"),
    (["--space", "metric", "--param", "gxy=2"], "positive definite"),
    (["--space", "metric", "--param", "gxx=__import__('os')"], "not allowed"),
    (["--space", "metric", "--param", "sides=pq"], "sides"),
    (["--space", "s3", "--spin", "1/2", "--spin-structure", "pa"], "spin structure"),
    (["--space", "s3", "--spin-structure", "ppp"], "spin structure"),
    (["--space", "s3", "--method", "mesh"], "spectral or grid"),
    (["--space", "conformal", "--method", "spectral"], "no spectral"),
    (["--space", "s3", "--surface", "torus"], "only one of --space, --surface or --mesh"),
    (["--space", "cube"], "unknown space"),
    (["--method", "spectral"], "for 3D spaces"),
    (["--space", "s3", "--method", "grid", "--resolution", "2"], "resolution"),
])
def test_bad_input_3d_one_line_exit_2(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv, "--out", "x.npz", "--quiet")
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("curvedspin: error: ")
    assert message in err
    assert "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == []            # nothing written


def test_extrapolate_3d(capsys):
    code, out, _ = run(capsys, "--space", "berger", "--spin", "1", "--method", "grid",
                       "--resolution", "16", "--extrapolate", "3", "--k", "8", "--json",
                       "--quiet")
    obj = json.loads(out)
    ex = obj["extrapolation"]
    assert code == 0 and ex["levels"] == [4, 8, 16]
    rel = np.array(ex["relative_error"])
    raw = np.array(ex["raw_relative_error"])[-1]
    assert np.all(rel < raw)            # extrapolation improves on the finest rung

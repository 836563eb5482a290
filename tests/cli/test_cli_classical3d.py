"""``curvedspin classical --space``: the 3D contract (JSON keys, npz arrays, plot), bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from curvedspin.cli import main


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["classical", *argv])
    out, err = capsys.readouterr()
    return code, out, err


S3 = ("--space", "s3", "--param", "radius=2", "--at", "0.6", "0.1", "0.2", "--velocity", "0",
      "1", "0.3", "--t-end", "20", "--samples", "401", "--quiet")


def test_json_contract(capsys):
    code, out, err = _run(capsys, *S3, "--spin-vector", "0.2", "0", "0.5", "--json")
    assert code == 0 and err == ""
    info = json.loads(out)
    assert info["dimension"] == 3 and info["space"] == "s3" and info["spin"] == [0.2, 0, 0.5]
    assert set(info["invariants"]) >= {"energy", "casimir", "killing", "killing_fields",
                                       "drift", "max_drift"}
    assert len(info["invariants"]["killing"]) == 6 and info["max_drift"] <= 1e-9
    assert info["invariants"]["energy"] == pytest.approx(0.5 * 1.09)
    # the Casimir S_ab S^ab with S = Σ/2: ½|s|²
    assert info["invariants"]["casimir"] == pytest.approx(0.5 * 0.29)
    assert len(info["final"]["xyz"]) == 4 and len(info["final"]["spin"]) == 3
    assert "period" in info


def test_geodesic_period_from_the_command_line(capsys):
    """No spin: a great circle of the sphere of radius 2, closed after 2πR/|v|."""
    speed = math.hypot(1, 0.3)
    t_end = 2 * math.pi * 2 / speed
    code, out, _ = _run(capsys, *S3[:-5], "--t-end", repr(t_end), "--samples", "401",
                        "--json", "--quiet")
    info = json.loads(out)
    assert code == 0 and info["period"] == pytest.approx(t_end, rel=1e-9)


def test_npz_and_plot(tmp_path, capsys):
    npz, png = tmp_path / "top.npz", tmp_path / "top.png"
    code, _, _ = _run(capsys, *S3, "--spin-vector", "0.2", "0", "0.5", "--out", str(npz),
                      "--plot", str(png))
    assert code == 0
    d = np.load(npz)
    T = 401
    assert d["t"].shape == (T,) and d["coords"].shape == (T, 3) and d["xyz"].shape == (T, 4)
    assert d["velocity"].shape == (T, 3) and d["spin"].shape == (T, 3)
    assert d["energy"].shape == (T,) and d["casimir"].shape == (T,)
    assert d["killing"].shape == (T, 6)
    assert np.allclose(np.linalg.norm(d["xyz"], axis=1), 2.0, atol=1e-12)
    assert np.ptp(d["killing"], axis=0).max() <= 1e-9 * np.abs(d["killing"]).max()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_box_spaces(capsys):
    code, out, _ = _run(capsys, "--space", "metric", "--at", "1", "2", "3", "--velocity",
                        "0.3", "0.8", "0.5", "--spin-vector", "0.2", "-0.3", "0.4", "--t-end",
                        "10", "--json", "--quiet")
    info = json.loads(out)
    assert code == 0 and info["invariants"]["killing_fields"] == ["d/dx", "d/dy"]


@pytest.mark.parametrize("extra, message", [
    (("--velocity", "0", "0", "0"), "not zero"),
    (("--velocity", "nan", "0", "1"), "unknown name"),
    (("--velocity", "1", "0"), "expected 3 arguments"),
    (("--velocity", "1", "0", "0", "--spin-vector", "1", "2"), "expected 3 arguments"),
    (("--velocity", "1", "0", "0", "--at", "2", "0.1"), "three coordinates"),
    (("--velocity", "1", "0", "0", "--at", "2", "0.1", "0.2"), "outside the chart"),
    (("--velocity", "1", "0", "0", "--spin", "1"), "--spin is for a surface"),
    (("--velocity", "1", "0", "0", "--param", "radius=-2"), "radius"),
    (("--at", "0.6", "0.1", "0.2"), "--velocity"),
])
def test_bad_input_one_line_exit_2(capsys, tmp_path, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    argv = ["--space", "s3", "--at", "0.6", "0.1", "0.2", "--t-end", "1", "--out", "x.npz",
            "--quiet"]
    # later flags win: the bad value replaces the good one
    code, out, err = _run(capsys, *argv, *extra)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("curvedspin: error: ")
    assert message in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []

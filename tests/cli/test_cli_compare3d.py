"""`curvedspin compare --space s3`: the JSON and npz keys, plot, text, bad input."""

import json

import numpy as np
import pytest

from curvedspin.cli import main

S3 = ["compare", "--space", "s3", "--spin", "1/2", "--at", "0.785", "0.3", "0.2",
      "--wavevector", "0", "6", "0", "--spin-direction", "0", "0", "1", "--width", "0.3",
      "--t-end", "0.1", "--samples", "5", "--ensemble", "8", "--quiet"]
SUMMARY_KEYS = {"max_distance_first_period", "max_distance_ensemble_first_period",
                "max_spin_angle_first_period", "max_spin_angle_ensemble_first_period",
                "period_classical", "first_period_covered", "max_distance",
                "max_distance_ensemble", "max_spin_angle", "max_spin_angle_ensemble",
                "final_distance", "final_distance_ensemble", "norm_drift", "ensemble_size",
                "distance_kind", "spin_frame", "spin_convention", "space", "params", "spin",
                "wavevector", "width", "at", "spin_direction", "t_end", "samples", "hbar",
                "mass", "speed", "quantum_method", "dof", "spin_length", "spin_distribution",
                "ensemble_mean_spin_length", "timings", "surface", "total_s"}
NPZ_KEYS = {"t", "quantum_xyz", "quantum_centroid", "classical_xyz", "ensemble_xyz",
            "quantum_spin", "classical_spin", "ensemble_spin", "distance", "distance_ensemble",
            "spin_angle", "spin_angle_ensemble", "norm", "energy"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_npz_plot(tmp_path, capsys):
    npz, png = tmp_path / "c.npz", tmp_path / "c.png"
    code, out, err = run(capsys, *S3, "--json", "--out", str(npz), "--plot", str(png))
    assert code == 0 and err == ""
    obj = json.loads(out)
    assert SUMMARY_KEYS <= set(obj)
    assert obj["space"] == "s3" and obj["spin"] == "1/2" and obj["ensemble_size"] == 8
    assert obj["quantum_method"] == "spectral" and obj["spin_frame"] == "right-invariant"
    assert obj["spin_distribution"] == "twa" and obj["spin_length"] == "casimir"
    assert obj["max_distance_first_period"] < 0.1        # a short time: still together
    d = np.load(npz)
    assert NPZ_KEYS <= set(d.files)
    assert d["quantum_xyz"].shape == (5, 4) and d["ensemble_spin"].shape == (5, 3)
    assert np.allclose(np.linalg.norm(d["quantum_xyz"], axis=1), 1.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_text_and_no_ensemble(capsys):
    argv = [a if a != "8" else "0" for a in S3]
    code, out, _ = run(capsys, *argv)
    assert code == 0
    assert out.startswith("s3, spin j = 1/2, |k| = 6, w = 0.3, spectral")
    assert "ensemble 0" in out and "to the ensemble mean" not in out
    code, out, _ = run(capsys, *argv, "--json")
    obj = json.loads(out)
    assert obj["ensemble_size"] == 0 and obj["max_distance_ensemble_first_period"] is None


@pytest.mark.parametrize("extra, message", [
    (["--space", "berger"], "supports s3"),
    (["--wavenumber", "3"], "--wavevector K1 K2 K3, not"),
    (["--heading", "1"], "--wavevector K1 K2 K3, not"),
    (["--method", "grid"], "for surfaces"),
    (["--ensemble", "1"], "0 or at least 2"),
    (["--movie", "m.gif"], "--movie is for surfaces"),
    (["--at", "0.7", "0.3"], "--at takes three numbers"),
    (["--wavevector", "0", "0", "0"], "non-zero"),
    (["--width", "-1"], "width"),
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, extra, message):
    npz = tmp_path / "c.npz"
    argv = [*S3, "--out", str(npz)]
    # later flags win in argparse: append the override
    code = main([*argv, *extra])
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not npz.exists() and out == ""


def test_surface_flags_still_checked(capsys):
    code = main(["compare", "--surface", "sphere", "--spin", "0", "--at", "1", "0", "0",
                 "--wavenumber", "3", "--width", "0.3", "--t-end", "0.1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2 and "--at takes two numbers" in err
    code = main(["compare", "--surface", "sphere", "--spin", "0", "--at", "1", "0",
                 "--width", "0.3", "--t-end", "0.1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2 and "needs --wavenumber" in err


def test_spin_distribution_flag(capsys):
    """--spin-distribution picks the ensemble's spins (twa by default); surfaces refuse it."""
    import json

    got = {}
    for dist in (None, "twa", "husimi"):
        extra = [] if dist is None else ["--spin-distribution", dist]
        code, out, err = run(capsys, *S3, *extra, "--json")
        assert code == 0, err
        got[dist] = json.loads(out)
    assert got[None]["spin_distribution"] == got["twa"]["spin_distribution"] == "twa"
    assert got["husimi"]["spin_distribution"] == "husimi"
    assert got[None]["max_distance_ensemble"] == got["twa"]["max_distance_ensemble"]
    code, out, err = run(capsys, "compare", "--at", "1", "0.5", "--wavenumber", "5",
                         "--width", "0.3", "--t-end", "0.1", "--spin-distribution", "twa")
    assert code == 2 and out == "" and "3D spaces" in err and err.count("\n") == 1

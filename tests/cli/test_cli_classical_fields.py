"""``curvedspin classical`` with external fields: --charge, --flux, --field, --potential.

The physics is tested in tests/physics/test_classical_fields.py; here the flags, the JSON
record and the refusals (one line, exit 2, nothing written).
"""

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


SPHERE = ("--spin", "1", "--at", "1.2", "0.3", "--heading", "0.4", "--speed", "1",
          "--t-end", "20", "--quiet")


def test_flux_on_the_unit_sphere_gives_the_haldane_cyclotron_period(capsys):
    """N = 2 on the unit sphere: qB = 2π·2/4π = 1, sK + qB = 2, T = 2πm/√(m²v² + 4)
    (the spin's closed form with s → s + N/2), to 1e-9; both forms agree."""
    finals = []
    for form in ("hamilton", "papapetrou"):
        code, out, err = _run(capsys, *SPHERE, "--flux", "2", "--form", form, "--json")
        assert code == 0 and err == ""
        info = json.loads(out)
        assert (info["charge"], info["flux"], info["field"], info["potential"]) == \
            (1.0, 2.0, None, None)
        assert info["period"] == pytest.approx(2 * math.pi / math.hypot(1, 2), rel=1e-9)
        finals.append(info["final"]["xyz"])
    assert np.max(np.abs(np.subtract(*finals))) <= 1e-8


def test_field_charge_and_potential_are_recorded_and_reported(capsys):
    argv = (*SPHERE, "--charge", "-2", "--field", "0.25 + 0.1*z", "--potential", "0.3*x")
    code, out, _ = _run(capsys, *argv, "--json")
    info = json.loads(out)
    assert code == 0
    assert (info["charge"], info["flux"], info["field"], info["potential"]) == \
        (-2.0, None, "0.25 + 0.1*z", "0.3*x")
    # the energy is m|v|²/2 + V at the start, conserved
    X0 = info["start"]["xyz"]
    assert info["energy"] == pytest.approx(0.5 + 0.3 * X0[0], rel=1e-13)
    assert info["energy_drift"] <= 1e-9
    code, out, _ = _run(capsys, *argv)
    assert code == 0
    assert "charge q = -2 in the field B = 0.25 + 0.1*z" in out
    assert "potential V = 0.3*x" in out


def test_without_fields_the_record_is_empty_and_the_orbit_unchanged(capsys):
    code, out, _ = _run(capsys, *SPHERE, "--json")
    info = json.loads(out)
    assert code == 0 and info["flux"] is None and info["field"] is None
    assert info["potential"] is None and info["charge"] == 1.0
    assert info["period"] == pytest.approx(2 * math.pi / math.hypot(1, 1), rel=1e-9)


def test_npz_keys_are_unchanged_with_fields(capsys, tmp_path):
    out_file = tmp_path / "orbit.npz"
    code, _, err = _run(capsys, *SPHERE, "--flux", "1", "--samples", "51", "--out",
                        str(out_file))
    assert code == 0 and err == ""
    with np.load(out_file) as data:
        assert set(data) >= {"t", "coords", "xyz", "velocity", "velocity_xyz", "spin",
                             "energy", "chart", "surface", "mass", "form", "period"}
        assert data["t"].shape == (51,)


@pytest.mark.parametrize("extra, message", [
    (("--flux", "0.5"), "--flux: N = 0.5 is not quantised"),
    (("--flux", "1", "--field", "1"), "either a uniform --flux or a --field formula"),
    (("--field", "log(theta - 1)"), "--field: the formula is not finite on the surface"),
    (("--potential", "sqrt(z)"), "--potential: the formula is not finite on the surface"),
    (("--potential", "__import__('os')"), "--potential: function '__import__'"),
    (("--field", "q"), "--field: unknown name 'q'"),
    (("--charge", "x"), "--charge"),
])
def test_bad_fields_exit_2_with_one_line_and_no_file(capsys, tmp_path, extra, message):
    out_file = tmp_path / "never.npz"
    code, out, err = _run(capsys, *SPHERE, *extra, "--out", str(out_file))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("curvedspin: error:") and message in err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_fields_are_refused_on_a_3d_space(capsys, tmp_path):
    code, out, err = _run(capsys, "--space", "s3", "--at", "1", "1", "1", "--velocity", "1",
                          "0", "0", "--t-end", "1", "--flux", "1", "--potential", "x")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "--flux: a magnetic field is a surface's" in err

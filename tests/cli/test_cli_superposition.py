"""``curvedspin evolve --packet ... --packet ...`` / ``--packet-file``: coherent superpositions.

The records (JSON ``packets``, ``reference``, ``anchor_phases``; npz ``packet_*``), the relative
phase acting on the state (a phase of 2π is the identity, π is not), and bad input: one line,
exit 2, nothing written.
"""

import json

import numpy as np
import pytest

from curvedspin.cli import main

# two packets on the torus grid, far from each other's tails (0.3-wide, 1 apart in φ ~ 3 R)
BASE = ["evolve", "--surface", "torus", "--wavenumber", "3", "--width", "0.3", "--t-end",
        "0.05", "--samples", "3", "--resolution", "32", "--propagator", "cn", "--quiet"]
PAIR = ["--packet", "at=1.2,0.5", "heading=0.3", "--packet", "at=1.2,1.5", "heading=-0.3"]


def _run(tmp_path, capsys, *extra, name="run.npz"):
    out = tmp_path / name
    assert main([*BASE, *PAIR, *extra, "--json", "--out", str(out)]) == 0
    return json.loads(capsys.readouterr().out), np.load(out)


def test_records(tmp_path, capsys):
    summary, d = _run(tmp_path, capsys, "--reference", "1.2", "1.0")
    assert [p["at"] for p in summary["packets"]] == [[1.2, 0.5], [1.2, 1.5]]
    assert [p["heading"] for p in summary["packets"]] == [0.3, -0.3]
    assert all(p["width"] == 0.3 and p["wavenumber"] == 3 for p in summary["packets"])
    assert summary["reference"] == [1.2, 1.0] and len(summary["anchor_phases"]) == 2
    np.testing.assert_array_equal(d["packet_at"], [[1.2, 0.5], [1.2, 1.5]])
    np.testing.assert_array_equal(d["packet_reference"], [1.2, 1.0])
    for key in ("packet_heading", "packet_wavenumber", "packet_width", "packet_amplitude",
                "packet_phase", "packet_anchor_phase"):
        assert d[key].shape == (2,)
    # the superposition is normalised as a whole (Crank–Nicolson: unitary to rounding)
    assert abs(d["norm"][0] - 1) < 1e-12 and summary["norm_drift"] < 1e-12


def test_relative_phase_acts_on_the_state(tmp_path, capsys):
    """Overlapping packets: phase π changes the density, 2π gives it back (to rounding)."""
    near = ["--packet", "at=1.2,0.9", "--packet", "at=1.2,1.1"]

    def density(phase, name):
        out = tmp_path / name
        assert main([*BASE, *near[:2], near[2], f"{near[3]}", f"phase={phase}", "--out",
                     str(out), "--snapshots", "1"]) == 0
        return np.load(out)["density"][0]

    d0, d2pi, dpi = density(0, "a.npz"), density(2 * np.pi, "b.npz"), density(np.pi, "c.npz")
    scale = float(np.max(d0))
    assert np.max(abs(d2pi - d0)) < 1e-10 * scale
    assert np.max(abs(dpi - d0)) > 0.1 * scale


def test_packet_file_equals_options(tmp_path, capsys):
    spec = {"reference": [1.2, 1.0], "packets": [{"at": [1.2, 0.5], "heading": 0.3},
                                                 {"at": [1.2, 1.5], "heading": -0.3}]}
    f = tmp_path / "packets.json"
    f.write_text(json.dumps(spec))
    a, da = _run(tmp_path, capsys, "--reference", "1.2", "1.0")
    out = tmp_path / "file.npz"
    assert main([*BASE, "--packet-file", str(f), "--json", "--out", str(out)]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["packets"] == b["packets"] and a["anchor_phases"] == b["anchor_phases"]
    np.testing.assert_array_equal(da["density"], np.load(out)["density"])


@pytest.mark.parametrize(("argv", "message"), [
    ([*PAIR, "--at", "1", "2"], "not both"),
    (["--at", "1.2", "0.5", "--reference", "1", "1"], "--reference anchors a superposition"),
    (["--packet", "at=1"], "at must be 2"),
    (["--packet", "at=1,2", "width=-1"], "width"),
    (["--packet", "at=1,2", "colour=red"], "colour"),
    (["--packet-file", "/nonexistent.json"], "no such file"),
    ([*PAIR, "--packet-file", __file__], "not both"),
])
def test_bad_input_one_line(tmp_path, capsys, argv, message):
    out = tmp_path / "bad.npz"
    code = main([*BASE, *argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_packet_file(tmp_path, capsys):
    f = tmp_path / "bad.json"
    f.write_text('[{"at": [1, 2]}, {"at": [1, 2.5], "phase": "x"}]')
    code = main([*BASE, "--packet-file", str(f)])
    err = capsys.readouterr().err
    assert code == 2 and "packet 2" in err and len(err.strip().splitlines()) == 1


def test_packet_at_a_wall_refused_before_work(tmp_path, capsys):
    """The capped cone's outer wall at r = 8: a packet 2 widths from it is refused (six are
    needed) before the exact propagator is built."""
    out = tmp_path / "cone.npz"
    code = main(["evolve", "--surface", "capped_cone", "--param", "r_outer=8", "--spin", "1",
                 "--packet", "at=5.86,2.016", "heading=-2.3", "--packet", "at=5.86,4.267",
                 "heading=-3.98", "--wavenumber", "15", "--width", "1", "--t-end", "0.5",
                 "--propagator", "exact", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "widths from the wall" in err and not out.exists()


def test_superposition_not_for_3d_spaces(capsys):
    code = main(["evolve", "--space", "s3", "--packet", "at=0.7,0.3,0.2", "--width", "0.3",
                 "--t-end", "0.1", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "for surfaces" in err

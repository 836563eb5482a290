"""Defaults the user should hear about: the spin a sub-command chose, an under-resolved packet.

Issue 18, item 7: ``eigs`` defaults to spin 1 and ``evolve`` (and ``compare``) to spin 0; the
defaults stay (scripts rely on them), and a run that did not give --spin names the spin it
used, on stderr, unless --quiet. A packet with k·h above 0.25 (the README's guidance for
⟨π⟩ = ħk within 1 %) gets a one-line warning with the resolution that would do, unless
--quiet (which asks for a clean stderr: a Python caller still gets UnderResolvedWarning).
"""

from __future__ import annotations

import json
import re

import pytest

from curvedspin.cli import main


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _note(spin: str) -> str:
    return f"curvedspin: spin s = {spin} (the default; --spin to change)\n"


EIGS = ("eigs", "--k", "3", "--method", "grid", "--resolution", "8")
# well resolved (k·h ≈ 0.08 on the default grid 64) so that only the note is printed
EVOLVE = ("evolve", "--at", "1.2", "0.5", "--wavenumber", "2", "--width", "0.4",
          "--t-end", "0.05", "--samples", "3")
COMPARE = ("compare", "--at", "1.2", "0.3", "--wavenumber", "6", "--width", "0.3",
           "--t-end", "0.1", "--samples", "7", "--ensemble", "0")


@pytest.mark.parametrize("argv, spin", [(EIGS, "1"), (EVOLVE, "0"), (COMPARE, "0")])
def test_a_defaulted_spin_is_named_on_stderr(capsys, argv, spin):
    code, out, err = _run(capsys, *argv, "--json")
    assert code == 0
    assert err == _note(spin)
    assert json.loads(out)["spin"] == spin                # stdout: the one JSON object


@pytest.mark.parametrize("argv, spin", [(EIGS, "1"), (EVOLVE, "0"), (COMPARE, "0")])
def test_no_note_with_spin_given_or_quiet(capsys, argv, spin):
    code, out, err = _run(capsys, *argv, "--spin", spin, "--json")
    assert code == 0 and err == "" and json.loads(out)["spin"] == spin
    code, out, err = _run(capsys, *argv, "--quiet", "--json")
    assert code == 0 and err == "" and json.loads(out)["spin"] == spin


def test_the_note_in_the_text_report_and_with_extrapolation(capsys):
    code, out, err = _run(capsys, *EIGS)
    assert code == 0 and err == _note("1") and "spin s = 1" in out
    code, out, err = _run(capsys, "eigs", "--method", "mesh", "--resolution", "2", "--k", "3",
                          "--extrapolate", "2", "--json")
    assert code == 0 and err == _note("1") and json.loads(out)["spin"] == "1"


def test_bad_input_keeps_its_one_line(capsys):
    """The note comes only after a successful run: a failing one prints its error alone."""
    code, out, err = _run(capsys, "eigs", "--surface", "cube")
    assert code == 2 and err.count("\n") == 1 and "unknown surface" in err


def test_sweep_names_a_defaulted_spin(tmp_path, capsys, monkeypatch):
    """sweep (the spin axis defaults to 1 when neither --spin nor the spec gives one); the
    dask run itself is replaced: the note is the command's, not the workers'."""
    from curvedspin.commands import sweep

    def run_sweep(jobs, out, **kwargs):
        sweep._write_table(out, [])
        assert {j.spin for j in jobs} == {"1"}
        return sweep.SweepStats(jobs=len(jobs), computed=len(jobs), reused=0, failed=0)

    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    out = tmp_path / "s.csv"
    assert main(["sweep", "--resolution", "2", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == _note("1") and json.loads(captured.out)["jobs"] == 1
    assert main(["sweep", "--resolution", "2", "--out", str(out), "--spin", "1"]) == 0
    assert capsys.readouterr().err == ""
    spec = tmp_path / "spec.json"
    spec.write_text('{"spin": 1}')
    assert main(["sweep", "--spec", str(spec), "--resolution", "2", "--out", str(out)]) == 0
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------ under-resolved packets

WARNING = re.compile(r"^curvedspin: warning: the packet is under-resolved: k·h = (\d+\.\d+) "
                     r".* (\d+\.\d) points per wavelength; .* needs k·h ≤ 0\.25: "
                     r"(.*) would reach it")


def _warnings(err: str) -> list[re.Match]:
    lines = [line for line in err.splitlines() if "warning" in line]
    assert all(WARNING.match(line) for line in lines), err
    return [WARNING.match(line) for line in lines]


def test_evolve_default_resolution_warns_with_the_cure(capsys):
    """The README's kind of packet (k = 10, Δ = 0.3) on evolve's default grid 64: k·h ≈ 0.45,
    one warning line naming grid resolution 116 (which gives k·h = 0.249, see
    tests/unit/test_packets.py); --quiet silences it; a finer grid has none."""
    argv = ("evolve", "--spin", "0", "--at", "1.1", "0.7", "--wavenumber", "10", "--width",
            "0.3", "--t-end", "0.02", "--samples", "3", "--json",
            # the warning is the subject, not the propagator: auto's accurate Chebyshev on
            # the pole-stiff grid 128 takes ~2 min
            "--propagator", "cn")
    code, out, err = _run(capsys, *argv)
    assert code == 0 and json.loads(out)["resolution"] == 64
    (m,) = _warnings(err)
    assert err.count("\n") == 1
    assert float(m.group(1)) == pytest.approx(0.45, abs=0.01)
    assert float(m.group(2)) == pytest.approx(2 * 3.14159 / 0.45, abs=0.3)
    assert m.group(3).startswith("grid resolution 116 (cells across the first coordinate)")
    code, out, err = _run(capsys, *argv, "--quiet")
    assert code == 0 and err == ""
    code, out, err = _run(capsys, *argv, "--resolution", "128")
    assert code == 0 and err == ""


def test_evolve_icosphere_advice_is_a_level(capsys):
    code, _, err = _run(capsys, "evolve", "--spin", "1", "--at", "1.1", "0.7", "--wavenumber",
                        "10", "--width", "0.3", "--t-end", "0.02", "--samples", "3",
                        "--method", "mesh", "--resolution", "4", "--propagator", "chebyshev")
    assert code == 0
    (m,) = _warnings(err)
    # level 4: k·h ≈ 0.75, so two halvings: level 6
    assert m.group(3).startswith("icosphere level 6 (h halves per level)")


def test_evolve_mesh_file_advice_is_an_edge_length(tmp_path, capsys):
    from curvedspin.quantum.discretisations.mesh import icosphere
    from curvedspin.quantum.discretisations.meshfiles import write_mesh

    obj = tmp_path / "ico.obj"
    write_mesh(obj, icosphere(4))
    code, _, err = _run(capsys, "evolve", "--mesh", str(obj), "--spin", "0", "--at", "0.4",
                        "0.57", "0.72", "--wavenumber", "10", "--width", "0.3", "--t-end",
                        "0.02", "--samples", "3", "--propagator", "chebyshev")
    assert code == 0
    (m,) = _warnings(err)
    assert m.group(3).startswith("a mesh with edges of about 0.02")


def test_compare_on_a_grid_warns_once(capsys):
    code, out, err = _run(capsys, *COMPARE, "--spin", "1", "--method", "grid",
                          "--resolution", "32", "--json")
    assert code == 0 and json.loads(out)["quantum_method"] == "grid"
    (m,) = _warnings(err)
    assert err.count("\n") == 1 and m.group(3).startswith("grid resolution 71")
    code, _, err = _run(capsys, *COMPARE, "--spin", "1", "--method", "grid",
                        "--resolution", "32", "--quiet")
    assert code == 0 and err == ""

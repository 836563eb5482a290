"""Work (time) estimates before a run (issue 23): requests whose predicted work is absurd are
refused with the numbers, one line, exit 2, nothing written, within 10 s
(:mod:`curvedspin.quantum.work`); a varying --field's flux is bounded like a uniform one's
(:func:`curvedspin.quantum.fields.check_field_flux`); the intrinsic Delaunay step is in the
memory estimate of a mesh file. Real requests stay far below the budget: the README and docs
commands (tests/integration/test_readme_commands.py) run under it.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from curvedspin.cli import main

PACKET = ["--at", "1", "1", "--width", "0.3", "--quiet"]
CLASSICAL = ["classical", "--spin", "1", "--heading", "0", "--speed", "1", "--at", "1", "1",
             "--quiet"]


def refused(capsys, tmp_path: Path, argv: list[str], match: str, out: str = "run.npz"
            ) -> str:
    """One stderr line containing ``match``, status 2, under 10 s, no output file."""
    out = tmp_path / out
    start = time.perf_counter()
    status = main([*argv, "--out", str(out)])
    elapsed = time.perf_counter() - start
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert status == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("curvedspin: error:"), captured.err
    assert match in lines[0], lines[0]
    assert captured.out == "" and not out.exists()
    assert elapsed < 10, elapsed
    return lines[0]


# ---------------------------------------------------------------------- work estimates

@pytest.mark.parametrize("argv, match", [
    (["--method", "axisym", "--k", "10000", "--quiet"], "azimuthal blocks"),
    (["--space", "s3", "--method", "grid", "--resolution", "200", "--k", "2", "--quiet"],
     "Bloch-reduced"),
    ([*CLASSICAL, "--t-end", "10000"], "dop853"),
    ([*CLASSICAL, "--t-end", "10000", "--integrator", "gauss"], "fixed steps"),
    ([*CLASSICAL, "--t-end", "1000", "--flux", "3"], "classical path"),
    (["classical", "--space", "s3", "--velocity", "1", "0", "0", "--at", "0.1", "0.2", "0.3",
      "--t-end", "10000", "--quiet"], "classical path"),
    (["compare", *PACKET, "--wavenumber", "5", "--t-end", "1", "--ensemble", "1000000"],
     "ensemble members"),
])
def test_absurd_work_is_refused_before_it_starts(capsys, tmp_path, monkeypatch, argv, match):
    # at a budget of 10¹¹ (the default is 10¹²): these requests are a few 10¹¹ operations,
    # 20-60 s measured, so each model is tested near where it refuses
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", "1e11")
    line = refused(capsys, tmp_path, argv, match)
    assert "operations of work" in line and "CURVEDSPIN_WORK_LIMIT" in line


def test_the_axisym_model_predicts_the_solver_blocks_and_basis():
    """The cost model's block count and basis size against the solver's own, on the sphere
    at k = 10², 10³, 3·10³ (s = 1). The basis size follows the solver's doubling exactly;
    the block count comes from Weyl's law, whose relative remainder is O(1/√λ_k): 10 % at the
    smallest λ_k here (≈ 100)."""
    from curvedspin.classical.surfaces import surface_profile
    from curvedspin.quantum.solve import solve_spectrum
    from curvedspin.quantum.work import axisym_operations

    profile = surface_profile("sphere", {"radius": 1.0})
    for k in (100, 1000, 3000):
        res = solve_spectrum("sphere", spin=1, method="axisym", k=k)
        _, blocks, n = axisym_operations(profile, 1, k)
        assert n == res.resolution, (k, n, res.resolution)
        assert abs(blocks - res.info["blocks"]) <= 0.1 * res.info["blocks"], (k, blocks)


def test_the_work_limit_variable(capsys, tmp_path, monkeypatch):
    """CURVEDSPIN_WORK_LIMIT lowers (or raises) the budget; a value that is not a positive
    number is refused by name, as the memory variable is."""
    argv = ["--method", "axisym", "--k", "20", "--quiet"]
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", "1e5")
    refused(capsys, tmp_path, argv, "more than the 1e+05 allowed")
    for value in ("lots", "nan", "-1", "0", ""):
        monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", value)
        refused(capsys, tmp_path, argv, "CURVEDSPIN_WORK_LIMIT")
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", "1e15")
    assert main([*argv, "--json"]) == 0
    capsys.readouterr()


def test_a_sweep_is_refused_by_its_heaviest_job_and_by_its_total(capsys, tmp_path,
                                                                 monkeypatch):
    from curvedspin.commands.sweep import Job, check_sweep_work, job_operations
    from curvedspin.quantum.work import SWEEP_JOB_RUNS, SWEEP_RUNS, WorkLimitError

    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", "1e11")
    refused(capsys, tmp_path, ["sweep", "--surface", "sphere", "--method", "mesh",
                               "--resolution", "9", "--k", "50", "--quiet"], "sweep job",
            out="s.csv")
    job = Job("sphere", (), "1", "axisym", None, 20)
    ops = job_operations(job)
    assert ops > 0
    # a job just within its budget passes, one just above it does not
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", repr(1.01 * ops / SWEEP_JOB_RUNS))
    assert check_sweep_work([job]) == ops
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", repr(0.99 * ops / SWEEP_JOB_RUNS))
    with pytest.raises(WorkLimitError, match="sweep job"):
        check_sweep_work([job])
    # SWEEP_RUNS runs' budget for the total: SWEEP_RUNS + 1 jobs of one run's work do not fit
    monkeypatch.setenv("CURVEDSPIN_WORK_LIMIT", repr(ops))
    assert check_sweep_work([job] * SWEEP_RUNS) == pytest.approx(SWEEP_RUNS * ops)
    with pytest.raises(WorkLimitError, match="sweep's 1,001 jobs"):
        check_sweep_work([job] * (SWEEP_RUNS + 1))


def test_reasonable_requests_are_far_below_the_budget():
    """The defaults of eigs (axisym, k = 20), classical (t = 20) and compare (512 members,
    t = 1) estimate at least 100 times below the default budget: the refusals above are
    not near a real request."""
    from curvedspin.classical.surfaces import make_surface, surface_profile
    from curvedspin.quantum.work import DEFAULT_WORK_LIMIT, axisym_operations, check_trajectory_work

    assert axisym_operations(surface_profile("sphere", {}), 1, 20)[0] < DEFAULT_WORK_LIMIT / 100
    sphere = make_surface("sphere", {})
    assert check_trajectory_work(sphere, (1.0, 0.0), 1.0, 20.0, 1001, "dop853",
                                 1.0) < DEFAULT_WORK_LIMIT / 100
    assert check_trajectory_work(sphere, (5.0, 0.0), 0.0, 1.0, 201, "dop853", 1.0,
                                 members=512) < DEFAULT_WORK_LIMIT / 100


# -------------------------------------------------------------- a varying field's flux

@pytest.mark.parametrize("argv", [
    ["--field", "1000*z", "--method", "axisym", "--k", "5", "--quiet"],
    ["--field", "2000+z", "--method", "mesh", "--resolution", "3", "--k", "5", "--quiet"],
    ["--field", "1e300*z", "--method", "grid", "--resolution", "16", "--k", "5", "--quiet"],
    ["--field", "800*cos(theta)", "--k", "5", "--quiet"],
    ["compare", *PACKET, "--wavenumber", "5", "--t-end", "1", "--field", "1000*z"],
])
def test_a_varying_field_of_too_many_flux_quanta_is_refused(capsys, tmp_path, argv):
    line = refused(capsys, tmp_path, argv, "--field")
    assert "quanta" in line


def _icosphere_off(tmp_path: Path) -> Path:
    """The level-2 icosphere (162 vertices) as an OFF file."""
    from curvedspin.quantum.discretisations.mesh import icosphere

    mesh = icosphere(2)
    path = tmp_path / "ico.off"
    lines = ["OFF", f"{len(mesh.vertices)} {len(mesh.faces)} 0"]
    lines += [" ".join(f"{x:.17g}" for x in v) for v in mesh.vertices]
    lines += ["3 " + " ".join(map(str, f)) for f in mesh.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_mesh_file_field_is_estimated_on_its_triangles(capsys, tmp_path):
    path = _icosphere_off(tmp_path)
    refused(capsys, tmp_path, ["--mesh", str(path), "--field", "1000*z", "--k", "4",
                               "--quiet"], "quanta")


def test_the_flux_estimate():
    """∫B dA/2π on the unit sphere by the 96 × 96 midpoint rule: B = 1 gives 2 quanta and
    B = z gives 0 net and 1 absolute (∫|cos θ| dA = 2π). The rule's error is (b − a)h²/24
    · max|f''| for the smooth sin θ (h = π/96: 1.4e-4 of the value); |cos θ| sin θ has a
    kink at the equator, a midpoint there, which keeps the error O(h²): 1e-3 relative
    allows the kink's constant a factor of 7."""
    from curvedspin.classical.surfaces import surface_profile
    from curvedspin.quantum.fields import field_flux_estimate, make_fields

    sphere = surface_profile("sphere", {"radius": 1.0})
    peak, net, total = field_flux_estimate(make_fields(field="1"), sphere)
    assert peak == 1.0 and math.isclose(net, 2.0, rel_tol=1.4e-4) and net == total
    peak, net, total = field_flux_estimate(make_fields(field="z", charge=2), sphere)
    assert abs(net) < 1e-12 and math.isclose(total, 2.0, rel_tol=1e-3)
    assert 1.99 < peak <= 2.0     # the samples' largest |qB|: cos of the first midpoint


def test_a_moderate_varying_field_still_runs(capsys):
    assert main(["--field", "3*z", "--method", "axisym", "--k", "6", "--quiet",
                 "--json"]) == 0
    capsys.readouterr()


# --------------------------------------------------- memory: the intrinsic Delaunay step

def test_the_intrinsic_step_is_in_the_memory_estimate(monkeypatch):
    """The flips' arrays of a mesh file are counted (390 bytes per face, with the estimate's
    10 % margin), and can make the difference between fitting and not."""
    from curvedspin.classical.errors import MemoryLimitError
    from curvedspin.quantum.memory import check_fits, estimate_memory

    dof, faces = 163_842, 327_680
    plain = estimate_memory(dof, 50)
    flips = estimate_memory(dof, 50, intrinsic_faces=faces)
    assert flips - plain == pytest.approx(1.1 * 390 * faces, abs=2)
    monkeypatch.setenv("CURVEDSPIN_MEMORY_LIMIT", repr((plain + flips) / 2))
    assert check_fits(None, "mesh", None, 50, dof=dof, faces=faces, intrinsic=False) == dof
    with pytest.raises(MemoryLimitError):
        check_fits(None, "mesh", None, 50, dof=dof, faces=faces, intrinsic=True)


def test_the_estimate_covers_a_mesh_file_solve(tmp_path, monkeypatch):
    """A mesh file's solve reaches check_fits with its face count (the intrinsic default)."""
    from curvedspin.quantum import memory, solve
    from curvedspin.quantum.solve import solve_spectrum

    path = _icosphere_off(tmp_path)
    seen = []

    def spy(*args, **kwargs):
        seen.append(kwargs)
        return memory.check_fits(*args, **kwargs)

    monkeypatch.setattr(solve, "check_fits", spy)
    solve_spectrum(mesh=path, spin=1, k=4)
    solve_spectrum(mesh=path, spin=1, k=4, mesh_operator="given")
    assert [(kw["faces"], kw["intrinsic"]) for kw in seen] == [(320, True),
                                                               (320, False)]   # icosphere(2)


@pytest.mark.parametrize("argv, match", [
    (["--space", "s3", "--method", "grid", "--resolution", "400", "--k", "2", "--quiet"],
     "Bloch-reduced"),
    ([*CLASSICAL, "--t-end", "1e6"], "dop853"),
    (["evolve", "--at", "1", "1", "--width", "0.3", "--t-end", "10000", "--quiet"], "products"),
])
def test_absurd_work_is_refused_at_the_default_budget(capsys, tmp_path, monkeypatch, argv,
                                                      match):
    monkeypatch.delenv("CURVEDSPIN_WORK_LIMIT", raising=False)
    line = refused(capsys, tmp_path, argv, match)
    assert "CURVEDSPIN_WORK_LIMIT" in line


@pytest.mark.parametrize("potential", ["z**-1", "log(abs(z) + 1e-3)"])
def test_a_formula_no_polynomial_resolves_is_refused_by_axisym(capsys, tmp_path, potential):
    """A potential singular inside the t-range (1/z at the equator) made the spectral solver
    double its basis and quadrature for minutes; its Chebyshev series does not decay, and it
    is refused at once (a kink, abs(z), is resolvable and runs)."""
    refused(capsys, tmp_path, ["--method", "axisym", "--k", "2", "--potential", potential,
                               "--quiet"], "singular or too rough")


def test_a_kinked_formula_still_runs_by_axisym(capsys):
    from curvedspin.cli import main

    assert main(["--method", "axisym", "--k", "2", "--potential", "abs(z)", "--quiet",
                 "--json"]) == 0
    capsys.readouterr()


def test_evolve_checks_a_varying_fields_flux_first(capsys, tmp_path):
    refused(capsys, tmp_path, ["evolve", "--at", "1", "1", "--width", "0.3", "--t-end", "0.1",
                               "--field", "1000*z", "--quiet"], "quanta")

"""``eigs``, ``evolve`` and ``compare`` with fields and orderings: --charge, --flux, --field,
--potential, --ordering, --xi (issue 22, items 5 and the bad-input acceptance).

The physics is tested in tests/physics/test_fields_*.py; here the flags, the JSON record,
the exact references and the refusals (one line on stderr, exit 2, nothing written).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from curvedspin.cli import main
from curvedspin.quantum.exact import haldane_sphere_eigenvalues

FIELD_KEYS = {"charge", "flux", "field", "potential", "ordering", "xi"}


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("spin, flux", [("1", "2"), ("1/2", "-3"), ("0", "5")])
def test_eigs_haldane_sphere_is_exact(capsys, spin, flux):
    code, out, err = _run(capsys, "eigs", "--spin", spin, "--flux", flux, "--k", "12",
                          "--json", "--quiet")
    assert code == 0 and err == ""
    d = json.loads(out)
    assert FIELD_KEYS <= set(d) and d["flux"] == float(flux) and d["ordering"] == "laplace"
    exact, _ = haldane_sphere_eigenvalues(spin, float(flux), 12)
    np.testing.assert_allclose(d["exact"], exact, rtol=1e-12)
    np.testing.assert_allclose(d["eigenvalues"], exact, rtol=1e-10, atol=1e-12)


def test_eigs_squared_dirac(capsys):
    """s = ½, ξ = ¼ on the unit sphere: (n + 1)²/2, each 2(n + 1)-fold."""
    code, out, _ = _run(capsys, "eigs", "--spin", "1/2", "--xi", "1/4", "--k", "12",
                        "--json", "--quiet")
    d = json.loads(out)
    assert code == 0 and d["xi"] == 0.25
    assert [m["multiplicity"] for m in d["multiplets"]] == [2, 4, 6]
    assert [m["energy"] for m in d["multiplets"]] == pytest.approx([0.5, 2.0, 4.5])
    np.testing.assert_allclose(d["eigenvalues"], d["exact"], rtol=1e-10)


def test_eigs_dacosta_vanishes_on_the_sphere_and_grid_takes_fields(capsys):
    base = json.loads(_run(capsys, "eigs", "--k", "9", "--json", "--quiet")[1])
    dc = json.loads(_run(capsys, "eigs", "--k", "9", "--ordering", "dacosta", "--json",
                         "--quiet")[1])
    np.testing.assert_allclose(dc["eigenvalues"], base["eigenvalues"], rtol=1e-10)
    assert dc["ordering"] == "dacosta"
    grid = json.loads(_run(capsys, "eigs", "--method", "grid", "--resolution", "24",
                           "--flux", "2", "--k", "3", "--json", "--quiet")[1])
    # Q = 2: l(l+1) − 4 = 2 at l = 2, 5-fold (grid: within its O(h²) error, ~1e-2 at 24)
    assert grid["exact"][:3] == pytest.approx([1.0] * 3)
    assert max(abs(e - 1.0) for e in grid["eigenvalues"]) < 0.02


def test_evolve_and_compare_record_the_fields(capsys, tmp_path):
    code, out, err = _run(capsys, "evolve", "--at", "1.2", "0.3", "--width", "0.3",
                          "--wavenumber", "3", "--t-end", "0.05", "--samples", "3",
                          "--resolution", "24", "--flux", "2", "--potential", "cos(theta)",
                          "--json", "--quiet")
    assert code == 0, err
    d = json.loads(out)
    assert (d["flux"], d["potential"]) == (2.0, "cos(theta)") and FIELD_KEYS <= set(d)
    code, out, err = _run(capsys, "compare", "--spin", "0", "--flux", "10", "--at", "1.2",
                          "0.3", "--heading", "0.4", "--wavenumber", "20", "--width", "0.3",
                          "--t-end", str(0.3 * 2 * math.pi / math.hypot(20, 5)),
                          "--samples", "11", "--ensemble", "32", "--json", "--quiet")
    assert code == 0, err
    d = json.loads(out)
    assert d["flux"] == 10.0 and d["max_distance_ensemble"] < 0.02


def _mobius(path) -> None:
    """A Möbius strip: 12 quads round the loop, triangulated, glued with a half twist."""
    n, lines = 12, []
    for i in range(n):
        a = 2 * math.pi * i / n
        for w in (-0.3, 0.3):
            r = 1 + w * math.cos(a / 2)
            lines.append(f"v {r * math.cos(a)} {r * math.sin(a)} {w * math.sin(a / 2)}")
    for i in range(n):
        a, b = 2 * i, 2 * i + 1
        c, d = (2 * (i + 1), 2 * (i + 1) + 1) if i < n - 1 else (1, 0)
        lines += [f"f {a + 1} {c + 1} {b + 1}", f"f {b + 1} {c + 1} {d + 1}"]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("argv, words", [
    (("eigs", "--flux", "1.5"), "quantised"),
    (("eigs", "--method", "grid", "--resolution", "16", "--flux", "0.5"), "whole number"),
    (("eigs", "--ordering", "foo"), "ordering"),
    (("eigs", "--potential", "log(theta - 1)"), "finite"),
    (("eigs", "--method", "grid", "--resolution", "16", "--potential", "log(theta - 1)"),
     "finite"),
    (("eigs", "--field", "1 + cos(phi)"), "grid"),
    (("eigs", "--potential", "__import__('os')"), "potential"),
    (("eigs", "--xi", "nan"), "xi"),
    (("eigs", "--flux", "1", "--field", "1"), "either"),
    (("eigs", "--space", "s3", "--flux", "1"), "magnetic"),
    (("evolve", "--at", "1", "0.5", "--width", "0.2", "--t-end", "0.1", "--flux", "0.5"),
     "whole number"),
])
def test_bad_field_input_is_one_line(capsys, tmp_path, argv, words):
    out_file = tmp_path / "out.npz"
    code, out, err = _run(capsys, *argv, "--out", str(out_file))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("curvedspin: error:"), err
    assert words in err
    assert not out_file.exists() and list(tmp_path.iterdir()) == []


def test_field_on_a_non_orientable_mesh_is_refused(capsys, tmp_path):
    mesh = tmp_path / "mobius.obj"
    _mobius(mesh)
    code, out, err = _run(capsys, "eigs", "--mesh", str(mesh), "--flux", "1", "--k", "2")
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "orient" in err

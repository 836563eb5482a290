"""``--mesh-operator`` and the mesh report in ``eigs --json`` (issue 23, items 1–2).

spot.obj is not Delaunay (269 negative cotan weights as given): the intrinsic default flips
281 edges and leaves none; its levels move by < 1e-3 relative (a change of operator, checked
against potpourri3d's intrinsic-Delaunay operator in tests/physics/test_intrinsic_delaunay.py),
and the mesh as given warns on stderr (one line) unless --quiet.
"""

from __future__ import annotations

import json

import numpy as np

from curvedspin.cli import main

SPOT = "tests/data/spot.obj"


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_mesh_operator_and_report(capsys):
    code, out, err = _run(capsys, "--mesh", SPOT, "--spin", "1", "--k", "4", "--json",
                          "--quiet")
    assert code == 0 and err == ""
    intrinsic = json.loads(out)
    rep = intrinsic["mesh_report"]
    assert rep["intrinsic"] and rep["flips"] > 0 and rep["negative_weights_intrinsic"] == 0
    assert rep["negative_weights_given"] > 0 and rep["euler_characteristic"] == 2
    code, out, err = _run(capsys, "--mesh", SPOT, "--spin", "1", "--k", "4", "--json",
                          "--mesh-operator", "given")
    assert code == 0
    assert err.count("curvedspin: warning:") == 1 and "negative cotan weights" in err
    given = json.loads(out)
    assert given["mesh_report"]["intrinsic"] is False
    rel = np.abs(np.subtract(intrinsic["eigenvalues"], given["eigenvalues"])) / np.abs(
        given["eigenvalues"])
    assert 0 < rel.max() < 1e-3


def test_unknown_mesh_operator_is_one_line(capsys):
    code, out, err = _run(capsys, "--mesh", SPOT, "--mesh-operator", "delaunay")
    assert code == 2 and out == "" and err.count("\n") == 1

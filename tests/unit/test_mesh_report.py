"""quantum.discretisations.mesh_report: counts, topology, suspect and refused meshes."""

import json
import math
import re

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import torus
from curvedspin.quantum.discretisations.mesh import MeshError, TriangleMesh, icosphere, mesh_bundle
from curvedspin.quantum.discretisations.mesh_report import MeshReport, mesh_report
from curvedspin.quantum.discretisations.surface_mesh import mesh_surface


def test_icosphere_report_is_clean_and_json_ready():
    rep = mesh_report(icosphere(2))
    assert (rep.vertices, rep.faces, rep.edges) == (162, 320, 480)
    assert rep.euler_characteristic == 2 and rep.genus == 0 and rep.closed
    assert rep.boundary_loops == 0 and rep.duplicate_vertices == 0
    assert rep.obtuse_faces == 0 and rep.folded_faces == 0
    assert rep.negative_weights_given == 0 and rep.flips == 0
    assert rep.negative_weights_intrinsic == 0 and rep.warning() is None
    d = rep.to_dict()
    assert json.loads(json.dumps(d, allow_nan=False)) == d
    assert set(d) >= {"vertices", "faces", "genus", "folded_faces", "flips",
                      "negative_weights_given", "negative_weights_intrinsic"}


def test_the_bundle_carries_the_report():
    m = icosphere(1)
    rep = mesh_bundle(m).info["mesh_report"]
    assert isinstance(rep, MeshReport) and rep.intrinsic and rep.flips == 0
    given = mesh_bundle(m, intrinsic=False).info["mesh_report"]
    assert not given.intrinsic and given.flips is None
    assert given.to_dict()["negative_weights_intrinsic"] is None
    assert mesh_report(m, intrinsic=False) == given


def test_torus_genus_and_open_mesh_boundary():
    t = mesh_report(mesh_surface(torus(), 8))
    assert t.euler_characteristic == 0 and t.genus == 1 and t.closed
    ico = icosphere(2)
    cap = ico.faces[np.einsum("fk,k->f", ico.vertices[ico.faces].mean(axis=1),
                              [0, 0, 1.0]) < 0.5]
    used = np.unique(cap)
    remap = np.full(ico.n_vertices, -1)
    remap[used] = np.arange(len(used))
    open_mesh = TriangleMesh(ico.vertices[used], remap[cap])
    rep = mesh_report(open_mesh)
    assert rep.boundary_loops == 1 and not rep.closed
    assert rep.euler_characteristic == 1 and rep.genus == 0


def test_obtuse_folded_and_negative_weights_are_counted():
    ico = icosphere(3)
    V = ico.vertices.copy()
    # drag vertex 0 well past its neighbours along the sphere: its fan folds over
    nb = np.unique(ico.faces[np.any(ico.faces == 0, axis=1)])
    nb = nb[nb != 0]
    far = V[nb[0]] + 1.5 * (V[nb[0]] - V[0])
    V[0] = far / np.linalg.norm(far)
    rep = mesh_report(TriangleMesh(V, ico.faces))
    assert rep.folded_faces > 0 and rep.obtuse_faces > 0
    assert rep.negative_weights_given > 0 and rep.negative_weights_intrinsic == 0
    assert rep.flips > 0
    line = rep.warning()
    assert line.startswith("mesh: ") and "folded" in line and "\n" not in line
    as_given = mesh_report(TriangleMesh(V, ico.faces), intrinsic=False).warning()
    assert "negative cotan weight" in as_given and "intrinsic" in as_given


def test_a_slit_gives_duplicate_vertices_and_a_boundary():
    """Two faces of vertex 0's fan moved to a copy of it: a slit, one boundary loop."""
    ico = icosphere(1)
    fan = np.flatnonzero(np.any(ico.faces == 0, axis=1))
    F = ico.faces.copy()
    # two adjacent faces of the fan (sharing an edge through vertex 0)
    first = F[fan[0]]
    nxt = [f for f in fan[1:] if len(set(F[f]) & set(first)) == 2][0]
    for f in (fan[0], nxt):
        F[f][F[f] == 0] = ico.n_vertices
    m = TriangleMesh(np.vstack([ico.vertices, ico.vertices[:1]]), F)
    rep = mesh_report(m)
    assert rep.duplicate_vertices == 1 and rep.boundary_loops == 1
    assert "share a position" in rep.warning()


@pytest.mark.parametrize("make,pattern", [
    (lambda: TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]]),
                          np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])), "shared by 3 faces"),
    (lambda: TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0.0]]),
                          np.array([[0, 1, 2], [0, 1, 3]])), "degenerate|direction"),
    (lambda: TriangleMesh(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0.0]]),
                          np.array([[0, 1, 2], [1, 0, 3]])), "degenerate"),
    (lambda: TriangleMesh(np.array([[0, 0, 0], [1, math.nan, 0], [0, 1, 0.0]]),
                          np.array([[0, 1, 2]])), "non-finite"),
    (lambda: TriangleMesh(icosphere(1).vertices,
                          np.vstack([icosphere(1).faces, icosphere(1).faces[:1]])), "duplicate"),
])
def test_what_cannot_be_solved_is_refused_in_one_line(make, pattern):
    with pytest.raises(InputError) as exc:
        mesh_report(make())
    assert isinstance(exc.value, MeshError)
    msg = str(exc.value)
    assert "\n" not in msg and re.search(pattern, msg), msg

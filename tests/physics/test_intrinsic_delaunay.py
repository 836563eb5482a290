"""Intrinsic Delaunay operators on meshes (issue 23, :mod:`curvedspin.quantum.discretisations.
intrinsic`): no change where the mesh is Delaunay, positive weights and the geometry's own
transports where it is not, the spin structure kept, fields on the intrinsic faces.

Numbers quoted in comments were measured on this code (ħ = m = 1, unit sphere: the levels of
D*D = 2Ĥ are l(l+1) − s², (2l+1)-fold).
"""

import math
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations.intrinsic import intrinsic_bundle
from curvedspin.quantum.discretisations.mesh import (
    TriangleMesh,
    check_spin_structure,
    face_holonomy,
    icosphere,
    jittered_icosphere,
    mesh_bundle,
)
from curvedspin.quantum.discretisations.meshfiles import read_mesh
from curvedspin.quantum.exact import sphere_eigenvalues
from curvedspin.quantum.fields import Fields
from curvedspin.quantum.spectrum import lowest_eigenpairs

DATA = Path(__file__).resolve().parents[1] / "data"


def dense_levels(bundle, s, k):
    H, M = assemble(bundle, s)
    return sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)[:k]


@pytest.mark.parametrize("level", [2, 3])
def test_a_delaunay_icosphere_is_unchanged(level):
    """Icospheres are Delaunay (smallest weight 0.37 at level 2): no flip, and then the
    operator is the given one (the same edges, transports, weights and masses: the 1e-12 and
    1e-10 bounds are the issue's; they hold with zero margin used)."""
    m = icosphere(level)
    given, intr = mesh_bundle(m, intrinsic=False), mesh_bundle(m)
    assert intr.info["mesh_report"].flips == 0
    assert np.array_equal(given.edges, intr.edges)
    assert np.max(np.abs(given.angles - intr.angles)) <= 1e-12
    assert np.allclose(given.weights, intr.weights, rtol=0, atol=1e-12)
    assert np.allclose(given.mass, intr.mass, rtol=1e-12, atol=0)
    for s in (0, Fraction(1, 2), 1):
        a, b = dense_levels(given, s, 30), dense_levels(intr, s, 30)
        assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, np.max(np.abs(a)))


def test_spot_needs_flips_and_stays_close():
    """meshes/spot.obj is not Delaunay: 269 negative weights (down to −0.62), 281 flips,
    none left. Its levels move by ≤ 7e-4 relative (s = 1/2, 1) — the change of the
    operator, not an error: with the given masses the intrinsic s = 1 operator equals
    potpourri3d's intrinsic-Delaunay connection Laplacian to 6e-15 (measured; the optional
    test below). As given (intrinsic=False) it is today's operator, unchanged."""
    m = read_mesh(DATA / "spot.obj")
    given, intr = mesh_bundle(m, intrinsic=False), mesh_bundle(m)
    rep = intr.info["mesh_report"]
    assert rep.negative_weights_given > 200 and rep.negative_weights_intrinsic == 0
    assert 200 < rep.flips < 400
    assert np.min(intr.weights) >= 0
    assert abs(intr.mass.sum() - given.mass.sum()) <= 1e-12 * given.mass.sum()
    for s in (Fraction(1, 2), 1):
        (a, b) = (lowest_eigenpairs(*assemble(x, s), 12, solver="arpack")[0]
                  for x in (given, intr))
        assert np.max(np.abs(a - b) / a) < 2e-3
    check_spin_structure(intr)


def test_spot_matches_potpourri3d_intrinsic_delaunay():
    """The same triangulation, weights and transports as geometry-central: with the mesh's
    own vertex areas as masses (potpourri3d's), the s = 1 levels agree to 1e-10 (6e-15
    measured: eigensolver rounding)."""
    pp3d = pytest.importorskip("potpourri3d")
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    m = read_mesh(DATA / "spot.obj")
    intr, given = mesh_bundle(m), mesh_bundle(m, intrinsic=False)
    H, M = assemble(replace(intr, mass=given.mass), 1)
    ours = lowest_eigenpairs(2 * H, M, 12, solver="arpack")[0]
    V, F = m.vertices, m.faces
    L = pp3d.MeshVectorHeatSolver(V, F).get_connection_laplacian()
    Mp = sps.diags(pp3d.vertex_areas(V, F)).tocsc()
    theirs = np.sort(spla.eigsh(L, 12, M=Mp, sigma=-0.01, return_eigenvectors=False).real)
    assert np.max(np.abs(ours - theirs) / theirs) < 1e-10


def test_flat_mesh_flips_to_the_plane_delaunay_triangulation():
    """On a flat jittered grid the intrinsic edges are straight segments: their lengths are
    the Euclidean distances, no weight is negative, and every transport between interior
    vertices is the plane rotation between their frames, ρ_ij = θ_j − θ_i (θ_v the plane
    angle of v's reference edge, its first outgoing halfedge in the given mesh) — the flipped
    edges' signposts included. Tolerance 1e-10: accumulated rounding of the signposts
    (a few flips per vertex)."""
    n = 14
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float), indexing="ij")
    P = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], 1)
    inner = (x.ravel() > 0) & (x.ravel() < n - 1) & (y.ravel() > 0) & (y.ravel() < n - 1)
    P[inner, :2] += np.random.default_rng(3).uniform(-0.3, 0.3, (inner.sum(), 2))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                        np.stack([a, c, d], -1).reshape(-1, 3)])
    mesh = TriangleMesh(P, F)
    given, intr = mesh_bundle(mesh, intrinsic=False), mesh_bundle(mesh)
    rep = intr.info["mesh_report"]
    assert rep.negative_weights_given > 0 and rep.flips > 0
    assert rep.negative_weights_intrinsic == 0
    _, tri = intrinsic_bundle(mesh, given)
    seg = np.linalg.norm(P[tri.heads] - P[tri.tails], axis=1)
    assert np.allclose(tri.lengths, seg, rtol=1e-12, atol=0)
    assert abs(intr.mass.sum() - given.mass.sum()) < 1e-12 * given.mass.sum()
    i, j = intr.edges.T
    tails, heads = mesh.tails, mesh.heads
    ref = np.full(mesh.n_vertices, -1)
    ref[tails[::-1]] = np.arange(len(tails))[::-1]
    dv = P[heads[ref]] - P[tails[ref]]
    theta = np.arctan2(dv[:, 1], dv[:, 0])
    both = inner[i] & inner[j]
    dev = intr.angles[both] - (theta[j[both]] - theta[i[both]])
    assert np.max(np.abs((dev + math.pi) % (2 * math.pi) - math.pi)) < 1e-10
    assert np.min(intr.weights[both]) >= 0


@pytest.fixture(scope="module")
def jittered():
    m = jittered_icosphere()
    return m, mesh_bundle(m), mesh_bundle(m, intrinsic=False)


def test_jittered_icosphere_is_repaired(jittered):
    """The issue's acceptance: as given the s = 1 levels are off by 8.3% (max relative
    error of any of the 50 lowest eigenvalues; the issue measured 8.2%), on the intrinsic
    Delaunay triangulation by 0.630% — potpourri3d's intrinsic Delaunay connection
    Laplacian on the same mesh: 0.631% (benchmarks/intrinsic_delaunay.py). Bound 1.2× that.
    1,157 flips (≈ the 1,128 negative weights), none left, no level below zero."""
    m, intr, given = jittered
    rep = intr.info["mesh_report"]
    assert rep.folded_faces == 5 and rep.negative_weights_given > 1000
    assert 0 < rep.flips <= 3 * rep.edges                 # terminates, and O(E)
    assert rep.negative_weights_intrinsic == 0 and np.min(intr.weights) >= 0
    exact = sphere_eigenvalues(1, 50)[0] * 2
    errs = {}
    for name, b in (("intrinsic", intr), ("given", given)):
        w = lowest_eigenpairs(2 * assemble(b, 1)[0], assemble(b, 1)[1], 50,
                              solver="arpack")[0]
        assert w.min() > 0
        errs[name] = np.max(np.abs(w - exact) / exact)
    assert errs["given"] > 0.07
    assert errs["intrinsic"] < 1.2 * 0.006308


def test_jittered_icosphere_keeps_the_spin_structure(jittered):
    """s = 1/2 on the flipped mesh: every face holonomy is e^{isK_f} (the lifts carried
    through 1,157 flips), and the levels l(l+1) − 1/4 within 0.5% (0.14% measured at
    l = 1/2, 0.34% at l = 11/2) with their multiplicities 2, 4, 6."""
    _, intr, _ = jittered
    check_spin_structure(intr)
    K = intr.info["face_curvature"]
    hol = face_holonomy(intr)
    dev = (hol - K) / (2 * math.pi)
    assert np.sum(np.abs(dev) > 1e-9) <= 1                # the root face carries −2πχ
    assert abs(np.sum(K) - 4 * math.pi) < 1e-9
    H, M = assemble(intr, Fraction(1, 2))
    w = lowest_eigenpairs(2 * H, M, 12, solver="arpack")[0]
    exact = 2 * sphere_eigenvalues(Fraction(1, 2), 12)[0]
    assert np.max(np.abs(w - exact) / exact) < 5e-3


def test_a_badly_folded_mesh_stays_positive():
    """The issue's second case (57 folded triangles, eigenvalues of −14.4): a stronger
    jitter on level 3 (0.5 of the edge length, 234 folded triangles); as given the s = 1 form
    is indefinite (lowest level −8.4), on the intrinsic triangulation it is positive (weights
    ≥ 0; 646 flips, some making loops round degree-1 vertices inside folds). The levels are
    not the sphere's (the folds add area and cone angles): the mesh is not that surface, which
    the report's warning says."""
    m = jittered_icosphere(level=3, amplitude=0.5, seed=1)
    given, intr = mesh_bundle(m, intrinsic=False), mesh_bundle(m)
    assert given.info["mesh_report"].folded_faces > 100
    assert dense_levels(given, 1, 5)[0] < 0
    assert np.min(intr.weights) >= 0
    for s in (0, Fraction(1, 2), 1):
        assert dense_levels(intr, s, 5)[0] > -1e-10
    check_spin_structure(intr)
    assert "folded" in intr.info["mesh_report"].warning()


def test_fields_live_on_the_intrinsic_faces():
    """A uniform field (Haldane, flux N = 2, Q = s + 1 = 1 for s = 0 here: levels
    l(l+1) − 1) on the jittered level-3 sphere: the face complex is the intrinsic one
    (fluxes by its areas, Σ = 2πN), phases exact; a formula field by the vertex rule; the
    levels close to Haldane's (bounds 3% and 5%: the mesh's O(h²) at level 3)."""
    m = jittered_icosphere(level=3)
    b = mesh_bundle(m, Fields(flux=2))
    assert b.info["mesh_report"].flips > 0
    Phi = b.info["face_flux"]
    assert len(Phi) == len(b.info["intrinsic_faces"])
    assert abs(Phi.sum() - 4 * math.pi) < 1e-10
    assert b.info["phase_residual"] < 1e-10
    w = dense_levels(b, 0, 8) * 2
    assert np.allclose(w[:3], 1.0, rtol=0.03) and np.allclose(w[3:8], 5.0, rtol=0.05)
    # the same uniform field as a formula, charge chosen for 2 quanta through the mesh's
    # area: the vertex rule on the intrinsic faces gives the same face fluxes
    area = float(np.sum(b.mass))
    bf = mesh_bundle(m, Fields(field="1", charge=4 * math.pi / area))
    assert bf.info["flux_quanta"] == 2
    assert np.allclose(bf.info["face_flux"], Phi, rtol=0, atol=1e-12)
    assert np.allclose(dense_levels(bf, 0, 8) * 2, w, rtol=1e-9)


def test_the_torus_spin_structures_survive_the_flips():
    """A curved height field (the catalogue's graph, resolution 24: 280 flips with
    intrinsic=True) keeps each chosen spin structure: the s = 1/2 levels stay within 2% of the
    given mesh's (0.5% measured at resolution 32; a wrong structure moves them by O(1): the
    "pp" ground level is 0, the "aa" one 0.25)."""
    from curvedspin.classical.surfaces import graph
    from curvedspin.quantum.discretisations.surface_mesh import surface_mesh_bundle

    m = graph()
    for st in ("pp", "aa", "ap"):
        given = surface_mesh_bundle(m, 24, st, intrinsic=False)
        intr = surface_mesh_bundle(m, 24, st, intrinsic=True)
        assert intr.info["mesh_report"].flips > 0 and intr.info["spin_structure"] == st
        check_spin_structure(intr)
        a, b = (lowest_eigenpairs(*assemble(x, Fraction(1, 2)), 6, solver="arpack")[0]
                for x in (given, intr))
        assert np.allclose(a, b, rtol=0.02, atol=2e-3)

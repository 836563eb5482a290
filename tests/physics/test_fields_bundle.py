"""Magnetic fields, potentials and orderings on the grid and mesh bundles
(:mod:`curvedspin.quantum.discretisations.fields_bundle`): Haldane's sphere, flat-torus Landau
levels, gauge independence, ξR and da Costa, refusals.

Units ħ = m = R = 1 unless stated. Numbers quoted in comments were measured on this code.
"""

import math
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import graph, revolution, sphere, torus
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations import discretise, mesh_bundle
from curvedspin.quantum.discretisations.fields_bundle import (
    edge_phases,
    mesh_curvatures,
    mesh_face_complex,
)
from curvedspin.quantum.discretisations.grid import grid_face_complex, plaquette_holonomy
from curvedspin.quantum.discretisations.mesh import MeshError, TriangleMesh, face_holonomy
from curvedspin.quantum.discretisations.surface_mesh import mesh_surface
from curvedspin.quantum.fields import Fields
from curvedspin.quantum.spectrum import lowest_eigenpairs

LADDERS = {"grid": [12, 24, 48], "mesh": [2, 3, 4]}


def levels(bundle, s, k, hbar=1.0, mass=1.0):
    H, M = assemble(bundle, s, hbar=hbar, mass=mass)
    if H.shape[0] <= 400:
        import scipy.linalg as sla

        return sla.eigh(H.toarray(), M.toarray(), eigvals_only=True)[:k]
    return lowest_eigenpairs(H, M, k, solver="arpack")[0]


def haldane(s, N, n_levels, R=1.0, hbar=1.0, mass=1.0):
    """Haldane's sphere: Q = s + N/2, E_l = ħ²[l(l+1) − Q²]/(2mR²), l = |Q|, |Q|+1, …,
    (2l+1)-fold. Returns the energies with multiplicity and the (E, 2l+1) pairs."""
    Q = Fraction(s) + Fraction(N) / 2
    pairs = [(hbar**2 * float(l * (l + 1) - Q * Q) / (2 * mass * R**2), int(2 * l + 1))
             for l in (abs(Q) + j for j in range(n_levels))]
    return np.repeat([e for e, _ in pairs], [m for _, m in pairs]), pairs


def order(errors, dofs):
    return np.polyfit(np.log(1 / np.sqrt(dofs)), np.log(errors), 1)[0]


# ---------------------------------------------------------------------------- Haldane
CASES = [(s, N) for s in ("0", "1", "1/2") for N in (1, 2, 5)]


@pytest.fixture(scope="module")
def haldane_ladders():
    """Every (method, s, N) on its ladder: the three lowest Landau levels of the sphere."""
    S = sphere(1.0)
    out = {}
    for method, ladder in LADDERS.items():
        for s, N in CASES:
            exact, pairs = haldane(s, N, 3)
            runs = []
            for r in ladder:
                b = discretise(S, method, r, fields=Fields(flux=N))
                runs.append((b.n_nodes, levels(b, Fraction(s), len(exact))))
            out[method, s, N] = (exact, pairs, runs)
    return out


@pytest.mark.parametrize("method", list(LADDERS))
@pytest.mark.parametrize("s, N", CASES)
def test_haldane_sphere_converges_at_order_two(haldane_ladders, method, s, N):
    exact, pairs, runs = haldane_ladders[method, s, N]
    err = np.array([np.max(np.abs(E - exact) / exact) for _, E in runs])
    p = order(err, [n for n, _ in runs])
    # measured orders 1.978–1.995 (grid), 1.972–1.997 (mesh); relative errors on the finest
    # rung ≤ 6.4e-3 (grid 48 × 96) and ≤ 8.9e-3 (icosphere level 4), largest at N = 5, s = 1
    assert abs(p - 2) < 0.1, f"order {p:.3f}, errors {err}"
    assert err[-1] < 0.012
    # the degeneracies are resolved: each exact (2l+1)-fold level is a cluster whose spread
    # (measured ≤ 2.0e-3 of the level) is far below the gap to the next level
    E = runs[-1][1]
    start = 0
    for (e, mult), nxt in zip(pairs, pairs[1:] + [(None, 0)], strict=True):
        cluster = E[start:start + mult]
        assert np.ptp(cluster) < 0.005 * e
        if nxt[0] is not None:
            assert E[start + mult] - cluster.max() > 0.5 * (nxt[0] - e)
        start += mult


def test_local_haldane_formula_matches_quantum_exact():
    """The formula above against quantum.exact (written independently, by another hand)."""
    exact = pytest.importorskip("curvedspin.quantum.exact")
    if not hasattr(exact, "haldane_sphere_eigenvalues"):
        pytest.skip("quantum.exact has no haldane_sphere_eigenvalues yet")
    for s, N in CASES + [("1", -2), ("-1/2", 3)]:
        mine = haldane(s, N, 3, R=1.3, hbar=0.7, mass=1.1)[0]
        theirs = exact.haldane_sphere_eigenvalues(Fraction(s), N, len(mine), radius=1.3,
                                                  hbar=0.7, mass=1.1)[0]
        assert np.allclose(mine, theirs, rtol=1e-14, atol=1e-14)


def test_charge_and_spin_add_with_the_stated_sign():
    """Q = s + N/2: s = 1 with N = −2 is the scalar sphere (Q = 0), with N = +2 it is Q = 2
    (grid 10 × 20: errors ≤ 5 % of the level, measured 4.8 % at l = 2); and s = 1, N = 0
    equals s = 0, N = 2 (both Q = 1) to rounding on the grid (measured 1.6e-13), where the
    face fluxes sK_f and Φ_f are the same numbers (both ∫_f dA/R² to quadrature)."""
    S = sphere(1.0)
    b = {N: discretise(S, "grid", 10, fields=Fields(flux=N)) for N in (-2, 2)}
    e_minus, e_plus = levels(b[-2], 1, 9), levels(b[2], 1, 9)
    exact = haldane(1, -2, 3)[0]                                   # Q = 0: 0, 1 ×3, 3 ×5
    assert np.max(np.abs(e_minus - exact) / np.maximum(exact, 1)) < 0.06
    assert np.max(np.abs(e_plus[:5] - 1.0)) < 0.03                 # Q = 2: l = 2, E = 1
    q1 = levels(discretise(S, "grid", 10), 1, 9)
    q1_flux = levels(discretise(S, "grid", 10, fields=Fields(flux=2)), 0, 9)
    assert np.max(np.abs(q1 - q1_flux)) < 1e-10


def test_field_formula_charge_and_hbar_scale_like_the_flux():
    """B = 1/4 with q = 2, ħ = 1/2 carries q∮B dA/ħ = 2π·2 quanta: the levels are ħ² times
    those of flux 2 (rounding), and B in (θ, φ) or in x, y, z gives the same phases."""
    S = sphere(1.0)
    for method, r in (("grid", 12), ("mesh", 2)):
        a = levels(discretise(S, method, r, fields=Fields(flux=2)), 1, 10)
        b = discretise(S, method, r, fields=Fields(field="0.25", charge=2), hbar=0.5)
        assert b.info["flux_quanta"] == 2
        assert np.allclose(levels(b, 1, 10, hbar=0.5), 0.25 * a, rtol=1e-10, atol=1e-12)
        c = discretise(S, method, r, fields=Fields(field="1 + 0.5*cos(theta)"))
        d = discretise(S, method, r, fields=Fields(field="1 + 0.5*z"))
        assert c.info["flux_quanta"] == 2        # ∮(1 + cos θ/2) dA = 4π
        assert np.max(np.abs(c.phases - d.phases)) < 1e-12


# ---------------------------------------------------------------------------- the phases
@pytest.mark.parametrize("method, res", [("grid", 8), ("mesh", 2)])
def test_face_holonomies_are_the_fluxes_mod_2pi(method, res):
    b = discretise(sphere(1.0), method, res, fields=Fields(field="1 + 1.5*cos(theta)**2",
                                                           charge=2))
    cx = grid_face_complex(b) if method == "grid" else mesh_face_complex(b)
    D = cx.incidence
    # the incidence walks the same loops as the spin holonomy checks
    spin = plaquette_holonomy(b) if method == "grid" else face_holonomy(b)
    assert np.max(np.abs(np.angle(np.exp(1j * (D @ b.angles - spin))))) < 1e-12
    Phi = b.info["face_flux"]
    assert abs(np.sum(Phi) - 2 * math.pi * b.info["flux_quanta"]) < 1e-11
    wrapped = np.angle(np.exp(1j * (D @ b.phases - Phi)))
    # the solve's residual is rounding (measured ≤ 2e-15 against fluxes of size 2π·N)
    assert np.max(np.abs(wrapped)) < 1e-12 and b.info["phase_residual"] < 1e-12


@pytest.mark.parametrize("method, res", [("grid", 8), ("mesh", 2)])
@pytest.mark.parametrize("s", [Fraction(0), Fraction(1, 2), Fraction(1)])
def test_gauge_independence(method, res, s):
    """Another Dirac-string face and a random χ (φ_ij → φ_ij + χ_i − χ_j): the spectrum is
    unchanged to 1e-10 (dense eigensolver, levels O(10): rounding ~1e-13)."""
    b = discretise(sphere(1.0), method, res, fields=Fields(flux=5))
    cx = grid_face_complex(b) if method == "grid" else mesh_face_complex(b)
    other, _ = edge_phases(cx, b.info["face_flux"], 5, weights=b.weights,
                           dirac_face=cx.n_faces // 2 + 3)
    assert np.max(np.abs(np.angle(np.exp(1j * (other - b.phases))))) > 0.1  # another gauge
    chi = np.random.default_rng(3).uniform(-10, 10, b.n_nodes)
    e0 = levels(b, s, 40)
    for g in (replace(b, phases=other), b.magnetic_regauge(chi)):
        assert np.max(np.abs(levels(g, s, 40) - e0)) < 1e-10


def test_trivial_fields_give_the_same_bundle():
    for method, r in (("grid", 8), ("mesh", 2)):
        a = discretise(sphere(1.0), method, r)
        for f in (None, Fields(), Fields(charge=0, flux=3)):
            b = discretise(sphere(1.0), method, r, fields=f)
            assert b.phases is None and b.potential is None
            for name in ("xyz", "mass", "edges", "weights", "angles"):
                assert np.array_equal(getattr(a, name), getattr(b, name))


# ---------------------------------------------------------------------------- Landau levels
@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_flat_torus_landau_levels(method):
    """z = 0 over [0, 2π)²: flux N = 4, ω_c = qB/m = 2πN/A; levels ħω_c(n + ½), N-fold.
    Errors 0.0199 → 0.0050 (of ħω_c) from 32 to 64 cells (order 2.00), each level exactly
    N-fold on this lattice (a discrete magnetic translation symmetry)."""
    N = 4
    wc = 2 * math.pi * N / (4 * math.pi**2)
    exact = np.repeat(np.arange(3) + 0.5, N)
    err = []
    for r in (32, 64):
        b = discretise(graph("0"), method, r, fields=Fields(flux=N))
        E = levels(b, 0, 3 * N) / wc
        err.append(np.max(np.abs(E - exact)))
        for n in range(3):
            assert np.ptp(E[n * N:(n + 1) * N]) < 1e-8
    assert err[-1] < 6e-3 and abs(math.log2(err[0] / err[1]) - 2) < 0.1


# ---------------------------------------------------------------------------- ξR, da Costa
@pytest.mark.parametrize("method, res", [("grid", 16), ("mesh", 3)])
def test_xi_shifts_the_sphere_levels(method, res):
    """ξR = 2ξK on the sphere of radius R shifts every level by ħ²ξ·2/(2mR²): exactly on
    the grid (K exact at the nodes: measured 2e-15); on the mesh the angle-defect K is only
    right on average (pointwise off by up to 15 % at the icosphere's irregular vertices), the
    shift is off by 2.0e-4 at level 3 and 5.0e-5 at level 4 (order 2)."""
    R, hbar, mass, xi = 1.5, 0.7, 1.3, 0.25
    S = sphere(R)
    e0 = levels(discretise(S, method, res), Fraction(1, 2), 12, hbar, mass)
    b = discretise(S, method, res, fields=Fields(xi=xi), hbar=hbar, mass=mass)
    e1 = levels(b, Fraction(1, 2), 12, hbar, mass)
    shift = hbar**2 * xi * 2 / (2 * mass * R**2)
    assert np.max(np.abs(e1 - e0 - shift)) < (1e-13 if method == "grid" else 4e-4)


def test_dacosta_vanishes_on_the_sphere():
    """H² = K on the round sphere: the grid's term is rounding; the mesh's discrete H² − K
    is not small pointwise (±0.17 at the icosphere's irregular vertices, its mean O(h²)),
    but the level shifts vanish at order 2: 9.1e-3, 2.2e-3, 5.6e-4 at levels 2, 3, 4."""
    S = sphere(1.0)
    g = discretise(S, "grid", 16, fields=Fields(ordering="dacosta"))
    assert np.max(np.abs(g.potential)) < 1e-13
    shifts = []
    for L in (2, 3, 4):
        e0 = levels(discretise(S, "mesh", L), 0, 9)
        e1 = levels(discretise(S, "mesh", L, fields=Fields(ordering="dacosta")), 0, 9)
        shifts.append(np.max(np.abs(e1 - e0)))
    assert shifts[-1] < 1e-3
    assert abs(order(shifts, [10 * 4**L + 2 for L in (2, 3, 4)]) - 2) < 0.1


def test_dacosta_torus_curvatures_converge_pointwise():
    """On the structured torus mesh (R = 2, r = 1) K and H² − K converge pointwise at
    order 2 (max errors 2.5e-2, 6.3e-3, 1.6e-3 at 16, 32, 64 cells) to
    K = cos θ/(r(R + r cos θ)), H² − K = R²/(4r²(R + r cos θ)²)."""
    T = torus(2.0, 1.0)
    err = []
    for n in (16, 32):
        m = mesh_surface(T, n)
        K, H = mesh_curvatures(m, mesh_bundle(m))
        c = np.cos(m.coords[:, 0])
        err.append(max(np.max(np.abs(K - c / (2 + c))),
                       np.max(np.abs(H**2 - K - 4 / (4 * (2 + c) ** 2)))))
    assert err[-1] < 8e-3 and abs(math.log2(err[0] / err[1]) - 2) < 0.15


@pytest.fixture(scope="module")
def dacosta_torus():
    T = torus(2.0, 1.0)
    return {(method, s): [levels(discretise(T, method, r, fields=Fields(ordering="dacosta")),
                                 s, 8) for r in (16, 32, 64)]
            for method in ("grid", "mesh") for s in (Fraction(0), Fraction(1, 2))}


# Richardson-extrapolated levels (h² from 32 and 64 cells), ħ = m = 1, torus R = 2, r = 1,
# da Costa ordering; grid and mesh agree to ≤ 1.5e-6 (for the lead's axisym cross-check)
DACOSTA_TORUS = {
    Fraction(0): [-0.1755829, 0.0, 0.0, 0.3144230, 0.3144230, 0.3193055, 0.3360172,
                  0.4883659],
    Fraction(1, 2): [-0.1556079, -0.0031825, -0.0031825, 0.2905516, 0.2905516, 0.3301425,
                     0.3631082, 0.4877163],
}


@pytest.mark.parametrize("method", ["grid", "mesh"])
@pytest.mark.parametrize("s", [Fraction(0), Fraction(1, 2)])
def test_dacosta_torus_levels_converge(dacosta_torus, method, s):
    """Successive differences fall at order 1.7–2.0 (grid s = 0: 1.72, still preasymptotic;
    the others 1.96–2.00); the extrapolations of both methods agree to 1.5e-6 and match the
    table. For s = 0 the m = ±1 modes constant in θ have E = m²/(2ρ²) − R²/(8r²ρ²) = 0
    exactly at R = 2, r = 1: a closed-form check (extrapolated |E| ≤ 8e-7)."""
    runs = np.array(dacosta_torus[method, s])
    d = np.max(np.abs(np.diff(runs, axis=0)), axis=1)
    assert 1.6 < math.log2(d[0] / d[1]) < 2.2
    rich = runs[-1] + (runs[-1] - runs[-2]) / 3
    assert np.max(np.abs(rich - DACOSTA_TORUS[s])) < 3e-6
    if s == 0:
        assert np.max(np.abs(rich[1:3])) < 2e-6


# ---------------------------------------------------------------------------- potentials
def test_potential_in_coordinates_or_embedding():
    """V = cos θ on the unit sphere is V = z: the same bundle potential to rounding; V enters
    at the free nodes only (none at the Dirichlet ghosts of a boundary)."""
    S = sphere(1.0)
    for method, r in (("grid", 8), ("mesh", 2)):
        a = discretise(S, method, r, fields=Fields(potential="cos(theta)"))
        b = discretise(S, method, r, fields=Fields(potential="z"))
        assert np.max(np.abs(a.potential - b.potential)) < 1e-14
    cyl = discretise(revolution("1", "-t", 0.0, 2.0), "grid", 12,
                     fields=Fields(potential="1/t"))
    assert np.all(cyl.potential[cyl.dirichlet] == 0)


def test_open_surface_takes_any_flux():
    """On a surface with boundary no Dirac condition: flux 1.5 on a cylinder is accepted,
    the phases solve Dφ = Φ exactly (no string), grid and mesh agree to their error."""
    C = revolution("1", "-t", 0.0, 2.0)
    e = {}
    for method in ("grid", "mesh"):
        b = discretise(C, method, 24, fields=Fields(flux=1.5))
        assert b.info["flux_quanta"] == 0 and b.info["phase_residual"] < 1e-12
        e[method] = levels(b, 0, 4)
    assert np.max(np.abs(e["grid"] - e["mesh"])) < 2e-3 * np.max(e["grid"])


# ---------------------------------------------------------------------------- refusals
@pytest.mark.parametrize("method, res", [("grid", 8), ("mesh", 2)])
@pytest.mark.parametrize("fields, words", [
    (dict(flux=1.5), "whole number of quanta, got 1.5"),
    (dict(field="0.3"), "2π·0.6"),
    (dict(potential="log(x)"), "not finite at (theta, phi, x, y, z)"),
    (dict(field="log(z)"), "field formula 'log(z)' is not finite"),
    (dict(potential="__import__('os')"), "potential:"),
])
def test_refusals_are_one_line(method, res, fields, words):
    with pytest.raises(InputError) as exc:
        discretise(sphere(1.0), method, res, fields=Fields(**fields))
    assert words in str(exc.value) and "\n" not in str(exc.value)


def test_mesh_file_formulas_are_in_xyz_and_orientation_is_required():
    ico = mesh_surface(sphere(1.0), 2)
    plain = TriangleMesh(ico.vertices, ico.faces)
    # a mesh file is its own surface: the flux of B = 1 + z/2 through the icosahedral
    # polyhedron (area 12.33, not 4π) is 2π·1.96, refused; scaled to its area it is 2 quanta
    with pytest.raises(InputError, match="2π·1.96"):
        mesh_bundle(plain, Fields(field="1 + 0.5*z"))
    scale = 4 * math.pi / plain.total_area
    b = mesh_bundle(plain, Fields(field=f"{scale!r}*(1 + 0.5*z)"))
    assert b.info["flux_quanta"] == 2
    with pytest.raises(InputError, match="theta"):
        mesh_bundle(plain, Fields(potential="theta"))
    # a Möbius strip: no orientation, refused (validation names the edge)
    n = 12
    ang = 2 * math.pi * np.arange(n) / n
    V = np.concatenate([np.stack([(1 + w * np.cos(ang / 2)) * np.cos(ang),
                                  (1 + w * np.cos(ang / 2)) * np.sin(ang),
                                  w * np.sin(ang / 2)], 1) for w in (-0.3, 0.3)])
    F = []
    for i in range(n):
        j = (i + 1) % n
        a, b_, c, d = i, j, n + i, n + j
        if j == 0:                               # the half twist swaps the two rims
            b_, d = d, b_
        F += [[a, b_, d], [a, d, c]]
    with pytest.raises(MeshError, match="orient|same direction"):
        mesh_bundle(TriangleMesh(V, np.array(F)), Fields(flux=1))

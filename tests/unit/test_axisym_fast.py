"""The numeric fast path of the axisymmetric solver: closed-form profiles of the catalogue's
surfaces of revolution against their symbolic Manifolds, and a start-up without sympy.

Tolerances: the closed forms and the lambdified sympy expressions evaluate the same functions
with different rounding (a few ε), and the solver is backward stable (measured ≲ 5e-15
relative on the levels), so the two paths agree to ~1e-15; 1e-13 leaves a factor ~30 for other
BLAS/LAPACK builds. The sphere's exact levels are met to 1e-12 (measured ≲ 5e-15). Sampled
eigenfunctions are compared at 1e-11 of their maximum (their coefficients carry the
eigenvector's rounding, ~1e-14, amplified by near-degeneracies inside a block: none here).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from curvedspin.classical.errors import CurvedspinError
from curvedspin.classical.revolution import RevolutionProfile
from curvedspin.classical.surfaces import (
    SURFACES,
    SurfaceError,
    make_surface,
    sphere,
    sphere_profile,
    spheroid,
    spheroid_profile,
    surface_profile,
    torus,
    torus_profile,
)
from curvedspin.quantum.discretisations.axisym import axisym_spectrum, is_axisymmetric
from curvedspin.quantum.exact import sphere_eigenvalues
from curvedspin.quantum.solve import solve_spectrum

ROOT = Path(__file__).resolve().parents[2]
K = 40
PATH_RTOL = 1e-13
EXACT_RTOL = 1e-12

# (symbolic factory, closed-form factory, parameters)
CASES = {
    "sphere-1": (sphere, sphere_profile, {"radius": 1.0}),
    "sphere-2": (sphere, sphere_profile, {"radius": 2.0}),
    "sphere-0.7": (sphere, sphere_profile, {"radius": 0.7}),
    "oblate": (spheroid, spheroid_profile, {"a": 1.0, "c": 0.5}),
    "prolate": (spheroid, spheroid_profile, {"a": 1.0, "c": 2.0}),
    "torus": (torus, torus_profile, {"R": 2.0, "r": 1.0}),
    "torus-thin": (torus, torus_profile, {"R": 3.0, "r": 0.5}),
}


@pytest.fixture(scope="module")
def pairs():
    """(Manifold, RevolutionProfile) of every case; the Manifolds are the slow part."""
    return {name: (sym(**p), num(**p)) for name, (sym, num, p) in CASES.items()}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a − b| / max(|b|, b_1), b_1 the lowest nonzero |b| (the s = 0 zero mode)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.min(np.abs(b[np.abs(b) > 1e-8]))
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), scale)))


# ---------------------------------------------------------------------------- the profiles
@pytest.mark.parametrize("name", list(CASES))
def test_closed_forms_match_the_symbolic_geometry(pairs, name):
    """ρ, √g_tt, ω_φ, the area element and the embedding, at interior points."""
    manifold, fast = pairs[name]
    slow = RevolutionProfile.from_manifold(manifold)
    assert fast.domain == slow.domain and fast.periodic == slow.periodic
    assert fast.name == manifold.name and fast.params == manifold.params
    (t0, t1), _ = fast.domain
    t = t0 + (t1 - t0) * np.linspace(0.003, 0.997, 101)
    for u, v in zip(fast.at(t), slow.at(t), strict=True):
        assert np.max(np.abs(u - v)) <= 1e-14 * max(1.0, np.max(np.abs(v)))
    assert np.allclose(fast.volume_element_at(t),
                       manifold.volume_element_at(t, np.zeros_like(t)), rtol=1e-14, atol=0)
    T, P = np.meshgrid(t[::10], np.linspace(0, 2 * np.pi, 7), indexing="ij")
    assert np.allclose(fast.embed(T, P), manifold.embed(T, P), rtol=0, atol=1e-14)


def test_catalogue_profiles_and_validation():
    assert all(SURFACES[n].profile is not None for n in ("sphere", "spheroid", "torus"))
    assert surface_profile("revolution") is None and surface_profile("graph") is None
    p = surface_profile("torus", {"R": "3", "r": 0.5})
    assert isinstance(p, RevolutionProfile) and p.params == {"R": 3.0, "r": 0.5}
    assert is_axisymmetric(p)
    # the same checks and messages as the symbolic factories
    for name, params in (("sphere", {"radius": "-1"}), ("torus", {"R": 1, "r": 2}),
                         ("spheroid", {"c": "0"}), ("sphere", {"radius": "inf"}),
                         ("sphere", {"radius": "2*x"}), ("torus", {"q": 1})):
        with pytest.raises(SurfaceError) as fast:
            surface_profile(name, params)
        with pytest.raises(SurfaceError) as slow:
            make_surface(name, params)
        assert str(fast.value) == str(slow.value)
    assert surface_profile("sphere", {"radius": "2*pi"}).params["radius"] == 2 * math.pi


# ---------------------------------------------------------------------------- the spectra
@pytest.mark.parametrize("name,spins", [
    ("sphere-1", ["0", "1/2", "1", "2"]), ("sphere-2", ["0", "1/2", "1", "2"]),
    ("sphere-0.7", ["1/2", "1"]), ("oblate", ["0", "1/2", "1"]),
    ("prolate", ["0", "1", "2"]), ("torus", ["0", "1"]), ("torus-thin", ["0", "1"]),
])
def test_fast_path_agrees_with_the_symbolic_path(pairs, name, spins):
    manifold, fast = pairs[name]
    for s in spins:
        a, b = axisym_spectrum(fast, s, K), axisym_spectrum(manifold, s, K)
        assert _rel(a.eigenvalues, b.eigenvalues) < PATH_RTOL
        assert a.resolution == b.resolution and sorted(a.blocks) == sorted(b.blocks)


@pytest.mark.parametrize("structure", ["pp", "pa", "ap", "aa"])
def test_fast_path_torus_spin_structures(pairs, structure):
    manifold, fast = pairs["torus"]
    a = axisym_spectrum(fast, "1/2", K, spin_structure=structure)
    b = axisym_spectrum(manifold, "1/2", K, spin_structure=structure)
    assert _rel(a.eigenvalues, b.eigenvalues) < PATH_RTOL


@pytest.mark.parametrize("radius", [1.0, 2.0])
@pytest.mark.parametrize("s", ["0", "1/2", "1", "2"])
def test_sphere_exact_through_solve_spectrum(radius, s):
    res = solve_spectrum("sphere", params={"radius": radius}, spin=s, method="axisym", k=48)
    exact, _ = sphere_eigenvalues(Fraction(s), 48, radius=radius)
    assert res.exact is not None and np.array_equal(res.exact, exact)
    assert _rel(res.eigenvalues, exact) < EXACT_RTOL


@pytest.mark.parametrize("name,params,spin", [
    ("sphere", {"radius": 2.0}, "1"), ("spheroid", {"a": 1.0, "c": 0.5}, "1/2"),
    ("torus", {"R": 2.0, "r": 1.0}, "1"),
])
def test_solve_spectrum_result_matches_the_manifold_path(name, params, spin):
    """Every field callers use (eigenvectors, xyz, weights, m, multiplets) agrees between the
    catalogue name (closed forms) and the Manifold passed in (symbolic)."""
    fast = solve_spectrum(name, params=params, spin=spin, method="axisym", k=24)
    slow = solve_spectrum(make_surface(name, params), spin=spin, method="axisym", k=24)
    assert fast.method == slow.method == "axisym"
    assert fast.surface == slow.surface == name and fast.params == slow.params
    assert _rel(fast.eigenvalues, slow.eigenvalues) < PATH_RTOL
    assert fast.eigenvectors.shape == slow.eigenvectors.shape == (48 * 96, 24)
    assert np.allclose(fast.xyz, slow.xyz, rtol=0, atol=1e-13)
    assert np.allclose(fast.weights, slow.weights, rtol=1e-13, atol=0)
    # levels of a degenerate multiplet may come in another order (their energies differ by
    # rounding), and an eigenvector's sign is arbitrary: match each level by its m and energy
    # (inside one block the levels are simple) and align the sign
    matched = 0
    for j, (m, E) in enumerate(zip(fast.info["m"], fast.eigenvalues, strict=True)):
        hit = np.flatnonzero((slow.info["m"] == m)
                             & (np.abs(slow.eigenvalues - E) < 1e-10 * E))
        if len(hit) == 0:      # a degenerate partner cut off by k in the other ordering
            continue
        a, b = fast.eigenvectors[:, j], slow.eigenvectors[:, hit[0]]
        sign = np.sign(np.real(np.vdot(b, fast.weights * a)))
        assert np.max(np.abs(a - sign * b)) < 1e-11 * np.max(np.abs(b))
        matched += 1
    assert matched >= 22
    assert [m.multiplicity for m in fast.multiplets] == [m.multiplicity for m in slow.multiplets]
    # sampled eigenfunctions are normalised to quadrature accuracy (Σ area·|ψ|² ≈ 1)
    norms = fast.weights @ np.abs(fast.eigenvectors) ** 2
    assert np.all(np.abs(norms - 1) < 1e-2)


def test_evaluate_grid_is_evaluate_on_the_meshgrid(pairs):
    for name in ("oblate", "torus"):
        res = axisym_spectrum(pairs[name][1], "1", 12)
        (t0, t1), _ = res.profile.domain
        t = t0 + (t1 - t0) * np.linspace(0.01, 0.99, 9)
        phi = np.linspace(0, 2 * np.pi, 5, endpoint=False)
        T, P = np.meshgrid(t, phi, indexing="ij")
        assert np.allclose(res.evaluate_grid(t, phi), res.evaluate(T, P), rtol=0, atol=1e-13)


def test_user_revolution_formula_uses_the_general_path(pairs):
    """A user profile (no closed form) goes through its sympy Manifold, and gives the torus."""
    params = {"rho": "2+cos(t)", "z": "sin(t)", "tmin": 0, "tmax": "2*pi"}
    ref = axisym_spectrum(pairs["torus"][1], 1, 20).eigenvalues
    for method in ("auto", "axisym"):
        res = solve_spectrum("revolution", params=params, spin=1, method=method, k=20)
        assert res.method == "axisym" and res.surface == "revolution"
        assert _rel(res.eigenvalues, ref) < 1e-12


def test_profile_only_with_axisym(pairs):
    fast = pairs["sphere-1"][1]
    assert solve_spectrum(fast, spin=1, k=9).method == "axisym"
    with pytest.raises(CurvedspinError, match="axisym"):
        solve_spectrum(fast, spin=1, k=9, method="grid")
    # an explicit grid/mesh method on a catalogue name still builds the Manifold
    res = solve_spectrum("sphere", spin=1, k=3, method="grid", resolution=6)
    assert res.method == "grid"


# ---------------------------------------------------------------------------- start-up
def test_axisym_command_imports_neither_sympy_nor_matplotlib():
    """`curvedspin eigs --surface sphere --method axisym ...` as a fresh process: no sympy,
    no matplotlib, and the JSON keys of the contract (README, --json)."""
    code = (
        "import io, json, sys, contextlib\n"
        "from curvedspin.cli import main\n"
        "out = []\n"
        "for argv in (['eigs', '--surface', 'sphere', '--method', 'axisym', '--spin', '1',\n"
        "              '--k', '48', '--json', '--quiet'],\n"
        "             ['--surface', 'torus', '--param', 'R=3', '--spin', '1/2', '--k', '6',\n"
        "              '--spin-structure', 'aa', '--json', '--quiet']):\n"
        "    buf = io.StringIO()\n"
        "    with contextlib.redirect_stdout(buf):\n"
        "        assert main(argv) == 0\n"
        "    out.append(json.loads(buf.getvalue()))\n"
        "bad = [m for m in ('sympy', 'matplotlib') if m in sys.modules]\n"
        "print(json.dumps({'bad': bad, 'out': out}))\n"
    )
    # the installed package, from outside the checkout (whose curvedspin/ is only the face)
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT / "tests",
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-800:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["bad"] == []
    sphere_obj, torus_obj = report["out"]
    assert set(sphere_obj) == {"surface", "params", "spin", "method", "resolution", "dof",
                               "eigenvalues", "exact", "multiplets", "timings",
                               "spin_structure", "m", "dimension", "charge", "flux",
                               "field", "potential", "ordering", "xi"}
    assert sphere_obj["method"] == "axisym" and sphere_obj["params"] == {"radius": 1.0}
    assert set(sphere_obj["timings"]) == {"assemble_s", "solve_s"}
    assert [m["multiplicity"] for m in sphere_obj["multiplets"]] == [3, 5, 7, 9, 11, 13]
    exact = [l * (l + 1) / 2 - 0.5 for l in range(1, 7) for _ in range(2 * l + 1)]
    assert sphere_obj["exact"] == exact
    assert _rel(sphere_obj["eigenvalues"], exact) < EXACT_RTOL
    assert torus_obj["params"] == {"R": 3.0, "r": 1.0} and torus_obj["spin_structure"] == "aa"
    assert set(torus_obj) == set(sphere_obj)

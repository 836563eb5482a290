"""curvedspin.classical.spaces: the 3D catalogue against closed-form geometry, and bad input.

Tolerances. The curvatures are the Manifold's symbolic expressions evaluated in floating
point: a few hundred operations on O(1) numbers, so rounding ≲ 1e-13 relative; 1e-10 leaves
a margin. The first structure equation is checked against central differences of the
numeric coframe (h = 1e-5: truncation ~h²·|∂³e| ≈ 1e-10, rounding ~1e-16/h ≈ 1e-11), to
1e-8; the metric against central differences of the embedding (h = 1e-6) to 1e-8. Volumes
are 64-point Gauss–Legendre of smooth integrands (√g = R³ε cosη sinη …), exact to ~1e-14;
checked to 1e-12 relative.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from curvedspin.classical.spaces import (
    SPACES,
    SpaceError,
    make_space,
    resolve_space_params,
    resolve_spin_structure,
    space_points,
    space_spin_structures,
)
from curvedspin.quantum.peter_weyl import frame_scales, scalar_curvature

_BUILT: dict = {}


@pytest.fixture(scope="module")
def build():
    """make_space, each (name, params) built once per module (the Berger sphere's symbolic
    curvature takes ~1.5 s)."""
    def get(name: str, **params: float | str):
        key = (name, tuple(sorted(resolve_space_params(name, params).items())))
        if key not in _BUILT:
            _BUILT[key] = make_space(name, params)
        return _BUILT[key]
    return get


def _points(m, count: int = 24, seed: int = 1) -> np.ndarray:
    """Random interior points, shape (3, count): 5 %–95 % of closed ranges."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.05, 0.95, size=(count, 3))
    lo = np.array([a for a, _ in m.domain])
    hi = np.array([b for _, b in m.domain])
    return (lo + (hi - lo) * f).T


def _scalar(m, pts: np.ndarray) -> np.ndarray:
    return np.einsum("pabab->p", m.riemann_at(*pts))


def _ricci(m, pts: np.ndarray) -> np.ndarray:
    return np.einsum("pabad->pbd", m.riemann_at(*pts))


@pytest.mark.parametrize("name", list(SPACES))
def test_every_space_builds_as_documented(build, name):
    spec = SPACES[name]
    m = build(name)
    assert m.dim == spec.dimension == 3 and m.name == name
    assert tuple(map(str, m.coords)) == spec.coords
    count = sum(m.periodic)
    allowed = space_spin_structures(name)
    assert allowed == spec.spin_structures and allowed[0] == "p" * count
    assert all(len(s) == count and set(s) <= set("pa") for s in allowed)
    assert resolve_spin_structure(name) == "p" * count
    for key in spec.params:
        assert key in m.params
    assert "Coordinates" in spec.factory.__doc__
    pts = space_points(name, _points(m, 5))
    assert pts.shape[0] == 5 and np.all(np.isfinite(pts))


@pytest.mark.parametrize("radius", [1.0, 2.0])
def test_s3_has_constant_sectional_curvature(build, radius):
    m = build("s3", radius=radius)
    R = m.riemann_at(*_points(m))
    d = np.eye(3)
    expect = (np.einsum("ac,bd->abcd", d, d) - np.einsum("ad,bc->abcd", d, d)) / radius**2
    assert np.max(np.abs(R - expect)) < 1e-12
    assert sp.simplify(m.scalar_curvature - sp.Rational(6) / sp.Rational(repr(radius))**2) == 0
    assert abs(m.integrate() - 2 * math.pi**2 * radius**3) < 1e-12 * radius**3


@pytest.mark.parametrize("radius", [1.0, 2.0])
@pytest.mark.parametrize("eps", [0.5, 0.8, 1.5])
def test_berger_curvature_and_volume(build, radius, eps):
    """Scalar (8 − 2ε²)/R² (as Peter–Weyl's constant-Γ computation), Ricci eigenvalues
    (4 − 2ε², 4 − 2ε², 2ε²)/R², volume 2π²R³ε."""
    m = build("berger", radius=radius, eps=eps)
    pts = _points(m)
    scal = (8 - 2 * eps**2) / radius**2
    assert np.allclose(_scalar(m, pts), scal, rtol=1e-10, atol=0)
    assert abs(scalar_curvature(frame_scales(radius, eps)) - scal) < 1e-12
    ric = np.linalg.eigvalsh(_ricci(m, pts))
    expect = np.sort([4 - 2 * eps**2, 4 - 2 * eps**2, 2 * eps**2]) / radius**2
    assert np.allclose(ric, expect, rtol=1e-10, atol=1e-12)
    assert abs(m.integrate() / (2 * math.pi**2 * radius**3 * eps) - 1) < 1e-12


def test_s3_and_berger_metrics_come_from_r4(build):
    """s3: g = pullback of the Euclidean R⁴ metric by the documented point map; berger: the
    same with the Hopf fibre V = ∂ξ1 + ∂ξ2 scaled by ε, g = g₀ + (ε² − 1)(g₀V)(g₀V)ᵀ/R²,
    so g(V, V) = ε²R² and g = g₀ on vectors g₀-orthogonal to V."""
    h = 1e-6
    for name, params, eps in (("s3", {"radius": 2.0}, 1.0),
                              ("berger", {"radius": 2.0, "eps": 0.5}, 0.5)):
        m = build(name, **params)
        u = _points(m, 12)
        J = np.stack([(space_points(name, u + h * e[:, None], params)
                       - space_points(name, u - h * e[:, None], params)) / (2 * h)
                      for e in np.eye(3)], axis=-1)                     # (P, 4, 3)
        g0 = np.einsum("pxi,pxj->pij", J, J)
        gV = g0 @ np.array([0.0, 1.0, 1.0])
        expect = g0 + (eps**2 - 1) * np.einsum("pi,pj->pij", gV, gV) / params["radius"]**2
        assert np.max(np.abs(m.metric_at(*u) - expect)) < 1e-8
        assert np.allclose(np.linalg.norm(space_points(name, u, params), axis=-1), 2.0)


def test_berger_first_structure_equation(build):
    """dθ^a = −ω^a_b ∧ θ^b, with dθ from central differences of the numeric coframe."""
    m = build("berger", radius=1.0, eps=0.5)
    u = _points(m, 16)
    h = 1e-5
    de = np.stack([(m.coframe_at(*(u + h * e[:, None])) - m.coframe_at(*(u - h * e[:, None])))
                   / (2 * h) for e in np.eye(3)], axis=-1)            # [p, a, k, j] = ∂_j e^a_k
    dtheta = np.swapaxes(de, -1, -2) - de                              # [p, a, j, k]
    e = m.coframe_at(*u)                                               # [p, a, i]
    w = m.connection_form_at(*u)                                       # [p, a, b, i]
    wedge = np.einsum("pabj,pbk->pajk", w, e) - np.einsum("pabk,pbj->pajk", w, e)
    assert np.max(np.abs(dtheta + wedge)) < 1e-8
    assert np.max(np.abs(w + np.swapaxes(w, 1, 2))) < 1e-14          # ω_ab = −ω_ba
    assert np.max(np.abs(m.metric_at(*u)[:, 1, 2])) > 0.01            # not orthogonal


@pytest.mark.parametrize("radius, length", [(1.0, 2 * math.pi), (2.0, 3.0)])
def test_s2xs1_curvature_and_volume(build, radius, length):
    m = build("s2xs1", radius=radius, length=length)
    pts = _points(m)
    assert np.allclose(_scalar(m, pts), 2 / radius**2, rtol=1e-12, atol=0)
    R = m.riemann_at(*pts)
    assert np.max(np.abs(R[:, 2])) < 1e-14                             # the z direction is flat
    assert abs(m.integrate() / (4 * math.pi * radius**2 * length) - 1) < 1e-12
    x = space_points("s2xs1", pts, {"radius": radius, "length": length})
    assert np.allclose(np.linalg.norm(x[:, :3], axis=-1), radius) and np.allclose(x[:, 3],
                                                                                    pts[2])


def test_t3_is_flat(build):
    m = build("t3", Lx=1.0, Ly=2.0, Lz=3.0)
    assert np.max(np.abs(m.riemann_at(*_points(m)))) == 0
    assert abs(m.integrate() - 6.0) < 1e-12


def test_conformal_scalar_curvature_closed_form(build):
    """R = −e^{−2φ}(4Δφ + 2|∇φ|²) for g = e^{2φ}δ in three dimensions (flat Δ, ∇)."""
    m = build("conformal")
    x, y, z = m.coords
    phi = sp.Rational(1, 5) * sp.cos(x) * sp.cos(y) * sp.cos(z)
    grad = [sp.diff(phi, c) for c in (x, y, z)]
    lap = sum(sp.diff(phi, c, 2) for c in (x, y, z))
    closed = sp.lambdify((x, y, z), -sp.exp(-2 * phi) * (4 * lap + 2 * sum(g**2 for g in grad)))
    pts = _points(m, 32)
    assert np.allclose(_scalar(m, pts), closed(*pts), rtol=1e-10, atol=1e-12)


def _coordinate_scalar(g: sp.Matrix, coords) -> sp.Expr:
    """The scalar curvature from Christoffel symbols in coordinates (independent of frames)."""
    n = len(coords)
    gi = g.inv()
    G = [[[sum(gi[k, l] * (sp.diff(g[j, l], coords[i]) + sp.diff(g[i, l], coords[j])
                           - sp.diff(g[i, j], coords[l])) for l in range(n)) / 2
           for j in range(n)] for i in range(n)] for k in range(n)]
    ric = sp.zeros(n)
    for s_, v in np.ndindex(n, n):
        ric[s_, v] = sum(sp.diff(G[r][v][s_], coords[r]) - sp.diff(G[r][r][s_], coords[v])
                         + sum(G[r][r][lam] * G[lam][v][s_] - G[r][v][lam] * G[lam][r][s_]
                               for lam in range(n)) for r in range(n))
    return sum(gi[a, b] * ric[a, b] for a in range(n) for b in range(n))


def test_metric_space_scalar_curvature_in_coordinates(build):
    """The default non-orthogonal metric (g_xy = 0.3 cos z): the frame computation against
    the textbook coordinate formula."""
    m = build("metric")
    scal = sp.lambdify(m.coords, _coordinate_scalar(m.metric, m.coords))
    pts = _points(m)
    ref = np.broadcast_to(scal(*pts), pts.shape[1:])
    assert np.allclose(_scalar(m, pts), ref, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(ref)) > 0.01


def test_metric_may_degenerate_on_a_closed_face_only():
    m = make_space("metric", {"gxy": "0", "gyy": "sin(x)**2", "xmax": "pi", "sides": "dpp"})
    assert m.periodic == (False, True, True)
    assert space_spin_structures("metric", {"sides": "dpp"}) == ("pp", "pa", "ap", "aa")
    assert space_spin_structures("metric", {"sides": "ddd"}) == ("",)
    with pytest.raises(SpaceError, match="not positive definite"):
        make_space("metric", {"gxy": "0", "gyy": "sin(x)**2", "xmax": "2*pi",
                              "sides": "dpp"})


@pytest.mark.parametrize("name, params, message", [
    ("s3", {"radius": "-1"}, "radius must be a positive finite number, got -1.0"),
    ("s3", {"radius": "0"}, "radius must be a positive"),
    ("s3", {"radius": "nan"}, "unknown name 'nan'"),
    ("s3", {"radius": "1/0"}, "division by zero"),
    ("berger", {"eps": "0"}, "eps must be a positive"),
    ("berger", {"radius": "-2"}, "radius must be a positive"),
    ("s2xs1", {"length": "-2*pi"}, "length must be a positive"),
    ("t3", {"Ly": "0"}, "Ly must be a positive"),
    ("conformal", {"Lz": "-1"}, "Lz must be a positive"),
    ("metric", {"xmax": "-1"}, "the box needs finite xmin < xmax, got xmin=0, xmax=-1"),
    ("metric", {"zmin": "7"}, "the box needs finite zmin < zmax"),
    ("metric", {"sides": "pp"}, "sides must be three letters p (periodic) or d"),
    ("metric", {"sides": "ppq"}, "sides must be three letters"),
    ("metric", {"gxx": "cos(x)"}, "the metric (gxx, ..., gzz) is not positive definite at "
                                  "(x, y, z) = ("),
    ("metric", {"gxy": "1"}, "is not positive definite"),
    ("metric", {"gxx": "1/sin(x)**2"}, "gxx is not finite at (x, y, z) = (0, "),
    ("metric", {"gyz": "sqrt(x - 1)"}, "gyz is not finite at (x, y, z) = (0, "),
    ("metric", {"gxy": "0.3*cos(z/2)"}, "gxy is not periodic in z over [0, 6.28319]"),
    ("metric", {"gxx": "2 + x*(2*pi - x)/10"},
     "gxx is not periodic in x over [0, 6.28319] (its derivative)"),
    ("metric", {"gxz": "w"}, "gxz: unknown name 'w'"),
    ("metric", {"gxx": "__import__('os')"}, "gxx: function '__import__' is not allowed"),
    ("metric", {"gzz": "z.real"}, "attribute access"),
    ("conformal", {"phi": "0.1*x"}, "phi is not periodic in x over [0, 6.28319]"),
    ("conformal", {"phi": "1/sin(y)"}, "phi is not finite at (x, y, z) = (0, 0, 0)"),
    ("conformal", {"phi": "-1000"}, "phi: the metric e^(2 phi) is not positive definite"),
    ("conformal", {"phi": "0.1*cos(x)", "Lx": "3"}, "phi is not periodic in x over [0, 3]"),
    ("s3", {"diameter": "1"}, "unknown parameter 'diameter' for space 's3'"),
    ("lens", {}, "unknown space 'lens'"),
])
def test_bad_spaces_are_refused_in_one_line(name, params, message):
    with pytest.raises(SpaceError) as info:
        make_space(name, params)
    text = str(info.value)
    assert message in text, text
    assert "\n" not in text


@pytest.mark.parametrize("name, structure", [("s3", "pa"), ("s3", "ap"), ("berger", "aa"),
                                             ("s2xs1", "ap"), ("s2xs1", "p"), ("t3", "pp"),
                                             ("t3", "ppx"), ("metric", "ppa" + "p")])
def test_spin_structures_are_checked(name, structure):
    with pytest.raises(SpaceError) as info:
        resolve_spin_structure(name, structure)
    assert "\n" not in str(info.value)
    assert "--spin-structure" in info.value.message_for_flags()


def test_contractible_loops_have_one_letter():
    assert space_spin_structures("s3") == space_spin_structures("berger") == ("pp",)
    assert space_spin_structures("s2xs1") == ("pp", "pa")
    assert len(space_spin_structures("t3")) == len(space_spin_structures("conformal")) == 8
    assert resolve_spin_structure("s2xs1", "pa") == "pa"
    assert resolve_spin_structure("t3", "apa") == "apa"


def test_factories_refuse_bad_numbers_directly():
    from curvedspin.classical.spaces import berger, metric, s3

    for call in (lambda: s3(math.inf), lambda: berger(eps=-0.5), lambda: s3(True),
                 lambda: metric(xmin=math.nan)):
        with pytest.raises(SpaceError):
            call()


def test_import_and_numeric_parameters_need_no_sympy():
    code = ("import sys\n"
            "from curvedspin.classical.spaces import resolve_space_params, SPACES\n"
            "resolve_space_params('berger', {'eps': '0.3'})\n"
            "from curvedspin.quantum.exact3d import exact_levels\n"
            "exact_levels('t3', {'Lx': '3'}, '1/2', 'apa', 10)\n"
            "assert 'sympy' not in sys.modules\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr

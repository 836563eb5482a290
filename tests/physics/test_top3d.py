"""The classical spinning top in three dimensions (issue 21): invariants, Papapetrou's
physics on S³ and the Berger sphere, Hamilton = Papapetrou on every catalogue space.

Tolerances. dop853 at rtol = atol = 1e-12 accumulates a global error of ~1e-12 per unit of
phase (measured 1e-11 … 4e-11 over 30 time units here); 100 periods (~630 time units) give
≲ 1e-9, which is the bound the issue asks for and the tests use. Exact geometric predictions
(the plane of a great circle, the radius and period of a bent orbit) are checked to 1e-9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from curvedspin.classical.charts import atlas
from curvedspin.classical.killing import (
    killing_fields,
    spin_from_vector,
    spin_vector,
    trajectory_invariants,
)
from curvedspin.classical.spaces import make_space
from curvedspin.classical.trajectory import integrate, measure_period
from curvedspin.quantum.spin import quaternion_multiply


@pytest.fixture(scope="module")
def spaces():
    return {"s3": make_space("s3", {"radius": 2.0}), "berger": make_space("berger", {}),
            "s2xs1": make_space("s2xs1", {}), "t3": make_space("t3", {}),
            "metric": make_space("metric", {"gxy": "0.3*cos(z)", "gzz": "1 + 0.2*sin(y)"}),
            "conformal": make_space("conformal", {})}


def test_killing_fields(spaces):
    counts = {"s3": 6, "berger": 4, "s2xs1": 4, "t3": 3, "metric": 1, "conformal": 0}
    for name, count in counts.items():
        fields = killing_fields(spaces[name])
        assert len(fields) == count, name
        pts = np.array([[0.4, 1.0, 2.0], [0.9, 3.0, 5.0]]).T
        for f in fields:           # ∇_a ξ_b is antisymmetric for a Killing field
            g = f.gradient(*pts)
            assert np.max(np.abs(g + np.swapaxes(g, -1, -2))) <= 1e-12 * (1 + np.abs(g).max())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["s3", "berger", "s2xs1", "metric"])
def test_invariants_over_100_periods(spaces, name):
    """Energy, Casimir and every Killing charge, relative drift ≤ 1e-9 over 100 orbit
    periods (period scale 2π/|v| for unit lengths)."""
    M = spaces[name]
    start = [0.6, 0.3, 0.2] if name != "metric" else [1.0, 2.0, 3.0]
    tr = integrate(M, start, [0.3, 0.8, 0.5], spin_from_vector([0.2, -0.3, 0.4]),
                   100 * 2 * math.pi, samples=2001)
    inv = trajectory_invariants(tr)
    assert inv["max_drift"] <= 1e-9, inv["drift"]


@pytest.mark.slow
def test_symplectic_energy_error_is_bounded_over_10000_periods(spaces):
    """Gauss–Legendre (symplectic) on S² × S¹ from the equator, 8 steps per turn, 10⁴
    periods (the issue's count; ~110 s on a quiet 2-core machine, the suite's longest test):
    the energy error oscillates at O(h⁶) and does not grow — its envelope over the last 5%
    of the run is within 20% of that over the first 5% (a secular drift of the same size
    would double it), and it stays below 1e-3 (measured 1.6e-8 at 100 periods)."""
    tr = integrate(spaces["s2xs1"], [math.pi / 2, 0.0, 0.0], [0.1, 1.0, 0.3],
                   spin_from_vector([0.0, 0.1, 0.2]), 1e4 * 2 * math.pi, samples=8001,
                   method="gauss", steps_per_turn=8)
    err = np.abs(tr.energy / tr.energy[0] - 1)
    assert tr.chart_switches == 0
    assert 0 < err.max() <= 1e-3
    assert err[-400:].max() <= 1.2 * err[:400].max()


def _r4(M, coords, vec):
    """Frame components at chart points → vectors in R⁴ (chart 0's frame)."""
    return np.einsum("kia,ka->ki", atlas(M).chart(0).frame_vectors(coords), vec)


@pytest.mark.parametrize("v", [[0.0, 0.8, 0.0], [0.3, 0.5, -0.4]])
def test_geodesics_are_great_circles(spaces, v):
    M, R = spaces["s3"], 2.0
    speed = float(np.linalg.norm(v))
    T = 2 * math.pi * R / speed
    tr = integrate(M, [0.5, 0.3, 0.2], v, np.zeros((3, 3)), 1.5 * T, samples=1501)
    X, V = tr.xyz, tr.velocity_xyz
    # in the plane of X₀ and V₀ through the origin of R⁴
    P = np.linalg.qr(np.stack([X[0], V[0]], 1))[0]
    assert np.max(np.linalg.norm(X - X @ P @ P.T, axis=1)) <= 1e-9 * R
    assert measure_period(tr) == pytest.approx(T, rel=1e-9)


def test_spin_parallel_to_the_velocity_keeps_the_geodesic(spaces):
    M, R = spaces["s3"], 2.0
    v = np.array([0.3, 0.5, -0.4])
    tr = integrate(M, [0.5, 0.3, 0.2], v, spin_from_vector(0.7 * v), 30.0, samples=601)
    P = np.linalg.qr(np.stack([tr.xyz[0], tr.velocity_xyz[0]], 1))[0]
    assert np.max(np.linalg.norm(tr.xyz - tr.xyz @ P @ P.T, axis=1)) <= 1e-9 * R
    # the spin stays along the velocity (both parallel transported)
    s = spin_vector(tr.spin)
    cos = np.einsum("ka,ka->k", s, tr.velocity) / np.linalg.norm(s, axis=1) / np.linalg.norm(
        tr.velocity, axis=1)
    assert np.min(cos) >= 1 - 1e-10


def test_spin_perpendicular_to_the_velocity_bends_the_orbit(spaces):
    """Round S³ of radius R, s ⊥ v: with R_abcd = (δ_acδ_bd − δ_adδ_bc)/R², Papapetrou gives
    m Dv/dt = R^a_bcd v^b S^cd = Σ·v/R² = (v × s)/R² (Σ_ab = ε_abc s_c) while s is parallel
    transported. So |v| is constant, the orbit turns at the constant geodesic curvature
    κ = |s|/(mR²|v|) about the fixed direction s, and stays in the totally geodesic S² ⊥ s:
    a circle of angular radius ρ, cot ρ = κR = |s|/(mR|v|), in R⁴ of radius R sin ρ, closed
    after 2πR sin ρ/|v|; in R⁴ s is constant (parallel along the circle, normal to its S²)
    and the path bends toward +v × s."""
    M, R, mass = spaces["s3"], 2.0, 1.0
    v, s = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.7])
    rho = math.atan2(mass * R * np.linalg.norm(v), np.linalg.norm(s))
    T = 2 * math.pi * R * math.sin(rho) / np.linalg.norm(v)
    u0 = np.array([0.5, 0.3, 0.2])
    tr = integrate(M, u0, v, spin_from_vector(s), 3 * T, samples=3001)
    E0 = atlas(M).chart(0).frame_vectors(u0)
    n = E0 @ s / np.linalg.norm(s)
    assert np.max(np.abs(tr.xyz @ n)) <= 1e-9 * R
    centre = tr.xyz[:1000].mean(axis=0)
    assert np.allclose(np.linalg.norm(tr.xyz - centre, axis=1), R * math.sin(rho), atol=1e-9)
    assert measure_period(tr) == pytest.approx(T, rel=1e-9)
    assert np.max(np.abs(_r4(M, tr.coords, spin_vector(tr.spin)) - E0 @ s)) <= 1e-9
    dv = (tr.velocity_xyz[2] - tr.velocity_xyz[0]) / (tr.t[2] - tr.t[0])
    assert dv @ (E0 @ np.cross(v, s)) > 0


def _invariant_frame_ode(eps: float, v0: np.ndarray, s0: np.ndarray, t: np.ndarray):
    """Papapetrou in the right-invariant orthonormal frame F_a = c_a x_a q of the Berger
    sphere of :mod:`curvedspin.classical.spaces` (the fibres of q ↦ e^{it}q along F_1 = i q,
    c = (1/ε, 1, 1)): [F_a, F_b] = −2ε_abc (c_a c_b/c_c) F_c, Koszul's Γ_abd = g(∇_aF_b, F_d),
    R from Γ and C — constant coefficients, so v and s obey an autonomous ODE:
    v̇_d = −Γ_abd v_a v_b + R_dbce v_b S_ce, ṡ_d = −Γ_abd v_a s_b (S = Σ/2)."""
    c = np.array([1 / eps, 1.0, 1.0])
    eps3 = np.zeros((3, 3, 3))
    for a, b, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps3[a, b, k], eps3[b, a, k] = 1, -1
    C = -2 * eps3 * c[:, None, None] * c[None, :, None] / c[None, None, :]
    G = 0.5 * (C - np.einsum("bca->abc", C) + np.einsum("cab->abc", C))
    Rpw = (np.einsum("bce,aed->abcd", G, G) - np.einsum("ace,bed->abcd", G, G)
           - np.einsum("abe,ecd->abcd", C, G))          # g(R(F_a, F_b)F_c, F_d)
    Rc = np.einsum("cdba->abcd", Rpw)                     # R_abcd, Ω_ab = ½R_abcd θ^c∧θ^d

    def rhs(_t, y):
        v, s = y[:3], y[3:]
        S = 0.5 * np.einsum("cde,e->cd", eps3, s)
        dv = -np.einsum("abd,a,b->d", G, v, v) + np.einsum("dbce,b,ce->d", Rc, v, S)
        ds = -np.einsum("abd,a,b->d", G, v, s)
        return np.concatenate([dv, ds])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([v0, s0]), t_eval=t, method="DOP853",
                    rtol=1e-13, atol=1e-13)
    return sol.y[:3].T, sol.y[3:].T, c


def test_berger_spin_precession_in_the_invariant_frame(spaces):
    """The chart integration, expressed in the Berger sphere's invariant frame, is the
    constant-coefficient frame ODE's solution (an independent formulation, no chart)."""
    M, eps = spaces["berger"], 0.5
    tr = integrate(M, [0.6, 0.3, 0.2], [0.3, 0.8, 0.5], spin_from_vector([0.2, -0.3, 0.4]),
                   20.0, samples=401)
    x = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float)

    _, _, c = _invariant_frame_ode(eps, np.zeros(3), np.zeros(3), np.array([0.0, 1.0]))
    F = np.stack([c[a] * quaternion_multiply(x[a], tr.xyz)
                  for a in range(3)], -1)                       # (T, 4, 3)
    E = atlas(M).chart(0).frame_vectors(tr.coords)
    rot = np.einsum("kai,kib->kab", np.linalg.pinv(E), F)       # F-frame → chart frame
    assert np.max(np.abs(np.einsum("kab,kac->kbc", rot, rot) - np.eye(3))) <= 1e-10
    vF = np.einsum("kab,ka->kb", rot, tr.velocity)
    # the spin as the tensor it is (the two frames have opposite orientations, det = −1,
    # so the spin *vector* ½ε_abcΣ_ab also flips its sign)
    sF = spin_vector(np.einsum("kab,kac,kcd->kbd", rot, tr.spin, rot))
    v_ode, s_ode, _ = _invariant_frame_ode(eps, vF[0], sF[0], tr.t)
    assert np.max(np.abs(vF - v_ode)) <= 1e-8
    assert np.max(np.abs(sF - s_ode)) <= 1e-8
    assert np.ptp(sF[:, 0]) > 0.05        # the spin does precess in that frame


@pytest.mark.parametrize("name", ["s3", "berger", "s2xs1", "t3", "conformal", "metric"])
def test_hamilton_equals_papapetrou(spaces, name):
    M = spaces[name]
    start = [0.6, 0.3, 0.2] if name in ("s3", "berger", "s2xs1") else [1.0, 2.0, 3.0]
    runs = [integrate(M, start, [0.3, 0.8, 0.5], spin_from_vector([0.2, -0.3, 0.4]), 20.0,
                      samples=201, form=form) for form in ("hamilton", "papapetrou")]
    assert np.max(np.abs(runs[0].coords - runs[1].coords)) <= 1e-9
    assert np.max(np.abs(runs[0].velocity - runs[1].velocity)) <= 1e-9
    assert np.max(np.abs(runs[0].spin - runs[1].spin)) <= 1e-9

"""The spin-coherent packet on the round S³ against the classical spinning top (issue 21).

Parameters: the unit S³, packet centre (η, ξ1, ξ2) = (π/4, 0.3, 0.2) (the Clifford torus,
farthest from the chart's axes), wave vector along e_2, spin along e_3 (perpendicular to
the motion: the orbit bends into a small circle, cot ρ = jħ/(mR|v|)), speed v = ħk = 8,
one classical period, the exact Peter–Weyl propagation, the TWA ensemble (seed 0). The
semiclassical family keeps the classical orbit fixed (jħ, ħk fixed) and scales the width as
w = 0.3·√ħ, so that the packet's spreading per period, δv·T/w ∝ ħ/w², stays the same: the
packet is equally coherent at each ħ, and only the quantum corrections change.

Measured (2 vCPUs shared with other jobs, one BLAS thread; 16,384 members, seeds 0–3):

* The acceptance packet, j = 8: jħ = 4 at ħ = ½ (k = 16, w = 0.212, a_max = 16, 212,993
  functions, 21 samples over T = 0.702; ~28 s, the quantum side ~20 s, the pair of slow
  tests ~35 s; the first version's j = 8 run took 100 s for 83,300 functions): the centroid
  stays within 0.0110–0.0117 R of the ensemble mean and ⟨Ŝ⟩ within 0.0042–0.0048 rad of
  the ensemble's spin over the period (bounds 0.03 R and 0.05 rad: margins 2.5× and 10×;
  the single orbit is 0.24 R and 0.32 rad off; the Husimi ensemble 0.094 R and 0.12 rad).
  It is the ħ = 1 packet j = 8, k = 16, w = 0.212 with t halved (the state depends on ħt,
  the orbit's shape on j/k). At the first version's parameters (j = 8, k = 8, w = 0.3, ħ = 1)
  the TWA ensemble gives 0.033 R and 0.009 rad (Husimi: 0.197 R and 0.11 rad). The residual
  falls with k at fixed j (0.033, 0.021, 0.012 R at k = 8, 12, 16) and hardly depends on w
  (0.033–0.034 R for w = 0.2–0.3 at k = 8): the limit is not the Gaussian's O(w²/R²)
  curvature corrections but the orbital O(1/(kR)²) ones.
* ħ-halving at jħ = 4, ħk = 8: (j, k, w) = (4, 8, 0.3) at ħ = 1 (25,830 functions, ~8 s)
  → the packet above: distance 0.0437 → 0.0117 (factor 3.74; seeds 0–3: 3.69–3.80), spin
  angle 0.0179 → 0.0045 (factor 3.97; 3.70–4.00); at 4,096 members the factors spread over
  3.56–3.73 and 3.45–4.5. At jħ = 2 (j = 2 → 4): 0.037 → 0.0094 R and 0.018 → 0.0043 rad
  (3.9, 4.2). The TWA ensemble's errors are O(ħ²) — the Moyal corrections to the Liouville
  flow and the spin's O(1/j²) — where the Husimi ensemble's excess spin variance made them
  O(ħ) (jħ = 4: factors 1.9 and 1.75; the first version measured 2.2 and 2.8 at jħ = 2).
  The test asserts 2^{1.5} ≤ factor ≤ 2^{2.5} for both: ħ² within half an order, which
  excludes ħ¹ and holds the measured spread with room.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from curvedspin.quantum.compare3d import (
    compare_space,
    ensemble_orbits,
    invariant_frame,
    local_momentum,
    radial_transport,
    space_wigner_ensemble,
)

AT = (math.pi / 4, 0.3, 0.2)
SPEED = 8.0
FAMILY_PERIOD = 2 * math.pi * math.sin(math.atan2(SPEED, 4.0)) / SPEED    # jħ = 4: T = 0.702


def _run(spin_hbar: float, hbar: float, t_end: float, samples: int, ensemble: int = 16384,
         **kw):
    return compare_space("s3", {"radius": 1.0}, spin=round(spin_hbar / hbar * 2) / 2, at=AT,
                         wavenumber=(0.0, SPEED / hbar, 0.0), spin_direction=(0, 0, 1),
                         width=0.3 * math.sqrt(hbar), t_end=t_end, samples=samples,
                         ensemble=ensemble, hbar=hbar, **kw)


def _packet(j):
    from curvedspin.quantum.packets3d import space_packet

    return space_packet("s3", {"radius": 1.0}, spin=j, at=AT, wavevector=(0.0, SPEED, 0.0),
                        spin_direction=(0, 0, 1), width=0.3)


def test_keys_and_short_time_agreement():
    """j = 2 over an eighth of the spinless period 2π/v, 1,024 members (~4 s): the centroid
    and the ensemble mean within 0.01 R (measured 0.0037–0.0044 over seeds 0–3; the single
    orbit 0.081), the spins within 0.012 rad (measured 0.0040–0.0050; Husimi spins 0.033),
    and the ensemble far closer than the single orbit."""
    c = _run(2.0, 1.0, 2 * math.pi / SPEED / 8, 5, ensemble=1024)
    d = c.to_dict()
    assert {"max_distance_first_period", "max_distance_ensemble_first_period",
            "max_spin_angle_first_period", "max_spin_angle_ensemble_first_period",
            "period_classical", "spin_frame", "spin_convention", "ensemble_size",
            "spin_distribution", "spin_length", "timings"} <= set(d)
    assert d["spin_distribution"] == "twa" and d["spin_length"] == "casimir"
    a = c.arrays()
    assert a["quantum_xyz"].shape == a["ensemble_xyz"].shape == (5, 4)
    assert a["quantum_spin"].shape == a["classical_spin"].shape == (5, 3)
    assert d["norm_drift"] < 1e-12 and d["ensemble_size"] == 1024
    # at t = 0 the spins agree in direction (the single orbit's exactly: −s = jħn̂ in F)
    assert c.spin_angle[0] < 1e-6 and c.spin_angle_ensemble[0] < 0.003   # (measured 3e-4)
    assert d["max_distance_ensemble"] <= 0.01
    assert d["max_spin_angle_ensemble"] <= 0.012
    assert d["max_distance_ensemble"] < 0.2 * d["max_distance"]


def test_spin_distributions_moments():
    """The members' spins −s/ħ against the coherent state's moments, j = 8, 4,096 members
    (a point-like packet, w = 1e-6: every member at the centre, in its frame): TWA has
    |s| = √(j(j+1))ħ, the mean jħ n̂ to 0.5 % (7.99: the lift onto the sphere) and the
    transverse variance jħ²/2 = 4 per component to 3 % (Sobol points); Husimi has
    |s| = (j+1)ħ, the mean jħ n̂ and about twice the variance, (j+1)(2j+1)/(2j+3)ħ² = 8.05."""
    p = _packet(8)
    out = {}
    for dist in ("twa", "husimi"):
        ens = space_wigner_ensemble(p.manifold, p.spin, p.at, p.wavevector, p.direction,
                                    1e-6, 4096, spin_distribution=dist)
        s = -ens.spin
        par = s @ p.direction
        out[dist] = (np.linalg.norm(s, axis=1), np.mean(par),
                     np.mean(np.sum(s * s, 1) - par**2) / 2)
    lengths, mean, var = out["twa"]
    assert np.allclose(lengths, math.sqrt(72.0), rtol=1e-6)
    assert abs(mean - 8.0) < 0.005 * 8 and abs(var - 4.0) < 0.03 * 4
    lengths, mean, var = out["husimi"]
    assert np.allclose(lengths, 9.0, rtol=1e-6)
    assert abs(mean - 8.0) < 0.005 * 8 and abs(var - 153 / 19) < 0.03 * 8


def test_local_momentum_is_the_packets_current():
    """The ensemble's local mean momentum (phase gradient and radial-gauge term, sign and
    size) equals the packet's ħ Im(ψ†Dψ)/|ψ|² (D the covariant derivative of the Peter–Weyl
    frame, E_a by central differences along q x_a) at 12 points ξ ~ N(0, 0.45²) (|ξ| up to
    1.5 R): to 1e-6 (measured 4e-8 at j = 8, where the gauge term reaches 5ħ/R)."""
    from curvedspin.classical.charts import atlas
    from curvedspin.quantum import packets3d as p3
    from curvedspin.quantum.compare3d import _to_frame
    from curvedspin.quantum.peter_weyl import connection_coefficients, frame_scales
    from curvedspin.quantum.spin import quaternion_multiply, so3_generators

    p = _packet(8)
    chart = atlas(p.manifold).chart(0)
    X0, E0 = chart.embed(p.at), chart.frame_vectors(p.at)
    xi = 0.45 * np.random.default_rng(1).standard_normal((12, 3))
    X, transport = radial_transport(1.0, X0, E0, xi)
    s0 = np.tile(-8.0 * p.direction, (len(xi), 1))
    mine = _to_frame(invariant_frame(1.0, 1.0, X), transport(local_momentum(
        xi, p.wavevector, s0, 1.0)))
    q = p3.peter_weyl_points(np.array([chart.coords_of(x) for x in X]))
    psi, _ = p3.hopf_packet(p, q)
    c = frame_scales(1.0, 1.0)
    sigma = so3_generators(p.spin)
    G = connection_coefficients(c)
    current = np.empty((len(q), 3))
    h = 1e-5
    for a in range(3):
        step = [np.r_[math.cos(t), math.sin(t) * np.eye(3)[a]] for t in (h, -h)]
        plus, minus = (p3.hopf_packet(p, quaternion_multiply(q, e))[0] for e in step)
        fibre = -0.5j * np.einsum("bc,bcpq->pq", G[a], sigma)
        Dpsi = c[a] * (plus - minus) / (2 * h) + psi @ fibre.T
        current[:, a] = np.imag(np.sum(psi.conj() * Dpsi, 1)) / np.sum(np.abs(psi) ** 2, 1)
    assert np.abs(current - mine).max() < 1e-6


def test_ensemble_orbits_match_integrate():
    """All members at once in R⁴ against integrate (Papapetrou, chart frame) one by one:
    positions and spins to 1e-8 over a period (j = 2, 8 members)."""
    from curvedspin.classical.killing import spin_from_vector
    from curvedspin.classical.trajectory import integrate
    from curvedspin.quantum.compare3d import _spin_r4

    p = _packet(2)
    ens = space_wigner_ensemble(p.manifold, p.spin, p.at, p.wavevector, p.direction,
                                p.width, 8)
    times = np.linspace(0.0, 2 * math.pi / SPEED, 9)
    X, S = ensemble_orbits(p.manifold, p.at, ens.xyz, ens.velocity_xyz, ens.spin_xyz, times)
    for n in range(8):
        tr = integrate(p.manifold, ens.coords[n], ens.velocity[n],
                       spin_from_vector(ens.spin[n]), float(times[-1]), samples=len(times),
                       form="papapetrou", rtol=1e-11, atol=1e-12)
        assert np.abs(tr.xyz - X[:, n]).max() < 1e-8
        assert np.abs(_spin_r4(tr) - S[:, n]).max() < 1e-8


@pytest.mark.parametrize("options, message", [
    ({"spin_distribution": "wigner"}, "spin_distribution must be one of twa, husimi"),
    ({"spin_length": "j"}, "spin_length applies to the husimi"),
    ({"spin_distribution": "husimi", "spin_length": "casimir"}, "spin_length must be one"),
])
def test_spin_options_are_checked(options, message):
    from curvedspin.classical.errors import InputError

    p = _packet(2)
    with pytest.raises(InputError, match=message):
        space_wigner_ensemble(p.manifold, p.spin, p.at, p.wavevector, p.direction, p.width, 8,
                              **options)
    with pytest.raises(InputError, match=message):
        _run(2.0, 1.0, 0.01, 2, ensemble=8, **options)


def test_coherent_column_matches_the_representation():
    """The closed-form D^j(q)|j, j⟩ of the fast packet against su2_representation's column
    (to 1e-13; j = ½, 2, 17/2)."""
    from fractions import Fraction

    from curvedspin.quantum.peter_weyl import coherent_column
    from curvedspin.quantum.spin import su2_representation

    q = np.random.default_rng(0).standard_normal((6, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for j in (Fraction(1, 2), Fraction(2), Fraction(17, 2)):
        assert np.abs(coherent_column(j, q) - su2_representation(j, q)[:, :, 0]).max() < 1e-13


@pytest.fixture(scope="module")
def family():
    """The jħ = 4 family at ħ = 1 and ½ (module docstring), one period each."""
    return {h: _run(4.0, h, 1.02 * FAMILY_PERIOD, 21).to_dict() for h in (1.0, 0.5)}


@pytest.mark.slow
def test_j8_follows_the_ensemble_over_one_period(family):
    """j = 8 (jħ = 4 at ħ = ½: k = 16, w = 0.212): measured 0.0117 R and 0.0045 rad over
    the period, the acceptance bounds 0.03 R and 0.05 rad (seed-to-seed spread ~5 %)."""
    d = family[0.5]
    assert d["spin"] == "8" and d["first_period_covered"]
    assert d["max_distance_ensemble_first_period"] <= 0.03
    assert d["max_spin_angle_ensemble_first_period"] <= 0.05
    # the ensemble, not the single orbit (0.24 R, 0.32 rad), is what the packet follows
    assert d["max_distance_ensemble_first_period"] < 0.2 * d["max_distance_first_period"]
    assert d["max_spin_angle_ensemble_first_period"] < 0.2 * d["max_spin_angle_first_period"]


@pytest.mark.slow
def test_halving_hbar_shrinks_both_distances(family):
    """jħ = 4, ħ = 1 → ½ (j = 4 → 8, k = 8 → 16, w ∝ √ħ): measured factors 3.74 and 3.97
    (module docstring: O(ħ²))."""
    big, small = family[1.0], family[0.5]
    fd = big["max_distance_ensemble_first_period"] / small["max_distance_ensemble_first_period"]
    fa = (big["max_spin_angle_ensemble_first_period"]
          / small["max_spin_angle_ensemble_first_period"])
    assert 2**1.5 <= fd <= 2**2.5, fd
    assert 2**1.5 <= fa <= 2**2.5, fa

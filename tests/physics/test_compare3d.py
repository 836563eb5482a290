"""The spin-coherent packet on the round S³ against the classical spinning top (issue 21).

Parameters: the unit S³, packet centre (η, ξ1, ξ2) = (π/4, 0.3, 0.2) (the Clifford torus,
farthest from the chart's axes), wave vector along e_2, spin along e_3 (perpendicular to
the motion: the orbit bends into a small circle, cot ρ = jħ/(mR|v|)), speed v = ħk = 8,
one classical period, the exact Peter–Weyl propagation, a 128-member Wigner/Husimi ensemble
(seed 0). The semiclassical family keeps the classical orbit fixed (jħ, ħk fixed) and scales
the width as w = 0.3·√ħ, so that the packet's spreading per period, δv·T/w ∝ ħ/w², stays the
same: the packet is equally coherent at each ħ, and only the quantum corrections change.

Measured (2 vCPUs, one BLAS thread):

* j = 8, ħ = 1 (jħ = 8, k = 8, w = 0.3, a_max = 23/2, 83,300 functions; ~100 s): over one
  period (T = 0.555) the centroid stays within 0.196 R of the ensemble mean and ⟨Ŝ⟩
  within 0.124 rad of the ensemble's spin (the single orbit: 0.42 R).
* ħ-scaling, jħ = 2: (j, k, w) = (2, 8, 0.3) at ħ = 1 (10,545 functions, 16 s) and
  (4, 16, 0.212) at ħ = 1/2 (85,095 functions, 62 s): distance 0.150 → 0.069 (factor
  2.17), spin angle 0.330 → 0.118 (factor 2.8). The expected leading order is ħ¹: the
  ensemble's mean follows the quantum centroid up to the O(ħ) corrections of the
  Moyal bracket on the packet's O(√ħ) spread, i.e. relative O(w²) = O(ħ), and the spin's
  O(1/j) = O(ħ) corrections at fixed jħ (the spinless geodesic case measured 2^{1.5},
  0.129 → 0.046, a subleading ħ^{3/2}). The test asserts a factor between 2^{2/3} and 3
  for the distance and at least 2^{2/3} for the angle.
* j = 16 at k = 32 (the brief's pair for j = 8) is out of reach of the spectral basis here:
  a_max ≈ 27, ~1.4 million functions and a quadrature of ~10⁶ points × 33 components per
  sample (the j = 8, ħ = 1/2 case, 212,993 functions, already takes 153 s).
"""

from __future__ import annotations

import math

import pytest

from curvedspin.quantum.compare3d import compare_space

AT = (math.pi / 4, 0.3, 0.2)
SPEED = 8.0


def _run(spin_hbar: float, hbar: float, t_end: float, samples: int, ensemble: int = 128):
    return compare_space("s3", {"radius": 1.0}, spin=round(spin_hbar / hbar * 2) / 2, at=AT,
                         wavenumber=(0.0, SPEED / hbar, 0.0), spin_direction=(0, 0, 1),
                         width=0.3 * math.sqrt(hbar), t_end=t_end, samples=samples,
                         ensemble=ensemble, hbar=hbar)


def test_keys_and_short_time_agreement():
    """j = 2 over an eighth of the spinless period 2π/v, 32 members (~8 s): the centroid
    and the ensemble mean within 0.04 R (measured 0.028; the single orbit 0.081), the spins
    within 0.06 rad (measured 0.035), and the ensemble closer than the single orbit."""
    c = _run(2.0, 1.0, 2 * math.pi / SPEED / 8, 5, ensemble=32)
    d = c.to_dict()
    assert {"max_distance_first_period", "max_distance_ensemble_first_period",
            "max_spin_angle_first_period", "max_spin_angle_ensemble_first_period",
            "period_classical", "spin_frame", "spin_convention", "ensemble_size",
            "timings"} <= set(d)
    a = c.arrays()
    assert a["quantum_xyz"].shape == a["ensemble_xyz"].shape == (5, 4)
    assert a["quantum_spin"].shape == a["classical_spin"].shape == (5, 3)
    assert d["norm_drift"] < 1e-12 and d["ensemble_size"] == 32
    # at t = 0 the spins agree in direction (the single orbit's exactly: −s = jħn̂ in F)
    assert c.spin_angle[0] < 1e-6 and c.spin_angle_ensemble[0] < 0.05   # (32 members: 0.024)
    assert d["max_distance_ensemble"] <= 0.04
    assert d["max_spin_angle_ensemble"] <= 0.06
    assert d["max_distance_ensemble"] < d["max_distance"]


@pytest.mark.slow
def test_j8_follows_the_ensemble_over_one_period():
    """j = 8, ħ = 1 (module docstring): measured 0.196 R and 0.124 rad over the period."""
    c = _run(8.0, 1.0, 2 * math.pi / SPEED, 11)
    d = c.to_dict()
    assert d["first_period_covered"]
    assert d["max_distance_ensemble_first_period"] <= 0.23
    assert d["max_spin_angle_ensemble_first_period"] <= 0.15
    # the ensemble, not the single orbit, is what the packet follows
    assert d["max_distance_ensemble_first_period"] < 0.6 * d["max_distance_first_period"]


@pytest.mark.slow
def test_halving_hbar_shrinks_both_distances():
    """jħ = 2, ħ = 1 → 1/2 (j = 2 → 4, k = 8 → 16, w ∝ √ħ): measured factors 2.17 and 2.8."""
    T = 2 * math.pi / SPEED
    big, small = (_run(2.0, h, T, 11).to_dict() for h in (1.0, 0.5))
    fd = big["max_distance_ensemble_first_period"] / small["max_distance_ensemble_first_period"]
    fa = (big["max_spin_angle_ensemble_first_period"]
          / small["max_spin_angle_ensemble_first_period"])
    assert 2 ** (2 / 3) <= fd <= 3.0, fd
    assert fa >= 2 ** (2 / 3), fa

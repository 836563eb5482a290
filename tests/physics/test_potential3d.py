"""The classical top in a potential on a 3D space (issue 22: "in the 3D spaces where they
apply, in the quantum and the classical code alike"): m Dv/dt = R(v, S) − ∇V.

Tolerances. With the adaptive integrator (rtol 1e-12) the energy m|v|²/2 + V is conserved to
~1e-10 relative over the runs below (measured 1.5e-10 on T³, 2e-11 on S³, 9e-11 across 16
chart switches where ∇V comes from central differences of step 1e-5, error ~1e-10); 1e-8
is that with a safety factor ~100. The T³ oscillator is exact: x(t) = A sin(ωt + φ), so the
period 2π/ω is checked by the state's return at t = π to 1e-8.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.killing import spin_from_vector
from curvedspin.classical.spaces import make_space
from curvedspin.classical.trajectory import integrate


def test_t3_oscillator_period_and_energy():
    """V = ½·4·(x − π)² on the flat T³, moving along x: ω = 2, period π exactly."""
    tr = integrate(make_space("t3"), [3.0, math.pi, math.pi], [0.5, 0.0, 0.0],
                   spin_from_vector([0.0, 0.0, 0.3]), 2 * math.pi, samples=2001,
                   potential="2*(x - pi)**2")
    E = tr.energy
    assert np.max(np.abs(E / E[0] - 1)) <= 1e-8
    assert E[0] == pytest.approx(0.5 * 0.25 + 2 * (3.0 - math.pi) ** 2, rel=1e-12)
    # t = π is sample 1000: one period, the state is back
    assert np.max(np.abs(tr.coords[1000] - tr.coords[0])) <= 1e-8
    assert np.max(np.abs(tr.velocity[1000] - tr.velocity[0])) <= 1e-8
    assert np.max(np.abs(tr.coords[500] - tr.coords[0])) > 0.1    # and not before
    assert tr.to_dict()["potential"] == "2*(x - pi)**2"


@pytest.mark.parametrize("form", ["hamilton", "papapetrou"])
def test_s3_energy_through_chart_switches(form):
    """A spinning top on the unit S³ in V = 0.3 cos 2η, crossing the Hopf chart's singular
    circle η = 0 (16 switches): the energy is conserved and both forms agree."""
    S = make_space("s3", {"radius": 1.0})
    runs = {f: integrate(S, [0.1, 0.3, 0.2], [-1.0, 0.2, 0.1],
                         spin_from_vector([0.2, -0.3, 0.4]), 20.0, samples=401, form=f,
                         potential="0.3*cos(2*eta)") for f in ("hamilton", "papapetrou")}
    tr = runs[form]
    assert tr.chart_switches > 0
    assert np.max(np.abs(tr.energy / tr.energy[0] - 1)) <= 1e-8
    assert np.max(np.abs(runs["hamilton"].xyz - runs["papapetrou"].xyz)) <= 1e-7


def test_potential_pulls_the_orbit_off_the_great_circle():
    """Without V a spinless particle on S³ follows a great circle (in a plane of R⁴ through
    the origin); a potential bends it out of that plane."""
    S = make_space("s3", {"radius": 1.0})
    start, v = [0.6, 0.3, 0.2], [0.3, 0.8, 0.5]
    free = integrate(S, start, v, np.zeros((3, 3)), 5.0, samples=201)
    pulled = integrate(S, start, v, np.zeros((3, 3)), 5.0, samples=201,
                       potential="2*cos(eta)")
    P = np.linalg.qr(np.stack([free.xyz[0], free.velocity_xyz[0]], 1))[0]
    assert np.max(np.linalg.norm(free.xyz - free.xyz @ P @ P.T, axis=1)) <= 1e-9
    assert np.max(np.linalg.norm(pulled.xyz - pulled.xyz @ P @ P.T, axis=1)) > 1e-2


@pytest.mark.parametrize("kw, match", [
    ({"potential": "log(x - 3)"}, "not finite"),
    ({"potential": "q*x"}, "unknown name"),
    ({"flux": 1}, "surface"),
])
def test_refusals(kw, match):
    with pytest.raises(InputError, match=match):
        integrate(make_space("t3"), [3.0, 3.0, 3.0], [0.5, 0.0, 0.0], np.zeros((3, 3)), 1.0,
                  **kw)

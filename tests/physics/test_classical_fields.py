"""The classical spinning particle in external fields: a charge in a magnetic field and a
potential on surfaces (curvedspin.classical.fields).

Conventions: m Dv/dt = −(sK + qB) J v − ∇V (dA = B θ¹∧θ², as dω = K θ¹∧θ²), so the spin's
curvature charge and the electric charge add and turn the path the same way; the energy is
m|v|²/2 + V; a uniform flux of N quanta is qB = 2πħN/Area.

Tolerances: DOP853 at rtol = atol = 1e-12, whose global error is ~5e-11 in position per
orbit (tests/physics/test_classical_trajectories.py). Measured here: periods within 1e-12
of the closed forms (asserted 1e-8, the acceptance criterion, margin 10⁴ against a wrong
sign or factor, which is O(1)); the two forms within 4e-10 over ~10 orbits with fields
(asserted 1e-8); energy drifts ≤ 6e-11 over ~10 orbits (asserted 1e-9). The Hamilton form's
gauge is a quadrature exact to rounding, so it adds nothing visible to these.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import ellipk

from curvedspin.classical.fields import FieldSpec, field_spec
from curvedspin.classical.papapetrou import geodesic_curvature, rotation_sense
from curvedspin.classical.surfaces import make_surface
from curvedspin.classical.trajectory import (
    TrajectoryError,
    canonical_momenta,
    initial_velocity,
    integrate,
    measure_period,
)

FORMS = ("hamilton", "papapetrou")
R2 = 2.0                            # the sphere of the cyclotron tests


@pytest.fixture(scope="module")
def surf() -> dict:
    return {"sphere": make_surface("sphere", {"radius": R2}), "unit": make_surface("sphere"),
            "torus": make_surface("torus"), "flat": make_surface("graph", {"h": "0"})}


def _qB(kw: dict, area: float) -> float:
    q = kw.get("charge", 1.0)
    return 2 * math.pi * kw["flux"] / area if "flux" in kw else q * float(kw["field"])


def _sphere_orbit(s: float, qB: float, v: float, R: float, m: float = 1.0
                  ) -> tuple[float, float]:
    """(ρ, T) of the cyclotron circle on the sphere of radius R: κ_g = |sK + qB|/(m|v|),
    cot ρ = R κ_g, T = 2πR sin ρ/|v| (a great circle, ρ = π/2, when sK + qB = 0)."""
    kappa = abs(s / R**2 + qB) / (m * v)
    rho = math.atan2(1.0, R * kappa)
    return rho, 2 * math.pi * R * math.sin(rho) / v


def _plane(xyz: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The plane n·X = d (d ≥ 0) through the points, and the worst residual."""
    c = xyz.mean(axis=0)
    n = np.linalg.svd(xyz - c)[2][-1]
    d = float(n @ c)
    if d < 0:
        n, d = -n, -d
    return n, d, float(np.max(np.abs(xyz @ n - d)))


# ------------------------------------------------------------- cyclotron orbits on S²
@pytest.mark.parametrize("s, kw", [
    (1.0, {"flux": 2}),                          # Q = s + N/2 = 2: sK + qB = 2/R²
    (-1.0, {"flux": 3}),                         # opposite signs, not cancelling
    (0.5, {"charge": 2.0, "field": "0.3"}),
    (0.0, {"field": "-0.4"}),                    # the charge alone
    (1.0, {"charge": -1.0, "field": "0.25"}),    # sK + qB = 0: a great circle
    (-1.0, {"flux": 2}),                         # Q = 0 through the flux: a great circle
])
@pytest.mark.parametrize("form", FORMS)
def test_cyclotron_circles_on_the_sphere(surf, s, kw, form):
    """Closed circles of angular radius cot ρ = R κ_g and period 2πR sin ρ/|v| (to 1e-8);
    the path turns with κ_g = −(sK + qB)/(m|v|), the sense of rotation_sense."""
    M, v = surf["sphere"], 1.0
    qB = _qB(kw, 4 * math.pi * R2**2)
    rho, period = _sphere_orbit(s, qB, v, R2)
    tr = integrate(M, [1.2, 0.3], initial_velocity(0.4, v), s, 3 * period, samples=901,
                   form=form, **kw)
    n, d, residual = _plane(tr.xyz)
    assert residual <= 1e-9 * R2                          # a plane section: a circle
    assert math.atan2(math.sqrt(R2**2 - d**2), d) == pytest.approx(rho, abs=1e-9)
    assert measure_period(tr) == pytest.approx(period, rel=1e-8)
    assert tr.energy_drift <= 1e-9
    # the signed geodesic curvature N·(V × A)/|V|³ (N = X/R outward = e_1 × e_2)
    dt = tr.t[1] - tr.t[0]
    A = (tr.velocity_xyz[2:] - tr.velocity_xyz[:-2]) / (2 * dt)
    kappa = np.einsum("ki,ki->k", tr.xyz[1:-1] / R2, np.cross(tr.velocity_xyz[1:-1], A)) / v**3
    expected = geodesic_curvature(s, 1 / R2**2, v, charge=1.0, field=qB)
    assert np.allclose(kappa, expected, rtol=0, atol=2e-3 * max(abs(expected), 1 / R2))
    sense = rotation_sense(s, 1 / R2**2, 1.0, qB)
    assert sense == (0 if abs(s / R2**2 + qB) < 1e-15 else int(np.sign(kappa.mean())))


def test_magnetic_and_spin_forces_turn_the_same_way(surf):
    """A spin s (curvature charge sK) and a charge in the field qB = sK give the same orbit,
    in both forms: the magnetic force rotates as the spin force does (clockwise seen from
    outside for qB > 0, as for s > 0)."""
    M, s = surf["sphere"], 1.0
    start, vel = [1.1, 0.2], initial_velocity(0.7, 0.8)
    runs = {form: (integrate(M, start, vel, s, 30.0, samples=601, form=form),
                   integrate(M, start, vel, 0.0, 30.0, samples=601, form=form,
                             charge=2.0, field=f"{0.5 * s / R2**2!r}"))
            for form in FORMS}
    for spin_run, charge_run in runs.values():
        assert np.max(np.linalg.norm(spin_run.xyz - charge_run.xyz, axis=1)) <= 1e-9
    assert rotation_sense(0.0, 1.0, 1.0, 0.25) == rotation_sense(1.0, 0.25) == -1
    assert rotation_sense(0.0, 1.0, -1.0, 0.25) == rotation_sense(-1.0, 0.25) == 1
    # the measured sense: (X × V)·n about the circle's centre has the sign of rotation_sense
    tr = runs["papapetrou"][1]
    n, _, _ = _plane(tr.xyz)
    turning = np.einsum("ki,i->k", np.cross(tr.xyz, tr.velocity_xyz), n)
    assert np.all(np.sign(turning) == -1)


@pytest.mark.parametrize("field", ["0.4 + 0.3*cos(theta)", "0.5*z + 0.2*x*y"])
def test_the_two_forms_agree_in_a_nonuniform_field_and_potential(surf, field):
    """Through chart switches (the second polar chart evaluates the formula through the
    first chart's coordinates, and the Hamilton form changes gauge): ≤ 1e-8 in space."""
    M = surf["unit"]
    start = [0.6, 0.3] if "theta" in field else [1.2, 0.3]
    runs = [integrate(M, start, initial_velocity(0.4, 1.0), 0.5, 40.0, samples=801,
                      form=form, field=field, potential="0.2*z + 0.1*x") for form in FORMS]
    assert np.max(np.linalg.norm(runs[0].xyz - runs[1].xyz, axis=1)) <= 1e-8
    assert np.max(np.abs(runs[0].energy - runs[1].energy)) <= 1e-9
    assert max(r.energy_drift for r in runs) <= 1e-9
    if "z" in field:
        assert runs[0].chart_switches >= 2


def test_a_formula_in_the_coordinates_equals_the_same_in_x_y_z(surf):
    """B = cos θ and B = z on the unit sphere are one field, also in the second chart."""
    M = surf["unit"]
    a, b = (integrate(M, [0.7, 0.1], initial_velocity(math.pi, 1.0), 0.3, 25.0, samples=401,
                      form="papapetrou", field=f, potential=p)
            for f, p in (("cos(theta)", "0.3*sin(theta)*cos(phi)"), ("z", "0.3*x")))
    assert a.chart_switches >= 2
    assert np.max(np.linalg.norm(a.xyz - b.xyz, axis=1)) <= 1e-9


def test_axisymmetric_field_conserves_the_canonical_p_phi(surf):
    """p_φ = m v_φ + s ω_φ + qA_φ (the gauge A = A_2 dφ) is conserved on the sphere in an
    axisymmetric field, and the Hamilton form's p is exactly that momentum."""
    M = surf["unit"]
    tr = integrate(M, [1.2, 0.3], initial_velocity(0.4, 1.0), 0.5, 30.0, samples=301,
                   form="hamilton", field="0.4 + 0.3*cos(theta)")
    p_phi = canonical_momenta(tr)[:, 1]
    assert np.ptp(p_phi) <= 1e-10 and np.ptp(tr.coords[:, 0]) > 0.2


# ------------------------------------------------------------------- flat: r = m|v|/qB
@pytest.mark.parametrize("kw, qB", [({"field": "2"}, 2.0), ({"charge": -1.5, "field": "1"}, -1.5),
                                    ({"flux": 4}, 4 / (2 * math.pi))])
@pytest.mark.parametrize("form", FORMS)
def test_cyclotron_radius_and_period_in_the_plane(surf, kw, qB, form):
    """On the flat torus (graph h = 0, area 4π²) the orbit is a circle of radius m|v|/|qB|
    and period 2πm/|qB|, clockwise seen from e_1 × e_2 (up) for qB > 0."""
    M, v, m = surf["flat"], 0.7, 1.3
    period = 2 * math.pi * m / abs(qB)
    tr = integrate(M, [1.0, 2.0], initial_velocity(0.3, v), 0.0, 2.5 * period, samples=501,
                   form=form, mass=m, **kw)
    x, y = tr.xyz[:, 0], tr.xyz[:, 1]
    # the circle x² + y² = 2ax + 2by + c by least squares (exact for points on a circle)
    (a, b, c), *_ = np.linalg.lstsq(np.column_stack([2 * x, 2 * y, np.ones_like(x)]),
                                    x**2 + y**2, rcond=None)
    radius = np.hypot(x - a, y - b)
    assert np.max(np.abs(radius - m * v / abs(qB))) <= 1e-9
    assert measure_period(tr) == pytest.approx(period, rel=1e-8)
    turning = (x - a) * tr.velocity_xyz[:, 1] - (y - b) * tr.velocity_xyz[:, 0]
    assert np.all(np.sign(turning) == rotation_sense(0.0, 0.0, 1.0, qB))


# ------------------------------------------------------------------------- potentials
@pytest.mark.parametrize("form", FORMS)
def test_energy_with_a_potential_is_conserved(surf, form):
    """E = m|v|²/2 + V (+ a field and a spin) on the torus: drift ≤ 1e-9 over ~10 turns, and
    the reported energy is the kinetic energy plus V at the start."""
    M = surf["torus"]
    start, v = [0.5, 0.0], 0.6
    tr = integrate(M, start, initial_velocity(1.0, v), 1.0, 60.0, samples=601, form=form,
                   field="0.5 + 0.3*cos(phi)", potential="0.2*cos(theta) + 0.1*z")
    V0 = 0.2 * math.cos(0.5) + 0.1 * math.sin(0.5)          # z = r sinθ, r = 1
    assert tr.energy[0] == pytest.approx(0.5 * v**2 + V0, rel=1e-13)
    assert tr.energy_drift <= 1e-9
    assert np.ptp(tr.speed) > 0.05                          # the potential does work


@pytest.mark.parametrize("form", FORMS)
def test_harmonic_trap_at_the_pole_of_a_large_sphere_has_the_flat_period(form):
    """V = ½mω²(x² + y²) near the pole of the sphere of radius R: a swing through the pole
    along a meridian is a pendulum in 2θ (θ̈ = −ω² sinθ cosθ), of period 4K(k)/ω with
    k = sin θ_max (to 1e-8), approaching the flat 2π/ω with the relative error
    k²/4 + 9k⁴/64 = E/(2mω²R²)·(1 + 9k²/16) ∝ 1/R²: asserted within 0.5 % of that factor
    (measured 1.0024, 1.0006, 1.00015 for R = 10, 20, 40, the 9k²/16 of the next term)."""
    m, w, a, v0 = 1.0, 2.0, 0.6, 0.5
    flat = 2 * math.pi / w
    trap = f"{0.5 * m * w * w!r}*(x**2 + y**2)"
    for R in (10.0, 20.0, 40.0):
        M = make_surface("sphere", {"radius": R})
        tr = integrate(M, [a / R, 0.3], initial_velocity(math.pi, v0), 0.0, 1.6 * flat,
                       samples=401, form=form, mass=m, potential=trap)
        E = 0.5 * m * v0**2 + 0.5 * m * w**2 * (R * math.sin(a / R)) ** 2
        k2 = 2 * E / (m * w**2 * R**2)                     # sin²θ_max
        assert tr.energy[0] == pytest.approx(E, rel=1e-12)
        T = measure_period(tr)
        assert T == pytest.approx(4 * ellipk(k2) / w, rel=1e-8)
        error = (T - flat) / flat
        assert error * R**2 == pytest.approx(E / (2 * m * w**2), rel=0.005)


# ---------------------------------------------------------------------- specification
def test_field_specifications_and_the_quantum_fields_object():
    """The keywords, a mapping and the quantum side's Fields give one FieldSpec; the
    quantum-only ordering terms are ignored; the JSON record has the four keys."""
    from curvedspin.quantum.fields import Fields

    spec = field_spec(charge=2.0, flux=3)
    assert spec == FieldSpec(charge=2.0, flux=3.0)
    assert field_spec(Fields(charge=2.0, flux=3, ordering="dacosta", xi=0.25)) == spec
    assert field_spec({"charge": 2.0, "flux": 3, "xi": 0.0}) == spec
    assert field_spec(spec, potential="z").potential == "z"
    assert spec.to_dict() == {"charge": 2.0, "flux": 3.0, "field": None, "potential": None}
    assert FieldSpec().trivial and not FieldSpec(charge=0.0, field="1").magnetic


def test_the_trajectory_records_its_fields(surf):
    tr = integrate(surf["unit"], [1.2, 0.3], initial_velocity(0.4, 1.0), 0.0, 2.0,
                   samples=11, flux=2, potential="0.1*z")
    info = tr.to_dict()
    assert (info["charge"], info["flux"], info["field"], info["potential"]) == \
        (1.0, 2.0, None, "0.1*z")
    plain = integrate(surf["unit"], [1.2, 0.3], initial_velocity(0.4, 1.0), 0.0, 2.0,
                      samples=11).to_dict()
    assert plain["flux"] is None and plain["potential"] is None


@pytest.mark.parametrize("kwargs, message", [
    ({"field": "log(theta - 1)"}, "field: the formula is not finite on the surface"),
    ({"potential": "sqrt(z)"}, "potential: the formula is not finite on the surface"),
    ({"potential": "1/sin(phi)"}, "potential: the formula is not finite"),
    ({"flux": 0.5}, "N = 0.5 is not quantised"),
    ({"flux": 1, "field": "1"}, "either a uniform flux or a field"),
    ({"field": "__import__('os')"}, "field: function '__import__' is not allowed"),
    ({"potential": "w"}, "potential: unknown name 'w'"),
    ({"charge": float("nan"), "flux": 1}, "charge must be finite"),
    ({"fields": {"spin": 1}}, "unknown field setting"),
])
def test_bad_fields_are_refused_with_one_line(surf, kwargs, message):
    with pytest.raises(TrajectoryError, match=message) as info:
        integrate(surf["unit"], [1.0, 0.0], [0.5, 0.0], 1.0, 1.0, **kwargs)
    assert "\n" not in str(info.value)


def test_a_fractional_flux_is_allowed_on_an_open_surface():
    """Dirac's condition binds closed surfaces only: on a finite tube (area 4π) N = 0.5 is
    the uniform qB = 2π·0.5/4π = 1/4, radius m|v|/qB on the flat cylinder."""
    tube = make_surface("revolution", {"rho": "1", "z": "t", "tmin": "-1", "tmax": "1"})
    tr = integrate(tube, [0.0, 0.0], initial_velocity(0.0, 0.1), 0.0, 10.0, samples=101,
                   flux=0.5, form="papapetrou")
    assert np.max(np.abs(tr.coords[:, 0])) == pytest.approx(0.4, rel=1e-4)  # r_L along t
    assert tr.energy_drift <= 1e-9

"""Packets, orbits and ensembles in fields (issue 22, items 4–5): the spin's curvature charge
and the electric charge are one U(1) bundle, so the dynamics must show it.

On the unit sphere a spin s in N flux quanta is the bundle of monopole strength Q = s + N/2:
(s, N) = (5, 0), (0, 10) and (3, 4) are the same Hamiltonian up to a gauge transformation.
The classical orbit sees ħsK + qB = 5 in each (exactly the same equations); the packet is
built in the radial gauge of both connections, the spin's exactly (parallel transport along
great circles) and the charge's by triangle fluxes in normal coordinates, which is exact in
the plane and errs by O(K b d⁴) on the sphere (:mod:`curvedspin.quantum.packet_gauge`).
Measured: the centroids of (0, 10) and (3, 4) follow that of (5, 0) to 2.9e-4 and 1.2e-4 over
a period; the bound 1e-3 is that with a safety factor ~3. The ensemble bound 0.02 is the
field-free acceptance of tests/physics/test_semiclassical.py (measured 0.013 there and here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from curvedspin.classical.surfaces import make_surface
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations import discretise
from curvedspin.quantum.fields import Fields
from curvedspin.quantum.packet_evolution import evolve_packet
from curvedspin.quantum.packets import gaussian_packet
from curvedspin.quantum.semiclassical import compare

AT, HEADING, K, WIDTH = (1.2, 0.3), 0.4, 20.0, 0.3


def _period(b: float) -> float:
    return 2 * math.pi / math.hypot(K, b)


@pytest.fixture(scope="module")
def sphere():
    return make_surface("sphere")


@pytest.fixture(scope="module")
def runs(sphere):
    out = {}
    for s, flux in ((5, None), (0, 10), (3, 4), (5, -10)):
        fields = None if flux is None else {"flux": flux}
        T = _period(0.0 if (s, flux) == (5, -10) else 5.0)
        out[s, flux] = compare(sphere, s, AT, HEADING, K, WIDTH, 1.02 * T, samples=61,
                               fields=fields, ensemble=256)
    return out


@pytest.mark.parametrize("key", [(0, 10), (3, 4)])
def test_spin_and_flux_add_into_one_bundle(runs, key):
    ref, run = runs[5, None], runs[key]
    np.testing.assert_allclose(run.classical_xyz, ref.classical_xyz, atol=1e-10)
    assert np.max(np.abs(run.quantum_centroid - ref.quantum_centroid)) <= 1e-3
    assert run.period_classical == pytest.approx(_period(5.0), rel=1e-9)
    assert run.info["flux"] == key[1] and run.info["charge"] == 1.0


@pytest.mark.parametrize("key", [(0, 10), (3, 4), (5, -10)])
def test_packet_follows_the_ensemble_in_a_field(runs, key):
    """Haldane's sphere: the centroid within the field-free bound of the ensemble mean, and
    the ensemble closer than the single cyclotron orbit."""
    c = runs[key]
    assert c.max_distance_ensemble_first_period <= 0.02
    assert c.max_distance_ensemble_first_period < c.max_distance_first_period


def test_cancelled_field_gives_the_great_circle(runs, sphere):
    """s = 5 in N = −10 quanta: Q = 0, the orbit of s = 0 (a great circle)."""
    c = runs[5, -10]
    X0 = sphere.embed(*AT)
    E = sphere.frame_vectors_at(*AT)
    n = np.cross(X0, math.cos(HEADING) * E[:, 0] + math.sin(HEADING) * E[:, 1])
    assert np.max(np.abs(c.classical_xyz @ n)) < 1e-9
    assert np.max(np.abs(c.quantum_xyz @ n)) <= 0.08


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_packet_is_gauge_covariant(sphere, method):
    """The packet on a regauged bundle (A → A + dχ) is e^{iχ} times the packet on the first,
    up to one global phase: the radial-gauge construction sees only gauge-invariant data."""
    fields = Fields(flux=3)
    res = 32 if method == "grid" else 3
    b0 = discretise(sphere, method, res, fields=fields)
    chi = np.random.default_rng(1).uniform(-3, 3, b0.n_nodes)
    b1 = b0.magnetic_regauge(chi)
    p0 = gaussian_packet(b0, sphere, 1, AT, HEADING, 4.0, 0.3, fields=fields,
                         check_resolution=False)
    p1 = gaussian_packet(b1, sphere, 1, AT, HEADING, 4.0, 0.3, fields=fields,
                         check_resolution=False)
    ratio = p1 * np.conj(np.exp(1j * chi) * p0)
    big = np.abs(p0) > 1e-6 * np.max(np.abs(p0))
    phase = ratio[big] / np.abs(ratio[big])
    np.testing.assert_allclose(np.abs(p1), np.abs(p0), atol=1e-12)
    np.testing.assert_allclose(phase, phase[0], atol=1e-9)
    # the same energy in both gauges
    E = [np.vdot(p, assemble(b, 1)[0] @ p).real for p, b in ((p0, b0), (p1, b1))]
    assert E[1] == pytest.approx(E[0], rel=1e-10)


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("propagator", ["chebyshev", "krylov", "cn"])
def test_constant_negative_potential_changes_only_the_phase(propagator):
    """V = −7 (below zero: the propagators run on H − V_min·M) leaves every density and
    centroid as they were, and lowers the energy by exactly 7."""
    kw = dict(spin=1, at=AT, heading=HEADING, wavenumber=3.0, width=0.3, t_end=0.2,
              samples=5, method="grid", resolution=24, propagator=propagator)
    a = evolve_packet("sphere", **kw)
    b = evolve_packet("sphere", fields={"potential": "-7"}, **kw)
    np.testing.assert_allclose(b.data["centroid_xyz"], a.data["centroid_xyz"], atol=1e-9)
    np.testing.assert_allclose(b.data["energy"], a.data["energy"] - 7.0, atol=1e-9)
    assert b.to_dict()["potential"] == "-7"


def test_tree_gauge_takes_one_edge_per_vertex_pair():
    """A doubled edge (an intrinsic triangulation can join two vertices twice) must not be
    summed into a wrong edge: the gauge is that of the first edge of each pair."""
    from curvedspin.quantum.packet_gauge import tree_gauge

    edges = np.array([[1, 0], [2, 1], [2, 1], [3, 2]])
    phases = np.array([0.1, 0.2, 2.9, 0.4])
    psi = np.ones(4, complex)
    xi = np.zeros((4, 2))
    b = np.zeros(4)
    once = tree_gauge(4, edges[[0, 1, 3]], phases[[0, 1, 3]], psi, xi, b, 0)
    twice = tree_gauge(4, edges, phases, psi, xi, b, 0)
    np.testing.assert_allclose(twice, once, atol=1e-15)
    # no flux (b = 0): covariantly constant along the tree, ψ_i = U_ij ψ_j = e^{iφ_ij} ψ_j
    np.testing.assert_allclose(np.angle(once), [0.0, 0.1, 0.3, 0.7], atol=1e-15)

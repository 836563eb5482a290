"""Propagators: conservation, order, agreement, exact revivals, gauge invariance, motion."""

import math

import numpy as np
import pytest

from curvedspin.classical.surfaces import sphere
from curvedspin.quantum.axisym_exact import AxisymExact
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations import grid_bundle, surface_mesh_bundle
from curvedspin.quantum.evolution import (
    Chebyshev,
    CrankNicolson,
    EigenDecomposition,
    EvolutionError,
    Krylov,
    check_times,
)
from curvedspin.quantum.observables import (
    Recorder,
    centroid,
    density,
    energy,
    kinetic_momentum,
    norm,
)
from curvedspin.quantum.packets import gaussian_packet, packet_at_points

pytestmark = pytest.mark.filterwarnings("ignore::curvedspin.quantum.packets.ResolutionWarning")


@pytest.fixture(scope="module")
def S2():
    return sphere(1.0)


@pytest.fixture(scope="module")
def small(S2):
    """Grid 20 × 40 on the unit sphere, s = 1, a slow packet; dense reference propagator."""
    b = grid_bundle(S2, 20)
    H, M = assemble(b, 1)
    psi = gaussian_packet(b, S2, 1, (1.2, 0.5), 0.3, 2.0, 0.3)
    return b, H, M, psi, EigenDecomposition(H, M)


def m_distance(b, a, c):
    return math.sqrt(norm(b, a - c))


def test_crank_nicolson_conserves_norm_and_energy(S2):
    b = grid_bundle(S2, 24)
    H, M = assemble(b, 1)
    psi = gaussian_packet(b, S2, 1, (1.2, 0.5), 0.3, 3.0, 0.3)
    E0 = energy(H, M, psi)
    cn = CrankNicolson(H, M, 0.01)
    out = cn.step(psi, 1000)
    assert cn.steps == 1000
    assert abs(norm(b, out) - 1) < 1e-12
    assert abs(energy(H, M, out) - E0) < 1e-12 * E0


def test_crank_nicolson_order_two(small):
    """Order 2 on a superposition of the eigenstates below E = 40 (the packet filtered): the
    raw sampled packet carries ~1e-7 of its weight in stiff modes (E up to 1.3e4 by the grid's
    poles) whose CN phase error is O(1) until dt ≪ 1/E, which hides the order at these dt."""
    from curvedspin.quantum.packets import superposition

    b, H, M, psi, ref = small
    c = ref.V.conj().T @ (M @ psi)
    sel = ref.E < 40
    psi = superposition(ref.V[:, sel], c[sel], M)
    exact = ref.propagate(psi, 1.0)
    dts = np.array([0.02, 0.01, 0.005])
    errs = np.array([m_distance(b, CrankNicolson(H, M, dt).propagate(psi, 1.0), exact)
                     for dt in dts])
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.1)


def test_chebyshev_agrees_with_exact(small):
    b, H, M, psi, ref = small
    ch = Chebyshev(H, M, tol=1e-12)
    for t in (0.3, 2.0):
        out = ch.propagate(psi, t)
        assert m_distance(b, out, ref.propagate(psi, t)) < 1e-8
        assert abs(norm(b, out) - 1) < 1e-10
        assert energy(H, M, out) == pytest.approx(energy(H, M, psi), rel=1e-10)
    back = ch.propagate(ch.propagate(psi, 1.0), -1.0)
    assert m_distance(b, back, psi) < 1e-9


@pytest.mark.parametrize("target", ["state", "autocorrelation"])
def test_krylov_agrees_with_exact(small, target):
    """The shift-invert Krylov propagator against the dense eigen-decomposition: 1e-8 (the
    issue's bar) with tol 1e-10 on the block-to-block change; its rigorous residual bound
    holds (it is an upper bound on the true error)."""
    b, H, M, psi, ref = small
    kr = Krylov(H, M, psi, 2.0, tol=1e-10, target=target)
    assert kr.dim <= H.shape[0]
    for t in (0.3, 2.0):
        exact = ref.propagate(psi, t)
        ac = np.vdot(psi, M @ exact)
        assert abs(kr.autocorrelation(t) - ac) < 1e-8
        if target == "state":
            assert m_distance(b, kr.propagate(psi, t), exact) < 1e-8
    assert m_distance(b, kr.propagate(psi, 2.0), ref.propagate(psi, 2.0)) <= kr.bound + 1e-12
    assert abs(kr.weights.sum() - 1) < 1e-12
    with pytest.raises(EvolutionError, match="only the state"):
        kr.propagate(2 * psi, 1.0)
    with pytest.raises(EvolutionError, match="beyond"):
        kr.propagate(psi, 3.0)


def test_krylov_crank_nicolson_autocorrelation(small):
    """Krylov.autocorrelation(t, cn_dt) is what Crank–Nicolson itself gives (same H, M)."""
    b, H, M, psi, ref = small
    kr = Krylov(H, M, psi, 1.0, tol=1e-11, target="autocorrelation")
    cn = CrankNicolson(H, M, 0.05)
    out = cn.step(psi, 20)
    assert abs(np.vdot(psi, M @ out) - kr.autocorrelation(1.0, cn_dt=0.05)) < 1e-9


def test_momentum_is_mass_times_centroid_velocity(small):
    b, H, M, psi, ref = small
    dt = 1e-4
    v = (centroid(b, ref.propagate(psi, dt)) - centroid(b, ref.propagate(psi, -dt))) / (2 * dt)
    p = kinetic_momentum(b, psi, 1)
    assert np.allclose(p, v, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("method", ["grid", "mesh"])
@pytest.mark.parametrize("s", [1, 0.5])
def test_gauge_invariance_of_evolution(S2, method, s):
    """Densities and centroids are unchanged (1e-10) when the node frames are randomly
    rotated: evolve ψ on the bundle and e^{−isα}ψ on bundle.regauge(α)."""
    b = grid_bundle(S2, 16) if method == "grid" else surface_mesh_bundle(S2, 3)
    alpha = np.random.default_rng(7).uniform(-math.pi, math.pi, b.n_nodes)
    rb = b.regauge(alpha)
    psi = gaussian_packet(b, S2, s, (1.2, 0.5), 0.3, 3.0, 0.35)
    phi = gaussian_packet(rb, S2, s, (1.2, 0.5), 0.3, 3.0, 0.35, frame_angles=alpha)
    H, M = assemble(b, s)
    rH, rM = assemble(rb, s)
    a = CrankNicolson(H, M, 0.01).step(psi, 100)
    c = CrankNicolson(rH, rM, 0.01).step(phi, 100)
    assert np.max(np.abs(density(a) - density(c))) < 1e-10
    assert np.allclose(centroid(b, a), centroid(rb, c), atol=1e-10)
    a = Chebyshev(H, M).propagate(psi, 0.5)
    c = Chebyshev(rH, rM).propagate(phi, 0.5)
    assert np.max(np.abs(density(a) - density(c))) < 1e-10


def axisym_state(m, s, at, heading, k, width):
    def state(T, P):
        E = m.frame_vectors_at(T, P)
        n = np.cross(E[..., 0], E[..., 1])
        return packet_at_points(m, s, at, heading, k, width, m.embed(T, P).reshape(-1, 3),
                                E[..., 0].reshape(-1, 3), n.reshape(-1, 3)).reshape(T.shape)
    return state


@pytest.mark.parametrize("s, period", [(1, 2 * math.pi), (0.5, 4 * math.pi),
                                       pytest.param(-2, 2 * math.pi, marks=pytest.mark.slow)])
def test_exact_revival_on_the_unit_sphere(S2, s, period):
    """E = (l(l+1) − s²)/2: integer s → l(l+1) even, every difference an integer, revival at
    2π; half-integer s → l(l+1) = n² + 2n + 3/4, differences (n−n')(n+n'+2)/2 ∈ ℤ/2, so 4π
    (and at 2π the packet is elsewhere). k = 10, Δ = 0.15."""
    ex = AxisymExact(S2, s, axisym_state(S2, s, (1.2, 2.0), 0.3, 10.0, 0.15), m_max=36,
                     resolution=64)
    assert ex.projection_loss < 1e-10
    assert abs(ex.overlap(period)) >= 1 - 1e-8
    assert abs(ex.overlap(1.0)) < 0.9
    if period > 2 * math.pi:
        assert abs(ex.overlap(2 * math.pi)) < 0.1


def revival_krylov(b, s, width=0.5, k=10.0):
    """Krylov propagator of the k = 10 packet at (1.2, 0.5), heading 0.3, on bundle b, up to
    T = 2π, its autocorrelation converged to 1e-4."""
    H, M = assemble(b, s)
    psi = gaussian_packet(b, sphere(1.0), s, (1.2, 0.5), 0.3, k, width)
    return Krylov(H, M, psi, 2 * math.pi, tol=1e-4, target="autocorrelation", block=50,
                  coords=b.xyz)


@pytest.mark.slow
def test_mesh_revival_at_level_7():
    """Unit sphere, s = 0, k = 10, Δ = 0.5 (kΔ = 5): the icosphere's l⁴h² spectral error
    dephases the revival at T = 2π. Measured overlaps (Krylov autocorrelation, converged to
    1e-4; dense eigenpairs agree at levels 4-5): 0.270 at level 4, 0.453 at 5, 0.924 at 6,
    0.994 at level 7 (163,842 vertices). Crank–Nicolson adds its own dephasing, E³dt²T/12
    per level (:func:`cn_energy`, checked against CN itself above): for this packet (⟨E⟩ = 50,
    spread 14) it needs dt ≤ 5e-4 (12,566 steps: 0.992), while dt = 1e-3 gives 0.984 and
    dt = 2e-3 0.937."""
    kr = revival_krylov(surface_mesh_bundle(sphere(1.0), 7), 0)
    T = 2 * math.pi
    assert abs(kr.autocorrelation(T)) >= 0.99
    assert abs(kr.autocorrelation(T, cn_dt=5e-4)) >= 0.99
    assert abs(kr.autocorrelation(T, cn_dt=2e-3)) < 0.99
    assert abs(kr.autocorrelation(1.0)) < 0.5          # the packet has left in between


@pytest.mark.slow
def test_grid_revival():
    """The same packet on the latitude-longitude grid: overlap at T = 2π 0.07 at grid 48
    (dense eigenpairs), 0.984 at 256, 0.993 at 320 cells across θ (204,800 nodes) — the
    grid needs more nodes than the icosphere for the same revival (its cells crowd at the
    poles, where they buy no accuracy for this packet)."""
    kr = revival_krylov(grid_bundle(sphere(1.0), 320), 0)
    assert abs(kr.autocorrelation(2 * math.pi)) >= 0.99


def test_s0_packet_moves_on_a_great_circle(S2):
    """s = 0, k = 20, Δ = 0.15: the centroid direction turns about the great circle of the
    heading at angular speed (ħk/m)·(1 + 2Δ²/3) (the centroid sinks below the surface by Δ²
    while ⟨π⟩ = ħk(1 − Δ²/3)), within 1.5 %, for t ≤ 0.05 (spreading time 2mΔ²/ħ = 0.045)."""
    at, A, k, W = (1.2, 2.0), 0.3, 20.0, 0.15
    ex = AxisymExact(S2, 0, axisym_state(S2, 0, at, A, k, W), m_max=45, resolution=48)
    x0 = S2.embed(*at)
    E = S2.frame_vectors_at(np.array(at[0]), np.array(at[1]))
    h = math.cos(A) * E[:, 0] + math.sin(A) * E[:, 1]
    axis = np.cross(x0, h)
    for t in (0.01, 0.02, 0.05):
        c = ex.centroid(ex.evaluate(t))
        u = c / np.linalg.norm(c)
        assert abs(u @ axis) < 1e-4
        speed = math.atan2(u @ h, u @ x0) / t
        assert speed / k == pytest.approx(1.0, abs=0.02)
        assert speed / k == pytest.approx(1 + 2 * W**2 / 3, abs=3e-3)


@pytest.mark.slow
def test_s0_packet_moves_on_a_great_circle_on_a_mesh(S2):
    """The same motion on the icosphere (level 6, 40,962 vertices, kh ≈ 0.19), Chebyshev:
    the centroid stays in the great circle's plane to 1e-4 (the mesh has no exact mirror
    symmetry; measured 1e-5) and turns at (ħk/m)(1 + 2Δ²/3) within 1 % (the discretisation's
    dispersion, O((kh)²): measured −0.7 % at t = 0.01, −2.5 % at level 5)."""
    at, A, k, W = (1.2, 2.0), 0.3, 10.0, 0.15
    b = surface_mesh_bundle(S2, 6)
    H, M = assemble(b, 0)
    psi = gaussian_packet(b, S2, 0, at, A, k, W)
    ch = Chebyshev(H, M, tol=1e-10)
    x0 = S2.embed(*at)
    E = S2.frame_vectors_at(np.array(at[0]), np.array(at[1]))
    h = math.cos(A) * E[:, 0] + math.sin(A) * E[:, 1]
    axis = np.cross(x0, h)
    t_prev = 0.0
    for t in (0.01, 0.02, 0.04):
        psi = ch.propagate(psi, t - t_prev)
        t_prev = t
        u = centroid(b, psi)
        u /= np.linalg.norm(u)
        assert abs(u @ axis) < 1e-4
        speed = math.atan2(u @ h, u @ x0) / t
        assert speed / k == pytest.approx(1 + 2 * W**2 / 3, abs=0.01)


def test_recorder_keeps_only_snapshots(small):
    b, H, M, psi, _ = small
    times = check_times(1.0, 0.01, 11)
    rec = Recorder(b, H, M, 1, snapshot_indices=(0, 5, 10))
    CrankNicolson(H, M, 0.01).run(psi, times, rec.record)
    out = rec.arrays()
    assert out["t"].shape == (11,) and out["centroid_xyz"].shape == (11, 3)
    assert out["density"].shape == (3, b.dof) and "states" not in out
    assert np.allclose(out["snapshot_t"], [0.0, 0.5, 1.0])
    assert np.max(np.abs(out["norm"] - 1)) < 1e-13


def test_recorders_equal_the_observable_functions(small):
    """Recorder (moments with cached positions, |x|² about the nodes' mean) and the packet
    recorder (the stacked momentum operator) give the module functions' values to rounding:
    relative 1e-12 (sums of 10³ terms at ε ≈ 2e-16, and ε·diameter²/spread² ≈ 1e-15 for the
    spread's one-pass form)."""
    from curvedspin.quantum.observables import spread
    from curvedspin.quantum.packet_evolution import _recorder

    b, H, M, psi, _ = small
    psi = psi * (0.7 + 0.2j)          # not normalised: every ratio is exercised
    for rec in (Recorder(b, H, M, 1), _recorder(b, H, M, 1, 1.0, (), False)):
        rec.record(0.0, psi)
        assert rec.norm[0] == pytest.approx(norm(b, psi), rel=1e-12)
        assert rec.energy[0] == pytest.approx(energy(H, M, psi), rel=1e-12)
        assert np.allclose(rec.centroid_xyz[0], centroid(b, psi), rtol=0, atol=1e-12)
        assert rec.spread[0] == pytest.approx(spread(b, psi), rel=1e-12)
        p = kinetic_momentum(b, psi, 1)
        assert np.allclose(rec.momentum[0], p, rtol=0, atol=1e-12 * np.linalg.norm(p))


def test_nearest_nodes_equal_the_brute_force_search(small):
    """The centroid's projection, by blocks of matrix products: the same nearest distance as
    a pass over the nodes per point (to rounding of |x|² ≤ 4, 1e-12)."""
    from curvedspin.quantum.observables import nearest_nodes, project_to_surface

    b = small[0]
    points = np.random.default_rng(0).standard_normal((257, 3)) * 0.8
    got = nearest_nodes(b, points)
    for p, i in zip(points, got, strict=True):
        d = np.sum((b.xyz - p) ** 2, axis=1)
        assert d[i] - d.min() < 1e-12
    assert project_to_surface(b, points[3])[0] == got[3]


def test_check_times():
    assert np.allclose(check_times(2.0, 0.1, 5), [0, 0.5, 1, 1.5, 2])
    with pytest.raises(EvolutionError, match="dt must be positive"):
        check_times(1.0, 0.0)
    with pytest.raises(EvolutionError, match="larger than t-end"):
        check_times(1.0, 2.0)
    with pytest.raises(EvolutionError, match="t-end must be positive"):
        check_times(-1.0, 0.1)
    with pytest.raises(EvolutionError, match="samples"):
        check_times(1.0, 0.1, 1)


def test_memory_does_not_grow_with_samples(S2):
    """Only the requested snapshots are kept: the traced peak of a run with 200 samples is
    within a few state vectors of one with 10 (storing the states would add 190 of them; the
    bound was 5 states until it failed by 0.5 % in one test order, the observables alone
    being ~5 states' worth)."""
    import tracemalloc

    b = grid_bundle(S2, 32)
    H, M = assemble(b, 1)
    psi = gaussian_packet(b, S2, 1, (1.2, 0.5), 0.3, 3.0, 0.3)
    cn = CrankNicolson(H, M, 0.01)
    peaks = []
    for samples in (11, 201):
        rec = Recorder(b, H, M, 1, snapshot_indices=(0, samples - 1))
        tracemalloc.start()
        cn.run(psi, check_times(2.0, 0.01, samples), rec.record)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert len(rec.snapshots) == 2 and not rec.states
    state_bytes = psi.nbytes
    # the observables of the 190 extra samples (time, centroid, norm, energy, spread: ~0.9 kB
    # each) take ~5 states' worth; storing the states would take 190
    assert peaks[1] - peaks[0] < 20 * state_bytes


@pytest.mark.slow
def test_memory_on_a_million_vertex_mesh(S2):
    """10⁶ vertices (geodesic sphere of frequency 317: 1,004,892): a run with 65 samples
    keeps the same traced peak as one with 17 (two snapshots each); storing the extra states
    would add 48 × 16 MB. Chebyshev's blocked outputs hold up to 16 states (CHEBYSHEV_BLOCK,
    counted by the memory estimate) whatever the number of samples, and the cost model may
    block the two runs differently (measured: 4.5 states apart), so the bound is those 16
    and 2 more — still far below the 48 that storing the states would add. Measured before
    blocking: 230 MiB traced peak, 1.26 GiB maximum RSS in all."""
    import tracemalloc

    from curvedspin.quantum.discretisations.mesh import geodesic_sphere, mesh_bundle
    from curvedspin.quantum.packet_evolution import CHEBYSHEV_BLOCK

    b = mesh_bundle(geodesic_sphere(317))
    assert b.n_nodes > 10**6
    H, M = assemble(b, 1)
    psi = gaussian_packet(b, S2, 1, (1.2, 0.5), 0.3, 10.0, 0.1)
    ch = Chebyshev(H, M)
    peaks = []
    for samples in (17, 65):
        rec = Recorder(b, H, M, 1, snapshot_indices=(0, samples - 1))
        tracemalloc.start()
        ch.run(psi, check_times(2e-5, None, samples), rec.record)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert len(rec.snapshots) == 2 and not rec.states
        assert rec.arrays()["t"].shape == (samples,)
    assert peaks[1] - peaks[0] < (CHEBYSHEV_BLOCK + 2) * psi.nbytes

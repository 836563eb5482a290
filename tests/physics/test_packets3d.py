"""Spin-coherent Gaussian packets on 3D spaces and their evolution (issue 21, item 5).

The frames of the Hopf chart against the Peter–Weyl functions, the exact spectral basis and
its quadrature, the exact Berger geodesics and transport, the chart packets against the
exact ones, and the evolution: conservation, the coherent spin, the geodesic motion, and
spectral against grid at second order.
"""

from fractions import Fraction

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from curvedspin.classical.errors import InputError
from curvedspin.classical.spaces import resolve_space_params
from curvedspin.quantum import packets3d as p3
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations.grid3d import chart_axes
from curvedspin.quantum.discretisations.grid3d_bloch import grid3d_bundle
from curvedspin.quantum.evolution3d import PeterWeylBasis, evolve_space_packet
from curvedspin.quantum.peter_weyl import (
    connection_coefficients,
    frame_scales,
    peter_weyl_eigenfunctions,
    peter_weyl_spectrum,
)
from curvedspin.quantum.solve3d import _space, grid3d_shape
from curvedspin.quantum.spin import (
    quaternion_from_rotvec,
    quaternion_multiply,
    so3_generators,
    spin_matrices,
    su2_representation,
)

BERGER = {"radius": 1.0, "eps": 0.6}
U0 = [0.7, 1.0, 2.0]


def space(name, params):
    return _space(name, tuple(sorted(resolve_space_params(name, params).items())))


def test_frames_of_the_hopf_chart():
    """R = g(e, F) is a proper rotation (to 1e-13, rounding) at any chart point of a Berger
    sphere: F = Φ*E is orthonormal and chart-oriented. The left-invariant frame c_a p x_a at
    the chart point p itself is not orthonormal for the chart's metric unless ε = 1 (then
    it is, with the opposite orientation): the chart's Berger metric is right-invariant."""
    rng = np.random.default_rng(3)
    u = rng.uniform([0.05, 0, 0], [1.5, 2 * np.pi, 2 * np.pi], (200, 3))
    m = space("berger", {"radius": 1.3, "eps": 0.5})
    R = p3.hopf_frame_rotation(m, u)
    assert np.abs(np.einsum("pab,pac->pbc", R, R) - np.eye(3)).max() < 1e-13
    assert np.abs(np.linalg.det(R) - 1).max() < 1e-13
    q = p3.quaternion_from_matrix(R)
    v = rng.normal(size=3)
    qv = quaternion_multiply(quaternion_multiply(q, np.r_[0, v]), q * [1, -1, -1, -1])
    assert np.abs(qv[:, 1:] - R @ v).max() < 1e-13
    for eps, orthonormal in ((0.5, False), (1.0, True)):
        m = space("berger", {"radius": 1.3, "eps": eps})
        c = frame_scales(1.3, eps)
        p = p3.hopf_quaternions(u)
        left = np.stack([c[a] * quaternion_multiply(p, np.eye(4)[a + 1]) for a in range(3)], 1)
        # coordinates of the R⁴ vectors: the Hopf Jacobian's columns are orthogonal
        h = 1e-6
        jac = np.stack([(p3.hopf_quaternions(u + h * e) - p3.hopf_quaternions(u - h * e))
                        / (2 * h) for e in np.eye(3)], -1)
        coords = np.einsum("pki,pbk->pbi", jac, left) / np.sum(jac**2, 1)[:, None, :]
        G = np.einsum("pbi,pij,pcj->pbc", coords, m.metric_at(*u.T), coords)
        err = np.abs(G - np.eye(3)).max()
        assert (err < 1e-8) if orthonormal else (err > 0.5)


def test_peter_weyl_eigenfunctions_solve_the_grid():
    """The exact eigenfunctions, sampled at Φ(p) and rotated into the chart frame by D^j(g),
    are eigenvectors of the Berger grid's H to O(h²): the Rayleigh quotient's relative error
    falls 3.9× from resolution 6 to 12 (2.5e-2 → 6.4e-3, measured) and the M⁻¹-norm
    residual 3.6×. j = ½, so the lifts of g (continued along the grid) matter."""
    m = space("berger", BERGER)
    spec = peter_weyl_spectrum("1/2", 10, radius=1.0, eps=0.6, mass=0.5)
    errs = []
    for n in (6, 12):
        bundle = grid3d_bundle(m, chart_axes(m, grid3d_shape(m, n)))
        H, M = assemble(bundle, "1/2", mass=0.5)
        V = p3.peter_weyl_on_grid(spec, bundle, m)
        den = np.real(np.einsum("ik,ik->k", V.conj(), M @ V))
        rq = np.real(np.einsum("ik,ik->k", V.conj(), H @ V)) / den
        res = np.linalg.norm((H @ V - (M @ V) * spec.energies)
                             / np.sqrt(M.diagonal().real)[:, None], axis=0) / np.sqrt(den)
        errs.append((np.max(np.abs(rq / spec.energies - 1)), np.max(res) / np.max(spec.energies)))
    (rq6, res6), (rq12, res12) = errs
    assert rq12 < 1e-2 and rq6 / rq12 > 3.0 and res6 / res12 > 3.0


def test_peter_weyl_basis_is_exact():
    """The FFT-and-Wigner-d synthesis reproduces peter_weyl_eigenfunctions at Φ(p), the
    analysis inverts it, and the quadrature integrates the kept functions' products
    exactly: all to 1e-13 (rounding ~ 3e-15 measured)."""
    j, R, eps = Fraction(1, 2), 1.3, 0.6
    basis = PeterWeylBasis(R, eps, j, Fraction(2), 6, 12)
    spec = peter_weyl_spectrum(j, 40, radius=R, eps=eps)
    ref = peter_weyl_eigenfunctions(spec, p3.peter_weyl_points(basis.coords))
    w = np.repeat(basis.weights, basis.dj)
    assert np.abs((ref.conj().T * w) @ ref - np.eye(40)).max() < 1e-13
    for n in range(40):
        a = Fraction(spec.block_spins[n]).limit_denominator(2)
        if a > 2:
            continue
        blocks = [np.zeros((int(2 * b) + 1, (int(2 * b) + 1) * basis.dj), complex)
                  for b in basis.spins]
        blocks[int(2 * a)][spec.copies[n]] = spec.coefficients[n]
        f = basis.synthesise(blocks)
        assert np.abs(f.reshape(-1) - ref[:, n]).max() < 1e-13
        back = basis.analyse(f)
        assert max(np.abs(x - y).max() for x, y in zip(back, blocks, strict=True)) < 1e-13


def test_berger_geodesics_and_transport_are_exact():
    """q0 exp(Ω + ½ωk) exp(−½ωk) solves the geodesic equation V̇ = −Γ(V, V) of the
    left-invariant Berger metric (central differences, step 1e-4: residual ~1e-8), the
    normal coordinates invert it to 1e-12, and the closed-form transport equals the
    integrated ψ̇ = (i/2)V_aΓ_abcΣ^bc ψ to 1e-9 (solve_ivp, rtol 1e-11)."""
    R, eps = 1.0, 0.6
    packet = p3.space_packet("berger", BERGER, spin=1, at=U0, wavevector=[1, 0, 0],
                             spin_direction=[0, 0, 1], width=0.1)
    q0 = p3.peter_weyl_points(np.array(U0))
    c = frame_scales(R, eps)
    G = connection_coefficients(c)
    kappa = (eps - 1 / eps) / R
    xi = np.array([0.3, -0.2, 0.4])

    def curve(t):
        a = p3._qexp(c * xi * t + [0, 0, kappa * xi[2] * t])
        return quaternion_multiply(q0, quaternion_multiply(a, p3._qexp([0, 0, -kappa * xi[2] * t])))

    def velocity(t, h=1e-5):
        dq = (curve(t + h) - curve(t - h)) / (2 * h)
        return quaternion_multiply(curve(t) * [1, -1, -1, -1], dq)[1:] / c

    for t in (0.0, 0.5, 1.0):
        acc = (velocity(t + 1e-4) - velocity(t - 1e-4)) / 2e-4
        V = velocity(t)
        assert np.abs(acc + np.einsum("abc,a,b->c", G, V, V)).max() < 1e-6
    found, tau = p3._hopf_normal(packet, curve(1.0)[None])
    assert np.abs(found[0] - xi).max() < 1e-12
    sigma = so3_generators(1)
    psi0 = np.array([0.3, 0.5 + 0.2j, -0.1j]) / np.linalg.norm([0.3, 0.5 + 0.2j, -0.1j])

    def rhs(t, y):
        d = 0.5j * np.einsum("a,abc,bcpq->pq", velocity(t), G, sigma) @ (y[:3] + 1j * y[3:])
        return np.r_[d.real, d.imag]

    sol = solve_ivp(rhs, (0, 1), np.r_[psi0.real, psi0.imag], rtol=1e-11, atol=1e-12)
    end = sol.y[:3, -1] + 1j * sol.y[3:, -1]
    assert np.abs(su2_representation(1, tau[0]) @ psi0 - end).max() < 1e-9


def test_chart_packet_matches_the_exact_one_on_s3():
    """The general chart construction (normal coordinates and transport to third order in
    the chart) against the exact group one on S³ (R = 1, w = 0.15, |k| = 2.3, j = 1): equal
    up to a global phase (the coherent state's), with a relative error below (1 + |k|R)d⁴
    (its O(d⁴) truncation; 0.4|k|d⁴ measured)."""
    packet = p3.space_packet("s3", {"radius": 1.0}, spin=1, at=U0, wavevector=[2, -1, 0.5],
                             spin_direction=[1, 0, 1], width=0.15)
    pts = packet.at + np.random.default_rng(0).normal(size=(400, 3)) * 0.2
    amp, T, near = p3.chart_packet(packet, pts)
    chart = amp[:, None] * (su2_representation(1, T) @ p3.coherent_state(1, packet.direction))
    q = p3.peter_weyl_points(pts)
    pw, near_pw = p3.hopf_packet(packet, q)
    g = p3.quaternion_from_matrix(p3.hopf_frame_rotation(packet.manifold, pts))
    exact = np.einsum("pab,pb->pa", su2_representation(1, g), pw)
    assert np.array_equal(near, near_pw)
    phase = np.vdot(exact.ravel(), chart.ravel())
    err = np.linalg.norm(chart - phase / abs(phase) * exact, axis=1)
    d = np.linalg.norm(p3._hopf_normal(packet, q)[0], axis=1)
    size = np.linalg.norm(exact, axis=1)
    assert np.all(err <= size * np.maximum((1 + np.linalg.norm(packet.wavevector)) * d**4,
                                           2e-4))


def test_spectral_s3_conservation_and_coherent_spin():
    """Spectral S³ (j = 1, w = 0.2, ħ = 0.7, m = 1.3): the norm captured is ≥ 1 − 1e-6;
    norm and energy are conserved to rounding (exact phases in an H-invariant basis);
    ⟨Ŝ⟩(0) points along n̂ (in the frame F) and has |⟨Ŝ⟩| = jħ(1 − w²/R²) + O(w⁴) (the
    fibre state turns by |ξ|/R relative to F across the packet: 1.05w⁴ off, measured;
    bound 2w⁴); and it precesses about k at the rate ħ|k|/(mR) of parallel transport seen
    from F, to O(w²/R²) (1.5 % measured at t ≤ 0.1, bound w²)."""
    hbar, mass, w = 0.7, 1.3, 0.2
    res = evolve_space_packet("s3", {"radius": 1.0}, spin=1, at=U0, wavenumber=[3, 0, 0],
                              spin_direction=[0, 1, 1], width=w, t_end=0.1, samples=3,
                              hbar=hbar, mass=mass)
    d = res.to_dict()
    assert d["method"] == "spectral" and d["captured_norm"] >= 1 - 1e-6
    assert d["norm_drift"] < 1e-13 and d["energy_drift"] < 1e-13
    S = res.data["spin_expectation"]
    n_f = np.array(d["spin_direction_frame"])
    assert abs(np.linalg.norm(S[0]) / hbar - (1 - w**2)) < 2 * w**4
    assert np.linalg.norm(S[0] / np.linalg.norm(S[0]) - n_f) < 1e-5
    rot = p3.hopf_frame_rotation(space("s3", {"radius": 1.0}), np.array(U0))[0]
    k_f = rot.T @ [1.0, 0.0, 0.0]
    for t, s in zip(res.data["t"][1:], S[1:], strict=True):
        perp0, perp = S[0] - (S[0] @ k_f) * k_f, s - (s @ k_f) * k_f
        angle = np.arctan2(np.cross(perp0, perp) @ k_f, perp0 @ perp)
        assert abs(angle / (-hbar * 3 * t / mass) - 1) < w**2


def test_spectral_centroid_follows_the_great_circle():
    """j = 0 on S³: the R⁴ centroid stays in the plane of p0 and the packet's initial
    direction (to 1e-10: symmetry) and turns along that great circle at ħ|k|/(mR), up to
    the packet's O(w²/R²) (the centroid lies inside the ball: 1.45w² measured, bound 2w²)."""
    hbar, mass, w = 0.7, 1.3, 0.2
    k = np.array([0.0, 4.0, 0.0])
    res = evolve_space_packet("s3", {"radius": 1.0}, spin=0, at=U0, wavenumber=k, width=w,
                              t_end=0.1, samples=3, hbar=hbar, mass=mass)
    m = space("s3", {"radius": 1.0})
    p0 = p3.hopf_quaternions(np.array(U0))
    jac = np.stack([(p3.hopf_quaternions(np.array(U0) + 1e-6 * e)
                     - p3.hopf_quaternions(np.array(U0) - 1e-6 * e)) / 2e-6 for e in np.eye(3)],
                   -1)
    tangent = jac @ m.frame_at(*U0) @ k
    tangent /= np.linalg.norm(tangent)
    for t, c in zip(res.data["t"], res.data["centroid"], strict=True):
        a, b = c @ p0, c @ tangent
        assert np.linalg.norm(c - a * p0 - b * tangent) < 1e-10
        if t > 0:
            assert 0 < np.arctan2(b, a) / (hbar * 4 * t / mass) - 1 < 2 * w**2


def test_s3_is_homogeneous_next_to_the_chart_axes():
    """S³ is homogeneous and isotropic: the same packet (|k|, w, j) centred next to the
    axis η = 0 (where the chart's ξ2 circle collapses) and at a generic point has the same
    energy and |⟨Ŝ⟩| (to 1e-8: both truncations capture 1 − 5e-7 of the norm)."""
    kw = {"spin": "1/2", "wavenumber": [1, 1, 1], "spin_direction": [1, 1, 0], "width": 0.2,
          "t_end": 0.1, "samples": 2}
    a = evolve_space_packet("s3", at=[0.03, 1.0, 2.0], **kw)
    b = evolve_space_packet("s3", at=[1.2, 0.3, 5.9], **kw)
    assert abs(a.data["energy"][0] / b.data["energy"][0] - 1) < 1e-8
    assert abs(np.linalg.norm(a.data["spin_expectation"][0])
               - np.linalg.norm(b.data["spin_expectation"][0])) < 1e-8


COARSE = pytest.mark.filterwarnings(    # the coarse grids of these tests warn, as they should
    "ignore::curvedspin.quantum.packet_resolution.ResolutionWarning")


@COARSE
@pytest.mark.parametrize("name, params, width", [("s3", {"radius": 1.0}, 0.3),
                                                 ("berger", BERGER, 0.22)])
def test_grid_converges_to_spectral_at_second_order(name, params, width):
    """The grid (bloch propagator, exact in time) against the spectral evolution, j = ½:
    centroid, ⟨Ŝ⟩ and energy errors (relative to their largest values) fall by (12/8)² = 2.25
    from resolution 8 to 12 (1.9–2.5 measured; accepted 1.8–2.9), and are below 5 % at 12
    (3.1 % measured on the Berger sphere, its fibre direction the coarsest)."""
    kw = {"spin": "1/2", "at": U0, "wavenumber": [2, 0, 0], "spin_direction": [1, 0, 1],
          "width": width, "t_end": 0.4, "samples": 3}
    ref = evolve_space_packet(name, params, method="spectral", **kw)
    errs = []
    for n in (8, 12):
        g = evolve_space_packet(name, params, method="grid", resolution=n, **kw)
        assert g.propagator == "bloch" and g.to_dict()["norm_drift"] < 1e-12
        errs.append([np.abs(g.data[key] - ref.data[key]).max() / np.abs(ref.data[key]).max()
                     for key in ("centroid", "spin_expectation", "energy")])
    ratio = np.array(errs[0]) / np.array(errs[1])
    assert np.all((ratio > 1.8) & (ratio < 2.9)) and max(errs[1]) < 0.05


@COARSE
def test_grid_propagators_on_flat_and_conformal_tori():
    """T³ with an antiperiodic loop (the Bloch twist δ = ½), j = ½: bloch and
    Crank–Nicolson (dt = 1e-3: phase error ~(E dt)³/12 per step) agree to 1e-5; both
    conserve the norm to 1e-12 and CN the energy to 1e-12 (a Cayley step); ⟨Ŝ⟩ = jħn̂
    exactly and constant (flat: the transports are 1, J commutes with H). At resolution
    32 (h = 0.2, w/h = 1.8) the centroid moves at the lattice's mean group velocity
    (ħ/m) sin(k_i h)/h · exp(−h²/8w²) (exact for the sampled Gaussian: 4.5 % below ħk/m
    here), to 1 % (0.44 % measured: the circular mean of the spreading, slightly skewed
    packet). On the conformal torus (no invariant axis: auto → cn) Chebyshev and CN agree
    to 1e-5."""
    n_hat = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    kw = {"spin": "1/2", "at": [0.3, 3.0, 6.0], "wavenumber": [1.0, 0.5, 0.0],
          "spin_direction": n_hat, "width": 0.35, "t_end": 0.3, "samples": 4,
          "method": "grid", "resolution": 8}
    bloch = evolve_space_packet("t3", spin_structure="apa", **kw)
    cn = evolve_space_packet("t3", spin_structure="apa", propagator="cn", dt=1e-3, **kw)
    assert bloch.propagator == "bloch" and cn.propagator == "cn"
    for r in (bloch, cn):
        d = r.to_dict()
        assert d["norm_drift"] < 1e-12 and d["energy_drift"] < 1e-12
        assert np.abs(r.data["spin_expectation"] - 0.5 * n_hat).max() < 1e-12
    assert np.abs(bloch.data["centroid"] - cn.data["centroid"]).max() < 1e-5
    fine = evolve_space_packet("t3", spin_structure="apa", **{**kw, "resolution": 32})
    shift = fine.data["centroid"][-1] - fine.data["centroid"][0]
    h = 2 * np.pi / 32
    velocity = np.sin(np.array([1.0, 0.5, 0.0]) * h) / h * np.exp(-h**2 / (8 * 0.35**2))
    assert np.abs(shift - 0.3 * velocity).max() < 0.01 * 0.3
    kw.update(spin_structure="ppa", width=0.3)      # 8w inside the loops, e^{−0.2}·π
    auto = evolve_space_packet("conformal", **kw)
    cheb = evolve_space_packet("conformal", propagator="chebyshev", **kw)
    assert auto.propagator == "cn" and auto.info["reduced_axes"] == []
    assert np.abs(auto.data["centroid"] - cheb.data["centroid"]).max() < 1e-5
    assert abs(np.linalg.norm(auto.data["spin_expectation"][0]) - 0.5) < 1e-2
    with pytest.raises(InputError, match="no translation-invariant"):
        evolve_space_packet("conformal", propagator="bloch", **kw)


def test_coherent_states():
    """⟨J⟩ = j n̂ and n̂·J|j, n̂⟩ = j|j, n̂⟩ (to 1e-14), for n̂ = ±ẑ too."""
    for j in ("1/2", "1", "3/2"):
        J = np.stack(spin_matrices(j))
        for n in ([0.3, -0.5, 0.8], [0, 0, 1], [0, 0, -1]):
            n = np.array(n) / np.linalg.norm(n)
            chi = p3.coherent_state(j, n)
            mean = np.real(np.einsum("a,kab,b->k", chi.conj(), J, chi))
            assert np.abs(mean - float(Fraction(j)) * n).max() < 1e-14
            assert np.abs(np.einsum("k,kab,b->a", n, J, chi) - float(Fraction(j)) * chi
                          ).max() < 1e-14
    q = quaternion_from_rotvec([0.4, -0.3, 1.1])
    assert np.allclose(Rotation.from_rotvec([0.4, -0.3, 1.1]).as_matrix() @ [1, 2, 3],
                       quaternion_multiply(quaternion_multiply(q, [0, 1, 2, 3]),
                                           q * [1, -1, -1, -1])[1:])

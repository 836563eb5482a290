"""Interference of coherent packets: the fringe fits on synthetic data with known answers, and
two packets crossing on flat surfaces, where the fringe spacing is 2π/(2k sin(θ/2)) and the
fringes move by exactly the relative phase put in (grid, mesh, the exact propagator's
callable)."""

import math

import numpy as np
import pytest
import scipy.sparse as sps
from scipy.sparse.linalg import expm_multiply

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import make_surface, sphere
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations import discretise
from curvedspin.quantum.interference import (
    Curve,
    density_exact,
    density_of_state,
    density_on_bundle,
    fit_fringes,
    fringe_shift,
    geodesic_curve,
    parallel_curve,
    polyline_curve,
)
from curvedspin.quantum.superposition import (
    PacketSpec,
    PacketSuperposition,
    anchor_phases,
    superposed_packets,
    superposition_state,
)

pytestmark = pytest.mark.filterwarnings("ignore::curvedspin.quantum.packets.ResolutionWarning")

# the acceptance for fringe shifts is 0.01 fringe; the flat-surface checks below are
# exact in the continuum (both runs share every envelope; only the cross term's phase moves,
# by Δφ), and the discretisation's and interpolation's errors are the same in both runs or
# periodic in the grid rather than in the fringes: a safety factor 5 below the acceptance
SHIFT_TOL = 2e-3

K, WIDTH = 6.0, 0.6                      # k·Δ = 3.6: about four fringes under the envelope
CROSSING = math.pi / 2                   # the packets' headings ±45°
SPACING = 2 * math.pi / (2 * K * math.sin(CROSSING / 2))


def _wrap(f):
    return 0.5 - ((0.5 - f) % 1.0)


# ------------------------------------------------------------------------ synthetic data
def _synthetic(seed, theta, x0=0.3, sigma=1.5, A=1.0, B=0.8, lam=0.6, noise=0.02):
    x = np.linspace(-6, 6, 601)
    G = np.exp(-(x - x0) ** 2 / (2 * sigma**2))
    rng = np.random.default_rng(seed)
    y = G * (A + B * np.cos(2 * math.pi / lam * x - theta)) + noise * rng.standard_normal(len(x))
    sel = np.abs(x - x0) <= 3 * sigma
    # Cramér–Rao bound of θ for a sinusoid of amplitude B·G in white noise (the fit's other
    # parameters nearly orthogonal to it): σ_θ² = 2σ_n²/(B² Σ G²)
    cr = noise * math.sqrt(2) / (B * math.sqrt(np.sum(G[sel] ** 2)))
    return x, y, cr


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_synthetic_fringes_recovered_within_their_errors(seed):
    """Spacing, visibility and phase within 5σ of the truth (σ the fit's own, a Gaussian
    tail of 6e-7); the phase's σ within [0.8, 1.5] of the Cramér–Rao bound (its estimate from
    ~450 residuals is good to ±7 % at 2σ, the parameters' correlations add ≤ 10 %)."""
    x, y, cr = _synthetic(seed, 0.7)
    f = fit_fringes(x, y, x_ref=0.0)
    assert abs(f.spacing - 0.6) <= 5 * f.spacing_error
    assert abs(f.visibility - 0.8) <= 5 * f.visibility_error
    assert abs(f.phase - 0.7) <= 5 * f.phase_error
    assert 0.8 <= f.phase_error / cr <= 1.5
    assert f.centre == pytest.approx(0.3, abs=0.05) and f.envelope_width == pytest.approx(
        1.5, rel=0.05)                                    # ≥ 10σ: a loose sanity bound


@pytest.mark.parametrize("shift", [0.23, -0.41, 0.6])
def test_synthetic_shift_recovered_and_wrapped(shift):
    x, ya, _ = _synthetic(10, 0.4)
    _, yb, _ = _synthetic(11, 0.4 + 2 * math.pi * shift)
    s = fringe_shift(x, ya, yb, x_ref=0.0)
    assert abs(s.shift - _wrap(shift)) <= 5 * s.error          # 0.6 is reported as −0.4
    # the error is the noise's: the two fits' phase errors, σ_θ/2π each, within 2× of √2 σ_θ
    assert 0.5 <= s.error / (math.sqrt(2) * s.fit_a.phase_error / (2 * math.pi)) <= 2


@pytest.mark.parametrize("x, y, words", [
    (np.arange(10.0), np.ones(10), "at least 16 samples"),
    (np.arange(20.0), np.r_[np.ones(19), np.nan], "non-finite"),
    (np.arange(20.0)[::-1], np.ones(20), "must increase"),
    (np.arange(20.0), np.zeros(20), "density along the curve is zero"),
])
def test_fit_bad_input_is_one_line(x, y, words):
    with pytest.raises(InputError, match=words) as exc:
        fit_fringes(x, y)
    assert "\n" not in str(exc.value)


def test_curves_are_uniform_in_arc_length(plane):
    """A geodesic arc is a great circle on the sphere (in the plane through the centre) and a
    straight line on the polar plane; a parallel's arc is sin θ Δφ; a polyline's steps are
    equal. The integrator's tolerance is 1e-10: 1e-8 is 100× it."""
    S = sphere(1.0)
    g = geodesic_curve(S, (1.0, 0.5), 0.7, 2.0, n=64)
    X = g.xyz
    n = np.cross(X[0], X[-1])
    assert np.max(np.abs(X @ n)) <= 1e-8 * np.linalg.norm(n)
    assert np.allclose(np.arccos(np.clip(X[1:] @ X[0], -1, 1)), g.arc[1:], atol=1e-8)
    line = geodesic_curve(plane, (5.0, 1.0), 2.0, 3.0, n=64)
    d = line.xyz - line.xyz[0]
    assert np.allclose(np.linalg.norm(d, axis=1), line.arc, atol=1e-8)
    assert np.max(np.abs(np.cross(d[-1], d)[:, 2])) <= 1e-8 * 9
    par = parallel_curve(S, 1.2, (0.0, 2.0), n=50)
    assert par.arc[-1] == pytest.approx(math.sin(1.2) * 2.0, rel=1e-12)
    poly = polyline_curve(plane, [(3.0, 0.0), (3.0, 1.0)], n=41)      # an arc of r = 3
    assert np.allclose(np.diff(poly.arc), 3.0 / 40, rtol=1e-12)
    assert poly.arc[-1] == pytest.approx(3.0, rel=1e-12)


# ------------------------------------------------------------------------ flat torus
@pytest.fixture(scope="module")
def flat():
    """A flat torus 3π × 3π: packets at its centre sit ≥ 7 widths from its seams (at 4
    widths the packet's jump across the seam, e^{−4} of its peak, moved the fringes by 4e-4
    fringe: the clearance rule of issue 25)."""
    return make_surface("graph", {"h": "0", "Lx": "3*pi", "Ly": "3*pi"})


@pytest.fixture(scope="module")
def bundles(flat):
    return {"grid": discretise(flat, "grid", 144), "mesh": discretise(flat, "mesh", 144)}


def _pair(centre, phase, d=0.0):
    """Two packets heading ±45°, started d before the point ``centre`` they cross at."""
    out = []
    for sign, ph in ((1, 0.0), (-1, phase)):
        h = sign * CROSSING / 2
        at = np.asarray(centre) - d * np.array([math.cos(h), math.sin(h)])
        out.append(PacketSpec(tuple(at), WIDTH, heading=h, wavenumber=K, phase=ph))
    return PacketSuperposition(tuple(out), reference=tuple(centre))


def _vertical(manifold, centre, half=2.4):
    """Through the crossing along k₁ − k₂ (+y): the fringes' direction."""
    return polyline_curve(manifold, [(centre[0], centre[1] - half),
                                     (centre[0], centre[1] + half)], n=801)


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_overlapping_packets_fringes(flat, bundles, method):
    """Two packets on one centre, headings ±45°: |ψ|² = 2G(1 + cos(q y − Δφ)), q = 2k sin 45°
    (the nodes hold the continuum state exactly; only the interpolation differs)."""
    b = bundles[method]
    c = (1.5 * math.pi, 1.5 * math.pi)
    curve = _vertical(flat, c)
    dens = {ph: density_on_bundle(b, superposed_packets(b, flat, 0, _pair(c, ph),
                                                        check_resolution=False), curve)
            for ph in (0.0, 1.0, -2.5)}
    f = fit_fringes(curve.arc, dens[0.0])
    # ε = (qh)²/8: the linear interpolation's bound on the density's relative error, which the
    # cubic spline (grid) and the quadratic (mesh) stay below at this h (order test below).
    # It lifts the minima by ≤ ε/2 of the maxima, and tilts the fringes' phase by ≤ 2ε across
    # the fitted window (±3 envelope widths): the spacing moves by ≤ 4ε/(q · 6σ) relative
    q, h = 2 * math.pi / SPACING, 3 * math.pi / 144
    eps = (q * h) ** 2 / 8
    assert f.spacing == pytest.approx(SPACING, rel=4 * eps / (q * 6 * f.envelope_width))
    assert f.visibility >= 1 - eps
    for ph in (1.0, -2.5):
        s = fringe_shift(curve.arc, dens[0.0], dens[ph])
        assert abs(s.shift - _wrap(ph / (2 * math.pi))) <= SHIFT_TOL
        assert s.error < SHIFT_TOL


def test_crossing_packets_on_the_grid(flat, bundles):
    """Packets launched 1.2 apart at ±45°, evolved (exactly in time, expm_multiply) to
    t* = 1.2/k where they cross: the fringes move by Δφ/2π, spacing 2π/(2k sin 45°)."""
    b = bundles["grid"]
    H, M = assemble(b, 0)
    A = (-1j * (sps.diags(1.0 / M.diagonal()) @ H)).tocsr()
    c, d = (1.5 * math.pi, 1.5 * math.pi), 1.2
    t_star = d / K
    curve = _vertical(flat, c)
    dens = {}
    for ph in (0.0, 2.0):
        psi = superposed_packets(b, flat, 0, _pair(c, ph, d), check_resolution=False)
        dens[ph] = density_on_bundle(b, expm_multiply(A * t_star, psi), curve)
    f = fit_fringes(curve.arc, dens[0.0])
    # the grid's group velocity is low by (kh)²/6, so the packets lag by ε = d(kh)²/6 and the
    # line is read ε ahead of their centres, where the free packet's chirp raises the local
    # wavenumber by ε τ/(2Δ²(1 + τ²)), τ = t/(2Δ²): that relative change, safety factor 2
    kh = K * 3 * math.pi / 144
    tau = t_star / (2 * WIDTH**2)
    chirp = d * kh**2 / 6 * tau / (2 * WIDTH**2 * (1 + tau**2)) / K
    assert f.spacing == pytest.approx(SPACING, rel=2 * chirp)
    assert f.visibility > 0.99                              # the requirement
    s = fringe_shift(curve.arc, dens[0.0], dens[2.0])
    assert abs(s.shift - 2.0 / (2 * math.pi)) <= SHIFT_TOL


# ------------------------------------------------------------------------ anchoring
def test_mesh_file_anchoring_matches_the_chart(flat, bundles):
    """Without a chart (a mesh file: centres and reference as R³ points) the anchoring uses the
    packets' flat approximations, exact on a plane: the same state as the chart's geodesics,
    to rounding (1e-12), for packets at different centres and s = 0, 1."""
    b = bundles["mesh"]
    c = (1.5 * math.pi, 1.5 * math.pi)
    curve = _vertical(flat, c)
    for s in (0, 1):
        sup = _pair(c, 1.0, 0.4)
        in_r3 = PacketSuperposition(tuple(
            PacketSpec((*p.at, 0.0), p.width, heading=p.heading, wavenumber=p.wavenumber,
                       phase=p.phase) for p in sup.packets), reference=(*c, 0.0))
        d_chart = density_on_bundle(b, superposed_packets(b, flat, s, sup,
                                                          check_resolution=False), curve)
        d_r3 = density_on_bundle(b, superposed_packets(b, None, s, in_r3,
                                                       check_resolution=False), curve)
        assert np.max(np.abs(d_chart - d_r3)) <= 1e-12 * np.max(d_chart)
        chi = in_r3.anchors(None, s, b)
        assert abs(chi[0]) > 1.0            # the packets sit 0.4 from x_ref: χ = k ĥ·v ≠ 0


@pytest.fixture(scope="module")
def plane():
    """The plane in polar coordinates: chart frames (e_r, e_φ) turn from point to point."""
    return make_surface("revolution", {"rho": "t", "z": "0", "tmin": 0, "tmax": 12})


def _polar(x, y):
    return (math.hypot(x, y), math.atan2(y, x))


def _plane_pair(phase, a=0.3):
    """Packets at (∓a, 6) heading ±45° from +x (chart headings from e_r there)."""
    c1, c2 = _polar(-a, 6.0), _polar(a, 6.0)
    return (PacketSpec(c1, WIDTH, heading=math.pi / 4 - c1[1], wavenumber=K),
            PacketSpec(c2, WIDTH, heading=-math.pi / 4 - c2[1], wavenumber=K, phase=phase))


def test_reference_anchoring_is_the_plane_wave_convention(plane):
    """On the plane, reference anchoring makes the packets pieces of plane waves with phases
    φ_k at x_ref, spin components in one parallel frame: along x = 0 the density is
    2G(1 + cos(q(y − y_ref) − (φ₂ − φ₁))) for every s (the chart frames' turning cancels).
    Centre anchoring differs by the anchoring phases: a shift (χ₁ − χ₂)/2π. The callable is
    exact here (a flat surface): 1e-9 is the geodesic shooting's tolerance ×10."""
    ref = (6.0, math.pi / 2)
    curve = polyline_curve(plane, [(3.6, math.pi / 2), (8.4, math.pi / 2)], n=801)
    base = None
    for s in (0, 0.5, 1):
        dens = [density_of_state(superposition_state(plane, s, PacketSuperposition(
            _plane_pair(ph), ref)), curve) for ph in (0.0, 1.0)]
        if base is None:
            base = dens[0]
        assert np.max(np.abs(dens[0] - base)) <= 1e-12 * np.max(base)
        f = fit_fringes(curve.arc, dens[1], x_ref=2.4)
        assert f.phase == pytest.approx(1.0, abs=1e-9)
        assert f.spacing == pytest.approx(SPACING, rel=1e-9)
        assert f.visibility == pytest.approx(1.0, abs=1e-9)
        centre = density_of_state(superposition_state(plane, s, PacketSuperposition(
            _plane_pair(0.0), None)), curve)
        chi = anchor_phases(plane, s, _plane_pair(0.0), ref)
        sh = fringe_shift(curve.arc, dens[0], centre, x_ref=2.4)
        assert sh.shift == pytest.approx(_wrap((chi[0] - chi[1]) / (2 * math.pi)), abs=1e-9)


def test_reference_anchoring_on_a_grid_with_turning_frames(plane):
    """The polar grid of the plane: its node frames (e_r, e_φ) turn by φ, so spin-s packets at
    different centres pick up e^{isΔφ} unless anchored. Reference anchoring: the nodal
    density is the same for s = 0, ½, 1 (the |ψ_k| do not depend on s; the relative phase is
    the frames' turning, taken out exactly — to rounding, 1e-13); centre anchoring: not."""
    b = discretise(plane, "grid", 96)
    ref = (6.0, math.pi / 2)
    dens = {}
    for s in (0, 0.5, 1):
        for anchor in (ref, None):
            psi = superposed_packets(b, plane, s, PacketSuperposition(_plane_pair(1.0), anchor),
                                     check_resolution=False)
            dens[s, anchor is None] = np.abs(psi) ** 2
    top = np.max(dens[0, False])
    for s in (0.5, 1):
        assert np.max(np.abs(dens[s, False] - dens[0, False])) <= 1e-13 * top
        assert np.max(np.abs(dens[s, True] - dens[0, True])) > 1e-2 * top


def test_density_exact_on_the_sphere():
    """The block sums at arbitrary points agree with AxisymExact.evaluate on its grid (also
    across the φ window's seam, half-integer s: 1e-12, rounding of a few hundred terms), and
    at t = 0 with the superposition it projected (to 100 × √projection_loss, the lost part's
    amplitude scale)."""
    from curvedspin.quantum.axisym_exact import AxisymExact

    S = sphere(1.0)
    sup = PacketSuperposition((PacketSpec((1.3, 2.0), 0.2, heading=0.5, wavenumber=10.0),
                               PacketSpec((1.8, 2.2), 0.2, heading=2.0, wavenumber=10.0,
                                          phase=0.7)), (1.5, 2.1))
    state = sup.state(S, 0.5)
    ex = AxisymExact(S, 0.5, state, m_max=30, resolution=64, phi_center=2.1)
    i = len(ex.t) // 2
    T = np.full(len(ex.phi), ex.t[i])
    P = ex.phi + 2 * math.pi * (np.arange(len(ex.phi)) % 2)      # every other one wrapped
    grid_curve = Curve(np.arange(len(P), dtype=float), S.embed(T, ex.phi),
                       np.stack([T, P], 1), "test")
    want = np.abs(ex.evaluate(0.37)[i]) ** 2
    assert np.max(np.abs(density_exact(ex, 0.37, grid_curve) - want)) <= 1e-12 * np.max(want)
    curve = parallel_curve(S, 1.5, (1.0, 3.2), n=300)
    d0 = density_exact(ex, 0.0, curve)
    ds = density_of_state(state, curve) * ex._scale**2
    assert np.max(np.abs(d0 - ds)) <= 100 * math.sqrt(ex.projection_loss) * np.max(ds)


@pytest.mark.parametrize("method, order, slope", [("grid", 3, 4), ("grid", 1, 2),
                                                  ("mesh", 2, 3), ("mesh", 1, 2)])
def test_interpolation_orders(flat, method, order, slope):
    """The documented orders (grid cubic 4, mesh quadratic 3, linear 2), observed over h and
    h/2 against the continuum density of one packet: slope p ± 0.3."""
    c = (1.5 * math.pi, 1.5 * math.pi)
    p = PacketSpec(c, WIDTH, heading=0.3, wavenumber=K)
    curve = polyline_curve(flat, [(c[0] - 1.1, c[1] - 1.7), (c[0] + 1.3, c[1] + 1.9)], n=301)
    exact = density_of_state(superposition_state(flat, 0, [p]), curve)
    errors = []
    for res in (72, 144):
        b = discretise(flat, method, res)
        psi = superposed_packets(b, flat, 0, [p], check_resolution=False)
        d = density_on_bundle(b, psi, curve, order=order)
        u = b.info["coords"]
        nodal = np.abs(superposition_state(flat, 0, [p])(u[:, 0], u[:, 1])) ** 2
        scale = float(nodal @ np.abs(psi) ** 2) / float(nodal @ nodal)  # the two norms
        errors.append(np.max(np.abs(d - scale * exact)) / np.max(scale * exact))
    assert math.log2(errors[0] / errors[1]) == pytest.approx(slope, abs=0.3)


# ------------------------------------------------------------------------ curvature AB
@pytest.mark.slow
def test_curvature_aharonov_bohm_fringe_shift():
    """Issue 25's experiment with these tools: on the capped cone (δ = π/2), packets from the
    unfolded (−4, ±4.5) heading +x (k = 15, Δ = 1), anchored at (−4, 0), cross behind the cap
    at t = 8.5/15 on the arc r = 6.36; the fringes (along increasing φ) move by −sδ/2π
    against s = 0. The issue's acceptance: 0.01 fringe. (Reduced run: r_outer = 11, 110
    basis functions, |m| ≤ 150; about a minute.)"""
    from curvedspin.classical.surfaces import SURFACES
    from curvedspin.quantum.axisym_exact import AxisymExact

    if "capped_cone" not in SURFACES:
        pytest.skip("the catalogue has no capped_cone")
    alpha = math.asin(0.75)
    cone = make_surface("capped_cone", {"alpha": alpha, "r_outer": 11.0})
    t_c, r0, sa = math.pi / 2 - alpha, 1 / math.tan(alpha), math.sin(alpha)

    def chart(x, y):
        """Unfolded point → (t, φ) with the seam φ = 0 behind the apex; and its polar angle."""
        th = math.atan2(y, x) % (2 * math.pi)
        return (t_c + math.hypot(x, y) - r0, math.pi + (th - math.pi) / sa), th

    packets = []
    for y in (4.5, -4.5):
        at, th = chart(-4.0, y)
        packets.append(PacketSpec(at, 1.0, heading=-th, wavenumber=15.0))
    sup = PacketSuperposition(tuple(packets), chart(-4.0, 0.0)[0])
    arc = parallel_curve(cone, t_c + 6.36 - r0, (-0.9, 0.9), n=721)
    dens = {}
    for s in (0, 1):
        ex = AxisymExact(cone, s, sup.state(cone, s), m_max=150, resolution=110,
                         phi_center=math.pi)
        dens[s] = density_exact(ex, 8.5 / 15, arc)
    f = fit_fringes(arc.arc, dens[0])
    assert f.visibility > 0.99
    shift = fringe_shift(arc.arc, dens[0], dens[1])
    assert abs(_wrap(shift.shift + 1 * (math.pi / 2) / (2 * math.pi))) <= 0.01

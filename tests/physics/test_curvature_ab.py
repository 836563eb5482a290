"""Issue 25's acceptance: the curvature Aharonov–Bohm fringe shift on the capped cone.

Two coherent Gaussian packets (wavenumber 15, width 1) pass on either side of the cap, which
holds all the curvature, ∬K dA = δ = 2π(1 − sin α), and meet behind it on the flat cone. The
exact azimuthal-block propagator (:class:`curvedspin.AxisymExact`, Dirichlet outer wall)
evolves them; the density along an arc r = const through the meeting point is fitted
(:func:`curvedspin.fringe_shift`) against the same run at s = 0, which is the zero of the
shift. The packets are anchored to one reference point in front of the cap (plane-wave
anchoring), so the only s-dependence of their relative phase is the holonomy s δ of the loop
round the cap: the fringes move by sδ/2π of a fringe.

Sign convention: the shift is positive toward increasing arc length, i.e. increasing φ
(:func:`~curvedspin.quantum.interference_fits.fringe_shift`); with the packets' frames
transported from the reference, the fringes move by −sδ/2π (mod 1, wrapped to (−½, ½]).

Layouts, in the unfolded plane of the cone (apex at the origin, the seam φ = 0 of the chart
behind the apex along +x, unfolded polar angle θ = π + sin α (φ − π)):

* δ = π/2 (sin α = ¾): the issue's layout, packets at (−4, ±4.5) heading +x; they cross at
  90° on the arc r = 6.36 at t = 8.5/15.
* δ = π (sin α = ½): packets at (−6.2, ±6.5) heading +x; the wedge removed is the half-plane
  x > 0, so each packet crosses the seam and meets the other head-on there, at r = 6.5 and
  t = 6.2/15 (standing-wave fringes of spacing π/k along the arc). s = 2 gives sδ/2π = 1 ≡ 0.

Six-widths clearance (the issue's rule, :func:`check_packet_clearance`), read as the distance
from the cone's virtual apex — where the cap's curvature sits in the flat-cone picture — and
from the seam rays from the apex, plus the outer wall (:func:`wall_distances`). The distance
to the cap's rim in the surface metric, r − r₀ (along the generator), is smaller:
test_layout_clearances records both.

Resolution: "fine" has twice the basis functions per block of "coarse" (LEVELS); both must
meet the 0.01 bound and agree within it. The runs of one
process are cached (s = 0 is the reference of three tests).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from curvedspin import (
    AxisymExact,
    PacketSpec,
    PacketSuperposition,
    check_packet_clearance,
    density_exact,
    fit_fringes,
    fringe_shift,
    make_surface,
    parallel_curve,
    wall_distances,
)

# the acceptance: the fringe shift within 0.01 fringe of sδ/2π
SHIFT_TOL = 0.01
K, WIDTH = 15.0, 1.0

# (sin α, packets' unfolded start (x, ±y), arc radius, time, outer wall, arc's φ half-range)
LAYOUTS = {
    "pi/2": (0.75, (-4.0, 4.5), 6.36, 8.5 / 15, 12.1, 0.9),
    "pi": (0.5, (-6.2, 6.5), 6.5, 6.2 / 15, 15.0, 0.5),
}
# (basis functions per block, |m| ≤ m_max) per layout. The coarse level is about the least
# that holds the packets (projection loss ≲ 1e-3: the wavenumber 15 over a meridian of
# length L needs ≳ 1.3 kL/π basis functions; 55 for L = 10.9 lost a fifth of the state);
# the fine level doubles it. |m| ≤ 100 is the same for both: a truncation set by the packets'
# angular momenta about the apex, m ≈ k y sin α ± 6σ_m ≲ 90 (σ_m ≈ 8), not a resolution —
# the loss was the same, 1.3e-3, with 100 and 120 at the coarse basis
LEVELS = {"pi/2": {"coarse": (80, 100), "fine": (160, 100)},
          "pi": {"coarse": (100, 100), "fine": (200, 100)}}
# what the coarse level may leave out of the initial state (AxisymExact.projection_loss)
MAX_LOSS = 1e-2


def _wrap(f: float) -> float:
    return 0.5 - ((0.5 - f) % 1.0)


@cache   # the symbolic Manifold and its frames take seconds of sympy: once per layout
def _geometry(delta: str):
    sa, (x, y), r_arc, t_hit, r_outer, half = LAYOUTS[delta]
    alpha = math.asin(sa)
    cone = make_surface("capped_cone", {"alpha": alpha, "r_outer": r_outer})
    t_c, r0 = math.pi / 2 - alpha, 1 / math.tan(alpha)

    def chart(px, py):
        """Unfolded point → chart (t, φ), and its unfolded polar angle."""
        th = math.atan2(py, px) % (2 * math.pi)
        return (t_c + math.hypot(px, py) - r0, math.pi + (th - math.pi) / sa), th

    packets = []
    for yy in (y, -y):
        at, th = chart(x, yy)
        packets.append(PacketSpec(at, WIDTH, heading=-th, wavenumber=K))
    sup = PacketSuperposition(tuple(packets), chart(x, 0.0)[0])
    # the arc through the meeting point: behind the apex, φ = 0 (≡ 2π)
    arc = parallel_curve(cone, t_c + r_arc - r0, (-half, half), n=721)
    return cone, sup, arc, t_hit


@cache
def _run(delta: str, spin: float, level: str) -> tuple[np.ndarray, float]:
    """The density on the arc at the meeting time, and the projection loss."""
    cone, sup, arc, t_hit = _geometry(delta)
    res, m_max = LEVELS[delta][level]
    # φ window centred on the packets (φ = π): the half-integer blocks' sign jump at the
    # window's seam then falls where the initial state vanishes
    ex = AxisymExact(cone, spin, sup.state(cone, spin), m_max=m_max, resolution=res,
                     phi_center=math.pi)
    return density_exact(ex, t_hit, arc), ex.projection_loss


def _shift(delta: str, spin: float, level: str):
    _, _, arc, _ = _geometry(delta)
    return fringe_shift(arc.arc, _run(delta, 0.0, level)[0], _run(delta, spin, level)[0])


def _expected(delta: str, spin: float) -> float:
    sa = LAYOUTS[delta][0]
    return _wrap(-spin * (1 - sa))                 # −sδ/2π, δ = 2π(1 − sin α)


# the whole file: 38 s in one process on a quiet machine (the element cache and the cached
# layouts; before them 27-83 s per test on the loaded machine), so the acceptance runs with
# the fast tests too
@pytest.mark.parametrize("delta, spin", [("pi/2", 0.5), ("pi/2", 1.0), ("pi/2", 2.0),
                                         ("pi", 2.0)])
def test_fringe_shift_is_the_enclosed_curvature_flux(delta, spin):
    """Both levels within 0.01 fringe of −sδ/2π (mod 1), and within 0.01 of each other;
    the fit's own error estimate is below the bound too (otherwise a pass could be luck).
    Both levels hold the state (projection loss below MAX_LOSS), and the s = 0 fringes at
    the fine level have visibility above 0.99 (the issue's figure)."""
    want = _expected(delta, spin)
    got = {}
    for level in LEVELS[delta]:
        sh = _shift(delta, spin, level)
        got[level] = sh.shift
        assert abs(_wrap(sh.shift - want)) <= SHIFT_TOL, (level, sh.shift, want)
        assert sh.error < SHIFT_TOL, (level, sh.error)
        assert _run(delta, spin, level)[1] < MAX_LOSS
    assert abs(_wrap(got["fine"] - got["coarse"])) <= SHIFT_TOL
    _, _, arc, _ = _geometry(delta)
    assert fit_fringes(arc.arc, _run(delta, 0.0, "fine")[0]).visibility > 0.99


@pytest.mark.parametrize("delta", ["pi/2", "pi"])
def test_layout_clearances(delta):
    """The packets start ≥ 6 widths from the apex, the seam rays and the outer wall
    (check_packet_clearance raises otherwise); the distance to the cap's rim along the
    generator, r − r₀, is recorded: 5.14 widths for the issue's δ = π/2 layout, which the
    apex reading of the rule lets through (module doc)."""
    cone, sup, _, _ = _geometry(delta)
    sa, (x, y), *_ = LAYOUTS[delta]
    r0 = math.sqrt(1 - sa**2) / sa
    r = math.hypot(x, y)
    seam = []
    for yy in (y, -y):
        # the seam's two rays from the apex in the unfolded plane, at θ = π ± π sin α
        d = []
        for th in (math.pi * (1 - sa), math.pi * (1 + sa)):
            u = np.array([math.cos(th), math.sin(th)])
            p = np.array([x, yy])
            along = max(float(p @ u), 0.0)
            d.append(float(np.linalg.norm(p - along * u)))
        seam.append(min(d))
    dist = {"the apex": [r, r], "the seam behind the apex": seam,
            **wall_distances(cone, sup.packets)}
    check_packet_clearance(sup.packets, dist)
    # the distance to the cap's rim in the surface metric: the annulus r₀ < r < r_outer has
    # the same chart, its inner wall is the rim, and wall_distances integrates √g_tt to it
    rim_wall = make_surface("capped_cone", {"alpha": math.asin(sa), "r_inner": r0 * (1 + 1e-12),
                                            "r_outer": LAYOUTS[delta][4]})
    rim = next(iter(wall_distances(rim_wall, sup.packets).values()))      # t₀'s wall first
    assert rim == pytest.approx([r - r0, r - r0], abs=1e-9), (rim, r - r0)  # along the generator
    if delta == "pi/2":
        assert r == pytest.approx(6.0208, abs=1e-4)
        assert rim[0] / WIDTH == pytest.approx(5.139, abs=1e-3)   # < 6: the apex reading

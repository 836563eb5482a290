"""Superpositions of packets: the packet records and their parser, the clearance check, the
chart geodesics behind the phase anchoring, and the superposed state on a bundle and as a
callable."""

import json
import math

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import make_surface, sphere
from curvedspin.quantum.discretisations import grid_bundle
from curvedspin.quantum.packet_specs import (
    PacketSpec,
    SuperpositionError,
    check_packet_clearance,
    check_packets,
    parse_packet_option,
    read_packet_file,
)
from curvedspin.quantum.packets import gaussian_packet, packet_at_points
from curvedspin.quantum.superposition import (
    PacketSuperposition,
    anchor_phases,
    dirichlet_distances,
    geodesic_between,
    superposed_packets,
    superposition_from_options,
    superposition_state,
    wall_distances,
)

pytestmark = pytest.mark.filterwarnings("ignore::curvedspin.quantum.packets.ResolutionWarning")


@pytest.fixture(scope="module")
def plane():
    """The Euclidean plane in polar coordinates (t = r, φ): frames (e_r, e_φ) that turn."""
    return make_surface("revolution", {"rho": "t", "z": "0", "tmin": 0, "tmax": 12})


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text and text
    return text


# ------------------------------------------------------------------------ records and parser
def test_option_round_trip_with_formulas_and_defaults():
    p = parse_packet_option("at=-4,4.5 heading=pi/2 wavenumber=15 phase=pi/4", 0,
                            defaults={"width": 1.0, "heading": 0.3})
    assert p.at == (-4.0, 4.5) and p.width == 1.0 and p.amplitude == 1.0
    assert p.heading == pytest.approx(math.pi / 2, abs=1e-15)      # the option wins
    assert p.phase == pytest.approx(math.pi / 4, abs=1e-15)
    assert PacketSpec.from_dict(json.loads(json.dumps(p.to_dict()))) == p


@pytest.mark.parametrize("tokens, words", [
    ("", "packet 3: empty"),
    ("at=1,2 width=1 wdth=2", "unknown key 'wdth'"),
    ("at=1,2 width=1 width=2", "width given twice"),
    ("heading=1 width=1", "at is missing"),
    ("at=1,2", "width is missing"),
    ("at=1,2 width", "is not KEY=VALUE"),
    ("at=1 width=1", "at must be 2"),
    ("at=1,nan width=1", "at must be"),
    ("at=1,2 width=0", "width must be positive"),
    ("at=1,2 width=inf", "width must be"),
    ("at=1,2 width=1 amplitude=-1", "amplitude must be ≥ 0"),
    ("at=1,2 width=1 phase=abc", "phase must be"),
    ("at=1,2 width=1 wavenumber=1e7", "at most"),
])
def test_bad_option_is_one_line(tokens, words):
    with pytest.raises(SuperpositionError) as exc:
        parse_packet_option(tokens, 2)
    text = _one_line(exc)
    assert text.startswith("packet 3: ") and words in text
    assert isinstance(exc.value, InputError)


def test_empty_list_zero_amplitude_and_mixed_centres_refused():
    with pytest.raises(SuperpositionError, match="no packets"):
        check_packets([])
    with pytest.raises(SuperpositionError, match="total amplitude is zero"):
        check_packets([PacketSpec((1, 2), 1.0, amplitude=0)] * 2)
    with pytest.raises(SuperpositionError, match="mix chart points"):
        check_packets([PacketSpec((1, 2), 1.0), PacketSpec((1, 2, 3), 1.0)])
    with pytest.raises(SuperpositionError, match="packet 2: unknown key"):
        check_packets([{"at": [1, 2], "width": 1}, {"at": [1, 2], "width": 1, "x": 0}])


def test_packet_file(tmp_path):
    good = tmp_path / "p.json"
    good.write_text(json.dumps({"reference": [1, 2], "packets": [
        {"at": [1, 2.5], "width": 0.5, "wavenumber": 10, "phase": "pi/2"},
        {"at": [1, 1.5], "width": 0.5, "wavenumber": 10, "amplitude": 2}]}))
    packets, ref = read_packet_file(good)
    assert ref == (1.0, 2.0) and len(packets) == 2
    assert packets[0].phase == pytest.approx(math.pi / 2) and packets[1].amplitude == 2
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps([{"at": [1, 2], "width": 0.5}]))
    assert read_packet_file(bare)[1] is None


@pytest.mark.parametrize("text, words", [
    ("{", "not JSON (line 1"),
    ("[]", "no packets"),
    ('{"packets": [], "x": 1}', "unknown key 'x'"),
    ('{"reference": [1, 2]}', "no \"packets\""),
    ('{"packets": [{"at": [1, 2], "width": 1}], "reference": [1]}', "reference must be"),
    ('{"packets": [{"at": [1, 2], "width": 1}], "reference": [1, 2, 3]}', "reference has 3"),
    ('{"packets": [3]}', "packet 1: a packet is an object"),
    ('{"packets": [{"at": [1, 2], "width": 1, "phase": NaN}]}', "phase must be a finite number"),
    ('{"packets": [{"at": [1, 2], "width": 1, "amplitude": 0}]}', "total amplitude is zero"),
    ('{"packets": [{"at": [1, 2], "width": true}]}', "width must be a number"),
    ('"text"', "JSON list of packet objects"),
])
def test_bad_packet_file_is_one_line(tmp_path, text, words):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(SuperpositionError) as exc:
        read_packet_file(path)
    msg = _one_line(exc)
    assert msg.startswith(f"packet list {path}: ") and words in msg
    with pytest.raises(SuperpositionError, match="no such file"):
        read_packet_file(tmp_path / "missing.json")


def test_clearance():
    packets = [PacketSpec((0, 0), 1.0), PacketSpec((0, 0), 0.5)]
    check_packet_clearance(packets, {"the cap": [6.0, 3.0], "the seam": [7.0, 100.0]})
    with pytest.raises(SuperpositionError) as exc:
        check_packet_clearance(packets, {"the cap": [6.0, 2.9]})
    text = _one_line(exc)
    assert "packet 2 starts 5.8 widths from the cap" in text and "at least 6 widths" in text
    with pytest.raises(SuperpositionError, match="packet 1 is inside or on the seam"):
        check_packet_clearance(packets, {"the seam": [-1.0, 9.0]})
    with pytest.raises(SuperpositionError, match="must be a finite number"):
        check_packet_clearance(packets, {"the seam": [math.nan, 9.0]})
    with pytest.raises(SuperpositionError, match="1 distances to the seam for 2 packets"):
        check_packet_clearance(packets, {"the seam": [9.0]})


# ------------------------------------------------------------------------ anchoring geodesics
def test_geodesic_on_the_polar_plane_is_the_straight_line(plane):
    """Velocity at b = (x_b − x_a) in b's polar frame; e_r(a) transported to b sits at
    φ_a − φ_b from e_r(b). Shooting tolerance 1e-9 and DOP853 at 1e-10: 1e-7 is 100× both."""
    a, b = (3.0, 2.0), (4.0, 3.1)
    g = geodesic_between(plane, a, b)
    xa = a[0] * np.array([math.cos(a[1]), math.sin(a[1])])
    xb = b[0] * np.array([math.cos(b[1]), math.sin(b[1])])
    er, ep = np.array([math.cos(b[1]), math.sin(b[1])]), np.array([-math.sin(b[1]),
                                                                   math.cos(b[1])])
    assert np.allclose(g["velocity"][-1], [(xb - xa) @ er, (xb - xa) @ ep], atol=1e-7)
    assert g["angle"][-1] == pytest.approx(a[1] - b[1], abs=1e-7)
    assert g["length"] == pytest.approx(np.linalg.norm(xb - xa), abs=1e-7)


def test_geodesic_on_the_sphere_is_the_great_circle():
    """Length = the great-circle angle; the transported e_1 keeps its angle to the tangent,
    so θ(b) = ψ_b − ψ_a (ψ the tangent's angle from e_1, from the R³ great circle)."""
    S = sphere(1.0)
    a, b = (1.0, 0.5), (2.0, 2.0)
    g = geodesic_between(S, a, b)
    X = [S.embed(np.array(u[0]), np.array(u[1])) for u in (a, b)]
    c = float(X[0] @ X[1])
    assert g["length"] == pytest.approx(math.acos(c), abs=1e-7)
    ta, tb = X[1] - c * X[0], -(X[0] - c * X[1])
    ang = []
    for u, tv in zip((a, b), (ta, tb), strict=True):
        E = S.frame_vectors_at(np.array(u[0]), np.array(u[1]))
        ang.append(math.atan2(tv @ E[:, 1], tv @ E[:, 0]))
    want = (ang[1] - ang[0] + math.pi) % (2 * math.pi) - math.pi
    assert g["angle"][-1] == pytest.approx(want, abs=1e-7)


def test_anchor_phase_is_the_plane_wave_phase(plane):
    """χ = k ĥ·(x_c − x_ref) + s(φ_ref − φ_c) on the plane (frames e_r turn by φ)."""
    ref = (6.0, 1.2)
    p = PacketSpec((5.0, 1.5), 0.5, heading=0.7, wavenumber=3.0)
    chi = anchor_phases(plane, 1.5, [p], ref)[0]
    xr = ref[0] * np.array([math.cos(ref[1]), math.sin(ref[1])])
    xc = p.at[0] * np.array([math.cos(p.at[1]), math.sin(p.at[1])])
    kdir = np.array([math.cos(p.at[1] + p.heading), math.sin(p.at[1] + p.heading)])
    want = p.wavenumber * kdir @ (xc - xr) + 1.5 * (ref[1] - p.at[1])
    assert chi == pytest.approx(want, abs=1e-6)
    assert anchor_phases(plane, 1.5, [p], None)[0] == 0.0


# ------------------------------------------------------------------------ the states
def test_single_packet_is_the_packet_times_its_phase():
    S = sphere(1.0)
    b = grid_bundle(S, 32)
    p = PacketSpec((1.2, 0.4), 0.25, heading=0.3, wavenumber=6.0, phase=0.9, amplitude=3.0)
    psi = superposed_packets(b, S, 1, [p])
    ref = gaussian_packet(b, S, 1, p.at, p.heading, p.wavenumber, p.width)
    assert np.allclose(psi, np.exp(0.9j) * ref, atol=1e-13)
    assert float(np.sum(b.mass * np.abs(psi) ** 2)) == pytest.approx(1.0, abs=1e-13)
    T, P = np.meshgrid(np.linspace(0.8, 1.6, 7), np.linspace(0.1, 0.7, 5), indexing="ij")
    f = superposition_state(S, 1, [p])(T, P)
    E = S.frame_vectors_at(T, P)
    n = np.cross(E[..., 0], E[..., 1]).reshape(-1, 3)
    g = packet_at_points(S, 1, p.at, p.heading, p.wavenumber, p.width,
                         S.embed(T, P).reshape(-1, 3), E[..., 0].reshape(-1, 3), n)
    want = 3.0 * np.exp(0.9j) * g.reshape(T.shape) / (math.sqrt(2 * math.pi) * p.width)
    assert np.allclose(f, want, atol=1e-13)


def test_cancelling_packets_refused():
    S = sphere(1.0)
    b = grid_bundle(S, 24)
    p = PacketSpec((1.2, 0.4), 0.3, wavenumber=2.0)
    q = PacketSpec((1.2, 0.4), 0.3, wavenumber=2.0, phase=math.pi)
    with pytest.raises(SuperpositionError, match="the packets cancel"):
        superposed_packets(b, S, 0, [p, q])


def test_records_are_json_and_npz_ready(tmp_path):
    sup = PacketSuperposition((PacketSpec((1, 2), 0.5, phase=1.0),
                               PacketSpec((1, 3), 0.5, amplitude=2.0)), reference=(1, 2.5))
    d = json.loads(json.dumps(sup.to_dict(anchors=np.array([0.5, -0.5]))))
    assert d["anchor_phases"] == [0.5, -0.5] and "anchor_phases" not in sup.to_dict()
    assert d["reference"] == [1.0, 2.5] and d["packets"][1]["amplitude"] == 2.0
    assert set(d["packets"][0]) == {"at", "heading", "wavenumber", "width", "amplitude",
                                    "phase"}
    arr = sup.arrays(anchors=np.zeros(2))
    np.savez(tmp_path / "a.npz", **arr)
    back = np.load(tmp_path / "a.npz")
    assert back["packet_at"].shape == (2, 2) and back["packet_phase"][0] == 1.0
    assert back["packet_anchor_phase"].shape == (2,)
    with pytest.raises(SuperpositionError, match="reference point must be"):
        PacketSuperposition((PacketSpec((1, 2), 0.5),), reference=(1, math.inf))


def test_superposition_from_options(tmp_path):
    sup = superposition_from_options(["at=1,2 phase=pi", ["at=1,3", "amplitude=2"]],
                                     defaults={"width": 0.5, "wavenumber": 4},
                                     reference=(1, 2.5))
    assert [p.at for p in sup.packets] == [(1.0, 2.0), (1.0, 3.0)]
    assert sup.packets[1].wavenumber == 4.0 and sup.reference == (1.0, 2.5)
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"reference": [1, 2], "packets": [{"at": [1, 2], "width": 1}]}))
    assert superposition_from_options(packet_file=path).reference == (1.0, 2.0)
    for kwargs, words in (({"packet": ["at=1,2 width=1"], "packet_file": path}, "not both"),
                          ({}, "no packets"),
                          ({"packet_file": path, "reference": (1, 2)}, "gives a reference")):
        with pytest.raises(SuperpositionError, match=words) as exc:
            superposition_from_options(**kwargs)
        # the command line names its flags: --packet, --packet-file, --reference
        assert "--packet" in exc.value.message_for_flags()


def test_wall_and_dirichlet_distances(plane):
    """The plane disk r < 12 with a Dirichlet rim: distance 12 − r from a centre at r; the
    grid's ghost nodes sit on the rim at the φ cell centres, so their chord distance exceeds
    12 − r by at most the half cell (12·π/n₂)²/(2(12 − r))."""
    packets = [PacketSpec((6.0, 1.0), 0.5), PacketSpec((9.0, 4.0), 0.5)]
    d = wall_distances(plane, packets)             # undeclared: the end where ρ > 0 is a wall
    assert list(d) == ["the wall at t = 12"]
    plane.revolution_ends = ("pole", "pole")
    try:
        assert wall_distances(plane, packets) == {}
    finally:
        del plane.revolution_ends
    assert np.allclose(d["the wall at t = 12"], [6.0, 3.0], atol=1e-12)
    with pytest.raises(SuperpositionError, match="packet 2 starts 6 widths"):
        check_packet_clearance(packets, d, min_widths=6.5)
    b = grid_bundle(plane, 32)
    dd = dirichlet_distances(b, packets, plane)["the boundary"]
    n2 = b.info["shape"][1]
    for got, want in zip(dd, (6.0, 3.0), strict=True):
        assert want <= got <= want + (12 * math.pi / n2) ** 2 / (2 * want) + 1e-12
    assert dirichlet_distances(grid_bundle(sphere(1.0), 8), packets[:1], sphere(1.0)) == {}


def test_wall_distances_on_the_capped_cone():
    """Capped cone (when the catalogue has it): t is arclength, so the distance to the outer
    wall is r_outer − r, and the annulus's inner wall is r − r_inner away."""
    from curvedspin.classical.surfaces import SURFACES

    if "capped_cone" not in SURFACES:
        pytest.skip("the catalogue has no capped_cone")
    m = make_surface("capped_cone", {"r_outer": 12, "r_inner": 2})
    (t0, t1), _ = m.domain
    p = [PacketSpec((t0 + 4.0, 1.0), 1.0)]            # r = 6
    d = wall_distances(m, p)
    assert sorted(v[0] for v in d.values()) == pytest.approx([4.0, 6.0], abs=1e-10)


def test_half_integer_anchoring_across_the_seam_refused():
    """A reference whose geodesic to a packet crosses the chart's seam: fine for integer s,
    refused for half-integer s (the bundle's components may change sign there)."""
    flat = make_surface("graph", {"h": "0"})
    p = [PacketSpec((6.1, 3.0), 0.3, wavenumber=2.0)]           # nearest image at x = −0.18
    assert np.isfinite(anchor_phases(flat, 1, p, (0.2, 3.0))).all()
    with pytest.raises(SuperpositionError, match="packet 1: the geodesic .* crosses the "
                                                 "chart's seam") as exc:
        anchor_phases(flat, 0.5, p, (0.2, 3.0))
    _one_line(exc)
    assert np.isfinite(anchor_phases(flat, 0.5, p, (5.0, 3.0))).all()


def test_geodesic_past_a_pole_refused():
    """Across the sphere's pole the chart frame is undefined: one line, not a wrong phase."""
    with pytest.raises(SuperpositionError) as exc:
        geodesic_between(sphere(1.0), (0.3, 0.0), (0.3, math.pi))
    _one_line(exc)

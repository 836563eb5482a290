"""Coherent superpositions of Gaussian packets, with relative phases that mean what they say.

    ψ = N Σ_k A_k e^{i(φ_k + χ_k)} ψ̂_k,        Σ_i M_i |ψ_i|² = 1,

ψ̂_k the unit-norm packet of :func:`~.packets.gaussian_packet` (or :func:`~.packets.packet_at_points`
for a callable state), A_k ≥ 0 the amplitude and φ_k the phase given by the user, and χ_k the
*anchoring phase* of packet k, which fixes what "relative phase" means:

* ``reference=None`` (centre anchoring): χ_k = 0. φ_k is the phase of ψ_k at its own centre, in
  the packet's centre frame (the chart frame e_1 there; :func:`~.packets.mesh_centre`'s frame on a
  mesh file) and the bundle's gauge there — each ψ̂_k is real and positive at its centre.
* ``reference=(u¹, u²)`` (plane-wave anchoring, the physicist's convention): each packet is
  written as a piece of the plane wave e^{i k·(x − x_ref)} whose phase vanishes at the common
  reference point x_ref, its spin components measured in the frame obtained by parallel
  transport of the reference's chart frame along the geodesic x_ref → centre:

      χ_k = k_k ĥ_k · v_k + s θ_k,

  v_k the geodesic's velocity at the centre (frame components; λ ∈ [0, 1], so |v_k| is the
  distance: on a flat region v_k = x_k − x_ref, and k ĥ·v is the plane wave's phase at the
  centre) and θ_k the angle, from the centre's e_1, of the reference's e_1 transported there
  (a packet whose centre frame is turned by θ carries e^{isθ}, :mod:`~.packets`). On a flat
  region the relative phase of two packets is then that of two plane waves in the unfolded
  plane, whatever the charts' frames; a loop reference → packet a → (the packets' paths) →
  packet b → reference that encloses curvature adds its holonomy s∬K dA — the
  curvature Aharonov–Bohm shift. The geodesic is shot in the chart
  (:func:`~.packet_geodesics.geodesic_between`, Newton on the initial velocity), to the image
  of the centre nearest the reference on a periodic chart; the parallel transport integrates
  dθ/dλ = ω_12(u̇) (from ∇e_b = e_a ω^a_b) with the geodesic. On a mesh file (no chart) the
  anchoring uses the packets' own flat approximations about the centre
  (:func:`~.packets.normal_coordinates`, the minimal rotation of the normals): exact on a
  plane, O(κ²d²) relative otherwise.

Half-integer s: e^{isθ} follows θ continuously along the geodesic, while a bundle's
half-integer components may change sign at the chart's seam (its spin structure): a geodesic
that crosses a periodic coordinate's seam is refused for half-integer s (move the reference
point). Geodesics that leave the chart through a pole or an edge are refused for every s.
A magnetic field's (q/ħ)∫A along the geodesic is not part of χ_k: with fields each packet's
phase is in the bundle's gauge at its centre.

Per-packet parameters (at, heading, wavenumber, width, amplitude, phase) are
:class:`PacketSpec`; :class:`PacketSuperposition` holds them with the reference, builds the state
on a bundle (:meth:`~PacketSuperposition.on_bundle`) or as a callable on chart points for
:class:`~.axisym_exact.AxisymExact` (:meth:`~PacketSuperposition.state`), and gives the JSON
(``to_dict``) and npz (``arrays``) records. The command-line forms (``--packet KEY=VALUE ...``
and a JSON packet list file) are parsed and validated by :mod:`.packet_specs`;
:func:`superposition_from_options` turns either into a :class:`PacketSuperposition`.
:func:`wall_distances` (the walls a surface of revolution declares) and
:func:`dirichlet_distances` (a bundle's Dirichlet nodes) give the distances that
:func:`~.packet_specs.check_packet_clearance` checks against six widths.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from curvedspin.classical.geometry import Manifold

from .packet_geodesics import (  # noqa: F401 — geodesic_path re-exported
    crosses_seam,
    geodesic_between,
    geodesic_path,
)
from .packet_specs import (
    PacketSpec,
    SuperpositionError,
    check_packets,
    parse_packet_option,
    read_packet_file,
)
from .packets import chart_centre, check_centre, mesh_centre, normal_coordinates

__all__ = ["PacketSpec", "PacketSuperposition", "SuperpositionError", "geodesic_path",
           "geodesic_between", "anchor_phases", "superposed_packets", "superposition_state",
           "superposition_from_options", "wall_distances", "dirichlet_distances"]


# ------------------------------------------------------------------------ anchoring
def _mesh_anchor(bundle, spec: PacketSpec, ref_centre, spin: float) -> float:
    """χ on a mesh file, from the flat approximations about the packet's centre."""
    c = mesh_centre(bundle, spec.at)
    v = -normal_coordinates(c, ref_centre.xyz[None, :])[0]        # x_c − x_ref, c's frame
    # the reference frame's first axis turned minimally from n_ref to n_c, read in c's frame
    e1, n0, n1 = ref_centre.frame[:, 0], ref_centre.normal, c.normal
    w = np.cross(n0, n1)
    w1 = e1 + np.cross(w, e1) + np.cross(w, np.cross(w, e1)) / (1.0 + n0 @ n1)
    theta = math.atan2(float(w1 @ c.frame[:, 1]), float(w1 @ c.frame[:, 0]))
    return spec.wavenumber * float(v @ spec.direction) + spin * theta


def anchor_phases(manifold: Manifold | None, spin: Fraction | float,
                  packets: Sequence[PacketSpec], reference: Sequence[float] | None,
                  bundle=None) -> np.ndarray:
    """The anchoring phases χ_k (module docstring) of ``packets``.

    Parameters
    ----------
    manifold : Manifold or None
        The surface (None: a mesh file, then ``bundle`` is needed and points are in R³).
    spin : Fraction or float
        The spin weight s.
    packets : sequence of PacketSpec
        The packets.
    reference : sequence of float or None
        The common reference point (a chart point; x y z on a mesh file); None: centre
        anchoring, all χ_k = 0.
    bundle : DiscreteBundle, optional
        The mesh bundle (mesh files only).

    Returns
    -------
    numpy.ndarray
        χ_k, shape (len(packets),).
    """
    s = float(spin)
    if reference is None:
        return np.zeros(len(packets))
    if manifold is None:
        if bundle is None:
            raise SuperpositionError("anchoring on a mesh file needs its bundle")
        ref = mesh_centre(bundle, tuple(reference))
        return np.array([_mesh_anchor(bundle, p, ref, s) for p in packets])
    half = Fraction(spin).limit_denominator(2).denominator == 2
    out = []
    for k, p in enumerate(packets):
        g = geodesic_between(manifold, reference, p.at)
        if half and crosses_seam(manifold, g["coords"]):
            # the bundle's half-integer transports may change sign at the seam (its spin
            # structure): the continuous e^{isθ} along the geodesic would then be off by −1
            raise SuperpositionError(
                f"packet {k + 1}: the geodesic from the reference point crosses the chart's "
                "seam, where half-integer spin components may change sign; choose a "
                "reference point on the packets' side of the seam", params=("reference",))
        out.append(p.wavenumber * float(g["velocity"][-1] @ p.direction) + s * g["angle"][-1])
    return np.array(out)


# ------------------------------------------------------------------------ the states
@dataclass(frozen=True)
class PacketSuperposition:
    """Packets and their common reference point: the recipe of a coherent superposition.

    Parameters
    ----------
    packets : tuple of PacketSpec
        At least one packet, total amplitude > 0.
    reference : tuple of float or None
        The anchoring reference point (module docstring); None: centre anchoring.
    """

    packets: tuple[PacketSpec, ...]
    reference: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "packets", check_packets(self.packets))
        if self.reference is not None:
            ref = tuple(float(x) for x in self.reference)
            if len(ref) not in (2, 3) or not all(math.isfinite(x) for x in ref):
                raise SuperpositionError("the reference point must be 2 (chart) or 3 (mesh "
                                         f"file: x y z) finite numbers, got {self.reference}",
                                         params=("reference",))
            object.__setattr__(self, "reference", ref)

    def anchors(self, manifold: Manifold | None, spin: Fraction | float, bundle=None
                ) -> np.ndarray:
        """χ_k for these packets (:func:`anchor_phases`)."""
        return anchor_phases(manifold, spin, self.packets, self.reference, bundle)

    def coefficients(self, manifold: Manifold | None, spin: Fraction | float, bundle=None,
                     anchors: np.ndarray | None = None) -> np.ndarray:
        """A_k e^{i(φ_k + χ_k)}, the weights of the unit-norm packets (``anchors``: the χ_k
        of :meth:`anchors`, if already computed — they shoot a geodesic per packet)."""
        chi = self.anchors(manifold, spin, bundle) if anchors is None else anchors
        return np.array([p.amplitude * np.exp(1j * (p.phase + c))
                         for p, c in zip(self.packets, chi, strict=True)])

    def on_bundle(self, bundle, manifold: Manifold | None, spin: Fraction | float, **kwargs
                  ) -> np.ndarray:
        """ψ on the bundle's unknowns, M-normalised (:func:`superposed_packets`)."""
        return superposed_packets(bundle, manifold, spin, self, **kwargs)

    def state(self, manifold: Manifold, spin: Fraction | float,
              anchors: np.ndarray | None = None) -> Callable:
        """ψ(T, P) as a callable on chart points (:func:`superposition_state`)."""
        return superposition_state(manifold, spin, self, anchors=anchors)

    def to_dict(self, anchors: np.ndarray | None = None) -> dict:
        """JSON record: ``packets`` (a list of per-packet dicts), ``reference`` and, if given,
        ``anchor_phases`` χ_k (what the anchoring added to each φ_k)."""
        out = {"packets": [p.to_dict() for p in self.packets],
               "reference": None if self.reference is None else list(self.reference)}
        if anchors is not None:
            out["anchor_phases"] = [float(a) for a in anchors]
        return out

    def arrays(self, anchors: np.ndarray | None = None) -> dict:
        """npz record: ``packet_at`` (n, 2|3), ``packet_heading``, ``packet_wavenumber``,
        ``packet_width``, ``packet_amplitude``, ``packet_phase`` (n,), ``packet_reference``
        (empty for centre anchoring) and, if given, ``packet_anchor_phase`` χ_k."""
        P = self.packets
        out = {"packet_at": np.array([p.at for p in P], float),
               "packet_heading": np.array([p.heading for p in P]),
               "packet_wavenumber": np.array([p.wavenumber for p in P]),
               "packet_width": np.array([p.width for p in P]),
               "packet_amplitude": np.array([p.amplitude for p in P]),
               "packet_phase": np.array([p.phase for p in P]),
               "packet_reference": np.array(self.reference or (), float)}
        if anchors is not None:
            out["packet_anchor_phase"] = np.asarray(anchors, float)
        return out


def superposed_packets(bundle, manifold: Manifold | None, spin: Fraction | float,
                       superposition: PacketSuperposition | Sequence[PacketSpec], *,
                       reference: Sequence[float] | None = None,
                       anchors: np.ndarray | None = None, **packet_kwargs
                       ) -> np.ndarray:
    """ψ = N Σ_k A_k e^{i(φ_k + χ_k)} ψ̂_k on the bundle's unknowns, Σ M|ψ|² = 1.

    Parameters
    ----------
    bundle : DiscreteBundle
        The discretisation (grid or mesh).
    manifold : Manifold or None
        Its surface (None: a mesh file; centres and reference are then x y z points).
    spin : Fraction or float
        The spin weight s.
    superposition : PacketSuperposition or sequence of PacketSpec
        The packets (a bare sequence takes ``reference``).
    reference : sequence of float, optional
        The anchoring reference point, if ``superposition`` is a bare sequence.
    anchors : numpy.ndarray, optional
        The anchoring phases χ_k, if already computed (:meth:`PacketSuperposition.anchors`).
    **packet_kwargs
        Passed to :func:`~.packets.gaussian_packet` for every packet (``frame_angles``,
        ``check_resolution``, ``fields``, ``hbar``).

    Returns
    -------
    numpy.ndarray
        ψ on the unknowns (Dirichlet nodes removed), complex.

    Raises
    ------
    SuperpositionError
        If the packets cancel (total norm zero) or a packet cannot be built.
    """
    from .packets import gaussian_packet

    sup = superposition if isinstance(superposition, PacketSuperposition) else \
        PacketSuperposition(tuple(superposition), reference)
    coef = sup.coefficients(manifold, spin, bundle, anchors)
    psi = None
    for p, c in zip(sup.packets, coef, strict=True):
        if c == 0:
            continue
        one = c * gaussian_packet(bundle, manifold, spin, p.at, p.heading, p.wavenumber,
                                  p.width, **packet_kwargs)
        psi = one if psi is None else psi + one
    mass = bundle.mass if bundle.dirichlet is None else bundle.mass[~bundle.dirichlet]
    norm2 = float(np.sum(mass * np.abs(psi) ** 2))
    if not norm2 > 1e-24:
        raise SuperpositionError("the packets cancel: the superposition has zero norm "
                                 "(change a phase or an amplitude)")
    return psi / math.sqrt(norm2)


def superposition_state(manifold: Manifold, spin: Fraction | float,
                        superposition: PacketSuperposition | Sequence[PacketSpec],
                        reference: Sequence[float] | None = None,
                        anchors: np.ndarray | None = None) -> Callable:
    """ψ(T, P) = Σ_k A_k e^{i(φ_k + χ_k)} ψ̂_k on chart points, components in the chart
    frame: the ``state`` of :class:`~.axisym_exact.AxisymExact`.

    Each ψ̂_k is :func:`~.packets.packet_at_points` divided by √(2π)Δ_k, its norm on a flat
    surface (to O(KΔ²) elsewhere); the sum is not renormalised (AxisymExact normalises its
    projection). For half-integer s put AxisymExact's ``phi_center`` where the packets are
    (the reference point's φ): the window's seam then lies where ψ vanishes.

    Parameters
    ----------
    manifold : Manifold
        The surface (a chart with an embedding).
    spin : Fraction or float
        The spin weight s.
    superposition : PacketSuperposition or sequence of PacketSpec
        The packets (a bare sequence takes ``reference``).
    reference : sequence of float, optional
        The anchoring reference point, if ``superposition`` is a bare sequence.
    anchors : numpy.ndarray, optional
        The anchoring phases χ_k, if already computed.

    Returns
    -------
    callable
        ``state(T, P)`` for arrays of chart coordinates of any (common) shape.
    """
    from .packets import packet_at_points
    from .spin import parse_spin

    if not isinstance(manifold, Manifold):
        raise SuperpositionError("a superposition's state needs the surface's Manifold (its "
                                 "chart and embedding), not a numeric profile")
    s = parse_spin(spin)
    sup = superposition if isinstance(superposition, PacketSuperposition) else \
        PacketSuperposition(tuple(superposition), reference)
    coef = sup.coefficients(manifold, s, anchors=anchors)
    centres = [chart_centre(manifold, p.at) for p in sup.packets]
    scale = [c / (math.sqrt(2 * math.pi) * p.width) for p, c in zip(sup.packets, coef,
                                                                       strict=True)]

    def state(T: np.ndarray, P: np.ndarray) -> np.ndarray:
        T, P = np.broadcast_arrays(np.asarray(T, float), np.asarray(P, float))
        E = manifold.frame_vectors_at(T, P)
        nrm = np.cross(E[..., 0], E[..., 1])
        xyz = manifold.embed(T, P).reshape(-1, 3)
        first = E[..., 0].reshape(-1, 3)
        nrm = (nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)).reshape(-1, 3)
        out = np.zeros(xyz.shape[0], complex)
        for p, cen, a in zip(sup.packets, centres, scale, strict=True):
            if a != 0:
                out += a * packet_at_points(cen, s, None, p.heading, p.wavenumber, p.width,
                                            xyz, first, nrm)
        return out.reshape(T.shape)

    return state


# ------------------------------------------------------------------------ inputs and walls
def superposition_from_options(packet: Sequence[str | Sequence[str]] | None = None,
                               packet_file=None, *, defaults: dict | None = None,
                               reference: Sequence[float] | None = None
                               ) -> PacketSuperposition:
    """The superposition a command line asks for: repeated ``packet`` options (each KEY=VALUE
    tokens, :func:`~.packet_specs.parse_packet_option`) or one ``packet_file`` (JSON,
    :func:`~.packet_specs.read_packet_file`), not both.

    Parameters
    ----------
    packet : sequence of str or of sequence of str, optional
        One entry per packet option.
    packet_file : str or Path, optional
        A packet list file.
    defaults : dict, optional
        Values for the keys a packet leaves out (heading, wavenumber, width).
    reference : sequence of float, optional
        The anchoring reference point (the file may give its own; not both).

    Returns
    -------
    PacketSuperposition

    Raises
    ------
    SuperpositionError
        One line: both or neither source, a bad entry, two references.
    """
    names = ("packet", "packet_file", "reference")
    if packet and packet_file is not None:
        raise SuperpositionError("give packet options or a packet_file, not both",
                                 params=names)
    if packet_file is not None:
        packets, ref = read_packet_file(packet_file, defaults)
        if ref is not None and reference is not None:
            raise SuperpositionError("the packet_file gives a reference point: do not give "
                                     "reference as well", params=names)
        return PacketSuperposition(packets, ref if ref is not None else reference)
    if not packet:
        raise SuperpositionError("no packets: give packet options or a packet_file",
                                 params=names)
    return PacketSuperposition(tuple(parse_packet_option(o, i, defaults)
                                     for i, o in enumerate(packet)), reference)


def wall_distances(manifold: Manifold, packets: Sequence[PacketSpec]) -> dict:
    """The geodesic distance from each packet's centre to each wall of a surface of
    revolution: the meridian arclength ∫√g_tt dt to the wall's parallel (the shortest path to
    a parallel runs along a meridian).

    Parameters
    ----------
    manifold : Manifold
        A surface of revolution (chart (t, φ)); its walls are the ends it declares
        ``"dirichlet"`` or ``"neumann"`` in ``revolution_ends`` (poles and periodic t have
        none); without that attribute every end where ρ > 0 counts as a wall.
    packets : sequence of PacketSpec
        The packets (chart centres).

    Returns
    -------
    dict
        ``{"the wall at t = …": [distance per packet], …}``, ready for
        :func:`~.packet_specs.check_packet_clearance`.
    """
    if manifold.periodic[0]:
        return {}
    (t0, t1), _ = manifold.domain
    ends = getattr(manifold, "revolution_ends", None)
    if not ends:
        # undeclared: an end where the parallel has length is an edge (the grid holds ψ = 0
        # there), one where it shrinks to a point a pole
        rho = np.sqrt(np.asarray(manifold.metric_at(np.array([t0, t1]), np.zeros(2)),
                                 float)[:, 1, 1])
        ends = tuple("dirichlet" if r > 1e-12 * max(1.0, float(np.max(rho))) else "pole"
                     for r in rho)
    breaks = sorted(float(b) for b in getattr(manifold, "revolution_breaks", ()))
    x, w = np.polynomial.legendre.leggauss(64)

    def arclength(a: float, b: float) -> float:
        lo, hi = min(a, b), max(a, b)
        edges = [lo, *[c for c in breaks if lo < c < hi], hi]
        total = 0.0
        for p, q in zip(edges[:-1], edges[1:], strict=True):
            t = p + 0.5 * (q - p) * (x + 1)     # Gauss on each smooth piece: spectral
            g = np.asarray(manifold.metric_at(t, np.zeros_like(t)), float)[:, 0, 0]
            total += 0.5 * (q - p) * float(w @ np.sqrt(g))
        return total

    out = {}
    for end, kind in zip((t0, t1), ends, strict=True):
        if kind in ("dirichlet", "neumann"):
            out[f"the wall at t = {end:.6g}"] = [
                arclength(check_centre(manifold, p.at)[0], end) for p in packets]
    return out


def dirichlet_distances(bundle, packets: Sequence[PacketSpec], manifold: Manifold | None = None
                        ) -> dict:
    """The chord distance (a lower bound of the geodesic one, so the check errs on the safe
    side) from each packet's centre to the nearest Dirichlet node of a bundle.

    Parameters
    ----------
    bundle : DiscreteBundle
        Its ``dirichlet`` nodes (ghost nodes on the walls) are the boundary.
    packets : sequence of PacketSpec
        The packets.
    manifold : Manifold, optional
        The surface (None: a mesh file, centres in R³).

    Returns
    -------
    dict
        ``{"the boundary": [distance per packet]}``, or {} without Dirichlet nodes.
    """
    if bundle.dirichlet is None or not np.any(bundle.dirichlet):
        return {}
    wall = bundle.xyz[bundle.dirichlet]
    out = []
    for p in packets:
        c = mesh_centre(bundle, p.at) if manifold is None else chart_centre(manifold, p.at)
        out.append(float(np.min(np.linalg.norm(wall - c.xyz, axis=1))))
    return {"the boundary": out}

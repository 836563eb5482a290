"""Initial states: gauge-covariant Gaussian wave packets, eigenstates and their superpositions.

A packet for spin weight s centred at the chart point ``at`` = (u¹, u²), with kinetic momentum
ħk along the heading A (the angle from e_1 toward e_2 of the coordinate frame at the centre,
as in the classical command) and width Δ (geodesic distance):

    ψ(x) ∝ exp(−|ξ|²/(4Δ²)) · exp(i k ξ·ĥ) · e^{isβ(x)},       |ψ|² ∝ exp(−d²/(2Δ²)),

in the radial gauge: ξ(x) are geodesic normal coordinates about the centre (so |ξ| = d, the
geodesic distance), and β(x) is the angle, in the node's own frame, of the centre frame's first
axis parallel transported to x. Components in any other frame follow from ψ → e^{−isα}ψ, so
the packet is gauge covariant: a discretisation's node frames (coordinate frames on the grid,
intrinsic vertex frames on a mesh, see :func:`node_frames`) enter only through β.

Approximations (all far below the discretisation errors for Δ ≤ 0.1 × the radius of curvature):

* normal coordinates from the tangent-plane projection p = P(x − x_c), corrected to third
  order with the shape operator S at the centre: ξ = p + (1/6)(pᵀSp) Sp (the geodesic's
  tangent part is ξ − (1/6) II(ξ,ξ) Sξ + O(ξ⁴)); exact to O(κ³d⁴);
* transport of the centre frame along the radial geodesic by the minimal rotation of R³ that
  takes the centre's normal to the node's (exact along great circles of a sphere, O(d³)
  otherwise);
* ψ is set to 0 beyond the chord 12Δ (|ψ| < e^{−36} there) and tapered smoothly to 0 where
  the normal turns by 60°–90° from the centre's (the far side of the surface, where the
  tangent-plane projection folds over): no effect above 1e-8 for Δ ≤ R/8.

Measured kinetic momentum (:func:`curvedspin.quantum.observables.kinetic_momentum`, the R³ vector
m d⟨x⟩/dt): on a sphere of radius R the continuum value is ħk(1 − Δ²/(3R²)) along ĥ (the R³
sum of tangent vectors that tilt away from the centre's tangent plane), i.e. 0.33 % low at
Δ = 0.1 R, growing like Δ²/R² beyond; the discretisation adds O((kh)²).

:func:`superposition` here combines eigenvectors; coherent superpositions of *packets*, with
relative phases anchored in a common frame, are :mod:`curvedspin.quantum.superposition`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from .bundle import DiscreteBundle
from .packet_resolution import (  # noqa: F401 — part of this module's API
    KH_TARGET,
    MIN_POINTS_PER_WAVELENGTH,
    WARN_POINTS_PER_WAVELENGTH,
    PacketError,
    PacketSpacing,
    ResolutionWarning,
    UnderResolvedWarning,
    check_packet_resolution,
    packet_spacing,
    resolution_advice,
)

if TYPE_CHECKING:   # annotations only: a mesh file's packet needs no sympy
    from curvedspin.classical.geometry import Manifold

__all__ = ["PacketError", "ResolutionWarning", "UnderResolvedWarning", "Centre",
           "chart_centre", "mesh_centre", "node_frames", "normal_coordinates",
           "shape_operator", "check_centre",
           "packet_at_points", "gaussian_packet", "check_packet_resolution",
           "PacketSpacing", "packet_spacing", "resolution_advice",
           "eigenstate", "superposition", "CUTOFF_WIDTHS", "MIN_POINTS_PER_WAVELENGTH",
           "WARN_POINTS_PER_WAVELENGTH", "KH_TARGET"]

CUTOFF_WIDTHS = 12.0
def node_frames(bundle: DiscreteBundle, manifold: Manifold | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """(first axis, unit normal) in R³ of every node's frame, shapes (N, 3).

    Grid: the coordinate frame e_1 at the node's chart point. Mesh: the intrinsic vertex frame
    (:func:`curvedspin.quantum.discretisations.mesh.vertex_frames`).
    """
    method = bundle.info.get("method")
    if method == "mesh":
        from .discretisations.mesh import TriangleMesh, vertex_frames

        return vertex_frames(TriangleMesh(bundle.xyz, bundle.info["faces"],
                                          bundle.info.get("corner_offsets")))
    if method == "grid":
        if manifold is None:
            raise PacketError("the grid's node frames need the manifold")
        u = bundle.info["coords"]
        E = manifold.frame_vectors_at(u[:, 0], u[:, 1])
        n = np.cross(E[:, :, 0], E[:, :, 1])
        return E[:, :, 0], n / np.linalg.norm(n, axis=1, keepdims=True)
    raise PacketError(f"unknown node frames for a bundle of method {method!r}")


def check_centre(manifold: Manifold, at: tuple[float, float]) -> tuple[float, float]:
    """The centre in the chart (periodic coordinates wrapped); refuses points off the chart
    and the chart's poles (the frame e_1 is undefined there)."""
    if manifold.dim != 2 or manifold.embedding is None or manifold.domain is None:
        raise PacketError("packets need an embedded surface with a coordinate domain")
    u = [float(x) for x in at]
    if len(u) != 2 or not all(math.isfinite(x) for x in u):
        raise PacketError(f"the packet centre must be two finite numbers, got {at}")
    for i, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic, strict=True)):
        if per:
            u[i] = lo + (u[i] - lo) % (hi - lo)
        elif not lo <= u[i] <= hi:
            raise PacketError(f"the packet centre u{i + 1} = {u[i]:g} is off the surface "
                              f"(the chart has {lo:g} ≤ u{i + 1} ≤ {hi:g})")
    g = manifold.metric_at(np.array(u[0]), np.array(u[1]))
    if not np.linalg.det(g) > 1e-14 * max(1.0, float(np.trace(g))) ** 2:
        raise PacketError(f"the packet centre ({u[0]:g}, {u[1]:g}) is a pole of the chart: "
                          "the heading is undefined there; move it off the pole")
    return u[0], u[1]


def shape_operator(manifold: Manifold, at: tuple[float, float], eps: float = 1e-5
                   ) -> np.ndarray:
    """S_ab = II(e_a, e_b) at the chart point, in the orthonormal frame (2×2, symmetric), by
    central differences of the normal; the sign makes II(v, v) the normal (n = e_1 × e_2)
    component of the acceleration of a geodesic with velocity v."""
    u = np.array(at, float)

    def normal(v: np.ndarray) -> np.ndarray:
        E = manifold.frame_vectors_at(np.array(v[0]), np.array(v[1]))
        n = np.cross(E[:, 0], E[:, 1])
        return n / np.linalg.norm(n)

    J, dn = np.zeros((3, 2)), np.zeros((3, 2))
    for i in range(2):
        step = np.zeros(2)
        step[i] = eps
        J[:, i] = (manifold.embed(*(u + step)) - manifold.embed(*(u - step))) / (2 * eps)
        dn[:, i] = (normal(u + step) - normal(u - step)) / (2 * eps)
    E = manifold.frame_vectors_at(np.array(u[0]), np.array(u[1]))
    B = E.T @ J                                     # coordinate -> frame components
    II = -dn.T @ J                                  # II_ij = −∂_i n · ∂_j X
    Binv = np.linalg.inv(B)
    S = Binv.T @ II @ Binv
    return 0.5 * (S + S.T)


@dataclass(frozen=True)
class Centre:
    """Where a packet sits: its point ``xyz`` in R³, the tangent frame ``frame`` (3, 2) from
    whose first column the heading is measured (toward the second), the unit ``normal``
    (frame[:, 0] × frame[:, 1]) and the shape operator ``shape`` S_ab (2, 2) in that frame."""

    xyz: np.ndarray
    frame: np.ndarray
    normal: np.ndarray
    shape: np.ndarray


def chart_centre(manifold: Manifold, at: tuple[float, float]) -> Centre:
    """The centre at the chart point ``at``; the heading is measured from the coordinate
    frame's e_1 (as for the classical command)."""
    u = check_centre(manifold, at)
    E = manifold.frame_vectors_at(np.array(u[0]), np.array(u[1]))
    nc = np.cross(E[:, 0], E[:, 1])
    return Centre(manifold.embed(np.array(u[0]), np.array(u[1])), E, nc / np.linalg.norm(nc),
                  shape_operator(manifold, u))


def _closest_on_triangles(p: np.ndarray, A: np.ndarray, B: np.ndarray, C: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points to p on triangles (A, B, C) (T, 3 each), and their barycentric weights
    (T, 3): minimise over the triangle by clamping the plane projection to it."""
    e0, e1 = B - A, C - A
    d = p - A
    a, b, c = (np.einsum("tk,tk->t", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    f, g = np.einsum("tk,tk->t", e0, d), np.einsum("tk,tk->t", e1, d)
    det = np.maximum(a * c - b * b, 1e-300)
    u, v = (c * f - b * g) / det, (a * g - b * f) / det
    inside = (u >= 0) & (v >= 0) & (u + v <= 1)
    best_w = np.stack([1 - u - v, u, v], axis=1)
    best_x = A + u[:, None] * e0 + v[:, None] * e1
    best_d = np.where(inside, np.linalg.norm(best_x - p, axis=1), np.inf)
    for P, Q, iP, iQ in ((A, B, 0, 1), (B, C, 1, 2), (C, A, 2, 0)):       # the three edges
        e = Q - P
        t = np.clip(np.einsum("tk,tk->t", p - P, e) / np.maximum(
            np.einsum("tk,tk->t", e, e), 1e-300), 0.0, 1.0)
        x = P + t[:, None] * e
        dist = np.linalg.norm(x - p, axis=1)
        better = ~inside & (dist < best_d)
        w = np.zeros((len(t), 3))
        w[:, iP], w[:, iQ] = 1 - t, t
        best_x[better], best_w[better], best_d[better] = x[better], w[better], dist[better]
    return best_x, best_w


def mesh_centre(bundle: DiscreteBundle, point: tuple[float, float, float]) -> Centre:
    """The centre on a triangle mesh: ``point`` in R³ projected to the closest point of the
    mesh (refused, with the numbers, if it lies farther than the local edge length).

    The heading is measured from the tangent projection of −ẑ (on a sphere centred at the
    origin that is e_θ, the sphere chart's e_1, so headings agree with ``--surface sphere``;
    where the normal is within 2.6° of ±ẑ the projection of +x̂ is used instead) toward
    normal × first. The normal is interpolated from the vertex normals; the shape operator
    is a least-squares quadric fit to the vertices within three edge lengths.
    """
    from .discretisations.mesh import TriangleMesh, vertex_frames

    p = np.asarray(point, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise PacketError(f"a packet centre on a mesh is a point x y z in R³, got {point}")
    faces = np.asarray(bundle.info["faces"])
    V = bundle.xyz
    _, normals = vertex_frames(TriangleMesh(V, faces))
    near = np.argsort(np.sum((V - p) ** 2, axis=1))[:8]
    cand = np.flatnonzero(np.isin(faces, near).any(axis=1))
    X, W = _closest_on_triangles(p, *(V[faces[cand, c]] for c in range(3)))
    best = int(np.argmin(np.linalg.norm(X - p, axis=1)))
    xc, f = X[best], faces[cand[best]]
    h = float(np.max(np.linalg.norm(V[f] - V[np.roll(f, 1)], axis=1)))
    off = float(np.linalg.norm(xc - p))
    if off > h:
        raise PacketError(f"the packet centre ({p[0]:g}, {p[1]:g}, {p[2]:g}) is {off:.3g} "
                          f"off the mesh (edges there are {h:.3g} long): give a point on "
                          "the surface")
    n = W[best] @ normals[f]
    n /= np.linalg.norm(n)
    ref = np.array([0.0, 0.0, -1.0]) if abs(n[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    e1 = ref - (ref @ n) * n
    e1 /= np.linalg.norm(e1)
    E = np.stack([e1, np.cross(n, e1)], axis=1)
    ring = np.sum((V - xc) ** 2, axis=1) <= (3 * h) ** 2
    ring &= normals @ n > 0.5
    q = (V[ring] - xc) @ E
    z = (V[ring] - xc) @ n
    A = np.column_stack([np.ones(len(q)), q, 0.5 * q[:, 0] ** 2, q[:, 0] * q[:, 1],
                         0.5 * q[:, 1] ** 2])
    if len(q) < 8:
        S = np.zeros((2, 2))                     # too few points for a quadric: flat
    else:
        c = np.linalg.lstsq(A, z, rcond=None)[0]
        S = np.array([[c[3], c[4]], [c[4], c[5]]])
    return Centre(xc, E, n, S)


def normal_coordinates(centre: Centre, xyz: np.ndarray) -> np.ndarray:
    """Geodesic normal coordinates ξ (P, 2) about the centre, in its frame: the tangent-plane
    projection corrected to third order by the shape operator (module docstring)."""
    p = (np.asarray(xyz, float) - centre.xyz) @ centre.frame
    Sp = p @ centre.shape
    return p + (np.einsum("pa,pa->p", p, Sp) / 6.0)[:, None] * Sp


def packet_at_points(manifold: Manifold | Centre, spin: Fraction | float,
                     at: tuple[float, float] | None, heading: float, wavenumber: float,
                     width: float, xyz: np.ndarray, first: np.ndarray, normal: np.ndarray
                     ) -> np.ndarray:
    """The (unnormalised) packet at points ``xyz`` (P, 3) whose frames have first axis
    ``first`` and normal ``normal`` (P, 3): components in those frames (module doc).

    The centre is the chart point ``at`` of ``manifold``, or a :class:`Centre` given in
    place of the manifold (``at`` is then ignored)."""
    if not (math.isfinite(width) and width > 0):
        raise PacketError(f"the packet width must be positive, got {width:g}")
    if not math.isfinite(wavenumber) or not math.isfinite(heading):
        raise PacketError("the wavenumber and the heading must be finite numbers")
    centre = manifold if isinstance(manifold, Centre) else chart_centre(manifold, at)
    xc, E, nc = centre.xyz, centre.frame, centre.normal
    s = float(spin)
    d = np.asarray(xyz, float) - xc
    chord = np.linalg.norm(d, axis=1)
    near = chord <= CUTOFF_WIDTHS * width
    facing = np.einsum("pk,k->p", np.asarray(normal), nc)
    near &= facing > 0.0                                            # the same sheet
    xi = normal_coordinates(centre, xyz[near])
    hvec = np.array([math.cos(heading), math.sin(heading)])
    amp = np.exp(-np.einsum("pa,pa->p", xi, xi) / (4 * width**2)) * _window(facing[near])
    # centre frame's first axis, rotated minimally from n_c to each node's normal
    ni = normal[near]
    e1 = E[:, 0]
    v = np.cross(nc, ni)
    c = ni @ nc
    w = e1 + np.cross(v, e1) + np.cross(v, np.cross(v, e1)) / (1.0 + c)[:, None]
    f1 = first[near]
    f2 = np.cross(ni, f1)
    beta = np.arctan2(np.einsum("pk,pk->p", w, f2), np.einsum("pk,pk->p", w, f1))
    out = np.zeros(len(d), dtype=complex)
    out[near] = amp * np.exp(1j * (wavenumber * (xi @ hvec) + s * beta))
    return out


def _window(c: np.ndarray) -> np.ndarray:
    """Smooth (C^∞) cut-off in the cosine c of the normals' angle: 1 for c ≥ 1/2, 0 for
    c ≤ 0 (the far side of the surface)."""
    x = np.clip(2 * c, 0.0, 1.0)
    a = np.where(x > 0, np.exp(-1 / np.maximum(x, 1e-300)), 0.0)
    b = np.where(x < 1, np.exp(-1 / np.maximum(1 - x, 1e-300)), 0.0)
    return a / (a + b)


def _follow_spin_structure(bundle: DiscreteBundle, spin: Fraction | float,
                           psi: np.ndarray) -> np.ndarray:
    """Half-integer s: e^{isβ} is defined up to sign; choose the signs continuously along the
    bundle's lifted transports (its spin structure), on a breadth-first tree of the packet's
    support grown from its largest node (the support is a disk, so any tree will do)."""
    import scipy.sparse as sps
    from scipy.sparse.csgraph import breadth_first_order

    n = bundle.n_nodes
    i, j = bundle.edges.T
    U = bundle.transports(spin)
    on = np.abs(psi) > 0
    keep = np.flatnonzero(on[i] & on[j])
    # one edge per vertex pair (an intrinsic triangulation may join two vertices twice: a
    # sparse matrix would sum their transports)
    keep = keep[np.unique(np.minimum(i[keep], j[keep]) * n + np.maximum(i[keep], j[keep]),
                          return_index=True)[1]]
    T = sps.coo_matrix((np.concatenate([U[keep], np.conj(U[keep])]),
                        (np.concatenate([i[keep], j[keep]]), np.concatenate([j[keep], i[keep]]))),
                       shape=(n, n)).tocsr()
    root = int(np.argmax(np.abs(psi)))
    order, pred = breadth_first_order(abs(T), root, directed=False, return_predecessors=True)
    child = order[1:]
    parent = pred[child]
    link = np.asarray(T[parent, child]).ravel()          # transport child -> parent
    rel = np.where(np.real(np.conj(psi[parent]) * link * psi[child]) < 0, -1.0, 1.0)
    sign = np.ones(n)
    rel_of = dict(zip(child.tolist(), rel.tolist(), strict=True))
    for c, p in zip(child.tolist(), parent.tolist(), strict=True):
        sign[c] = sign[p] * rel_of[c]
    return psi * sign


def gaussian_packet(bundle: DiscreteBundle, manifold: Manifold | None, spin: Fraction | float,
                    at: tuple[float, ...], heading: float, wavenumber: float, width: float,
                    *, frame_angles: np.ndarray | None = None,
                    check_resolution: bool = True, fields=None,
                    hbar: float = 1.0) -> np.ndarray:
    """The packet on the bundle's unknowns (Dirichlet nodes removed), normalised in the M
    inner product: Σ M_i |ψ_i|² = 1.

    ``at`` is the chart point (u¹, u²) of ``manifold``; for a mesh read from a file
    (``manifold=None``) it is a point (x, y, z) in R³, projected onto the mesh, with the
    heading measured as in :func:`mesh_centre`. ``frame_angles`` α_i: the node frames of
    this bundle are those of the discretisation rotated by α_i (as after
    ``bundle.regauge(alpha)``); ψ_i then carries e^{−isα_i}. A bundle with a charge's
    phases (a magnetic field) needs its ``fields`` (and ħ): the packet is built in the
    radial gauge and carried to the bundle's (:mod:`~.packet_gauge`), so that its kinetic
    momentum is ħk whatever the gauge.
    """
    if not (math.isfinite(width) and width > 0):
        raise PacketError(f"the packet width must be positive, got {width:g}")
    if manifold is None:
        if bundle.info.get("method") != "mesh":
            raise PacketError("a packet without a manifold needs a mesh bundle")
        centre = mesh_centre(bundle, at)
    else:
        centre = chart_centre(manifold, at)
    if check_resolution:
        check_packet_resolution(bundle, centre.xyz, wavenumber, width,
                                manifold=manifold)
    first, normal = node_frames(bundle, manifold)
    psi = packet_at_points(centre, spin, None, heading, wavenumber, width, bundle.xyz,
                           first, normal)
    if frame_angles is not None:
        psi = psi * np.exp(-1j * float(spin) * np.asarray(frame_angles, float))
    if bundle.phases is not None:
        from .packet_gauge import charge_field_at_nodes, to_bundle_gauge

        if fields is None or not fields.magnetic:
            raise PacketError("a packet on a bundle with a magnetic field needs its fields")
        b = charge_field_at_nodes(bundle, manifold, fields, hbar)
        root = int(np.argmin(np.linalg.norm(bundle.xyz - centre.xyz, axis=1)))
        psi = to_bundle_gauge(bundle, psi, normal_coordinates(centre, bundle.xyz), b, root)
    if Fraction(spin).limit_denominator(2).denominator == 2:
        psi = _follow_spin_structure(bundle, spin, psi)
    mass = bundle.mass
    if bundle.dirichlet is not None:
        keep = ~bundle.dirichlet
        psi, mass = psi[keep], mass[keep]
    norm2 = float(np.sum(mass * np.abs(psi) ** 2))
    if not norm2 > 0:
        raise PacketError("the packet has no weight on the unknowns (centre too close to a "
                          "boundary, or width far below the resolution)")
    return psi / math.sqrt(norm2)


def eigenstate(H, M, n: int = 0, **kwargs) -> tuple[float, np.ndarray]:
    """The n-th eigenpair (E_n, ψ_n) of Hψ = EMψ, ψ M-normalised (lowest_eigenpairs)."""
    from .spectrum import lowest_eigenpairs

    E, V = lowest_eigenpairs(H, M, k=n + 1, **kwargs)
    return float(E[n]), V[:, n] / math.sqrt(float(np.real(np.vdot(V[:, n], M @ V[:, n]))))


def superposition(vectors: np.ndarray, coefficients: np.ndarray, M) -> np.ndarray:
    """Σ_n c_n ψ_n (columns of ``vectors``), normalised in the M inner product."""
    psi = np.asarray(vectors) @ np.asarray(coefficients, dtype=complex)
    norm2 = float(np.real(np.vdot(psi, M @ psi)))
    if not norm2 > 0:
        raise PacketError("the superposition vanishes")
    return psi / math.sqrt(norm2)

"""Gaussian wave packets with a spin-coherent fibre state on three-dimensional spaces.

A packet of spin j centred at the chart point u0, with wave vector k and spin direction n̂
(both in the orthonormal chart frame at u0) and width w is, as on surfaces
(:mod:`curvedspin.quantum.packets`),

    ψ(x) ∝ exp(−|ξ|²/(4w²) + i k·ξ) · P_{x←u0} |j, n̂⟩,        |ψ|² ∝ exp(−d²/(2w²)),

ξ(x) the geodesic normal coordinates of x about u0 (|ξ| = d, components in the frame at u0),
P the parallel transport of the fibre along the radial geodesic (the radial gauge), and
|j, n̂⟩ the spin-coherent state, n̂·J |j, n̂⟩ = j |j, n̂⟩. It is cut at |ξ| = 8w (|ψ| < 1.2e-7
there, a norm of 1e-13 beyond). How ξ and P are computed:

* **S³ and the Berger spheres** (Hopf chart) — exactly, from the group. The chart's metric
  R²(σ1² + σ2² + ε²σ3²) is invariant under p ↦ p r (its σ_a are right-invariant: the squashed
  fibres are the orbits of p ↦ e^{it} p), while the Peter–Weyl functions of
  :mod:`~curvedspin.quantum.peter_weyl` live on the *left*-invariant Berger metric (frame
  E_a = c_a q x_a). The isometry between them is q = Φ(p) = r p̄ r̄, r = (1 − j)/√2 (inversion,
  then the rotation i ↦ k); it pulls E_a back to the right-invariant, chart-oriented frame
  F_a(p) = −c_a (r̄ x_a r) p. A geodesic from q0 with frame velocity ξ is
  q0 exp(Ω + ½ω k) exp(−½ω k) (Ω = Σ c_a ξ_a x_a, ω = 2ξ_3(ε − 1/ε)/R: the frame velocity
  precesses about E_3), and the transport along it is e^{−iωJ_3} e^{i(θ + ω e_3)·J},
  θ_d = ½ ξ_a Γ_abc ε_bcd; ξ(q) solves one scalar equation (Newton, to 1e-12 R). Fibre
  components are in F (the Peter–Weyl frame); on the grid they are rotated into the chart
  frame e by R_ab = g(e_a, F_b) (orthogonal to 1e-15, determinant +1, tested).
* **Every other space** — in the chart, to third order: ξ_a = e^a_i(u0) x^i,
  x = Δ + ½Γ(Δ, Δ) + ⅙[Γ(Γ(Δ, Δ), Δ) + ∂Γ(Δ, Δ, Δ)] (Δ = u − u0, the minimal image on
  periodic axes; Γ and ∂Γ the Christoffel symbols at u0 and their derivatives, by central
  differences of the metric), error O(d⁴); P along the geodesic's Taylor cubic from u0 with
  velocity x, closed on u (the geodesic to O(d⁴): P is the geodesic transport to O(d⁵)),
  by the grid's own midpoint rule on 8 sub-steps (O(d³/64)). On S³ this agrees with the
  exact packet to a relative 0.4|k|d⁴ (tested); exact on the flat torus. The ball of
  radius 8w must stay inside the regular part of the chart (refused otherwise).

For half-integer j the fibre state is defined up to sign: the signs are made continuous along
the grid's own transports (its spin structure and axis lifts), outward from the centre.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .packet_resolution import PacketError, ResolutionWarning
from .peter_weyl import coherent_column
from .spin import (
    parse_spin,
    quaternion_conjugate,
    quaternion_from_rotvec,
    quaternion_multiply,
    su2_representation,
)

__all__ = ["CUTOFF_WIDTHS", "HOPF_SPACES", "SpacePacket", "space_packet", "coherent_state",
           "hopf_quaternions", "peter_weyl_points", "hopf_frame_rotation",
           "quaternion_from_matrix", "peter_weyl_gauge", "peter_weyl_on_grid",
           "hopf_packet", "chart_packet", "grid_packet"]

CUTOFF_WIDTHS = 8.0
HOPF_SPACES = ("s3", "berger")
_R_PHI = np.array([1.0, 0.0, -1.0, 0.0]) / math.sqrt(2)       # r of Φ(p) = r p̄ r̄
_UNITS = np.eye(4)[1:]                                          # i, j, k
_EPS = np.zeros((3, 3, 3))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_a, _b, _c], _EPS[_b, _a, _c] = 1.0, -1.0
_SUBSTEPS = 8


@dataclass(frozen=True)
class SpacePacket:
    """A checked packet: ``at`` (chart coordinates, periodic ones wrapped), ``wavevector``
    and unit ``direction`` (components in the orthonormal chart frame at ``at``), ``width``,
    ``spin`` j, on ``manifold`` (space ``space`` with parameters ``params``)."""

    space: str
    params: dict
    manifold: object
    spin: Fraction
    at: np.ndarray
    wavevector: np.ndarray
    direction: np.ndarray
    width: float

    @property
    def dim(self) -> int:
        return int(2 * self.spin) + 1

    @property
    def hopf(self) -> bool:
        return self.space in HOPF_SPACES

    @property
    def radius_eps(self) -> tuple[float, float]:
        return float(self.params["radius"]), float(self.params.get("eps", 1.0))


def _vector(what: str, value: Sequence[float]) -> np.ndarray:
    v = np.asarray(value, dtype=float).ravel()
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise PacketError(f"the {what} must be three finite numbers, got {list(value)}")
    return v


def space_packet(space: str, params: Mapping | None = None, *, spin: str | float | Fraction,
                 at: Sequence[float], wavevector: Sequence[float],
                 spin_direction: Sequence[float], width: float) -> SpacePacket:
    """Check a packet's parameters and build its space (one-line :class:`PacketError`s).

    Parameters
    ----------
    space, params
        A 3D catalogue space and its parameters (:mod:`curvedspin.classical.spaces`).
    spin
        j ≥ 0, integer or half-integer.
    at
        The centre u0: three chart coordinates, inside the chart and off its axes.
    wavevector, spin_direction
        k (nonzero) and n̂ (nonzero, normalised here) in the orthonormal frame at u0.
    width
        w > 0: |ψ|² ∝ exp(−d²/(2w²)).

    Returns
    -------
    SpacePacket
        The checked parameters, with the space's manifold.
    """
    from curvedspin.classical.spaces import resolve_space_params

    from .space_cache import cached_space as _space

    j = parse_spin(spin)
    if j < 0:
        raise PacketError(f"the spin of a 3D field is j ≥ 0 (2j+1 components), got {j}",
                          params=("spin",))
    values = resolve_space_params(space, params)
    m = _space(space, tuple(sorted(values.items())))
    u = _vector("packet centre", at)
    k = _vector("wave vector", wavevector)
    n = _vector("spin direction", spin_direction)
    if not np.linalg.norm(k) > 0:
        raise PacketError("the wave vector must be nonzero (the packet moves along it)",
                          params=("wavevector",))
    if not np.linalg.norm(n) > 0:
        raise PacketError("the spin direction must be a nonzero vector",
                          params=("spin_direction",))
    if not (math.isfinite(width) and width > 0):
        raise PacketError(f"the packet width must be positive, got {width:g}",
                          params=("width",))
    for i, ((lo, hi), per) in enumerate(zip(m.domain, m.periodic, strict=True)):
        if per:
            u[i] = lo + (u[i] - lo) % (hi - lo)
        elif not lo <= u[i] <= hi:
            raise PacketError(f"the packet centre {m.coords[i]} = {u[i]:g} is outside the "
                              f"chart ({lo:g} ≤ {m.coords[i]} ≤ {hi:g})", params=("at",))
    g = m.metric_at(*u)
    if not np.linalg.det(g) > 1e-12 * max(1.0, float(np.trace(g))) ** 3:
        raise PacketError(f"the packet centre {tuple(u)} is on an axis of the chart, where "
                          "its frame is undefined: move it off the axis", params=("at",))
    packet = SpacePacket(space, values, m, j, u, k, n / np.linalg.norm(n), float(width))
    _check_support(packet)
    return packet


def _check_support(p: SpacePacket) -> None:
    """The ball of radius 8w must fit: inside a lower bound of the injectivity radius on the
    Hopf spaces (Klingenberg: π/√K_max and half the fibre, πR·min(ε, (4 − 3ε²)^{−1/2}) for
    ε ≤ 1; the conjugate radius πR/ε for ε > 1); in the chart's regular part elsewhere (a
    lower bound of the distance to each closed face, and to half of each periodic loop)."""
    r = CUTOFF_WIDTHS * p.width
    if p.hopf:
        R, eps = p.radius_eps
        inj = math.pi * R * (min(eps, (4 - 3 * eps**2) ** -0.5) if eps <= 1 else 1 / eps)
        if r >= inj:
            raise PacketError(f"width {p.width:g} is too large for this space: 8 × width "
                              f"must stay below its injectivity radius {inj:.4g}",
                              params=("width",))
        return
    m = p.manifold
    for i, ((lo, hi), per) in enumerate(zip(m.domain, m.periodic, strict=True)):
        ends = [lo, hi] if not per else [p.at[i] + 0.5 * (hi - lo)]
        for end in ends:
            t = np.linspace(0.0, 1.0, 33)
            line = np.tile(p.at, (33, 1))
            line[:, i] = p.at[i] + t * (end - p.at[i])
            with np.errstate(all="ignore"):
                gii = np.linalg.inv(m.metric_at(*line.T)[:-1])[:, i, i]
            dist = abs(end - p.at[i]) / math.sqrt(float(np.max(gii)))
            if not dist > r:
                what = "half its loop" if per else f"its edge {m.coords[i]} = {end:g}"
                raise PacketError(f"the packet does not fit in the chart (radius 8 × width = "
                                  f"{r:g}): {m.coords[i]} reaches {what}; give a smaller "
                                  "width or move the centre", params=("width",))


def coherent_state(j: Fraction | float | str, n: Sequence[float]) -> np.ndarray:
    """|j, n̂⟩ = D^j(q)|j, j⟩ with q the rotation taking ẑ to n̂ (basis m = j … −j):
    n̂·J |j, n̂⟩ = j |j, n̂⟩ and ⟨J⟩ = j n̂."""
    return coherent_column(parse_spin(j), _coherent_quaternion(n))


def _coherent_quaternion(n: Sequence[float]) -> np.ndarray:
    """The rotation taking ẑ to n̂ about ẑ × n̂ (about ŷ if n̂ = ±ẑ), as a quaternion."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    axis, angle = np.cross([0.0, 0.0, 1.0], n), math.atan2(math.hypot(n[0], n[1]), n[2])
    s = np.linalg.norm(axis)
    return quaternion_from_rotvec(axis / s * angle if s > 1e-15 else np.array([0, angle, 0.]))


# ------------------------------------------------------------------ the Hopf chart's frames
def hopf_quaternions(coords: np.ndarray) -> np.ndarray:
    """p = cos η e^{iξ1} + sin η e^{iξ2} j for chart points (…, 3) = (η, ξ1, ξ2): (…, 4)."""
    eta, x1, x2 = np.moveaxis(np.asarray(coords, float), -1, 0)
    return np.stack([np.cos(eta) * np.cos(x1), np.cos(eta) * np.sin(x1),
                     np.sin(eta) * np.cos(x2), np.sin(eta) * np.sin(x2)], -1)


def peter_weyl_points(coords: np.ndarray) -> np.ndarray:
    """Φ(p) = r p̄ r̄: the point of the Peter–Weyl (left-invariant) Berger sphere isometric to
    the chart point (module docstring), (…, 4)."""
    p = hopf_quaternions(coords)
    return quaternion_multiply(quaternion_multiply(_R_PHI, quaternion_conjugate(p)),
                               quaternion_conjugate(_R_PHI))


def hopf_frame_rotation(manifold, coords: np.ndarray) -> np.ndarray:
    """R_ab = g(e_a, F_b) (P, 3, 3) at chart points: e the chart's Gram–Schmidt frame, F_b =
    −c_b (r̄ x_b r) p the Peter–Weyl frame pulled back by Φ, taken to coordinates through the
    analytic Jacobian of the Hopf map (its columns are orthogonal in R⁴)."""
    from .peter_weyl import frame_scales

    R, eps = float(manifold.params["radius"]), float(manifold.params.get("eps", 1.0))
    c = frame_scales(R, eps)
    u = np.atleast_2d(np.asarray(coords, float))
    eta, x1, x2 = u.T
    z = np.zeros_like(eta)
    ce, se = np.cos(eta), np.sin(eta)
    jac = np.stack([np.stack([-se * np.cos(x1), -se * np.sin(x1), ce * np.cos(x2),
                              ce * np.sin(x2)], -1),
                    np.stack([-ce * np.sin(x1), ce * np.cos(x1), z, z], -1),
                    np.stack([z, z, -se * np.sin(x2), se * np.cos(x2)], -1)], -1)  # (P, 4, 3)
    p = hopf_quaternions(u)
    axes = quaternion_multiply(quaternion_multiply(quaternion_conjugate(_R_PHI), _UNITS),
                               _R_PHI)                                    # r̄ x_b r
    F4 = -c[None, :, None] * quaternion_multiply(axes[None], p[:, None])   # (P, b, 4)
    Fc = np.einsum("pki,pbk->pbi", jac, F4) / np.sum(jac**2, 1)[:, None, :]
    return np.einsum("pai,pbi->pab", manifold.coframe_at(*u.T), Fc)


def quaternion_from_matrix(rot: np.ndarray) -> np.ndarray:
    """A unit quaternion q (…, 4) with v ↦ q v q̄ = rot·v (rot ∈ SO(3), …, 3, 3); the sign of
    q is arbitrary."""
    from scipy.spatial.transform import Rotation

    m = np.asarray(rot, float)
    q = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat()             # (x, y, z, w)
    return np.concatenate([q[:, 3:], q[:, :3]], -1).reshape(*m.shape[:-2], 4)


def _follow_lifts(bundle, Q: np.ndarray, on: np.ndarray | None = None,
                  root: int | None = None) -> np.ndarray:
    """Node quaternions Q (N, 4), each defined up to sign, made continuous along the
    bundle's transports U_e (j → i, wrap lifts included): on a breadth-first tree of the
    nodes ``on`` (connected) from ``root``, the sign of q_child is chosen so that
    q_parent⁻¹ U q_child (the transport seen in the nodes' own gauge, ≈ 1) has a positive
    scalar part."""
    import scipy.sparse as sps
    from scipy.sparse.csgraph import breadth_first_order

    n = len(Q)
    on = np.ones(n, bool) if on is None else on
    i, j = bundle.edges.T
    keep = np.flatnonzero(on[i] & on[j])
    T = sps.coo_matrix((np.r_[keep, keep] + 1, (np.r_[i[keep], j[keep]],
                                                 np.r_[j[keep], i[keep]])), shape=(n, n)).tocsr()
    root = int(np.flatnonzero(on)[0]) if root is None else int(root)
    order, pred = breadth_first_order(T, root, directed=False, return_predecessors=True)
    child = order[1:]
    if len(child) == 0:
        return Q
    parent = pred[child]
    e = np.asarray(T[parent, child]).ravel().astype(np.int64) - 1
    fwd = (bundle.edges[e, 0] == parent)[:, None]           # U maps child → parent
    a, b = np.where(fwd, Q[parent], Q[child]), np.where(fwd, Q[child], Q[parent])
    s = quaternion_multiply(quaternion_multiply(quaternion_conjugate(a),
                                                bundle.quaternions[e]), b)[:, 0]
    rel = np.where(s < 0, -1.0, 1.0)
    sign = np.ones(n)
    for c, par, r in zip(child.tolist(), parent.tolist(), rel.tolist(), strict=True):
        sign[c] = sign[par] * r
    return Q * sign[:, None]


def peter_weyl_gauge(bundle, manifold, on: np.ndarray | None = None,
                     root: int | None = None) -> np.ndarray:
    """g (N, 4): the lift of R = g(e, F) at each grid node (:func:`hopf_frame_rotation`),
    signs continuous along the grid (:func:`_follow_lifts`), so that chart-frame components
    are D^j(g) times Peter–Weyl-frame ones."""
    g = quaternion_from_matrix(hopf_frame_rotation(manifold, bundle.xyz))
    return _follow_lifts(bundle, g, on, root)


def peter_weyl_on_grid(spectrum, bundle, manifold) -> np.ndarray:
    """The Peter–Weyl eigenfunctions of ``spectrum`` at the grid's nodes in the chart frame,
    ψ_e(p) = D^j(g(p)) ψ(Φ(p)): (N·(2j+1), k), node-major — eigenvectors of the grid's H to
    O(h²) (tests/physics/test_packets3d.py)."""
    from .peter_weyl import peter_weyl_eigenfunctions

    dj = int(2 * spectrum.j) + 1
    n = bundle.n_nodes
    V = peter_weyl_eigenfunctions(spectrum, peter_weyl_points(bundle.xyz)).reshape(n, dj, -1)
    D = su2_representation(spectrum.j, peter_weyl_gauge(bundle, manifold))
    return np.einsum("pab,pbk->pak", D, V).reshape(n * dj, -1)


# ---------------------------------------------------------------- packets on the Hopf spaces
def _qexp(u: np.ndarray) -> np.ndarray:
    """exp(u) of imaginary quaternions u (…, 3)."""
    th = np.linalg.norm(u, axis=-1)
    return np.concatenate([np.cos(th)[..., None], np.sinc(th / np.pi)[..., None] * u], -1)


def _qlog(q: np.ndarray) -> np.ndarray:
    """The principal log (…, 3) of unit quaternions, |log| ≤ π."""
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    th = np.arctan2(s, q[..., 0])
    return v * (th / np.where(s > 0, s, 1.0))[..., None]


def _hopf_centre(p: SpacePacket) -> tuple[np.ndarray, np.ndarray]:
    """(q0 = Φ(p0), R0 = g(e, F) at u0)."""
    return peter_weyl_points(p.at), hopf_frame_rotation(p.manifold, p.at)[0]


def _hopf_normal(p: SpacePacket, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ξ (P, 3), τ (P, 4)) of Peter–Weyl points q: the geodesic normal coordinates about
    q0 in the frame E (= F at u0) and the SU(2) transport of the fibre from q0 (module
    docstring); exact, ξ by Newton on ξ_3 to 1e-12 R."""
    from .peter_weyl import connection_coefficients, frame_scales

    R, eps = p.radius_eps
    c = frame_scales(R, eps)
    q0, _ = _hopf_centre(p)
    Q = quaternion_multiply(quaternion_conjugate(q0), q)
    kappa = (eps - 1 / eps) / R                 # ½ω = κ ξ_3

    def residual(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        L = _qlog(quaternion_multiply(Q, _qexp(np.stack([0 * s, 0 * s, kappa * s], -1))))
        return L[:, 2] - s * eps / R, L

    s = R * _qlog(Q)[:, 2] / eps
    for _ in range(50):
        f, _L = residual(s)
        d = 1e-6 * R
        slope = (residual(s + d)[0] - residual(s - d)[0]) / (2 * d)
        step = f / np.where(np.abs(slope) > 1e-12, slope, -1.0 / (eps * R))
        s = s - step
        if np.max(np.abs(step), initial=0.0) < 1e-12 * R:
            break
    f, L = residual(s)
    xi = np.stack([L[:, 0] / c[0], L[:, 1] / c[1], s], -1)
    inside = np.sum(xi**2, -1) <= (CUTOFF_WIDTHS * p.width) ** 2
    if np.any(np.abs(f[inside]) > 1e-9):
        raise PacketError("the packet's geodesics did not converge: it is too wide for this "
                          "space; give a smaller width", params=("width",))
    theta = xi @ (0.5 * np.einsum("abc,bcd->ad", connection_coefficients(c), _EPS))
    w = np.stack([0 * s, 0 * s, 2 * kappa * s], -1)
    tau = quaternion_multiply(quaternion_from_rotvec(w), quaternion_from_rotvec(-theta - w))
    return xi, tau


def hopf_packet(p: SpacePacket, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (unnormalised) packet at Peter–Weyl points q (P, 4): components (P, 2j+1) in the
    Peter–Weyl frame, and the mask of points inside the cut-off."""
    R, eps = p.radius_eps
    q0, R0 = _hopf_centre(p)
    r = CUTOFF_WIDTHS * p.width
    near = np.linalg.norm(np.asarray(q) - q0, axis=-1) * R * min(1.0, eps) <= r * (1 + 1e-9)
    psi = np.zeros((len(q), p.dim), dtype=complex)
    if not near.any():
        return psi, near
    xi, tau = _hopf_normal(p, np.asarray(q)[near])
    amp = _amplitude(p, xi, R0.T @ p.wavevector)
    chi = _coherent_quaternion(R0.T @ p.direction)       # D^j(τ)|j, n̂⟩ = D^j(τ q_n)|j, j⟩
    psi[near] = amp[:, None] * coherent_column(p.spin, quaternion_multiply(tau, chi))
    near[near] = amp != 0
    return psi, near


def _amplitude(p: SpacePacket, xi: np.ndarray, k: np.ndarray) -> np.ndarray:
    r2 = np.sum(xi**2, -1)
    out = np.exp(-r2 / (4 * p.width**2) + 1j * (xi @ k))
    return np.where(r2 <= (CUTOFF_WIDTHS * p.width) ** 2, out, 0.0)


# ------------------------------------------------------------------- packets in any chart
def _christoffel(m, u: np.ndarray) -> np.ndarray:
    """Γ^i_jk at u (central differences of the metric, step 1e-5: error ~1e-10)."""
    h = 1e-5
    dg = np.empty((3, 3, 3))                     # dg[l, i, j] = ∂_l g_ij
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = h
        dg[axis] = (m.metric_at(*(u + e)) - m.metric_at(*(u - e))) / (2 * h)
    ginv = np.linalg.inv(m.metric_at(*u))
    low = 0.5 * (np.einsum("jlk->ljk", dg) + np.einsum("klj->ljk", dg) - dg)  # Γ_l,jk
    return np.einsum("il,ljk->ijk", ginv, low)


def chart_packet(p: SpacePacket, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """(scalar part (P,), transports T (P, 4) from u0, mask) at chart points (P, 3): the
    packet is scalar · D^j(T) |j, n̂⟩ in the chart frame (module docstring)."""
    m = p.manifold
    delta = _wrap(m, np.asarray(coords, float) - p.at, centred=True)
    gam = _christoffel(m, p.at)
    dgam = np.empty((3, 3, 3, 3))                       # dgam[l, i, j, k] = ∂_l Γ^i_jk
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 1e-3
        dgam[axis] = (_christoffel(m, p.at + e) - _christoffel(m, p.at - e)) / 2e-3

    def quad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.einsum("ijk,pj,pk->pi", gam, a, b)

    def cube(a: np.ndarray) -> np.ndarray:
        return np.einsum("lijk,pl,pj,pk->pi", dgam, a, a, a)

    x = delta + 0.5 * quad(delta, delta) + (quad(quad(delta, delta), delta) + cube(delta)) / 6
    amp = _amplitude(p, x @ m.coframe_at(*p.at).T, p.wavevector)
    near = amp != 0
    T = np.tile([1.0, 0.0, 0.0, 0.0], (len(delta), 1))
    # the geodesic's Taylor cubic (third derivative −∂Γ(x, x, x) + 2Γ(Γ(x, x), x)),
    # closed on the node exactly by a term t·(miss), miss = O(d⁴)
    x, xx = x[near], quad(x[near], x[near])
    third = -cube(x) + 2 * quad(xx, x)
    miss = delta[near] - (x - 0.5 * xx + third / 6)
    for step in range(_SUBSTEPS):
        t = (step + 0.5) / _SUBSTEPS
        point = _wrap(m, p.at + t * x - 0.5 * t**2 * xx + t**3 * third / 6 + t * miss)
        velocity = (x - t * xx + 0.5 * t**2 * third + miss) / _SUBSTEPS
        omega = m.connection_form_at(*point.T)                  # [P, a, b, i]
        v = 0.5 * np.einsum("kab,pabi,pi->pk", _EPS, omega, velocity)
        T[near] = quaternion_multiply(quaternion_from_rotvec(v), T[near])
    return amp, T, near


def _wrap(m, u: np.ndarray, centred: bool = False) -> np.ndarray:
    """Periodic coordinates taken into [lo, hi) (or, ``centred``, differences into
    [−L/2, L/2))."""
    u = np.array(u, dtype=float)
    for i, ((lo, hi), per) in enumerate(zip(m.domain, m.periodic, strict=True)):
        if per:
            L = hi - lo
            u[..., i] = ((u[..., i] + 0.5 * L) % L - 0.5 * L if centred
                         else lo + (u[..., i] - lo) % L)
    return u


def grid_packet(p: SpacePacket, bundle) -> np.ndarray:
    """The packet on the 3D grid's nodes, chart-frame components (N·(2j+1),), node-major,
    normalised in M (Σ mass |ψ|² = 1). Warns (:class:`ResolutionWarning`) when the width or
    1/|k| is below the largest cell side at the centre."""
    coords = bundle.xyz
    m = p.manifold
    sides = [(hi - lo) / n for (lo, hi), n in zip(m.domain, bundle.info["shape"], strict=True)]
    h = float(np.max(np.sqrt(np.diagonal(m.metric_at(*p.at))) * sides))
    if p.width < h or np.linalg.norm(p.wavevector) * h > 1:
        warnings.warn(ResolutionWarning(
            f"the packet is poorly resolved: width {p.width:g}, 1/|k| = "
            f"{1 / np.linalg.norm(p.wavevector):.3g}, cells up to {h:.3g} across at its "
            "centre: raise the resolution"), stacklevel=3)
    if p.hopf:
        psi_pw, near = hopf_packet(p, peter_weyl_points(coords))
        amp = np.linalg.norm(psi_pw, axis=1)
        if not near.any():
            raise PacketError("the packet falls between the grid's nodes: refine the grid")
        root = int(np.argmax(amp))
        g = peter_weyl_gauge(bundle, p.manifold, near, root)
        psi = np.zeros_like(psi_pw)
        psi[near] = np.einsum("pab,pb->pa", su2_representation(p.spin, g[near]), psi_pw[near])
    else:
        amp, T, near = chart_packet(p, coords)
        if not near.any():
            raise PacketError("the packet falls between the grid's nodes: refine the grid")
        if p.spin.denominator == 2:
            T = _follow_lifts(bundle, T, near, int(np.argmax(np.abs(amp))))
        chi = coherent_state(p.spin, p.direction)
        psi = np.zeros((len(coords), p.dim), dtype=complex)
        psi[near] = amp[near, None] * (su2_representation(p.spin, T[near]) @ chi)
    flat = psi.reshape(-1)
    norm2 = float(np.sum(np.repeat(bundle.mass, p.dim) * np.abs(flat) ** 2))
    return flat / math.sqrt(norm2)

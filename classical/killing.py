"""Killing fields and the conserved charges of the spinning particle.

For a Killing field ξ (L_ξ g = 0, so ∇_a ξ_b = −∇_b ξ_a) the charge

    J_ξ = m v^a ξ_a − S^ab ∇_a ξ_b = m v·ξ − ½ Σ^ab ∇_a ξ_b = m v·ξ + ½ L^ab ∇_a ξ_b

(S the paper's spin, Σ = 2S the physical one, L = −Σ the body's angular momentum,
:mod:`curvedspin.classical.mechanics`) is conserved by Papapetrou's equations DS/dt = 0,
m Dv/dt = R(v, S) (:mod:`curvedspin.classical.papapetrou`). Derivation: dJ/dt =
m (Dv/dt)·ξ + m v^a v^c ∇_c ξ_a − S^ab v^c ∇_c∇_a ξ_b; the middle term vanishes by
antisymmetry, and a Killing field has ∇_c∇_a ξ_b = R_dcab ξ^d (the second derivative of a
Killing field is fixed by the curvature), so the last term is the curvature force on ξ,
which cancels the first by the pair symmetry R_abcd = R_cdab — with coefficient exactly −1
on the paper's S in curvedspin's sign conventions (dθ = −ω∧θ, Ω = ½R θ∧θ). It is the
Souriau–Dixon charge p·ξ + ½L^ab∇_aξ_b with p the kinetic momentum and L the angular
momentum; the paper's S enters with −1, not the ½ its bracket (13) might suggest. Measured
(tests/physics/test_killing.py): the least-squares coefficient along trajectories on s3,
berger, s2xs1 and a formula metric is −0.500000 on Σ, and J is then constant to 1e-10.
In canonical variables m v_a = p_a − γ_acd S^cd (15), so J_ξ = p·ξ − γ_acd S^cd ξ^a −
S^ab ∇_a ξ_b.

Frame components: ξ_c = θ^c(ξ), ∇_a ξ_c = e_a(ξ_c) + γ_acb ξ_b with γ_acb = ω_cb(e_a)
(``Manifold.connection[a][c][b]``), from ∇_X e_b = ω^c_b(X) e_c.

Fields, in the chart's coordinates:

* s3 — the six generators of SO(4): q ↦ e^{t x} q and q ↦ q e^{t x}, x = i, j, k (ξ = x q,
  q x on the quaternion q = cos η e^{iξ₁} + sin η e^{iξ₂} j), pulled back through the
  Hopf map; berger — the four that preserve its squashed fibres: q x (three) and i q;
* s2xs1 — the rotations of the sphere and ∂_z; t3 — ∂_x, ∂_y, ∂_z;
* any other manifold — the coordinate fields ∂_i along which the metric does not change.

Every field is verified to satisfy Killing's equation at probe points before it is used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from .cache import per_manifold
from .errors import InputError
from .geometry import Manifold
from .symbolic import _simplify

__all__ = ["KillingField", "killing_fields", "killing_charges", "casimir", "spin_vector",
           "trajectory_invariants",
           "spin_from_vector", "KILLING_TOLERANCE"]

KILLING_TOLERANCE = 1e-9     # |L_ξ g| relative to |g||∂ξ|, at the probe points


@dataclass
class KillingField:
    """A Killing field ξ with its frame components and their covariant derivative."""

    label: str
    components: list          # ξ^i, sympy expressions in the coordinates
    frame: Callable[..., np.ndarray]       # u ↦ ξ_a (…, n)
    gradient: Callable[..., np.ndarray]    # u ↦ ∇_a ξ_b (…, n, n)


def _quaternion_fields(m: Manifold, which: tuple[str, ...]) -> list[tuple[str, list]]:
    """Killing fields of the Hopf chart from quaternion multiplications (see docstring)."""
    eta, x1, x2 = m.coords
    q = sp.Matrix([sp.cos(eta) * sp.cos(x1), sp.cos(eta) * sp.sin(x1),
                   sp.sin(eta) * sp.cos(x2), sp.sin(eta) * sp.sin(x2)])
    J = q.jacobian(sp.Matrix(m.coords))
    G = sp.simplify(J.T * J)

    def prod(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
        w1, i1, j1, k1 = a
        w2, i2, j2, k2 = b
        return sp.Matrix([w1 * w2 - i1 * i2 - j1 * j2 - k1 * k2,
                          w1 * i2 + i1 * w2 + j1 * k2 - k1 * j2,
                          w1 * j2 - i1 * k2 + j1 * w2 + k1 * i2,
                          w1 * k2 + i1 * j2 - j1 * i2 + k1 * w2])

    units = {"i": sp.Matrix([0, 1, 0, 0]), "j": sp.Matrix([0, 0, 1, 0]),
             "k": sp.Matrix([0, 0, 0, 1])}
    out = []
    for tag in which:
        side, unit = tag.split(":")
        v = prod(units[unit], q) if side == "left" else prod(q, units[unit])
        comps = G.LUsolve(J.T * v)
        out.append((f"{side} {unit}", [_simplify(c) for c in comps]))
    return out


def _catalogue_fields(m: Manifold) -> list[tuple[str, list]] | None:
    if m.dim == 3 and m.name == "s3":
        return _quaternion_fields(m, tuple(f"{s}:{u}" for s in ("left", "right")
                                           for u in "ijk"))
    if m.dim == 3 and m.name == "berger":
        return _quaternion_fields(m, ("right:i", "right:j", "right:k", "left:i"))
    if m.dim == 3 and m.name == "s2xs1":
        th, ph, _ = m.coords
        cot = sp.cos(th) / sp.sin(th)
        return [("rotation x", [-sp.sin(ph), -cot * sp.cos(ph), 0]),
                ("rotation y", [sp.cos(ph), -cot * sp.sin(ph), 0]),
                ("rotation z", [0, 1, 0]), ("translation z", [0, 0, 1])]
    return None


def _coordinate_fields(m: Manifold) -> list[tuple[str, list]]:
    """∂_i for every coordinate the metric does not depend on (exactly, symbolically)."""
    out = []
    for i, u in enumerate(m.coords):
        if all(_simplify(sp.diff(g, u)) == 0 for g in m.metric):
            comps = [sp.S.One if k == i else sp.S.Zero for k in range(m.dim)]
            out.append((f"d/d{u}", comps))
    return out


def _lie_derivative_check(m: Manifold, label: str, comps: list) -> None:
    """Refuse a field that is not Killing: L_ξ g_ij at the manifold's probe points."""
    g, u, n = m.metric, m.coords, m.dim
    L = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            L[i, j] = sum((comps[k] * sp.diff(g[i, j], u[k]) + g[k, j] * sp.diff(comps[k], u[i])
                           + g[i, k] * sp.diff(comps[k], u[j]) for k in range(n)), sp.S.Zero)
    pts = _probe(m)
    f = sp.lambdify(u, list(L), modules="numpy")
    vals = np.array([np.broadcast_to(np.asarray(v, float), pts.shape[:1])
                     for v in f(*pts.T)])
    scale = 1.0 + float(np.max(np.abs(m.metric_at(*pts.T))))
    if np.max(np.abs(vals)) > KILLING_TOLERANCE * scale:
        raise InputError(f"{label} is not a Killing field of {m.name or 'this manifold'} "
                         f"(|L_xi g| = {np.max(np.abs(vals)):.2e})")


def _probe(m: Manifold) -> np.ndarray:
    rng = np.random.default_rng(11)
    lo = np.array([a for a, _ in m.domain])
    hi = np.array([b for _, b in m.domain])
    return lo + (hi - lo) * (0.1 + 0.8 * rng.random((64, m.dim)))


def _evaluators(m: Manifold, comps: list) -> tuple[Callable, Callable]:
    n, u = m.dim, m.coords
    e, E, gam = m.coframe, m.frame, m.connection
    xi = [_simplify(sum((e[c, i] * comps[i] for i in range(n)), sp.S.Zero)) for c in range(n)]
    grad = [[sum((E[i, a] * sp.diff(xi[c], u[i]) for i in range(n)), sp.S.Zero)
             + sum((gam[a][c][b] * xi[b] for b in range(n)), sp.S.Zero)
             for c in range(n)] for a in range(n)]
    f_xi = sp.lambdify(u, xi, modules="numpy", cse=True)
    f_grad = sp.lambdify(u, [x for row in grad for x in row], modules="numpy", cse=True)

    def frame(*x: np.ndarray) -> np.ndarray:
        x = np.broadcast_arrays(*[np.asarray(v, float) for v in x])
        return np.stack([np.broadcast_to(np.asarray(v, float), x[0].shape)
                         for v in f_xi(*x)], -1)

    def gradient(*x: np.ndarray) -> np.ndarray:
        x = np.broadcast_arrays(*[np.asarray(v, float) for v in x])
        vals = np.stack([np.broadcast_to(np.asarray(v, float), x[0].shape)
                         for v in f_grad(*x)], -1)
        return vals.reshape(*x[0].shape, n, n)

    return frame, gradient


@per_manifold
def killing_fields(m: Manifold) -> list[KillingField]:
    """The Killing fields curvedspin knows for ``m`` (module docstring), each verified."""
    fields = _catalogue_fields(m)
    if fields is None:
        fields = _coordinate_fields(m) if m.domain is not None else []
    out = []
    for label, comps in fields:
        _lie_derivative_check(m, label, comps)
        frame, gradient = _evaluators(m, comps)
        out.append(KillingField(label, comps, frame, gradient))
    return out


def killing_charges(m: Manifold, coords: np.ndarray, velocity: np.ndarray,
                    spin: np.ndarray, mass: float = 1.0) -> np.ndarray:
    """J_ξ = m v·ξ − ½ Σ^ab ∇_a ξ_b (= m v·ξ − S^ab∇_aξ_b) for every Killing field:
    (T, count).

    ``coords`` (T, n), ``velocity`` (T, n) and ``spin`` (T, n, n, the physical Σ) in the
    chart's frame, as a :class:`~curvedspin.classical.trajectory.Trajectory` holds them.
    """
    fields = killing_fields(m)
    out = np.empty((len(coords), len(fields)))
    U = np.asarray(coords, float).T
    for k, f in enumerate(fields):
        xi, grad = f.frame(*U), f.gradient(*U)
        out[:, k] = (mass * np.einsum("ta,ta->t", velocity, xi)
                     - 0.5 * np.einsum("tab,tab->t", spin, grad))
    return out


def casimir(spin: np.ndarray) -> np.ndarray:
    """S_ab S^ab with the paper's S = Σ/2 (summed over all a, b): ½|s|² in 3D."""
    S = 0.5 * np.asarray(spin, float)
    return np.einsum("...ab,...ab->...", S, S)


def spin_vector(spin: np.ndarray) -> np.ndarray:
    """s_c = ½ ε_abc Σ_ab of a 3D spin tensor (…, 3, 3): Σ_12 = s_3."""
    sig = np.asarray(spin, float)
    return np.stack([sig[..., 1, 2], sig[..., 2, 0], sig[..., 0, 1]], -1)


def spin_from_vector(s: np.ndarray) -> np.ndarray:
    """Σ_ab = ε_abc s_c (the inverse of :func:`spin_vector`)."""
    s = np.asarray(s, float)
    out = np.zeros((*s.shape[:-1], 3, 3))
    out[..., 1, 2], out[..., 2, 0], out[..., 0, 1] = s[..., 0], s[..., 1], s[..., 2]
    return out - np.swapaxes(out, -1, -2)


def trajectory_invariants(traj) -> dict:
    """The invariants along a trajectory and their largest relative drift.

    ``energy`` (17), ``casimir`` (S_ab S^ab, paper's S) and one charge per Killing field
    (``killing``, labelled by ``killing_fields``), each as its value at t = 0 and its
    ``max_drift``: max_t |X(t) − X(0)| over a scale — |X(0)| for the energy and the
    Casimir (absolute if zero), and for a charge the largest magnitude of its two terms
    along the trajectory, m|v||ξ| + ½|Σ||∇ξ| (a charge may vanish while its terms do not).
    ``max_drift`` at the top level is the largest of them all.
    """
    M = traj.manifold
    E = np.asarray(traj.energy, float)
    C = casimir(traj.spin)
    fields = killing_fields(M)
    K = killing_charges(M, traj.coords, traj.velocity, traj.spin, traj.mass)
    U = np.asarray(traj.coords, float).T
    speed = np.linalg.norm(traj.velocity, axis=-1)
    sig = np.linalg.norm(np.asarray(traj.spin, float), axis=(-2, -1))

    def drift(x: np.ndarray, scale: float) -> float:
        return float(np.max(np.abs(x - x[0])) / scale) if scale > 0 else float(
            np.max(np.abs(x - x[0])))

    k_drift = []
    for k, f in enumerate(fields):
        terms = (traj.mass * speed * np.linalg.norm(f.frame(*U), axis=-1)
                 + 0.5 * sig * np.linalg.norm(f.gradient(*U), axis=(-2, -1)))
        k_drift.append(drift(K[:, k], float(np.max(terms))))
    drifts = {"energy": drift(E, abs(float(E[0]))), "casimir": drift(C, abs(float(C[0]))),
              "killing": k_drift}
    return {"energy": float(E[0]), "casimir": float(C[0]),
            "killing": [float(x) for x in K[0]], "killing_fields": [f.label for f in fields],
            "drift": drifts,
            "max_drift": max([drifts["energy"], drifts["casimir"], *k_drift])}

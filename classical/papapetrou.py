"""The second-order (Papapetrou) form of the motion: m Dv/dt = R(v, S), DS/dt = 0.

In the orthonormal frame, with v^a = e^a_i ẋ^i and the paper's S_ab = Σ_ab/2
(:mod:`curvedspin.classical.mechanics`),

    ẋ^i = e_a^i v^a,
    m Dv^a/dt = m (v̇^a + γ_cab v^c v^b) = R_abcd v^b S^cd,
    DS_ab/dt  = Ṡ_ab + v^c (γ_cad S_db + γ_cbd S_ad) = 0,

(D the Levi-Civita derivative along the path, ∇e_b = ω^a_b e_a.) This module builds these
equations from the connection and the Riemann tensor alone — not from the Hamiltonian — so
that their agreement with :mod:`curvedspin.classical.mechanics` is a test of the paper's claim.

On a surface R_abcd S^cd = s R_ab12 = s K ε_ab (S^12 = s/2), so the force is

    m Dv/dt = −s K J v,     J the +90° rotation e_1 → e_2,

a charge s in the field B = K (DESIGN.md): |v| is conserved, and the path has the geodesic
curvature κ_g = −sK/(m|v|) (positive = turning toward Jv, counterclockwise seen from the side
e_1×e_2 points to). :func:`rotation_sense` exposes this sign for the quantum side.

External fields (:mod:`curvedspin.classical.fields`) add −qB J v − ∇V to m Dv/dt, so that
κ_g = −(sK + qB)/(m|v|): :func:`rotation_sense` and :func:`geodesic_curvature` take the charge
and the field too.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property

import numpy as np
import sympy as sp

from .cache import per_manifold
from .geometry import Manifold
from .mechanics import (
    MechanicsError,
    _call_state,
    _VectorFunction,
    paper_spin,
    physical_spin,
    spin_pairs,
)

__all__ = ["PapapetrouSystem", "papapetrou_system", "rotation_sense", "geodesic_curvature",
           "grad_curvature_drift"]


def rotation_sense(spin: float, curvature: float = 1.0, charge: float = 0.0,
                   field: float = 0.0) -> int:
    """The sense in which the velocity turns, seen from the side e_1×e_2 points to.

    +1 counterclockwise (toward Jv), −1 clockwise, 0 straight (geodesic): the sign of
    κ_g = −(sK + qB)/(m|v|) (:mod:`curvedspin.classical.fields`: a charge q in the field B,
    dA = B θ¹∧θ², adds to the spin's curvature charge). On the unit sphere (K = 1, e_1×e_2
    outward) s > 0 turns clockwise as seen from outside, and so does qB > 0.
    """
    return int(-np.sign(spin * curvature + charge * field))


def geodesic_curvature(spin: float, curvature: float, speed: float, mass: float = 1.0,
                       charge: float = 0.0, field: float = 0.0) -> float:
    """κ_g = −(sK + qB)/(m|v|) of the path (signed: positive turns toward J v)."""
    return -(spin * curvature + charge * field) / (mass * speed)


def grad_curvature_drift(manifold: Manifold, coords: Sequence[float], spin: float,
                         speed: float, mass: float = 1.0) -> np.ndarray:
    """The guiding-centre drift velocity (frame components) of a spinning particle on a surface.

    The force −sKJv is that of a charge s in a magnetic field B = K normal to the surface, so the
    guiding centre of the small gyration (radius r_L = m|v|/|sK|, frequency sK/m) drifts like a
    charge in a weak field gradient (the ∇B drift):

        v_d = (m |v|² / (2 s K²)) J ∇K,      ∇K = e_a(K) e_a,

    along the level lines of K. Derivation (locally flat, K = K_0 + r·∇K): the unperturbed
    gyration has r = (m/(sK_0)) J v about the centre, so the force −s(r·∇K) J v averages to
    ⟨F⟩ = −(m|v|²/(2K_0)) ∇K (⟨(a·w) a⟩ = |a|² w/2 for a uniformly rotating a), and a
    constant force drifts the centre at v_d = −J⟨F⟩/(sK_0) (from 0 = ⟨F⟩ − sK_0 J v_d).
    Higher gradients of K and the curvature of the metric itself enter at relative order
    r_L²/L² and K r_L² (L the scale of K), so this is the small-speed limit. On the torus
    (R, r) ∇K lies along e_1 (poloidal) and the drift along e_2, i.e. along φ; it reverses
    with s → −s.
    """
    if manifold.dim != 2:
        raise MechanicsError("the guiding-centre drift formula is for surfaces")
    u = [float(c) for c in coords]
    K = float(manifold.gaussian_curvature_at(*u))
    grad = _frame_gradient(manifold)(*u)
    Jgrad = np.array([-grad[1], grad[0]])
    return mass * speed**2 / (2 * spin * K**2) * Jgrad


@per_manifold
def _frame_gradient(manifold: Manifold) -> Callable[..., np.ndarray]:
    """u ↦ (e_a(K))_a, lambdified once per manifold."""
    K, E, u = manifold.gaussian_curvature, manifold.frame, manifold.coords
    exprs = [sum((E[i, a] * sp.diff(K, u[i]) for i in range(2)), sp.S.Zero)
             for a in range(2)]
    return _VectorFunction(u, exprs)


class PapapetrouSystem:
    """The first-order system for the state ``z = (x^i, v^a, S_ab for a < b)``.

    S is in the paper's normalisation (S = Σ/2); the state layout matches
    :class:`curvedspin.classical.mechanics.PhaseSpace` with p replaced by the frame velocity v.
    """

    def __init__(self, manifold: Manifold) -> None:
        n = manifold.dim
        self.manifold = manifold
        self.dim = n
        self.x: tuple[sp.Symbol, ...] = manifold.coords
        self.v: tuple[sp.Symbol, ...] = tuple(sp.Symbol(f"v_{a + 1}", real=True)
                                             for a in range(n))
        self.pairs = spin_pairs(n)
        self.S: tuple[sp.Symbol, ...] = tuple(sp.Symbol(f"S_{a + 1}{b + 1}", real=True)
                                             for a, b in self.pairs)
        self.mass_symbol = sp.Symbol("m", positive=True)
        self.state_size = 2 * n + len(self.pairs)

    @property
    def state_symbols(self) -> tuple[sp.Symbol, ...]:
        return self.x + self.v + self.S

    @cached_property
    def spin_matrix(self) -> sp.Matrix:
        n = self.dim
        S = sp.zeros(n, n)
        for sym, (a, b) in zip(self.S, self.pairs, strict=True):
            S[a, b], S[b, a] = sym, -sym
        return S

    @cached_property
    def equations(self) -> tuple[sp.Expr, ...]:
        """(ẋ^i, v̇^a, Ṡ_ab) as sympy expressions (see the module docstring)."""
        M, n, v, S, m = self.manifold, self.dim, self.v, self.spin_matrix, self.mass_symbol
        E, gam, R = M.frame, M.connection, M.riemann
        rng = range(n)
        xdot = [sum((E[i, a] * v[a] for a in rng), sp.S.Zero) for i in rng]
        vdot = [-sum((gam[c][a][b] * v[c] * v[b] for c in rng for b in rng), sp.S.Zero)
                + sum((R[a][b][c][d] * v[b] * S[c, d] for b in rng for c in rng for d in rng),
                      sp.S.Zero) / m
                for a in rng]
        Sdot = [-sum((v[c] * (gam[c][a][d] * S[d, b] + gam[c][b][d] * S[a, d])
                      for c in rng for d in rng), sp.S.Zero)
                for a, b in self.pairs]
        return tuple(xdot + vdot + Sdot)

    @cached_property
    def _rhs(self) -> Callable[..., np.ndarray]:
        return _VectorFunction(self.state_symbols + (self.mass_symbol,), self.equations)

    def rhs(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        """ż at the state z (shape ``(size,)`` or ``(size, k)``)."""
        return _call_state(self._rhs, z, mass)

    def energy(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        """m|v|²/2."""
        n = self.dim
        z = np.asarray(z, dtype=float)
        return 0.5 * mass * np.sum(z[n:2 * n] ** 2, axis=0)

    def state(self, coords: Sequence[float], velocity: Sequence[float],
              spin: float | np.ndarray, mass: float = 1.0) -> np.ndarray:
        """The state z from a point, the frame velocity v^a and the physical spin."""
        return np.concatenate([np.asarray(coords, float), np.asarray(velocity, float),
                               paper_spin(spin, self.dim)])

    def velocity(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        """The frame velocity at the state(s) z (shape ``(size,)`` or ``(k, size)``)."""
        n = self.dim
        return np.asarray(z, dtype=float)[..., n:2 * n]

    def spin(self, z: np.ndarray) -> np.ndarray:
        """The physical spin tensor Σ_ab = 2 S_ab at the state(s) z."""
        return physical_spin(np.asarray(z, dtype=float)[..., 2 * self.dim:], self.dim)


@per_manifold
def papapetrou_system(manifold: Manifold) -> PapapetrouSystem:
    """The (cached) :class:`PapapetrouSystem` of ``manifold``."""
    return PapapetrouSystem(manifold)

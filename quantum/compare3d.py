"""Quantum against classical on the round S³: the spinning top and its ensemble.

:func:`compare_space` launches the spin-coherent packet of :mod:`~.evolution3d`
(:func:`~.evolution3d.evolve_space_packet`, by default the exact Peter–Weyl propagation) and the
classical tangent rigid body of :func:`curvedspin.classical.trajectory.integrate` (Papapetrou
form) from the same point, heading and spin, and returns a :class:`SpaceComparison`.

Conventions.

* **Positions** are points of R⁴ (the chart's Hopf embedding X = R·hopf(u), the one both sides
  use): the quantum centroid ⟨X⟩ lies inside the sphere and is projected radially,
  R·⟨X⟩/|⟨X⟩|; so is the ensemble's (weighted) mean position. Distances are chordal in R⁴.
* **Spins** are compared in the global invariant frame F of the Peter–Weyl basis
  (``spin_frame`` "right-invariant" of :class:`~.evolution3d.SpaceEvolutionResult`): the
  classical spin vector is taken to R⁴ along the orbit (chart frame vectors) and expressed
  there in F (:func:`invariant_frame`; least squares, exact: both span the tangent space).
* **Sign and size of the spin.** The fibre generators are J with Σ^bc = ε_bcd J_d, and the
  classical spin vector s (Σ_ab = ε_abc s_c, :func:`~curvedspin.classical.killing.spin_vector`)
  is *minus* the body's angular momentum: s ↔ −ħJ (docs/physics.md, "In n dimensions").
  The single orbit therefore starts with s = −jħ n̂: the force of Papapetrou's equation is
  linear in s, so Ehrenfest's theorem pairs it with ⟨Ŝ⟩ = jħ n̂ of the coherent state
  (not √(j(j+1))ħ, the length of the operator vector). Measured: with s = +jħn̂ the orbit
  bends the wrong way (j = 2, k = 10, w = 0.2 on the unit S³: 0.30 R off the packet after a
  fifth of a period, against 0.09 R with −jħn̂). The classical spins reported here are in
  the quantum convention: ``classical_spin`` and ``ensemble_spin`` are −s (in F).
* **The ensemble** is drawn from the packet's Wigner function in position and momentum:
  normal coordinates ξ ~ N(0, w²) per frame direction at the centre, weighted by the volume
  element (sin r/r)² (r = |ξ|/R) so that weighted means are over the packet's density; the
  packet's local kinetic momentum at exp(ξ) (:func:`local_momentum`: the gradient of its
  phase k·ξ, k_∥ + (r/sin r)k_⊥, plus the radial gauge's −(s × ξ̂) tan(r/2)/R, the 3D form
  of the surfaces' −(ħsK/2)Jξ of :mod:`~.ensembles`; equal to the packet's current
  ħ Im(ψ†Dψ)/|ψ|² to 1e-7 at j = 8, and with the sign 0 or −1 the j = 2 ensemble ends 2× or
  3× farther from the packet) plus ħη, η ~ N(0, 1/(4w²)) per direction. Each member is
  placed on the great circle exp(ξ), its momentum and spin transported along it (exact).
* **The spins** (``spin_distribution``): ``"twa"`` (default), the truncated-Wigner
  Gaussian — transverse components N(0, jħ²/2) (the coherent state's ⟨J_x²⟩ = j/2) lifted
  onto the sphere of the Casimir radius √(j(j+1))ħ (the fraction e^{−(j+1)} beyond it onto
  its equator): ⟨s_∥²⟩ = j²ħ² as well, mean ≈ jħ n̂ (7.99 at j = 8); or ``"husimi"``, the Q
  function ((1 + n̂·m̂)/2)^{2j} (exact: cos θ = 2u^{1/(2j+1)} − 1) with the length (j+1)ħ:
  the exact mean jħ n̂, but twice the quantum transverse variance, (j+1)(2j+1)/(2j+3)ħ²
  (``spin_length="j"`` biases the mean by j/(j+1)). The spins' spread tilts the members'
  orbits, which the mean orbit feels at second order: the Husimi excess is an O(ħ) error at
  fixed jħ. Measured (unit S³, ħk = 8, w = 0.3√ħ, one period, 16,384 members), jħ = 2 at
  ħ = 1 → ½: Husimi 0.109 → 0.045 R and 0.27 → 0.093 rad, TWA 0.037 → 0.009 R and
  0.018 → 0.004 rad, O(ħ²) (a Gaussian wrapped onto the sphere along great circles instead
  has 7 % less transverse variance and twice the spin error at j = 8; left in the plane,
  |s| fluctuating, 2.7×). The Stratonovich Wigner function is not positive here.
* **Integration.** Scrambled Sobol points in groups of four, (±ξ, ±η) × (φ, φ + π), keep
  the sampling noise low (a multiple of 4 members; at j = 8, 4,096 leave ~5 % noise in the
  distances, 16,384 ~2 %). All members are integrated at once in R⁴ (:func:`ensemble_orbits`:
  Papapetrou's equations on the round S³, DOP853, rtol 1e-10; equal to
  :func:`~curvedspin.classical.trajectory.integrate` to 1e-8, tested): 16,384 members over
  a period in ~5 s, where one integrate call took 0.05 s per member.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from curvedspin.classical.errors import InputError

__all__ = ["SpaceComparison", "compare_space", "space_wigner_ensemble", "ensemble_orbits",
           "local_momentum", "radial_transport", "invariant_frame", "COMPARE_SPACES",
           "SPIN_DISTRIBUTIONS", "SPIN_LENGTHS"]

COMPARE_SPACES = ("s3",)
SPIN_DISTRIBUTIONS = ("twa", "husimi")
SPIN_LENGTHS = ("j+1", "j")
_PERMS4 = [(p, round(np.linalg.det(np.eye(4)[list(p)])))
           for p in __import__("itertools").permutations(range(4))]     # (ijkl, ε_ijkl)


@dataclass
class SpaceComparison:
    """The packet against the classical top and its ensemble on a Hopf space (module doc).

    Arrays at ``t`` (N,): positions (N, 4) in R⁴, spins (N, 3) in the invariant frame F in
    the quantum convention (ħ⟨J⟩ and −s), distances (N,) chordal, angles (N,) in radians.
    """

    t: np.ndarray
    quantum_xyz: np.ndarray
    quantum_centroid: np.ndarray
    classical_xyz: np.ndarray
    ensemble_xyz: np.ndarray
    quantum_spin: np.ndarray
    classical_spin: np.ndarray
    ensemble_spin: np.ndarray
    distance: np.ndarray
    distance_ensemble: np.ndarray
    spin_angle: np.ndarray
    spin_angle_ensemble: np.ndarray
    norm: np.ndarray
    energy: np.ndarray
    period_classical: float | None
    ensemble_size: int
    info: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    def _first_period(self) -> np.ndarray:
        T = self.period_classical
        if T is None or T >= self.t[-1]:
            return np.ones(len(self.t), bool)
        return self.t <= T + 0.5 * (self.t[1] - self.t[0])

    def summary(self) -> dict:
        """The JSON summary (ensemble values None without an ensemble)."""
        fp = self._first_period()

        def top(x: np.ndarray) -> float | None:
            return float(np.max(x)) if self.ensemble_size else None

        return {
            "max_distance_first_period": float(np.max(self.distance[fp])),
            "max_distance_ensemble_first_period": top(self.distance_ensemble[fp]),
            "max_spin_angle_first_period": float(np.max(self.spin_angle[fp])),
            "max_spin_angle_ensemble_first_period": top(self.spin_angle_ensemble[fp]),
            "period_classical": self.period_classical,
            "first_period_covered": bool(self.period_classical is not None
                                         and self.period_classical <= self.t[-1]),
            "max_distance": float(np.max(self.distance)),
            "max_distance_ensemble": top(self.distance_ensemble),
            "max_spin_angle": float(np.max(self.spin_angle)),
            "max_spin_angle_ensemble": top(self.spin_angle_ensemble),
            "final_distance": float(self.distance[-1]),
            "final_distance_ensemble": top(self.distance_ensemble[-1:]),
            "norm_drift": float(np.max(np.abs(self.norm - self.norm[0]))),
            "ensemble_size": int(self.ensemble_size),
            "distance_kind": "chordal (R⁴)",
            "spin_frame": "right-invariant",
            "spin_convention": "hbar<J> = -s (classical spin vector s)",
            **self.info,
            "timings": {k: round(v, 6) for k, v in self.timings.items()},
        }

    def to_dict(self) -> dict:
        """The JSON summary of ``curvedspin compare --space`` (its keys are a contract)."""
        return self.summary()

    def arrays(self) -> dict:
        """npz-ready arrays (their keys are a contract for scripts)."""
        return {"t": self.t, "quantum_xyz": self.quantum_xyz,
                "quantum_centroid": self.quantum_centroid, "classical_xyz": self.classical_xyz,
                "ensemble_xyz": self.ensemble_xyz, "quantum_spin": self.quantum_spin,
                "classical_spin": self.classical_spin, "ensemble_spin": self.ensemble_spin,
                "distance": self.distance, "distance_ensemble": self.distance_ensemble,
                "spin_angle": self.spin_angle, "spin_angle_ensemble": self.spin_angle_ensemble,
                "norm": self.norm, "energy": self.energy}

    def save(self, path: str | Path) -> None:
        """Write :meth:`arrays` to ``path`` (.npz), atomically."""
        from curvedspin.files import save_npz

        save_npz(Path(path), self.arrays())


# ------------------------------------------------------------------------- the frame F
def invariant_frame(radius: float, eps: float, X: np.ndarray) -> np.ndarray:
    """The R⁴ vectors (…, 4, 3) of the invariant frame F_b (orthonormal in the space's
    metric) at points X (…, 4) of the sphere of radius R: F_b = −R c_b (r̄ x_b r) p,
    p = X/|X| (:func:`~.packets3d.hopf_frame_rotation`)."""
    from .packets3d import _R_PHI, _UNITS
    from .peter_weyl import frame_scales
    from .spin import quaternion_conjugate, quaternion_multiply

    c = frame_scales(radius, eps)
    X = np.asarray(X, float)
    p = X / np.linalg.norm(X, axis=-1, keepdims=True)
    axes = quaternion_multiply(quaternion_multiply(quaternion_conjugate(_R_PHI), _UNITS),
                               _R_PHI)                                  # (3, 4)
    F = -radius * c[:, None] * quaternion_multiply(axes, p[..., None, :])   # (…, 3, 4)
    return np.swapaxes(F, -1, -2)


def _to_frame(F: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Components in F (…, 4, 3) of tangent vectors v (…, 4) (least squares: exact)."""
    G = np.einsum("...ia,...ib->...ab", F, F)
    return np.linalg.solve(G, np.einsum("...ia,...i->...a", F, v)[..., None])[..., 0]


def _spin_r4(traj) -> np.ndarray:
    """The classical spin vector s along a trajectory, in R⁴ (T, 4)."""
    from curvedspin.classical.charts import atlas
    from curvedspin.classical.killing import spin_vector

    E = atlas(traj.manifold).chart(0).frame_vectors(traj.coords)
    return np.einsum("kia,ka->ki", E, spin_vector(traj.spin))


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    cos = np.sum(a * b, -1) / np.maximum(na * nb, 1e-300)
    sin = np.linalg.norm(np.cross(a, b), axis=-1) / np.maximum(na * nb, 1e-300)
    return np.arctan2(sin, cos)


# ----------------------------------------------------------------------------- ensemble
@dataclass
class SpaceEnsemble:
    """Initial conditions: chart coordinates (N, 3), frame velocities (N, 3) and spin
    vectors s (N, 3) in the chart frame at each point; ``xyz`` (N, 4) and the same velocities
    and spins as vectors of R⁴, ``velocity_xyz`` and ``spin_xyz`` (N, 4); ``weights`` (N,)
    summing to 1 (ensemble means are weighted)."""

    coords: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    xyz: np.ndarray
    weights: np.ndarray
    velocity_xyz: np.ndarray
    spin_xyz: np.ndarray


def _sobol(n: int, dim: int, seed: int) -> np.ndarray:
    import warnings

    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.clip(qmc.Sobol(dim, scramble=True, seed=seed).random(n), 1e-12, 1 - 1e-12)


def _basis_about(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _spin_polar(j: float, u: np.ndarray, distribution: str, spin_length: str
                ) -> tuple[np.ndarray, float]:
    """(polar angle θ of m̂ about n̂ (N,), length |s|/ħ) from uniform numbers u (module doc):
    TWA on the Casimir sphere, or the Husimi function with its length."""
    if distribution == "twa":       # |s_⊥| Rayleigh (σ² = j/2), lifted onto the sphere
        length = math.sqrt(j * (j + 1))
        return np.arcsin(np.minimum(math.sqrt(j / 2) * np.sqrt(-2 * np.log1p(-u)) / length,
                                    1.0)), length
    cos_t = 2 * u ** (1 / (2 * j + 1)) - 1
    return np.arccos(np.clip(cos_t, -1, 1)), j + 1 if spin_length == "j+1" else j


def local_momentum(xi: np.ndarray, wavevector: np.ndarray, s: np.ndarray, radius: float,
                   hbar: float = 1.0) -> np.ndarray:
    """The packet's local mean kinetic momentum at exp(ξ) (N, 3), in the centre's frame
    (parallel transport along the radial geodesic, as the fibre's gauge): ħ∇(k·ξ) =
    ħ(k_∥ + (r/sin r) k_⊥) and the radial gauge's −(s × ξ̂) tan(r/2)/R (exact on S³: equal
    to ħ Im(ψ†Dψ)/|ψ|² of the packet to 1e-7, tests/physics/test_compare3d.py)."""
    L = np.linalg.norm(xi, axis=1)
    uhat = xi / np.maximum(L, 1e-300)[:, None]
    r = L / radius
    stretch = np.where(r > 0, r / np.maximum(np.sin(r), 1e-300), 1.0)
    k_par = (uhat @ wavevector)[:, None] * uhat
    k_loc = k_par + stretch[:, None] * (wavevector - k_par)
    return hbar * k_loc - np.cross(s, uhat) * (np.tan(r / 2) / radius)[:, None]


def radial_transport(radius: float, X0: np.ndarray, E0: np.ndarray, xi: np.ndarray
                     ) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """(points exp(ξ) (N, 4), transport): ξ (N, 3) in the orthonormal frame E0 (4, 3) at
    X0, and the map taking frame vectors w (N, 3) at X0 to R⁴ vectors at exp(ξ) along the
    great circle (exact)."""
    L = np.linalg.norm(xi, axis=1)
    d = (xi / np.maximum(L, 1e-300)[:, None]) @ E0.T                        # (N, 4)
    c, sn = np.cos(L / radius)[:, None], np.sin(L / radius)[:, None]

    def transport(w: np.ndarray) -> np.ndarray:
        W = w @ E0.T
        along = np.sum(W * d, 1)[:, None]
        return W - along * d + along * (c * d - sn * X0 / radius)

    return c * X0 + radius * sn * d, transport


def space_wigner_ensemble(manifold, spin: Fraction, at: Sequence[float],
                          wavevector: Sequence[float], direction: Sequence[float],
                          width: float, size: int, *, seed: int = 0, hbar: float = 1.0,
                          mass: float = 1.0, spin_distribution: str = "twa",
                          spin_length: str | None = None) -> SpaceEnsemble:
    """``size`` members drawn from the packet's Wigner function in position and momentum and
    from its spin's TWA or Husimi distribution (module docstring); ``spin_length`` (Husimi
    only) ``"j+1"`` (default) or ``"j"``. Vectors in the chart frame at each member's point
    and in R⁴."""
    from scipy.special import ndtri

    from curvedspin.classical.charts import atlas

    if int(size) != size or size < 2:
        raise InputError(f"the ensemble needs at least 2 members, got {size}",
                         params=("ensemble",))
    spin_length = _check_spin_options(spin_distribution, spin_length)
    j = float(spin)
    R = float(manifold.params["radius"])
    quarter = (int(size) + 3) // 4
    u = _sobol(quarter, 8, seed)
    g = ndtri(u[:, :6])
    xi, eta = width * g[:, :3], g[:, 3:] / (2 * width)
    theta, length = _spin_polar(j, u[:, 6], spin_distribution, spin_length) if j > 0 else (
        np.zeros(quarter), 0.0)
    phi = 2 * math.pi * u[:, 7]
    # groups of four: (±ξ, ±η) × (φ, φ + π) cancel the linear terms and their products
    xi, eta = np.vstack([xi, -xi, xi, -xi])[:size], np.vstack([eta, -eta, eta, -eta])[:size]
    theta = np.tile(theta, 4)[:size]
    phi = np.r_[phi, phi, phi + math.pi, phi + math.pi][:size]
    n = np.asarray(direction, float) / np.linalg.norm(direction)
    e1, e2 = _basis_about(n)
    m_hat = (np.cos(theta)[:, None] * n + np.sin(theta)[:, None]
             * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    s0 = -hbar * length * m_hat                                   # s ↔ −ħJ
    v0 = (local_momentum(xi, np.asarray(wavevector, float), s0, R, hbar) + hbar * eta) / mass
    # importance weights: the packet's density in normal coordinates is
    # exp(−|ξ|²/(2w²)) (sin r / r)² (the volume element), the samples' exp(−|ξ|²/(2w²))
    r = np.linalg.norm(xi, axis=1) / R
    weights = np.where(r > 0, (np.sin(r) / np.maximum(r, 1e-300)) ** 2, 1.0)
    weights = weights / np.sum(weights)
    chart = atlas(manifold).chart(0)
    X, transport = radial_transport(R, chart.embed(np.asarray(at, float)),
                                    chart.frame_vectors(np.asarray(at, float)), xi)
    V, S = transport(v0), transport(s0)
    U = np.array([chart.coords_of(x) for x in X])
    to = np.linalg.pinv(chart.frame_vectors(U))
    return SpaceEnsemble(U, np.einsum("kai,ki->ka", to, V), np.einsum("kai,ki->ka", to, S),
                         X, weights, V, S)


def _check_spin_options(distribution: str, spin_length: str | None) -> str | None:
    if distribution not in SPIN_DISTRIBUTIONS:
        raise InputError(f"spin_distribution must be one of {', '.join(SPIN_DISTRIBUTIONS)}")
    if distribution == "twa":
        if spin_length not in (None, "casimir"):
            raise InputError("the TWA spins have the Casimir length √(j(j+1))ħ: "
                             "spin_length applies to the husimi distribution")
        return "casimir"
    if spin_length is None:
        return "j+1"
    if spin_length not in SPIN_LENGTHS:
        raise InputError(f"spin_length must be one of {', '.join(SPIN_LENGTHS)}")
    return spin_length


def _tangent_cross(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """c_l = ε_ijkl x_i a_j b_k (…, 4), i.e. c·y = det[x, a, b, y]: the cross product of the
    tangent vectors a, b at the unit vector x (right-handed where det[x, e1, e2, e3] > 0)."""
    c = np.zeros(np.broadcast_shapes(x.shape, a.shape, b.shape))
    for (i, j, k, l), sign in _PERMS4:
        c[..., l] += sign * x[..., i] * a[..., j] * b[..., k]
    return c


def ensemble_orbits(manifold, at: Sequence[float], X: np.ndarray, V: np.ndarray,
                    S: np.ndarray, times: np.ndarray, *, mass: float = 1.0,
                    rtol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Positions and spins (T, N, 4) in R⁴ of tops on the round S³ of radius R started at
    X, V, S (N, 4), all integrated at once (DOP853): Papapetrou's m Dv/dt = (v × s)/R²,
    Ds/dt = 0 embedded, Ẍ = (v × s)/(mR²) − |v|²X/R², Ṡ = −(s·v)X/R², the cross product
    oriented as the chart frame at ``at`` (agrees with
    :func:`~curvedspin.classical.trajectory.integrate` to 1e-9, tested)."""
    from scipy.integrate import solve_ivp

    from curvedspin.classical.charts import atlas

    R = float(manifold.params["radius"])
    chart = atlas(manifold).chart(0)
    X0, E0 = chart.embed(np.asarray(at, float)), chart.frame_vectors(np.asarray(at, float))
    sign = float(np.sign(np.linalg.det(np.column_stack([X0 / R, E0]).T)))
    N = len(X)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        x, v, s = y.reshape(3, N, 4)
        acc = (sign * _tangent_cross(x / R, v, s) / (mass * R**2)
               - np.sum(v * v, 1)[:, None] * x / R**2)
        return np.concatenate([v, acc, -np.sum(s * v, 1)[:, None] * x / R**2]).ravel()

    times = np.asarray(times, float)
    sol = solve_ivp(rhs, (times[0], times[-1]), np.concatenate([X, V, S]).ravel(),
                    method="DOP853", t_eval=times, rtol=rtol, atol=rtol * R)
    if not sol.success:
        raise InputError(f"the ensemble's orbits failed: {sol.message}")
    y = np.moveaxis(sol.y.reshape(3, N, 4, len(times)), -1, 0)
    return y[:, 0], y[:, 2]


# ------------------------------------------------------------------------------ compare
def compare_space(space: str = "s3", params: Mapping | None = None, *,
                  spin: str | float | Fraction, at: Sequence[float],
                  wavenumber: Sequence[float], spin_direction: Sequence[float] = (0, 0, 1),
                  width: float, t_end: float, samples: int = 101, ensemble: int = 1024,
                  seed: int = 0, hbar: float = 1.0, mass: float = 1.0, method: str = "spectral",
                  resolution: int | None = None, spin_distribution: str = "twa",
                  spin_length: str | None = None, quiet: bool = True,
                  progress=None) -> SpaceComparison:
    """The packet, the single classical top and its Wigner ensemble (module docstring).

    Parameters
    ----------
    space, params
        ``s3`` (the round sphere; its parameter ``radius``).
    spin, at, wavenumber, spin_direction, width
        The packet of :func:`~.evolution3d.evolve_space_packet`: j, the chart centre u0, the
        wave vector k and spin direction n̂ in the orthonormal chart frame at u0, the width.
    t_end, samples
        Observables at ``samples`` equal times from 0 to ``t_end``.
    ensemble, seed
        Members of the classical ensemble (0, or ≥ 2; a multiple of 4) and its Sobol seed.
    spin_distribution, spin_length
        The members' spins: ``"twa"`` (default: the truncated-Wigner Gaussian on the
        Casimir sphere) or ``"husimi"`` (Q function) with the length ``"j+1"`` ((j+1)ħ, its
        exact mean; default) or ``"j"`` (module docstring).
    hbar, mass
        Units; the classical speed is ħ|k|/m.
    method, resolution
        The quantum propagation: ``spectral`` (exact) or ``grid`` (with its resolution).
    """
    from curvedspin.classical.killing import spin_from_vector
    from curvedspin.classical.trajectory import TrajectoryError, integrate, measure_period

    from .evolution3d import evolve_space_packet
    from .packets3d import space_packet

    if space not in COMPARE_SPACES:
        raise InputError(f"compare --space supports {', '.join(COMPARE_SPACES)}, not "
                         f"{space!r}", params=("space",))
    if int(ensemble) != ensemble or ensemble < 0 or ensemble == 1:
        raise InputError(f"the ensemble needs 0 or at least 2 members, got {ensemble}",
                         params=("ensemble",))
    spin_length = _check_spin_options(spin_distribution, spin_length)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    q = evolve_space_packet(space, params, spin=spin, at=at, wavenumber=wavenumber,
                            spin_direction=spin_direction, width=width, t_end=t_end,
                            samples=samples, method=method, resolution=resolution,
                            hbar=hbar, mass=mass, quiet=quiet, progress=progress)
    timings["quantum_s"] = time.perf_counter() - t0
    p = space_packet(space, params, spin=spin, at=at, wavevector=wavenumber,
                     spin_direction=spin_direction, width=width)
    M, (R, eps) = p.manifold, p.radius_eps
    times = q.data["t"]
    t1 = time.perf_counter()
    try:
        tr = integrate(M, p.at, hbar * p.wavevector / mass,
                       spin_from_vector(-float(p.spin) * hbar * p.direction), float(t_end),
                       samples=len(times), form="papapetrou", mass=mass, rtol=1e-10, atol=1e-11)
    except TrajectoryError as exc:
        raise InputError(f"the classical orbit failed: {exc}") from None
    period = measure_period(tr)
    timings["classical_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    Xsum = np.full((len(times), 4), np.nan)
    Ssum = np.full((len(times), 3), np.nan)
    if ensemble:
        ens = space_wigner_ensemble(M, p.spin, p.at, p.wavevector, p.direction, width,
                                    int(ensemble), seed=seed, hbar=hbar, mass=mass,
                                    spin_distribution=spin_distribution,
                                    spin_length=spin_length)
        Xt, St = ensemble_orbits(M, p.at, ens.xyz, ens.velocity_xyz, ens.spin_xyz, times,
                                 mass=mass)
        Xsum = np.einsum("n,tni->ti", ens.weights, Xt)
        Ssum = np.einsum("n,tni->ti", ens.weights, _to_frame(invariant_frame(R, eps, Xt), St))
    timings["ensemble_s"] = time.perf_counter() - t2

    def on_sphere(X):
        return R * X / np.linalg.norm(X, axis=1, keepdims=True)

    qxyz = on_sphere(q.data["centroid"])
    exyz = on_sphere(Xsum)
    qspin = q.data["spin_expectation"]
    cspin = -_to_frame(invariant_frame(R, eps, tr.xyz), _spin_r4(tr))
    espin = -Ssum
    info = {"space": space, "params": p.params, "spin": str(p.spin),
            "wavevector": [float(x) for x in p.wavevector], "width": float(width),
            "at": [float(x) for x in p.at], "spin_direction": [float(x) for x in p.direction],
            "t_end": float(t_end), "samples": int(samples), "hbar": float(hbar),
            "mass": float(mass), "speed": float(hbar * np.linalg.norm(p.wavevector) / mass),
            "quantum_method": q.method, "dof": int(q.dof),
            "spin_length": spin_length, "spin_distribution": spin_distribution,
            "ensemble_integrator": "R⁴, all members at once (DOP853, rtol 1e-10)",
            "ensemble_mean_spin_length": (float(np.linalg.norm(espin[0])) if ensemble
                                          else None),
            **{k: v for k, v in q.info.items() if k != "spin_frame"}}
    timings["total_s"] = time.perf_counter() - t0
    return SpaceComparison(
        t=times, quantum_xyz=qxyz, quantum_centroid=q.data["centroid"], classical_xyz=tr.xyz,
        ensemble_xyz=exyz, quantum_spin=qspin, classical_spin=cspin, ensemble_spin=espin,
        distance=np.linalg.norm(qxyz - tr.xyz, axis=1),
        distance_ensemble=np.linalg.norm(qxyz - exyz, axis=1),
        spin_angle=_angle(qspin, cspin), spin_angle_ensemble=_angle(qspin, espin),
        norm=q.data["norm"], energy=q.data["energy"], period_classical=period,
        ensemble_size=int(ensemble), info=info, timings=timings)

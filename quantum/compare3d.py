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
  packet's local kinetic wavevector at exp(ξ) — the gradient of its phase k·ξ, k_∥ +
  (r/sin r)k_⊥, plus the radial gauge's −(s × ξ̂) tan(r/2)/R (exact on S³; the 3D form of the
  surfaces' −(ħsK/2)Jξ of :mod:`~.ensembles`) — plus ħη, η ~ N(0, 1/(4w²)) per direction.
  Each member is placed on the great circle exp(ξ), its momentum and spin transported along
  it (exact, in R⁴). Spin directions m̂ are drawn from the coherent state's Husimi (Q)
  function, Q(m̂) ∝ ((1 + n̂·m̂)/2)^{2j} — positive, and sampled exactly (cos θ =
  2u^{1/(2j+1)} − 1) — with length (j + 1)ħ: the Husimi mean of m̂ is j/(j + 1) n̂, so
  (j+1)ħ m̂ (the P-symbol of Ŝ, whose Q-average is the expectation value) gives the ensemble
  exactly the packet's mean spin jħ n̂. The length jħ would bias the mean spin, hence the
  spin-curvature force, by j/(j + 1) (20 % at j = 4: measured, it triples the early-time
  distance); ``spin_length="j"`` selects it for comparison. The spin's own Wigner function
  (Stratonovich, length √(j(j+1))ħ) is not positive for a coherent state, so it is not used.
  Scrambled Sobol points in groups of four, (±ξ, ±η) × (φ, φ + π), keep the sampling
  noise low (use a multiple of 4 for the size); every member is integrated by
  :func:`~curvedspin.classical.trajectory.integrate` (Papapetrou form, rtol 1e-10): about
  0.05 s per member and period.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from curvedspin.classical.errors import InputError

__all__ = ["SpaceComparison", "compare_space", "space_wigner_ensemble", "invariant_frame",
           "COMPARE_SPACES", "SPIN_LENGTHS"]

COMPARE_SPACES = ("s3",)
SPIN_LENGTHS = ("j+1", "j")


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
    vectors s (N, 3) in the chart frame at each point; ``xyz`` (N, 4); ``weights`` (N,)
    summing to 1 (ensemble means are weighted)."""

    coords: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    xyz: np.ndarray
    weights: np.ndarray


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


def space_wigner_ensemble(manifold, spin: Fraction, at: Sequence[float],
                          wavevector: Sequence[float], direction: Sequence[float],
                          width: float, size: int, *, seed: int = 0, hbar: float = 1.0,
                          mass: float = 1.0, spin_length: str = "j+1") -> SpaceEnsemble:
    """``size`` members drawn from the packet's Wigner function and its spin's Husimi
    function (module docstring); vectors in the chart frame at each member's point."""
    from scipy.special import ndtri

    from curvedspin.classical.charts import atlas

    if int(size) != size or size < 2:
        raise InputError(f"the ensemble needs at least 2 members, got {size}",
                         params=("ensemble",))
    if spin_length not in SPIN_LENGTHS:
        raise InputError(f"spin_length must be one of {', '.join(SPIN_LENGTHS)}")
    j = float(spin)
    length = hbar * (j + 1 if spin_length == "j+1" else j)
    R = float(manifold.params["radius"])
    quarter = (int(size) + 3) // 4
    u = _sobol(quarter, 8, seed)
    g = ndtri(u[:, :6])
    xi, eta = width * g[:, :3], g[:, 3:] / (2 * width)
    cos_t = 2 * u[:, 6] ** (1 / (2 * j + 1)) - 1 if j > 0 else np.ones(quarter)
    phi = 2 * math.pi * u[:, 7]
    # groups of four: (±ξ, ±η) × (φ, φ + π) cancel the linear terms and their products
    xi, eta = np.vstack([xi, -xi, xi, -xi])[:size], np.vstack([eta, -eta, eta, -eta])[:size]
    cos_t = np.tile(cos_t, 4)[:size]
    phi = np.r_[phi, phi, phi + math.pi, phi + math.pi][:size]
    n = np.asarray(direction, float) / np.linalg.norm(direction)
    e1, e2 = _basis_about(n)
    sin_t = np.sqrt(np.maximum(0.0, 1 - cos_t**2))
    m_hat = (cos_t[:, None] * n + sin_t[:, None] * (np.cos(phi)[:, None] * e1
                                                    + np.sin(phi)[:, None] * e2))
    s0 = -length * m_hat if j > 0 else np.zeros((size, 3))      # s ↔ −ħJ
    # the packet's local kinetic wavevector at exp(ξ), in the centre's frame (transported
    # below): the phase k·ξ has the gradient k_∥ + (r/sin r) k_⊥ (r = |ξ|/R: the normal
    # coordinates' metric) and the radial gauge adds −(s × û) tan(r/2)/R (exact on S³)
    k = np.asarray(wavevector, float)
    L = np.linalg.norm(xi, axis=1)
    uhat = xi / np.maximum(L, 1e-300)[:, None]
    r = L / R
    stretch = np.where(r > 0, r / np.maximum(np.sin(r), 1e-300), 1.0)
    k_par = (uhat @ k)[:, None] * uhat
    k_loc = k_par + stretch[:, None] * (k - k_par)
    p0 = hbar * (k_loc + eta) - np.cross(s0, uhat) * (np.tan(r / 2) / R)[:, None]
    v0 = p0 / mass
    # importance weights: the packet's density in normal coordinates is
    # exp(−|ξ|²/(2w²)) (sin r / r)² (the volume element), the samples' exp(−|ξ|²/(2w²))
    weights = np.where(r > 0, (np.sin(r) / np.maximum(r, 1e-300)) ** 2, 1.0)
    weights = weights / np.sum(weights)
    chart = atlas(manifold).chart(0)
    X0 = chart.embed(np.asarray(at, float))
    E0 = chart.frame_vectors(np.asarray(at, float))                       # (4, 3)
    d = uhat @ E0.T                                                        # (N, 4)
    c, sn = np.cos(r)[:, None], np.sin(r)[:, None]
    X = c * X0 + R * sn * d

    def transport(w: np.ndarray) -> np.ndarray:
        W = w @ E0.T
        along = np.sum(W * d, 1)[:, None]
        return W - along * d + along * (c * d - sn * X0 / R)

    V, S = transport(v0), transport(s0)
    U = np.array([chart.coords_of(x) for x in X])
    E = chart.frame_vectors(U)
    to = np.linalg.pinv(E)
    return SpaceEnsemble(U, np.einsum("kai,ki->ka", to, V), np.einsum("kai,ki->ka", to, S),
                         X, weights)


# ------------------------------------------------------------------------------ compare
def compare_space(space: str = "s3", params: Mapping | None = None, *,
                  spin: str | float | Fraction, at: Sequence[float],
                  wavenumber: Sequence[float], spin_direction: Sequence[float] = (0, 0, 1),
                  width: float, t_end: float, samples: int = 101, ensemble: int = 128,
                  seed: int = 0, hbar: float = 1.0, mass: float = 1.0, method: str = "spectral",
                  resolution: int | None = None, spin_length: str = "j+1",
                  quiet: bool = True, progress=None) -> SpaceComparison:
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
    ensemble, seed, spin_length
        Members of the classical ensemble (≥ 2), its Sobol seed, and its spin length:
        ``"j+1"`` ((j+1)ħ, the Husimi ensemble's exact mean; default) or ``"j"``.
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
    if spin_length not in SPIN_LENGTHS:
        raise InputError(f"spin_length must be one of {', '.join(SPIN_LENGTHS)}")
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
    j = float(p.spin)

    def run(u, v, s):
        try:
            return integrate(M, u, v, spin_from_vector(s), float(t_end), samples=len(times),
                             form="papapetrou", mass=mass, rtol=1e-10, atol=1e-11)
        except TrajectoryError as exc:
            raise InputError(f"the classical orbit failed: {exc}") from None

    t1 = time.perf_counter()
    s_single = -j * hbar * p.direction
    tr = run(p.at, hbar * p.wavevector / mass, s_single)
    period = measure_period(tr)
    timings["classical_s"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    Xsum = np.full((len(times), 4), np.nan)
    Ssum = np.full((len(times), 3), np.nan)
    if ensemble:
        ens = space_wigner_ensemble(M, p.spin, p.at, p.wavevector, p.direction, width,
                                    int(ensemble), seed=seed, hbar=hbar, mass=mass,
                                    spin_length=spin_length)
        Xsum[:], Ssum[:] = 0.0, 0.0
        for u, v, s, wt in zip(ens.coords, ens.velocity, ens.spin, ens.weights, strict=True):
            m = run(u, v, s)
            Xsum += wt * m.xyz
            Ssum += wt * _to_frame(invariant_frame(R, eps, m.xyz), _spin_r4(m))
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
            "spin_length": spin_length, "spin_distribution": "husimi",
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

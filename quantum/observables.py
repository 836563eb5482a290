"""Observables of a state ψ on a discrete bundle (ψ on the unknowns, Dirichlet nodes removed).

* norm Σ M_i|ψ_i|², energy ⟨H⟩ = ψ*Hψ / ψ*Mψ;
* density |ψ_i|² per node (a probability per area; M_i|ψ_i|² is the probability of node i);
* centroid ⟨x⟩ in the embedding R³, its projection onto the surface (the nearest node), and the
  spread √⟨|x − ⟨x⟩|²⟩;
* kinetic momentum ⟨π⟩, π = −iħD, as the R³ vector

      ⟨π⟩ = ħ Σ_edges w_ij Im(ψ̄_i e^{isρ_ij} ψ_j) (x_j − x_i) / ψ*Mψ,

  built from the gauge-invariant edge currents. It is exactly m d⟨x⟩/dt of the discrete
  dynamics iħMψ̇ = Hψ (continuity equation on the bundle), for every state and time.

:class:`Recorder` computes these on samples during a run, keeping only the requested density
snapshots (never every state).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.sparse as sps

from .bundle import DiscreteBundle

__all__ = ["unknowns", "full_vector", "norm", "energy", "density", "centroid", "spread",
           "project_to_surface", "kinetic_momentum", "Recorder"]


def unknowns(bundle: DiscreteBundle) -> np.ndarray:
    """Indices of the nodes that are unknowns (not Dirichlet)."""
    if bundle.dirichlet is None:
        return np.arange(bundle.n_nodes)
    return np.flatnonzero(~bundle.dirichlet)


def full_vector(bundle: DiscreteBundle, psi: np.ndarray) -> np.ndarray:
    """ψ on every node (0 on Dirichlet nodes)."""
    if bundle.dirichlet is None:
        return np.asarray(psi)
    out = np.zeros(bundle.n_nodes, dtype=complex)
    out[unknowns(bundle)] = psi
    return out


def _mass(bundle: DiscreteBundle) -> np.ndarray:
    return bundle.mass[unknowns(bundle)]


def norm(bundle: DiscreteBundle, psi: np.ndarray) -> float:
    """Σ M_i |ψ_i|²."""
    return float(np.sum(_mass(bundle) * np.abs(psi) ** 2))


def energy(H, M, psi: np.ndarray) -> float:
    """⟨H⟩ = ψ*Hψ / ψ*Mψ."""
    return float(np.real(np.vdot(psi, H @ psi)) / np.real(np.vdot(psi, M @ psi)))


def density(psi: np.ndarray) -> np.ndarray:
    """|ψ_i|² per node (unknowns)."""
    return np.abs(psi) ** 2


def centroid(bundle: DiscreteBundle, psi: np.ndarray) -> np.ndarray:
    """⟨x⟩ = Σ M_i|ψ_i|² x_i / Σ M_i|ψ_i|² in R³."""
    p = _mass(bundle) * np.abs(psi) ** 2
    return p @ bundle.xyz[unknowns(bundle)] / np.sum(p)


def spread(bundle: DiscreteBundle, psi: np.ndarray) -> float:
    """√⟨|x − ⟨x⟩|²⟩ in R³."""
    p = _mass(bundle) * np.abs(psi) ** 2
    x = bundle.xyz[unknowns(bundle)]
    c = p @ x / np.sum(p)
    return float(np.sqrt(p @ np.sum((x - c) ** 2, axis=1) / np.sum(p)))


def project_to_surface(bundle: DiscreteBundle, point: np.ndarray) -> tuple[int, np.ndarray]:
    """The node nearest to ``point`` (index, position): the centroid's projection onto the
    discretised surface (to within one edge length)."""
    i = int(nearest_nodes(bundle, np.asarray(point, dtype=float)[None, :])[0])
    return i, bundle.xyz[i]


def nearest_nodes(bundle: DiscreteBundle, points: np.ndarray) -> np.ndarray:
    """The nearest node to each of ``points`` (m × 3), by |x − p|² = |x|² − 2x·p + |p|² in
    blocks of points (one matrix product per block instead of a pass per point)."""
    x = np.asarray(bundle.xyz, dtype=float)
    x0 = x.mean(axis=0)
    x = x - x0                 # about the nodes' mean: the cancellation is that of |x − p|²
    x2 = np.einsum("ij,ij->i", x, x)
    points = np.atleast_2d(np.asarray(points, dtype=float)) - x0
    out = np.empty(len(points), dtype=np.intp)
    step = max(1, 2**22 // max(len(x), 1))           # ≤ 4M distances (32 MB) at a time
    for a in range(0, len(points), step):
        p = points[a:a + step]
        out[a:a + step] = np.argmin(x2[:, None] - 2.0 * (x @ p.T), axis=0)
    return out


def kinetic_momentum(bundle: DiscreteBundle, psi: np.ndarray, spin: Fraction | float,
                     hbar: float = 1.0) -> np.ndarray:
    """⟨π⟩ in R³ from the edge currents (module doc); equals m d⟨x⟩/dt."""
    f = full_vector(bundle, psi)
    i, j = bundle.edges.T
    U = bundle.transports(spin)
    current = bundle.weights * np.imag(np.conj(f[i]) * U * f[j])
    dx = bundle.xyz[j] - bundle.xyz[i]
    return hbar * (current @ dx) / norm(bundle, psi)


@dataclass
class Recorder:
    """Observables at the sample times, and density snapshots at ``snapshot_times``' indices.

    ``record(t, psi)`` is called once per sample; only ``len(snapshots)`` densities are kept.
    """

    bundle: DiscreteBundle
    H: object
    M: object
    spin: Fraction | float
    hbar: float = 1.0
    snapshot_indices: tuple[int, ...] = ()
    keep_states: bool = False
    t: list = field(default_factory=list)
    norm: list = field(default_factory=list)
    energy: list = field(default_factory=list)
    centroid_xyz: list = field(default_factory=list)
    spread: list = field(default_factory=list)
    momentum: list = field(default_factory=list)
    snapshots: dict = field(default_factory=dict)
    states: list = field(default_factory=list)
    _cache: tuple | None = field(default=None, init=False, repr=False)

    def record(self, t: float, psi: np.ndarray) -> None:
        k = len(self.t)
        self.t.append(float(t))
        self._moments(psi)
        self.momentum.append(self._momentum(psi))
        if k in self.snapshot_indices:
            self.snapshots[k] = density(psi)
        if self.keep_states:
            self.states.append(np.array(psi))

    def _momentum(self, psi: np.ndarray) -> np.ndarray:
        """⟨π⟩ of ψ (:func:`kinetic_momentum`); called after :meth:`_moments`, so subclasses
        may use the sample's norm."""
        return kinetic_momentum(self.bundle, psi, self.spin, self.hbar)

    def _moments(self, psi: np.ndarray) -> None:
        """Append the norm, energy, centroid and spread of ψ: :func:`norm`, :func:`energy`,
        :func:`centroid` and :func:`spread`, with the unknowns' positions, masses and |x|²
        taken once per run (gathering them cost more than the sums, at every sample)."""
        if self._cache is None:
            u = unknowns(self.bundle)
            xyz = np.asarray(self.bundle.xyz[u], dtype=float)
            x0 = np.mean(xyz, axis=0)
            x = np.ascontiguousarray(xyz - x0)       # about the nodes' mean
            m = np.ascontiguousarray(self.bundle.mass[u], dtype=float)
            md = None     # M's diagonal when M is diagonal (lumped): ψ*Mψ = Σ M_ii|ψ_i|²
            if sps.issparse(self.M):
                d = np.real(self.M.diagonal())
                if (self.M - sps.diags(d)).count_nonzero() == 0:
                    md = d
            self._cache = (x, m, md, x0, np.einsum("ij,ij->i", x, x))
        x, m, md, x0, x2 = self._cache
        a = psi.real ** 2 + psi.imag ** 2
        p = m * a
        total = float(np.sum(p))
        c = (p @ x) / total
        self.norm.append(total)
        Hpsi = self.H @ psi
        denominator = float(np.real(md @ a)) if md is not None else float(
            np.real(np.vdot(psi, self.M @ psi)))
        self.energy.append(float(np.real(np.vdot(psi, Hpsi))) / denominator)
        self.centroid_xyz.append(c + x0)
        # ⟨|x − c|²⟩ = ⟨|x|²⟩ − |c|² about the nodes' mean (|x| ≤ the diameter): the relative
        # rounding of the spread is ε·diameter²/spread², 1e-8 for a packet 1e-4 of the surface
        self.spread.append(float(np.sqrt(max(p @ x2 / total - c @ c, 0.0))))

    def arrays(self) -> dict:
        """The records as numpy arrays (npz-ready)."""
        keys = sorted(self.snapshots)
        out = {"t": np.array(self.t), "norm": np.array(self.norm),
               "energy": np.array(self.energy), "centroid_xyz": np.array(self.centroid_xyz),
               "spread": np.array(self.spread), "momentum": np.array(self.momentum),
               "snapshot_t": np.array([self.t[k] for k in keys]),
               "density": (np.array([self.snapshots[k] for k in keys]) if keys
                           else np.zeros((0, self.bundle.dof))),
               "xyz": self.bundle.xyz[unknowns(self.bundle)]}
        if self.keep_states:
            out["states"] = np.array(self.states)
        return out

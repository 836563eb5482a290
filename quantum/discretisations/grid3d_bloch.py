"""The 3D grid's operator: as one sparse bundle, or block by block where it is translation
invariant.

When neither the metric nor the chart frame depends on a periodic coordinate (the Hopf
angles of S³ and the Berger spheres, φ and z on S² × S¹, every axis of T³), the discrete
operator commutes with the shift by one cell along it, twisted by the wrap lift. Bloch's
theorem then splits it exactly: ψ(…, i_d, …) = e^{iκ_d i_d} φ(…) with κ_d = 2π(n_d + δ_d)/N_d
(δ_d = ½ for an antiperiodic lift), and every κ gives a block on the remaining axes. Each
block is a trigonometric polynomial of degree one in every e^{iκ_d}, L(κ) = Σ_o L_o e^{iκ·o}
(o ∈ {−1, 0, 1}^R), so the L_o are recovered exactly from 3^R samples. The *same* discrete
spectrum as the full sparse problem (tests/physics/test_grid3d.py compares them), at a cost
that no longer grows with the reduced axes: the S³ default resolution has 10⁶ nodes.

Which blocks hold the k lowest levels is decided by a proven bound, not by a guess: the edge
part of L dominates the whole (1 − 1/μ ≤ 1 with μ the positivity margin, :mod:`.grid3d`),
and its links along the reduced axes alone give, node by node, λ_min ≥ Σ_d w_d min_m
4 sin²((κ_d − θ_d m)/2) (θ_d the rotation angle of the link, m = −j…j the weights of D^j).
Blocks are solved in increasing order of that bound until it passes the k-th level found.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.linalg as sla

from curvedspin.classical.geometry import Manifold

from ..bundle import CrossTerms, DiscreteBundle, cross_form, dirichlet_form
from ..spin import parse_spin, su2_representation
from .grid3d import ChartAxis, ChartGrid, chart_grid

__all__ = ["grid3d_bundle", "invariant_axes", "BlochOperator", "bloch_operator", "bloch_spectrum",
           "BlochSpectrum"]

_INVARIANCE_RTOL = 1e-11


def grid3d_bundle(m: Manifold, axes: tuple[ChartAxis, ...], *,
                  grid: ChartGrid | None = None) -> DiscreteBundle:
    """The whole grid as a :class:`~curvedspin.quantum.bundle.DiscreteBundle` (3D: SU(2)
    transports, cross terms, Dirichlet conductances); wrap lifts folded into the
    quaternions (q → −q is the other lift)."""
    grid = chart_grid(m, axes) if grid is None else grid
    a, fa = grid.flat(grid.edge_a)
    b, fb = grid.flat(grid.edge_b)
    q = grid.edge_q * (fb / fa).real[:, None]
    node, f = grid.flat(grid.corner_ref)
    cross = CrossTerms(node=node, row=grid.corner_row, coef=grid.corner_coef,
                       q=grid.corner_q * f.real[..., None], K=grid.corner_K)
    return DiscreteBundle(
        xyz=grid.coords, mass=grid.mass, edges=np.stack([a, b], 1), weights=grid.edge_w,
        angles=np.zeros(len(a)), quaternions=q, cross=cross,
        boundary=grid.boundary if np.any(grid.boundary) else None,
        info={"method": "grid", "shape": tuple(ax.n for ax in axes), "coords": grid.coords,
              "positivity_margin": grid.margin})


def _signature(m: Manifold, axes: tuple[ChartAxis, ...], base: tuple[np.ndarray, ...]
               ) -> list[np.ndarray]:
    g = chart_grid(m, axes, base, positivity=False)
    return [g.mass, g.edge_w, g.edge_q, g.boundary, g.corner_K, g.corner_q]


def invariant_axes(m: Manifold, axes: tuple[ChartAxis, ...]) -> tuple[int, ...]:
    """The periodic axes along which every element of the grid is the same (to 1e-11
    relative): compared between three positions along the axis, at three positions along
    the other periodic axes."""
    periodic = [d for d, ax in enumerate(axes) if ax.periodic]
    found = []
    for d in periodic:
        def base(shift: int, d: int = d) -> tuple[np.ndarray, ...]:
            out = []
            for k, ax in enumerate(axes):
                if k == d:
                    out.append(np.array([shift]))
                elif ax.periodic:
                    out.append(np.array([0, ax.n // 3, (2 * ax.n) // 3]))
                else:
                    out.append(np.arange(ax.n))
            return tuple(out)

        ref = _signature(m, axes, base(0))
        same = True
        for shift in (axes[d].n // 3 + 1, (2 * axes[d].n) // 3 + 1):
            for x, y in zip(ref, _signature(m, axes, base(shift)), strict=True):
                scale = max(float(np.max(np.abs(x), initial=0.0)), 1e-300)
                if x.shape != y.shape or np.max(np.abs(x - y), initial=0.0) > \
                        _INVARIANCE_RTOL * scale:
                    same = False
        if same:
            found.append(d)
    return tuple(found)


@dataclass
class BlochOperator:
    """L(κ) = Σ_o L_o e^{iκ·o} and M on the nodes of the remaining axes, for spin j."""

    grid: ChartGrid
    reduced: tuple[int, ...]
    j: Fraction
    offsets: list[tuple[int, ...]]
    terms: list[np.ndarray]
    mass: np.ndarray              # (n·d,)
    link_w: np.ndarray            # (R, N) conductance of each node's link along each axis
    link_theta: np.ndarray        # (R, N) rotation angle of that link

    @property
    def dim(self) -> int:
        return int(2 * self.j) + 1

    def kappa(self, n: np.ndarray) -> np.ndarray:
        """κ_d = 2π(n_d + δ_d)/N_d for Bloch numbers n (…, R)."""
        out = []
        for col, d in enumerate(self.reduced):
            ax = self.grid.axes[d]
            delta = 0.5 if ax.sign == -1 and self.j.denominator == 2 else 0.0
            out.append(2 * math.pi * (np.asarray(n)[..., col] + delta) / ax.n)
        return np.stack(out, -1)

    def matrix(self, kappa: np.ndarray) -> np.ndarray:
        """The dense block L(κ)."""
        out = np.zeros_like(self.terms[0])
        for o, L in zip(self.offsets, self.terms, strict=True):
            out += L * np.exp(1j * float(np.dot(kappa, o)))
        return out

    def lower_bound(self, kappa: np.ndarray) -> np.ndarray:
        """A proven lower bound of λ_min(L(κ), M) for κ (…, R) (module docstring)."""
        m = float(self.j) - np.arange(self.dim)
        node_mass = self.mass.reshape(-1, self.dim)[:, 0]
        total = 0.0
        for col in range(len(self.reduced)):
            phase = (kappa[..., col, None, None]
                     - self.link_theta[col][None, :, None] * m[None, None, :])
            total = total + self.link_w[col][None] * np.min(4 * np.sin(phase / 2) ** 2, -1)
        mu = self.grid.margin
        factor = 1.0 if math.isinf(mu) else 1.0 - 1.0 / mu
        return factor * np.min(total / node_mass[None], axis=-1)


def _operator_at(grid: ChartGrid, j: Fraction, kappa: np.ndarray,
                 d_edge: np.ndarray, d_corner: np.ndarray) -> np.ndarray:
    n = grid.n_nodes
    lifts = Fraction(j).denominator == 2
    a, fa = grid.flat(grid.edge_a, kappa, lifts=lifts)
    b, fb = grid.flat(grid.edge_b, kappa, lifts=lifts)
    L = dirichlet_form(n, np.stack([a, b], 1), grid.edge_w,
                       d_edge * (fb / fa)[:, None, None])
    if len(grid.corner_K):
        node, f = grid.flat(grid.corner_ref, kappa, lifts=lifts)
        blocks = (grid.corner_coef * f)[..., None, None] * d_corner
        L = L + cross_form(n, node, grid.corner_row, blocks, grid.corner_K)
    out = L.toarray()
    dim = d_edge.shape[-1]
    out[np.diag_indices_from(out)] += np.repeat(grid.boundary, dim)
    return out


def bloch_operator(m: Manifold, axes: tuple[ChartAxis, ...], reduced: tuple[int, ...],
                   j: Fraction | str | float) -> BlochOperator:
    """The Fourier coefficients L_o of the reduced blocks (module docstring)."""
    j = parse_spin(j)
    base = tuple(np.array([0]) if d in reduced else np.arange(ax.n)
                 for d, ax in enumerate(axes))
    grid = chart_grid(m, axes, base)
    d_edge = su2_representation(j, grid.edge_q)
    d_corner = su2_representation(j, grid.corner_q)
    R = len(reduced)
    samples = [2 * math.pi * np.array(s) / 3 for s in itertools.product(range(3), repeat=R)]
    values = []
    for s in samples:
        kappa = np.zeros(3)
        kappa[list(reduced)] = s
        values.append(_operator_at(grid, j, kappa, d_edge, d_corner))
    offsets = list(itertools.product((-1, 0, 1), repeat=R))
    terms = [sum(v * np.exp(-1j * float(np.dot(s, o))) for s, v in zip(samples, values,
                                                                         strict=True))
             / len(samples) for o in offsets]
    dim = int(2 * j) + 1
    theta = 2 * np.arctan2(np.linalg.norm(grid.edge_q[:, 1:], axis=1), grid.edge_q[:, 0])
    a, _ = grid.flat(grid.edge_a, np.zeros(3))
    link_w = np.zeros((R, grid.n_nodes))
    link_theta = np.zeros((R, grid.n_nodes))
    for col, d in enumerate(reduced):
        sel = grid.edge_dir == d
        link_w[col, a[sel]] = grid.edge_w[sel]
        link_theta[col, a[sel]] = theta[sel]
    return BlochOperator(grid=grid, reduced=tuple(reduced), j=j, offsets=offsets,
                         terms=terms, mass=np.repeat(grid.mass, dim), link_w=link_w,
                         link_theta=link_theta)


@dataclass
class BlochSpectrum:
    """The k lowest eigenvalues of the whole grid (of L, without ħ²/2m), the Bloch numbers
    and block eigenvectors φ (M-orthonormal on the block's nodes) of each."""

    eigenvalues: np.ndarray
    bloch: np.ndarray             # (k, R) integers n_d
    kappa: np.ndarray             # (k, R)
    vectors: np.ndarray           # (n·d, k)
    blocks_solved: int
    info: dict = field(default_factory=dict)


def bloch_spectrum(op: BlochOperator, k: int) -> BlochSpectrum:
    """The k lowest levels of the full grid, block by block in the order of the proven
    lower bound, stopping when the bound passes the k-th level found."""
    R = len(op.reduced)
    ranges = [np.arange(-(op.grid.axes[d].n // 2), op.grid.axes[d].n - op.grid.axes[d].n // 2)
              for d in op.reduced]
    numbers = np.stack(np.meshgrid(*ranges, indexing="ij"), -1).reshape(-1, R)
    kappas = op.kappa(numbers)
    bounds = np.concatenate([op.lower_bound(kappas[i:i + 4096])
                             for i in range(0, len(kappas), 4096)])
    order = np.argsort(bounds, kind="stable")
    M = np.diag(op.mass)
    found_w: list[np.ndarray] = []
    found: list[tuple[int, np.ndarray]] = []
    kth = math.inf
    solved = 0
    size = len(op.mass)
    for idx in order:
        if bounds[idx] > kth:
            break
        kap = np.zeros(3)
        kap[list(op.reduced)] = kappas[idx]
        A = op.matrix(kappas[idx])
        A = 0.5 * (A + A.conj().T)
        w, v = sla.eigh(A, M, subset_by_index=(0, min(k, size) - 1))
        solved += 1
        found_w.append(w)
        found.extend((idx, v[:, c]) for c in range(len(w)))
        allw = np.concatenate(found_w)
        if len(allw) >= k:
            kth = np.partition(allw, k - 1)[k - 1]
    allw = np.concatenate(found_w)
    pick = np.argsort(allw, kind="stable")[:k]
    return BlochSpectrum(eigenvalues=allw[pick],
                         bloch=numbers[[found[i][0] for i in pick]],
                         kappa=kappas[[found[i][0] for i in pick]],
                         vectors=np.stack([found[i][1] for i in pick], 1),
                         blocks_solved=solved,
                         info={"blocks": len(numbers), "bound_at_stop": float(
                             bounds[order[min(solved, len(order) - 1)]])})

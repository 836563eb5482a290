"""The discrete spin bundle and the one assembly of the Hamiltonian.

Every discretisation (coordinate grid, triangle mesh, …) produces the same object: nodes with
mass weights M_i (areas), and edges (i, j) with a conductance w_ij and a parallel transport
U_ij from node j to node i. The Hamiltonian is the Dirichlet form

    ⟨ψ, Hψ⟩ = (ħ²/2m) Σ_edges w_ij |ψ_i − U_ij ψ_j|²  (+ Σ_i M_i V_i |ψ_i|²),   Hψ = E Mψ,

the discrete (ħ²/2m) D*D with D = d − isω: Hermitian, positive semi-definite and gauge covariant
by construction, whatever produced the bundle.

On a surface U_ij = e^{isρ_ij}, where ρ_ij is the angle, in node i's frame, of node j's first
frame vector parallel transported to i (ρ_ij = ∫_j^i ω on a coordinate grid). Angles are stored
as real numbers, not modulo 2π: for half-integer s the lift (the spin structure) matters.

In three dimensions (``quaternions`` given) an edge carries the SU(2) lift q_ij of the frame
rotation from j to i, and U_ij = D^j(q_ij), the spin-j matrix: the same (E, d, d) assembly.
A non-orthogonal chart adds cross terms (:class:`CrossTerms`, :func:`cross_form`) and a
Dirichlet face a conductance to ψ = 0 (``boundary``); both keep H Hermitian and gauge
covariant (:mod:`curvedspin.quantum.discretisations.grid3d` for their derivation).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from fractions import Fraction

import numpy as np
import scipy.sparse as sps

from curvedspin.classical.errors import InputError

from .spin import (
    parse_spin,
    phase_transport,
    quaternion_conjugate,
    quaternion_multiply,
    su2_representation,
)

__all__ = ["DiscreteBundle", "CrossTerms", "dirichlet_form", "cross_form", "assemble"]


@dataclass(frozen=True)
class CrossTerms:
    """The cross terms Σ_P Σ_{i≠j} K_P,ij ⟨ā_i, ā_j⟩ of a non-orthogonal chart.

    ā_{P,i} = Σ_t coef_t D^j(q_t) ψ_{node_t} over the entries t of row (P, i); ``node`` (C, T)
    node numbers, ``row`` (C, T) the direction i, ``coef`` (C, T), ``q`` (C, T, 4) the
    transports node → P, ``K`` (C, 3, 3) with zero diagonal.
    """

    node: np.ndarray
    row: np.ndarray
    coef: np.ndarray
    q: np.ndarray
    K: np.ndarray


@dataclass(frozen=True)
class DiscreteBundle:
    """Nodes, mass weights, edges, conductances and transport angles of a surface bundle.

    Attributes
    ----------
    xyz : (N, 3) node positions in the embedding (for output and plots).
    mass : (N,) node weights (lumped areas), the diagonal of M.
    edges : (E, 2) node pairs (i, j).
    weights : (E,) conductances w_ij (cotan weights, face length / distance, …).
    angles : (E,) lifted transport angles ρ_ij (node j to node i).
    dirichlet : (N,) bool or None — nodes where ψ = 0 (eliminated from H and M).
    spinor_ok : whether the angles are lifted to a spin structure (half-integer s allowed).
    info : free-form description (method, resolution, surface, …).
    quaternions : (E, 4) or None — 3D: the SU(2) transports j → i (``angles`` unused).
    cross : :class:`CrossTerms` or None — the cross terms of a non-orthogonal chart.
    boundary : (N,) or None — conductances w_b|ψ_i|² to a Dirichlet face.
    phases : (E,) or None — the charge's transport phases φ_ij = (q/ħ)∫_j^i A (a magnetic
        field, :mod:`curvedspin.quantum.fields`): U_ij = e^{i(sρ_ij + φ_ij)}, independent of s.
    potential : (N,) or None — a scalar potential V_i at the nodes (fields, ordering terms),
        added to any ``potential`` given to :func:`assemble`.
    """

    xyz: np.ndarray
    mass: np.ndarray
    edges: np.ndarray
    weights: np.ndarray
    angles: np.ndarray
    dirichlet: np.ndarray | None = None
    spinor_ok: bool = True
    info: dict = field(default_factory=dict)
    quaternions: np.ndarray | None = None
    cross: CrossTerms | None = None
    boundary: np.ndarray | None = None
    phases: np.ndarray | None = None
    potential: np.ndarray | None = None

    def __post_init__(self) -> None:
        n, e = len(self.mass), len(self.edges)
        if self.xyz.shape[0] != n or self.weights.shape != (e,) or self.angles.shape != (e,):
            raise InputError("inconsistent bundle arrays")
        if self.phases is not None and np.shape(self.phases) != (e,):
            raise InputError("inconsistent bundle arrays (phases)")
        if self.potential is not None and np.shape(self.potential) != (n,):
            raise InputError("inconsistent bundle arrays (potential)")
        if np.any(self.mass <= 0):
            raise InputError("node masses must be positive (a vertex with no area)")

    @property
    def n_nodes(self) -> int:
        return len(self.mass)

    @property
    def dof(self) -> int:
        """Unknowns: the nodes that are not Dirichlet nodes."""
        return self.n_nodes - (0 if self.dirichlet is None else int(self.dirichlet.sum()))

    @property
    def fibre_dim(self) -> int:
        """3 for an SO(3) bundle (quaternion transports), else 2 (a surface)."""
        return 2 if self.quaternions is None else 3

    def components(self, spin: Fraction | float) -> int:
        """Components per node: 1 on a surface, 2j+1 in 3D."""
        return 1 if self.quaternions is None else int(2 * parse_spin(spin)) + 1

    def transports(self, spin: Fraction | float) -> np.ndarray:
        """U_ij = e^{isρ_ij} for every edge (surfaces), D^j(q_ij) in 3D."""
        if self.quaternions is not None:
            j = parse_spin(spin)
            if j < 0:
                raise InputError(f"the spin j of a 3D field must be ≥ 0, got {j}")
            return su2_representation(j, self.quaternions)
        if Fraction(spin).denominator == 2 and not self.spinor_ok:
            raise InputError("half-integer spin needs a spin structure, and none could be "
                             "built on this mesh")
        U = phase_transport(spin, self.angles)
        return U if self.phases is None else U * np.exp(1j * self.phases)

    def regauge(self, alpha: np.ndarray) -> DiscreteBundle:
        """The same bundle with node frames rotated by α_i.

        Components change as ψ_i → e^{−isα_i} ψ_i, so ρ_ij → ρ_ij − α_i + α_j and
        H → P H P* with P = diag(e^{−isα}): spectra are unchanged (the charge's phases are
        a separate gauge: φ_ij → φ_ij + χ_i − χ_j, :meth:`magnetic_regauge`). In 3D α is (N, 4), the
        SU(2) rotation of each node's frame (ψ_i → D^j(α_i)ψ_i).
        """
        alpha = np.asarray(alpha, dtype=float)
        i, j = self.edges.T
        if self.quaternions is not None:
            return self._regauge_su2(alpha)
        return replace(self, angles=self.angles - alpha[i] + alpha[j])

    def magnetic_regauge(self, chi: np.ndarray) -> DiscreteBundle:
        """The same bundle in another electromagnetic gauge: A → A + dχ, so ψ_i →
        e^{iχ_i}ψ_i and φ_ij → φ_ij + χ_i − χ_j (``chi`` (N,), in units of ħ/q)."""
        chi = np.asarray(chi, dtype=float)
        i, j = self.edges.T
        base = np.zeros(len(self.edges)) if self.phases is None else self.phases
        return replace(self, phases=base + chi[i] - chi[j])

    def _regauge_su2(self, g: np.ndarray) -> DiscreteBundle:
        """3D: node frames rotated by the SU(2) elements g_i (N, 4), so components change
        as ψ_i → D(g_i)ψ_i, q_ij → g_i q_ij g_j⁻¹ and the cross terms' q → q g⁻¹."""
        i, j = self.edges.T
        q = quaternion_multiply(quaternion_multiply(g[i], self.quaternions),
                                quaternion_conjugate(g[j]))
        cross = self.cross
        if cross is not None:
            cross = replace(cross, q=quaternion_multiply(cross.q,
                                                         quaternion_conjugate(g[cross.node])))
        return replace(self, quaternions=q, cross=cross)


def dirichlet_form(n: int, edges: np.ndarray, weights: np.ndarray,
                   transports: np.ndarray) -> sps.csr_matrix:
    """The matrix L of ⟨ψ, Lψ⟩ = Σ_e w_e |ψ_i − U_e ψ_j|² on n nodes.

    ``transports`` is (E,) for a one-dimensional fibre (phases) or (E, d, d) for a
    d-dimensional one (unitary matrices; ψ then has n·d components, node-major).
    """
    edges = np.asarray(edges)
    i, j = edges[:, 0], edges[:, 1]
    w = np.asarray(weights, dtype=float)
    U = np.asarray(transports)
    if U.ndim == 1:
        rows = np.concatenate([i, j, i, j])
        cols = np.concatenate([i, j, j, i])
        data = np.concatenate([w, w, -w * U, -w * U.conj()]).astype(complex)
        L = sps.coo_matrix((data, (rows, cols)), shape=(n, n))
        return L.tocsr()
    d = U.shape[-1]
    eye = np.broadcast_to(np.eye(d), U.shape)
    blocks = np.concatenate([w[:, None, None] * eye, w[:, None, None] * eye,
                             -w[:, None, None] * U,
                             -w[:, None, None] * np.conj(np.swapaxes(U, -1, -2))])
    brow = np.concatenate([i, j, i, j])
    bcol = np.concatenate([i, j, j, i])
    a, b = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    rows = (brow[:, None, None] * d + a).ravel()
    cols = (bcol[:, None, None] * d + b).ravel()
    L = sps.coo_matrix((blocks.ravel().astype(complex), (rows, cols)), shape=(n * d, n * d))
    return L.tocsr()


def cross_form(n: int, node: np.ndarray, row: np.ndarray, blocks: np.ndarray,
               K: np.ndarray) -> sps.csr_matrix:
    """The matrix C of Σ_P Σ_{i≠j} K_P,ij ⟨ā_i, ā_j⟩ on n nodes of d components.

    ā_{P,i} = Σ_t blocks_t ψ_{node_t} over the entries t (axis 1) of corner P with
    row_t = i; ``blocks`` (C, T, d, d) already include coefficients and phases. C = Gᴴ K G
    with G the sparse map ψ ↦ ā: Hermitian by construction.
    """
    C, T = node.shape
    d = blocks.shape[-1]
    a, b = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    grow = ((np.arange(C)[:, None] * 3 + row)[..., None, None] * d + a)
    gcol = node[..., None, None] * d + b
    G = sps.coo_matrix((blocks.ravel(), (np.broadcast_to(grow, blocks.shape).ravel(),
                                         np.broadcast_to(gcol, blocks.shape).ravel())),
                       shape=(3 * C * d, n * d)).tocsr()
    Kd = sps.kron(sps.block_diag(list(K)) if C < 64 else _block_diag3(K),
                  sps.identity(d), format="csr")
    C = G.conj().T @ Kd @ G
    return (0.5 * (C + C.conj().T)).tocsr()      # Hermitian to the last bit, not to rounding


def _block_diag3(K: np.ndarray) -> sps.csr_matrix:
    """block_diag of C 3×3 blocks, built directly (scipy's is slow for many blocks)."""
    C = len(K)
    r, c = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    rows = (np.arange(C)[:, None, None] * 3 + r).ravel()
    cols = (np.arange(C)[:, None, None] * 3 + c).ravel()
    return sps.coo_matrix((K.ravel(), (rows, cols)), shape=(3 * C, 3 * C)).tocsr()


def assemble(bundle: DiscreteBundle, spin: Fraction | float, *, hbar: float = 1.0,
             mass: float = 1.0, potential: np.ndarray | None = None
             ) -> tuple[sps.csr_matrix, sps.csr_matrix]:
    """H and M (complex CSR) of Hψ = E Mψ for spin weight s on the bundle.

    H = (ħ²/2m) L + diag(M_i V_i) (V the bundle's potential plus ``potential``),
    M = diag(M_i); Dirichlet nodes are eliminated (ψ = 0).
    """
    if not (hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive")
    n, dim = bundle.n_nodes, bundle.components(spin)
    L = dirichlet_form(n, bundle.edges, bundle.weights, bundle.transports(spin))
    if bundle.cross is not None and len(bundle.cross.K):
        cr = bundle.cross
        blocks = cr.coef[..., None, None] * su2_representation(parse_spin(spin), cr.q)
        L = L + cross_form(n, cr.node, cr.row, blocks, cr.K)
    if bundle.boundary is not None:
        L = L + sps.diags(np.repeat(bundle.boundary, dim).astype(complex))
    H = (hbar**2 / (2 * mass)) * L
    mass_diag = np.repeat(bundle.mass, dim)
    V = bundle.potential
    if potential is not None:
        V = np.asarray(potential, dtype=float) + (0.0 if V is None else V)
    if V is not None:
        H = H + sps.diags(mass_diag * np.repeat(np.asarray(V, dtype=float), dim))
    M = sps.diags(mass_diag.astype(complex)).tocsr()
    if bundle.dirichlet is not None and bundle.dirichlet.any():
        keep = np.flatnonzero(np.repeat(~bundle.dirichlet, dim))
        H, M = H[keep][:, keep], M[keep][:, keep]
    return sps.csr_matrix(H, dtype=complex), sps.csr_matrix(M, dtype=complex)

"""The packet in a magnetic field: from the radial gauge to the bundle's gauge.

A Gaussian packet ψ ∝ exp(−|ξ|²/4Δ²) e^{ik·ξ} (:mod:`~.packets`) has kinetic momentum ħk only
in the *radial* gauge of the charge's connection, the gauge in which A vanishes along every
geodesic from the centre (the Fock–Schwinger gauge). There, by Stokes, the transport phase
along an edge j → i is the flux through the triangle (centre, j, i),

    φ^rad_ij = (q/ħ) ∫_{(c, j, i)} B dA ≈ b̄ · ½ (ξ_j × ξ_i),     b = qB/ħ,

(ξ normal coordinates about the centre, × the 2D cross product in the centre frame's
orientation, b̄ the mean of b over the triangle's corners: exact for a uniform field in the
plane, O(∇b·d³) + O(K b d⁴) otherwise; measured on the unit sphere, Δ = 0.3, k = 20: the
packet of s = 0 in N = 10 flux quanta follows that of s = 5 without a field — the same
bundle, Q = 5 — to 3e-4 in its centroid over a period. A first-order correction of the
sector's area, 1 − Kr²/12, made it worse: the O(d⁴) terms there are not the leading error).
The bundle's own phases φ_ij (any gauge: a Dirac string, two charts, …) differ from these
by a gauge transformation χ on the packet's support,
φ^rad_ij = φ_ij + χ_i − χ_j, found along a breadth-first tree of the support grown from the
centre; the packet in the bundle's gauge is then e^{−iχ}ψ^rad. Both φ's have the same curl on
every face (the face's flux) up to the discretisation's quadrature, so χ does not depend on
the tree beyond that error.
"""

from __future__ import annotations

import numpy as np

from .bundle import DiscreteBundle

__all__ = ["charge_field", "charge_field_at_nodes", "to_bundle_gauge", "to_axisym_gauge",
           "tree_gauge"]


def charge_field(fields, manifold, coords: np.ndarray | None, xyz: np.ndarray, area: float,
                 hbar: float = 1.0) -> np.ndarray:
    """b = qB/ħ at points (P,): the uniform field of ``fields.flux`` quanta over ``area``,
    or the ``fields.field`` formula at the points (chart ``coords`` (P, 2) where there are
    some, and ``xyz`` (P, 3); the discretisations' own reading of a field formula,
    :func:`~.discretisations.fields_bundle.surface_function`)."""
    from .discretisations.fields_bundle import surface_function

    if not fields.magnetic:
        return np.zeros(len(xyz))
    if fields.flux is not None:
        return np.full(len(xyz), 2 * np.pi * fields.flux / float(area))
    B = surface_function(fields.field, "field", manifold)(coords, np.asarray(xyz, float))
    return fields.charge / hbar * B


def charge_field_at_nodes(bundle: DiscreteBundle, manifold, fields, hbar: float = 1.0
                          ) -> np.ndarray:
    """:func:`charge_field` at the bundle's nodes (its area the bundle's)."""
    coords = bundle.info.get("coords") if manifold is not None else None
    return charge_field(fields, manifold, coords, bundle.xyz, float(np.sum(bundle.mass)),
                        hbar)


def to_bundle_gauge(bundle: DiscreteBundle, psi: np.ndarray, xi: np.ndarray, b: np.ndarray,
                    root: int) -> np.ndarray:
    """ψ (radial gauge, zero off its support) in the gauge of ``bundle.phases``.

    ``xi`` (N, 2): normal coordinates of the nodes about the centre (any value off the
    support), ``b`` (N,): qB/ħ at the nodes, ``root``: the node nearest the centre.
    """
    if bundle.phases is None:
        return psi
    return tree_gauge(bundle.n_nodes, bundle.edges, bundle.phases, psi, xi, b, root)


def to_axisym_gauge(psi: np.ndarray, T: np.ndarray, P: np.ndarray, xi: np.ndarray,
                    root: int, charge_potential, b: np.ndarray) -> np.ndarray:
    """ψ (radial gauge) sampled on a (t, φ) grid (``T``, ``P`` (n_t, n_φ) from meshgrid,
    indexing "ij") carried to the axisymmetric gauge A = A_φ(t) dφ: along t the phase is 0,
    along φ it is (q/ħ)A_φ(t)Δφ (``charge_potential``); ``xi`` (n_t·n_φ, 2) the normal
    coordinates of the samples, ``root`` the sample nearest the centre, ``b`` qB/ħ."""
    nt, nphi = T.shape
    idx = np.arange(nt * nphi).reshape(nt, nphi)
    et = np.stack([idx[1:, :].ravel(), idx[:-1, :].ravel()], 1)          # t-neighbours
    ep = np.stack([np.roll(idx, -1, axis=1).ravel(), idx.ravel()], 1)    # φ-neighbours
    dphi = (np.roll(P, -1, axis=1) - P).ravel()
    dphi = np.mod(dphi + np.pi, 2 * np.pi) - np.pi                       # across the seam
    a = np.asarray(charge_potential(T.ravel()), float)
    edges = np.vstack([et, ep])
    phases = np.r_[np.zeros(len(et)), a * dphi]
    flat = np.asarray(psi, complex).ravel()
    out = tree_gauge(nt * nphi, edges, phases, flat, xi, np.asarray(b, float).ravel(), root)
    return out.reshape(T.shape)


def tree_gauge(n: int, edges: np.ndarray, phases: np.ndarray, psi: np.ndarray,
               xi: np.ndarray, b: np.ndarray, root: int) -> np.ndarray:
    """The mechanism of :func:`to_bundle_gauge` on any graph: ``edges`` (E, 2) (i, j) whose
    ``phases`` transport j → i."""
    import scipy.sparse as sps
    from scipy.sparse.csgraph import breadth_first_order

    i, j = np.asarray(edges).T
    on = np.abs(psi) > 0
    keep = np.flatnonzero(on[i] & on[j])
    # one edge per vertex pair: an intrinsic triangulation may join two vertices twice, and
    # a sparse matrix would sum the two entries into a wrong edge index
    keep = keep[np.unique(np.minimum(i[keep], j[keep]) * n + np.maximum(i[keep], j[keep]),
                          return_index=True)[1]]
    # edge index + 1 in both directions (0 is "no edge" in a sparse matrix)
    E = sps.coo_matrix((np.r_[keep + 1, -(keep + 1)].astype(float),
                        (np.r_[i[keep], j[keep]], np.r_[j[keep], i[keep]])),
                       shape=(n, n)).tocsr()
    order, pred = breadth_first_order(abs(E), root, directed=False, return_predecessors=True)
    child = order[1:]
    parent = pred[child]
    code = np.asarray(E[child, parent]).ravel()          # +e: edge (child, parent), i.e.
    e = np.abs(code).astype(int) - 1                     # its phase transports parent → child
    phi = np.where(code > 0, 1.0, -1.0) * np.asarray(phases)[e]
    cross = xi[parent, 0] * xi[child, 1] - xi[parent, 1] * xi[child, 0]
    rad = (b[root] + b[parent] + b[child]) / 3 * 0.5 * cross
    step = dict(zip(child.tolist(), (rad - phi).tolist(), strict=True))
    chi = np.zeros(n)
    for c, p in zip(child.tolist(), parent.tolist(), strict=True):
        chi[c] = chi[p] + step[c]
    return psi * np.exp(-1j * chi)

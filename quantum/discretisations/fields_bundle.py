"""External fields and ordering terms on the grid and mesh bundles: one mechanism for both.

**Magnetic phases.** A bundle's faces (the grid's plaquettes and pole caps, the mesh's
triangles) are cycles of its edges, collected in a :class:`FaceComplex`: the incidence D
(faces × edges, ±1) with D[f, e] = +1 when face f's counter-clockwise boundary (in the
orientation of the frame, θ¹∧θ² > 0) runs along edge (i, j) from j to i — the direction of
its transport U_ij. A face's holonomy is then (Dρ)_f for the spin connection (= ∫_f K dA,
:func:`~.grid.plaquette_holonomy`, :func:`~.mesh.face_holonomy`) and (Dφ)_f for the charge's
phases, so sρ and φ add in one U(1) bundle exactly as sK and qB/ħ add in dω and dA.

1. Face fluxes Φ_f = (q/ħ)∫_f B dA by the discretisation's :class:`FaceQuadrature`
   (``flux`` N: Φ_f = 2πN·A_f/A with A = Σ_f A_f, exactly the uniform field).
2. On a closed surface ΣΦ_f = (q/ħ)∮B dA must be 2πn (Dirac): the total is taken from the
   accurate chart integral where there is one (:func:`quantised_total` refuses otherwise),
   the face fluxes are corrected by their share of the (quadrature-sized) difference, and the
   "Dirac string" 2πn is put on one face: Φ'_f = Φ_f − 2πn δ_{f,f₀}, ΣΦ' = 0.
3. φ solves Dφ = Φ' exactly (so (Dφ)_f = Φ_f mod 2π on every face): the minimum of
   Σ_e w_e φ_e² under that constraint, φ = W⁻¹Dᵀy with (DW⁻¹Dᵀ) y = Φ' (one sparse
   symmetric solve on the faces, y pinned on f₀ where the system is singular: its null space
   is the constants, Dᵀ1 = 0 on a closed oriented complex, and ΣΦ' = 0 makes it consistent).
   Any positive weights give an exact solution; the weights (the conductances, floored) only
   fix the gauge: the discrete Coulomb gauge, with no harmonic part. That matters where the
   surface has non-contractible loops (torus, annulus): the field does not fix the holonomies
   round them (Aharonov–Bohm fluxes), and this gauge is the convention — for a uniform field
   on a flat torus a change of it is a magnetic translation, which leaves the levels alone.

**Scalar terms** (bundle.potential, in energy units — hence ``hbar`` and ``mass``): the
``potential`` formula, (ħ²/2m)·ξ·2K and for ``dacosta`` −(ħ²/2m)(H² − K), at the free nodes
(Dirichlet nodes are eliminated, so nothing is evaluated there). Grid: exact K and H of the
chart at the nodes (:func:`chart_mean_curvature`). Mesh: :func:`mesh_curvatures`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sps

from curvedspin.classical.errors import InputError

from ..bundle import DiscreteBundle
from ..fields import Fields

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    from .intrinsic import IntrinsicTriangulation
    from .mesh import TriangleMesh

__all__ = ["FaceComplex", "FaceQuadrature", "edge_phases", "quantised_total",
           "face_fluxes", "surface_function", "chart_mean_curvature", "mesh_curvatures",
           "mesh_face_complex", "mesh_face_quadrature", "apply_fields", "mesh_fields",
           "QUANTISATION_TOLERANCE"]

# Relative tolerance of Dirac's condition, |N − round(N)| ≤ tol·(1 + ∫|qB/ħ|dA/2π): the
# total comes from 64-point Gauss–Legendre on the chart (smooth fields: error ~1e-14) or is a
# sum of face fluxes (rounding ~1e-15 each); 1e-9 is far above both and far below any flux a
# user means to be fractional (a typed field with 7 digits fails: give pi, or use flux).
QUANTISATION_TOLERANCE = 1e-9


@dataclass(frozen=True)
class FaceComplex:
    """The faces of a bundle's graph as signed cycles of its edges (module docstring).

    ``face``, ``edge``, ``sign`` (nnz,): face f contains edge e with sign ±1 (+1: the face's
    counter-clockwise boundary runs along edge (i, j) from j to i). ``closed``: every edge in a
    face lies in two (no boundary).
    """

    face: np.ndarray
    edge: np.ndarray
    sign: np.ndarray
    n_faces: int
    n_edges: int

    @property
    def incidence(self) -> sps.csr_matrix:
        """D (faces × edges): the discrete exterior derivative on 1-forms."""
        return sps.csr_matrix((self.sign.astype(float), (self.face, self.edge)),
                              shape=(self.n_faces, self.n_edges))

    @property
    def closed(self) -> bool:
        count = np.bincount(self.edge, minlength=self.n_edges)
        return not np.any(count == 1)

    def check_oriented(self) -> None:
        """Refuse a complex whose faces do not induce opposite signs on shared edges (no
        orientation: a magnetic field, a 2-form, needs one)."""
        count = np.bincount(self.edge, minlength=self.n_edges)
        if np.any(count > 2):
            raise InputError("a magnetic field needs a manifold surface: an edge lies in "
                             f"{int(count.max())} faces")
        net = np.bincount(self.edge, weights=self.sign, minlength=self.n_edges)
        bad = np.flatnonzero((count == 2) & (net != 0))
        if bad.size:
            raise InputError("a magnetic field needs an oriented surface: the faces on both "
                             f"sides of edge {int(bad[0])} traverse it the same way")


@dataclass(frozen=True)
class FaceQuadrature:
    """Quadrature points of the faces: point t lies in face ``face[t]`` with area weight
    ``weight[t]`` (∫_f g dA ≈ Σ_t weight·g), chart coordinates ``coords`` (T, 2) (None on a
    mesh file) and position ``xyz`` (T, 3)."""

    face: np.ndarray
    weight: np.ndarray
    coords: np.ndarray | None
    xyz: np.ndarray

    def areas(self, n_faces: int) -> np.ndarray:
        return np.bincount(self.face, weights=self.weight, minlength=n_faces)


def surface_function(text: str, name: str, manifold: Manifold | None
                     ) -> Callable[[np.ndarray | None, np.ndarray], np.ndarray]:
    """A formula (safe parser) in the surface's coordinates and x, y, z of the embedding,
    as a function of (coords (T, 2) or None, xyz (T, 3)) refusing non-finite values.

    A coordinate named like an embedding axis (the graph's x, y) is that coordinate: on the
    graph they are equal anyway.
    """
    import sympy as sp

    from curvedspin.classical.formula import FormulaError, parse_formula

    coords = list(manifold.coords) if manifold is not None else []
    taken = {str(c) for c in coords}
    embedded = manifold is None or (manifold.embedding is not None
                                    and manifold.embedding.shape[0] == 3)
    # without an embedding in R³ there is no x, y, z: the parser then refuses those names
    axes = [(k, sp.Symbol(a, real=True)) for k, a in enumerate("xyz")
            if a not in taken and embedded]
    try:
        expr = parse_formula(text, [*coords, *(s for _, s in axes)])
    except FormulaError as exc:
        raise InputError(f"{name}: {exc}", params=(name,)) from None
    f = sp.lambdify([*coords, *(s for _, s in axes)], expr, modules="numpy")
    labels = ", ".join([*map(str, coords), *(str(s) for _, s in axes)])

    def evaluate(u: np.ndarray | None, xyz: np.ndarray) -> np.ndarray:
        if coords and u is None:
            raise InputError(f"the {name} formula uses the surface's coordinates, which a "
                             "mesh file does not have: write it in x, y, z", params=(name,))
        args = ([u[:, k] for k in range(len(coords))] if coords else []) + \
            [xyz[:, k] for k, _ in axes]
        with np.errstate(all="ignore"):
            try:
                v = np.broadcast_to(np.asarray(f(*args), dtype=float), (len(xyz),))
            except (TypeError, ValueError):
                raise InputError(f"the {name} formula {text!r} is not real on the surface",
                                 params=(name,)) from None
        bad = ~np.isfinite(v)
        if bad.any():
            t = int(np.argmax(bad))
            point = [*(u[t] if coords else []), *(xyz[t, k] for k, _ in axes)]
            raise InputError(f"the {name} formula {text!r} is not finite at ({labels}) = "
                             f"({', '.join(f'{p:.6g}' for p in point)})", params=(name,))
        return np.array(v)

    return evaluate


def quantised_total(total: float, magnitude: float) -> int:
    """n with (q/ħ)∮B dA = 2πn, refusing an unquantised total (``magnitude`` = ∫|qB/ħ| dA)."""
    N = total / (2 * math.pi)
    n = int(round(N))
    tol = QUANTISATION_TOLERANCE * (1 + magnitude / (2 * math.pi))
    if abs(N - n) > tol:
        raise InputError(f"the total flux on a closed surface must be quantised: "
                         f"(q/ħ)∮B dA = 2π·{N:.10g}, not 2π times an integer (Dirac)",
                         params=("field", "charge"))
    return n


def face_fluxes(fields: Fields, cx: FaceComplex, quad: FaceQuadrature, *, hbar: float,
                manifold: Manifold | None = None, surface_area: float | None = None
                ) -> tuple[np.ndarray, int]:
    """Φ_f and, on a closed surface, the total flux quanta n (0 on an open one)."""
    F = cx.n_faces
    A_f = quad.areas(F)
    closed = cx.closed
    if fields.flux is not None:
        N = float(fields.flux)
        if closed:
            if abs(N - round(N)) > QUANTISATION_TOLERANCE * (1 + abs(N)):
                raise InputError(f"the flux through a closed surface must be a whole number "
                                 f"of quanta, got {N:g}", params=("flux",))
            N = float(round(N))
        # A = Σ A_f on a closed surface makes ΣΦ_f = 2πN to rounding; a grid with boundary
        # rows has faces short of the surface, so the uniform B = 2πNħ/(qA) uses the true A
        area = float(np.sum(A_f)) if closed or surface_area is None else surface_area
        return 2 * math.pi * N * A_f / area, int(round(N)) if closed else 0
    B = surface_function(fields.field, "field", manifold)
    scale = fields.charge / hbar
    Phi = scale * np.bincount(quad.face, weights=quad.weight * B(quad.coords, quad.xyz),
                              minlength=F)
    if not closed:
        return Phi, 0
    total, magnitude = float(np.sum(Phi)), float(np.sum(np.abs(Phi)))
    if manifold is not None and manifold.domain is not None and manifold.embedding is not None:
        def qb(*u: np.ndarray) -> np.ndarray:
            pts = np.stack([np.ravel(x) for x in u], 1)
            return scale * B(pts, manifold.embed(*pts.T)).reshape(np.shape(u[0]))

        total = manifold.integrate(qb)
        magnitude = manifold.integrate(lambda *u: np.abs(qb(*u)))
    n = quantised_total(total, magnitude)
    # the faces' quadrature misses 2πn by its own error (O(h²) on a mesh, O(h⁸) on the grid):
    # shared out by area it is a field change of that size, and Σ Φ_f = 2πn to rounding
    Phi -= (np.sum(Phi) - 2 * math.pi * n) * A_f / np.sum(A_f)
    return Phi, n


def edge_phases(cx: FaceComplex, Phi: np.ndarray, n: int = 0, *,
                weights: np.ndarray | None = None, dirac_face: int = 0
                ) -> tuple[np.ndarray, float]:
    """φ (E,) with (Dφ)_f = Φ_f mod 2π on every face, and the residual max|Dφ − Φ'|.

    Φ' = Φ − 2πn δ_{f, dirac_face}; φ minimises Σ w_e φ_e² under Dφ = Φ' (module docstring),
    w the conductances floored at 1e-3 of their median (cotan weights may be ≤ 0; the floor
    only chooses the gauge). Two rounds of refinement leave a residual of rounding size,
    checked against 1e-10·(1 + max|Φ'|).
    """
    from scipy.sparse.linalg import splu

    from ..eigensolver.ordering import fill_reducing_order

    cx.check_oriented()
    D = cx.incidence
    target = np.asarray(Phi, dtype=float).copy()
    closed = cx.closed
    if closed:
        if not 0 <= dirac_face < cx.n_faces:
            raise InputError(f"dirac_face {dirac_face} is not a face (0..{cx.n_faces - 1})")
        target[dirac_face] -= 2 * math.pi * n
    elif n:
        raise InputError("a Dirac string needs a closed surface")
    w = np.ones(cx.n_edges) if weights is None else np.abs(np.asarray(weights, float))
    w = np.maximum(w, 1e-3 * np.median(w[w > 0]))
    Dw = D @ sps.diags(1.0 / w)
    L = (Dw @ D.T).tocsc()
    keep = np.flatnonzero(np.arange(cx.n_faces) != dirac_face) if closed else \
        np.arange(cx.n_faces)
    A = sps.csr_matrix(L[keep][:, keep])
    # METIS nested dissection of the dual graph: SuperLU's own orderings fill in badly here
    # (MMD: 12.7 s at 20,480 faces against 0.1 s)
    perm, _ = fill_reducing_order(A)
    lu = splu(sps.csc_matrix(A[perm][:, perm]), permc_spec="NATURAL", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    y = np.zeros(cx.n_faces)
    phi = np.zeros(cx.n_edges)
    for _ in range(3):             # a solve and two refinements (the residual then rounding)
        r = (target - D @ phi)[keep]
        y[keep[perm]] = lu.solve(r[perm])
        phi = phi + Dw.T @ y
        y[:] = 0
    residual = float(np.max(np.abs(D @ phi - target), initial=0.0))
    if residual > 1e-10 * (1 + np.max(np.abs(target), initial=0.0)):
        raise RuntimeError(f"magnetic phases: residual {residual:.3g} is not rounding")
    return phi, residual


def chart_mean_curvature(manifold: Manifold, *u: np.ndarray) -> np.ndarray:
    """H = ½ g^{ij} II_ij, II_ij = ∂_i∂_jX · n with n = e_1 × e_2 (the frame's normal), of
    a surface embedded in R³. The sign follows n; the da Costa term needs only H²."""
    import sympy as sp

    from curvedspin.classical.symbolic import _diff

    X, c = manifold.embedding, manifold.coords
    if X is None or X.shape[0] != 3 or manifold.dim != 2:
        raise InputError("the da Costa ordering needs a surface embedded in R³",
                         params=("ordering",))
    second = [[[_diff(_diff(X[k], c[a]), c[b]) for k in range(3)] for b in range(2)]
              for a in range(2)]
    f = sp.lambdify(c, second, modules="numpy")
    pts = np.broadcast_arrays(*[np.asarray(x, dtype=float) for x in u])
    Xuu = np.empty((2, 2, 3) + pts[0].shape)
    for a in range(2):
        for b in range(2):
            for k, v in enumerate(f(*pts)[a][b]):
                Xuu[a, b, k] = v
    E = manifold.frame_vectors_at(*pts)                           # (..., 3, 2)
    nrm = np.cross(E[..., :, 0], E[..., :, 1])
    II = np.einsum("abk...,...k->...ab", Xuu, nrm)
    ginv = np.linalg.inv(manifold.metric_at(*pts))
    return 0.5 * np.einsum("...ab,...ab->...", ginv, II)


def mesh_curvatures(mesh: TriangleMesh, bundle: DiscreteBundle
                    ) -> tuple[np.ndarray, np.ndarray]:
    """K and H at the vertices of a mesh bundle.

    K_v = (2π − Θ_v)/M_v, the angle defect over the vertex's (barycentric) mass, so that
    Σ_v M_v K_v = 2πχ exactly; H_v = ½|Δx|_v with the sign of n_v·Δx (n_v the area-weighted
    face normal), Δx_v = (1/M_v) Σ_{h out of v} w_h (x_head − x_v), the cotan Laplacian of
    the positions (Δx = 2Hn on a smooth surface), edge vectors from the developed faces.
    """
    tail = mesh.tails
    nv = mesh.n_vertices
    theta = np.bincount(tail, weights=mesh.corner_angles, minlength=nv)
    K = (2 * math.pi - theta) / bundle.mass
    w = bundle.weights[bundle.info["halfedge_edge"]]
    lap = np.stack([np.bincount(tail, weights=w * mesh.halfedge_vectors[:, k], minlength=nv)
                    for k in range(3)], 1) / bundle.mass[:, None]
    P = mesh.corner_positions
    fn = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    normal = np.stack([np.bincount(mesh.faces.ravel(), weights=np.repeat(fn[:, k], 3),
                                   minlength=nv) for k in range(3)], 1)
    H = 0.5 * np.linalg.norm(lap, axis=1) * np.sign(np.einsum("vk,vk->v", lap, normal))
    return K, H


def mesh_face_complex(bundle: DiscreteBundle) -> FaceComplex:
    """A mesh bundle's triangles as cycles of its edges (the halfedge signs of
    :func:`~.mesh.face_holonomy`)."""
    e = bundle.info["halfedge_edge"]
    return FaceComplex(face=np.arange(len(e)) // 3, edge=e,
                       sign=bundle.info["halfedge_sign"].astype(np.int64),
                       n_faces=len(e) // 3, n_edges=len(bundle.edges))


def mesh_face_quadrature(mesh: TriangleMesh) -> FaceQuadrature:
    """The vertex rule on each flat triangle, A_f/3 at each corner: exact for a field linear
    on the face, so second order like the mesh itself, and it needs the field only at the
    vertices, where both a mesh file's x, y, z and a catalogue mesh's chart coordinates are
    known (a chart point inside a triangle across a seam or round a pole is not)."""
    F = mesh.faces.ravel()
    coords = getattr(mesh, "coords", None)
    return FaceQuadrature(face=np.repeat(np.arange(len(mesh.faces)), 3),
                          weight=np.repeat(mesh.face_areas / 3, 3),
                          coords=None if coords is None else coords[F],
                          xyz=mesh.vertices[F])


def _node_potential(fields: Fields, *, hbar: float, mass: float, free: np.ndarray,
                    coords: np.ndarray | None, xyz: np.ndarray, manifold: Manifold | None,
                    curvatures: Callable[[], tuple[np.ndarray, np.ndarray | None]]
                    ) -> np.ndarray:
    """V + V_order at the nodes (zero at Dirichlet nodes, which are eliminated)."""
    V = np.zeros(len(free))
    c = None if coords is None else coords[free]
    if fields.potential is not None:
        V[free] += surface_function(fields.potential, "potential", manifold)(c, xyz[free])
    if fields.xi != 0 or fields.ordering == "dacosta":
        K, H = curvatures()
        unit = hbar**2 / (2 * mass)
        V[free] += unit * fields.xi * 2 * K[free]
        if fields.ordering == "dacosta":
            V[free] -= unit * (H[free] ** 2 - K[free])
    return V


def apply_fields(bundle: DiscreteBundle, fields: Fields | None, *, hbar: float,
                 mass: float, complex_: Callable[[], FaceComplex],
                 quadrature: Callable[[], FaceQuadrature],
                 curvatures: Callable[[], tuple[np.ndarray, np.ndarray]],
                 coords: np.ndarray | None, manifold: Manifold | None = None,
                 surface_area: float | None = None, dirac_face: int = 0) -> DiscreteBundle:
    """The bundle with ``phases`` and ``potential`` filled from ``fields`` (unchanged, the
    same object, for None or trivial fields). ``complex_``, ``quadrature`` and
    ``curvatures`` (K, H at the nodes) are called only when needed."""
    if fields is None or fields.trivial:
        return bundle
    if not (math.isfinite(hbar) and math.isfinite(mass) and hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive numbers")
    phases = potential = None
    info = dict(bundle.info, fields=fields.to_dict())
    if fields.magnetic:
        cx = complex_()
        cx.check_oriented()
        Phi, n = face_fluxes(fields, cx, quadrature(), hbar=hbar, manifold=manifold,
                             surface_area=surface_area)
        phases, residual = edge_phases(cx, Phi, n, weights=bundle.weights,
                                       dirac_face=dirac_face)
        info.update(flux_quanta=n, face_flux=Phi, phase_residual=residual)
    if fields.scalar:
        free = np.ones(bundle.n_nodes, bool) if bundle.dirichlet is None else ~bundle.dirichlet
        potential = _node_potential(fields, hbar=hbar, mass=mass, free=free, coords=coords,
                                    xyz=bundle.xyz, manifold=manifold, curvatures=curvatures)
    return replace(bundle, phases=phases, potential=potential, info=info)


def mesh_fields(bundle: DiscreteBundle, mesh: TriangleMesh | IntrinsicTriangulation,
                fields: Fields | None, *, hbar: float = 1.0, mass: float = 1.0,
                manifold: Manifold | None = None, dirac_face: int = 0) -> DiscreteBundle:
    """:func:`apply_fields` on a mesh bundle (``manifold``: the catalogue surface that
    ``mesh`` — then a :class:`~.surface_mesh.SurfaceMesh` — meshes, for formulas in its
    coordinates and the exact total flux).

    ``mesh`` is the triangulation whose faces the bundle's halfedges are: the mesh as given,
    or its :class:`~.intrinsic.IntrinsicTriangulation` (the default of
    :func:`~.mesh.mesh_bundle`). Then the face complex is the intrinsic one, a uniform flux is
    shared by the intrinsic face areas, a formula field is integrated by the vertex rule on the
    intrinsic faces (it needs only the vertex values, which do not change), and the da Costa
    mean curvature is the intrinsic cotan Laplacian of the positions (chords across the
    intrinsic edges)."""
    return apply_fields(
        bundle, fields, hbar=hbar, mass=mass,
        complex_=lambda: mesh_face_complex(bundle),
        quadrature=lambda: mesh_face_quadrature(mesh),
        curvatures=lambda: mesh_curvatures(mesh, bundle),
        coords=getattr(mesh, "coords", None) if manifold is not None else None,
        manifold=manifold, dirac_face=dirac_face)

"""Finite volumes on a three-dimensional coordinate chart, for spin-j fields.

The same Dirichlet form as on surfaces (:mod:`curvedspin.quantum.bundle`), now with an SO(3)
frame bundle: ψ has 2j+1 components in the chart's orthonormal frame (Gram–Schmidt of
∂_1, ∂_2, ∂_3, :class:`~curvedspin.classical.geometry.Manifold`), nodes are the cell centres
(cell-centred in every coordinate, so no node sits on a coordinate axis), and

    ⟨ψ, Lψ⟩ = Σ_edges w_e |ψ_A − U_e ψ_B|² + Σ_corners Σ_{i≠j} K_ij ⟨ā_i, ā_j⟩
              + Σ_boundary w_b |ψ_A|²,

the discrete ∫ g^ij ⟨D_iψ, D_jψ⟩ √g d³u:

* **edges** join neighbouring centres A, B = A + h_d e_d. w_e = (√g g^dd)(midpoint)·h_1h_2h_3/h_d²
  (the two-point flux, midpoint rule); U_e the SU(2) lift of the parallel transport B → A,
  exp(−i v·J) with v_k = ½ ε_kab ∫_B^A ω_ab (the connection 1-form of the frame at the midpoint;
  D_i = ∂_i + (i/2) ω_ab,i Σ^ab, docs "Physics"), stored as a unit quaternion.
* **corners** carry the cross terms g^ij, i ≠ j, of a non-orthogonal metric: at each interior
  vertex P of the cell grid, ā_i = (1/4h_i) Σ_{4 edges ∥ i round P} T_A (U_e ψ_B − ψ_A), each
  edge difference taken to P's frame by the transport T_A from its end A to P; K = vol_P
  (g^ij)_{i≠j}(P). The average over the four parallel edges is a centred difference at P
  (the holonomy of the triangles P-A-B cancels between opposite edges), so the cross terms
  are second order. The layer of corners on a closed face is left out: there √g g^ij → 0
  (an axis) or the tangential derivatives vanish (Dirichlet), an O(h²) omission.
* **boundary** links join a row of centres to a Dirichlet face (ψ = 0 there) at distance h/2.
* masses are the cell volumes ∫√g d³u (Gauss–Legendre, 3 points per axis).

Hermitian and gauge covariant by construction (random frame rotations per node leave the
spectrum unchanged: tests/physics/test_grid3d.py). Positive semi-definite: Cauchy–Schwarz
gives |ā_i|² ≤ (1/4h_i²) Σ_e |U_eψ_B − ψ_A|², and K + Λ ≥ 0 for Λ_i = vol g^ii Σ_{j≠i}|ρ_ij|
(ρ_ij = g^ij/√(g^ii g^jj), Gershgorin on D^{-1/2}KD^{-1/2}), so L ≥ 0 whenever every edge has
w_e ≥ Σ_{P∋e} Λ_{P,i}/(4h_i²). That margin is computed for every bundle and a chart that fails
it (a metric too far from orthogonal for this grid) is refused, not solved.

Ends of a non-periodic coordinate are either **axes**, where a coordinate circle collapses
(√g → 0: η = 0, π/2 in Hopf coordinates on S³, θ = 0, π on S² × S¹) and no flux crosses,
or **Dirichlet** faces. A circle collapsing on an axis is contractible, so its spin
structure is unique: the chart frame winds round the axis and the lift of the wrap link is
the sign of the SU(2) holonomy of a small loop next to the axis (−1 for the coordinate frame
of S², as on surfaces). Other periodic coordinates take 'p' or 'a' from ``spin_structure``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.geometry import Manifold

from ..spin import quaternion_from_rotvec, quaternion_multiply

__all__ = ["ChartAxis", "ChartGrid", "chart_axes", "chart_grid", "Grid3dError",
           "POSITIVITY_MARGIN"]

POSITIVITY_MARGIN = 1.0      # w_e / bound_e must exceed this for L ≥ 0 (module docstring)
_AXIS_TOL = 1e-12            # g_dd(face) ≤ this · max g_dd: the d-circle collapses there
_GAUSS = 3                   # Gauss–Legendre points per axis for the cell volumes
_LOOP_STEPS = 2048           # transports round the small loop next to an axis
_EPS = np.zeros((3, 3, 3))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_a, _b, _c], _EPS[_b, _a, _c] = 1.0, -1.0


class Grid3dError(InputError):
    """The 3D grid cannot discretise this chart (one-line message)."""


@dataclass(frozen=True)
class ChartAxis:
    """One coordinate of the chart: [lo, hi] in n cells; ``ends`` for a closed coordinate
    ('axis' or 'dirichlet' at lo and hi), ``sign`` the lift of the wrap link (periodic)."""

    lo: float
    hi: float
    n: int
    periodic: bool
    ends: tuple[str, str] | None = None
    sign: int = 1

    @property
    def h(self) -> float:
        return (self.hi - self.lo) / self.n

    def centre(self, i: np.ndarray) -> np.ndarray:
        return self.lo + (np.asarray(i) + 0.5) * self.h


def _wrap(m: Manifold, pts: list[np.ndarray]) -> list[np.ndarray]:
    """Coordinates of periodic axes taken into [lo, hi) (formulas are trusted on the box)."""
    out = []
    for d, x in enumerate(pts):
        lo, hi = m.domain[d]
        out.append(lo + np.mod(x - lo, hi - lo) if m.periodic[d] else x)
    return out


def _transport(m: Manifold, x: list[np.ndarray], y: list[np.ndarray]) -> np.ndarray:
    """q of the parallel transport x → y along the straight coordinate segment (midpoint
    rule, O(|y − x|³)): exp(−i v·J), v_k = ½ ε_kab ω_ab,i (y − x)^i at the midpoint."""
    mid = _wrap(m, [0.5 * (a + b) for a, b in zip(x, y, strict=True)])
    omega = m.connection_form_at(*mid)                     # [..., a, b, i]
    delta = np.stack(np.broadcast_arrays(*[b - a for a, b in zip(x, y, strict=True)]), -1)
    v = 0.5 * np.einsum("kab,...abi,...i->...k", _EPS, omega, delta)
    return quaternion_from_rotvec(v)


def _inverse_metric(m: Manifold, pts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(√g, g^ij) at the points."""
    pts = _wrap(m, pts)
    g = m.metric_at(*pts)
    return np.sqrt(np.linalg.det(g)), np.linalg.inv(g)


def chart_axes(m: Manifold, shape: tuple[int, int, int], spin_structure: str | None = None,
               dirichlet: tuple[bool, bool, bool] | None = None) -> tuple[ChartAxis, ...]:
    """The three axes of an n1×n2×n3 cell grid: ends classified, wrap lifts fixed.

    ``spin_structure`` has one letter, 'p' or 'a', per periodic coordinate (in order;
    default all 'p'); a circle that collapses on an axis must be given 'p' (its structure
    is unique). ``dirichlet[d]`` makes the non-axis ends of coordinate d Dirichlet faces
    (the default for every closed coordinate).
    """
    if m.dim != 3 or m.domain is None:
        raise Grid3dError("the 3D grid needs a three-dimensional chart with a domain")
    if len(shape) != 3 or any(int(n) < 3 for n in shape):
        raise Grid3dError(f"grid too small: {tuple(shape)} cells (at least 3 per axis)")
    periodic = [bool(p) for p in m.periodic]
    n_loops = sum(periodic)
    letters = "p" * n_loops if spin_structure is None else str(spin_structure)
    if len(letters) != n_loops or any(c not in "pa" for c in letters):
        raise Grid3dError(f"spin structure {spin_structure!r}: give one letter p or a per "
                          f"periodic coordinate ({n_loops} here)", params=("spin_structure",))
    # which circles collapse where: g_dd → 0 on a face of a closed coordinate
    collapse: dict[int, list[tuple[int, float]]] = {d: [] for d in range(3)}
    ends: dict[int, tuple[str, str]] = {}
    for c in range(3):
        if periodic[c]:
            continue
        kinds = []
        for end in m.domain[c]:
            pts = _face_points(m, c, end)
            g_face = m.metric_at(*pts)
            g_mid = m.metric_at(*_face_points(m, c, 0.5 * sum(m.domain[c])))
            shrinking = [d for d in range(3) if d != c and np.max(g_face[..., d, d])
                         <= _AXIS_TOL * np.max(g_mid[..., d, d])]
            for d in shrinking:
                collapse[d].append((c, end))
            kinds.append("axis" if shrinking else "dirichlet")
        ends[c] = (kinds[0], kinds[1])
    axes = []
    letter = iter(letters)
    for d in range(3):
        lo, hi = map(float, m.domain[d])
        if not periodic[d]:
            if collapse[d]:
                raise Grid3dError(f"coordinate {d + 1} collapses on a face but is not "
                                  "periodic: only a periodic coordinate circle can shrink "
                                  "to an axis")
            axes.append(ChartAxis(lo, hi, int(shape[d]), False, ends[d]))
            continue
        choice = next(letter)
        if collapse[d]:
            if choice != "p":
                raise Grid3dError(f"coordinate {d + 1} is a circle that collapses on an "
                                  "axis: its spin structure is unique (give 'p')",
                                  params=("spin_structure",))
            signs = {_axis_winding(m, d, c, end) for c, end in collapse[d]}
            if len(signs) != 1:
                raise Grid3dError(f"the frame winds inconsistently round the axes of "
                                  f"coordinate {d + 1}: no spin structure on this chart")
            sign = signs.pop()
        else:
            sign = -1 if choice == "a" else 1
        axes.append(ChartAxis(lo, hi, int(shape[d]), True, None, sign))
    return tuple(axes)


def _face_points(m: Manifold, c: int, value: float, count: int = 9) -> list[np.ndarray]:
    """A count² grid of interior points on the face u_c = value."""
    grids = []
    for d in range(3):
        lo, hi = m.domain[d]
        grids.append(np.array([value]) if d == c
                     else lo + (np.arange(count) + 0.5) * (hi - lo) / count)
    return list(np.meshgrid(*grids, indexing="ij"))


def _axis_winding(m: Manifold, d: int, c: int, end: float) -> int:
    """The lift (±1) of the d-loop that shrinks on the face u_c = end: the SU(2) holonomy of
    the loop at distance 1e-6 of the axis, which is ±1 (a loop that small is trivial in
    SO(3)); −1 means the frame winds round the axis and the wrap link needs that sign."""
    lo, hi = m.domain[c]
    inside = end + (1e-6 if end == lo else -1e-6) * (hi - lo)
    steps = _LOOP_STEPS
    t = m.domain[d][0] + (m.domain[d][1] - m.domain[d][0]) * np.arange(steps + 1) / steps
    pts = []
    for k in range(3):
        if k == d:
            pts.append(t)
        elif k == c:
            pts.append(np.full(steps + 1, inside))
        else:
            pts.append(np.full(steps + 1, 0.5 * sum(m.domain[k])))
    q = _transport(m, [p[:-1] for p in pts], [p[1:] for p in pts])
    total = np.array([1.0, 0.0, 0.0, 0.0])
    for step in q:
        total = quaternion_multiply(step, total)
    if abs(abs(total[0]) - 1) > 1e-3:
        raise Grid3dError(f"the loop of coordinate {d + 1} next to its axis has holonomy "
                          f"{total[0]:.3g}, not ±1: the chart is singular there")
    return 1 if total[0] > 0 else -1


@dataclass
class ChartGrid:
    """The elements of the Dirichlet form on (part of) a 3D cell grid.

    Node references are integer multi-indices (…, 3) that may step one past the last cell of
    a periodic axis (the wrap); :meth:`flat` maps them to node numbers and the factor (the
    wrap lift, or a Bloch phase) their components carry. ``base`` lists, per axis, the cell
    indices of the nodes this grid holds: all of them, or one (a translation-invariant axis
    reduced by Bloch's theorem, :mod:`.grid3d_bloch`).
    """

    axes: tuple[ChartAxis, ...]
    base: tuple[np.ndarray, ...]
    coords: np.ndarray                 # (N, 3) node coordinates (N = Π len(base))
    mass: np.ndarray                   # (N,)
    edge_a: np.ndarray                 # (E, 3) multi-indices
    edge_b: np.ndarray
    edge_w: np.ndarray                 # (E,)
    edge_q: np.ndarray                 # (E, 4): transport B → A
    edge_dir: np.ndarray               # (E,)
    boundary: np.ndarray               # (N,) conductance to a Dirichlet face (0: none)
    corner_ref: np.ndarray             # (C, 24, 3) node multi-indices of the cross terms
    corner_q: np.ndarray               # (C, 24, 4): node → corner frame
    corner_coef: np.ndarray            # (C, 24) ±1/(4h_i)
    corner_row: np.ndarray             # (C, 24) i ∈ {0, 1, 2}
    corner_K: np.ndarray               # (C, 3, 3) vol_P g^ij, zero diagonal
    corner_gii: np.ndarray             # (C, 3) g^ii(P), for the positivity margin
    margin: float = math.inf           # min w_e / bound_e (positivity, module docstring)
    info: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return len(self.mass)

    def flat(self, ref: np.ndarray, kappa: np.ndarray | None = None, *,
             lifts: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Node numbers and component factors of multi-indices ``ref`` (..., 3).

        A full axis: the index modulo n, and (``lifts``) the wrap lift ``sign`` for each
        step past the end — it matters only for half-integer j, where D^j(−q) = −D^j(q). A
        reduced axis (one base index): node 0 along it and the Bloch phase e^{iκ_d·index}
        (κ from ``kappa``, one per axis; unused entries ignored).
        """
        ref = np.asarray(ref)
        idx = np.zeros(ref.shape[:-1], dtype=np.int64)
        factor = np.ones(ref.shape[:-1], dtype=complex)
        for d, ax in enumerate(self.axes):
            r = ref[..., d]
            size = len(self.base[d])
            if size == ax.n:
                wraps = np.floor_divide(r, ax.n)
                if lifts and np.any(wraps) and ax.sign == -1:
                    factor = factor * np.where(wraps % 2 == 1, -1.0, 1.0)
                local = np.mod(r, ax.n)
            else:
                factor = factor * np.exp(1j * kappa[d] * (r - self.base[d][0]))
                local = np.zeros_like(r)
            idx = idx * size + local
        return idx, factor


def chart_grid(m: Manifold, axes: tuple[ChartAxis, ...],
               base: tuple[np.ndarray, ...] | None = None, *,
               positivity: bool = True) -> ChartGrid:
    """The elements of the finite-volume form on the nodes ``base`` (default: every cell).

    Raises :class:`Grid3dError` if the positivity margin fails (module docstring);
    ``positivity=False`` skips that check (element arrays only, for comparisons).
    """
    if base is None:
        base = tuple(np.arange(ax.n) for ax in axes)
    base = tuple(np.asarray(b, dtype=np.int64) for b in base)
    h = np.array([ax.h for ax in axes])
    vol = float(np.prod(h))
    grids = np.meshgrid(*base, indexing="ij")
    node_ref = np.stack([g.ravel() for g in grids], -1)            # (N, 3)
    centres = [ax.centre(node_ref[:, d]) for d, ax in enumerate(axes)]

    mass = _cell_volumes(m, axes, node_ref)

    # edges: from each node along each axis to the next (closed axes: not past the end)
    ea, eb, ew, eq, edir = [], [], [], [], []
    for d, ax in enumerate(axes):
        keep = np.ones(len(node_ref), bool) if ax.periodic else node_ref[:, d] < ax.n - 1
        a = node_ref[keep]
        b = a.copy()
        b[:, d] += 1
        xa = [ax_.centre(a[:, k]) for k, ax_ in enumerate(axes)]
        xb = [ax_.centre(b[:, k]) for k, ax_ in enumerate(axes)]
        mid = [0.5 * (p + q) for p, q in zip(xa, xb, strict=True)]
        rootg, ginv = _inverse_metric(m, mid)
        ea.append(a)
        eb.append(b)
        ew.append(rootg * ginv[:, d, d] * vol / h[d] ** 2)
        eq.append(_transport(m, xb, xa))
        edir.append(np.full(len(a), d))
    edge_a, edge_b = np.concatenate(ea), np.concatenate(eb)
    edge_w, edge_q, edge_dir = np.concatenate(ew), np.concatenate(eq), np.concatenate(edir)

    # Dirichlet faces: a link of length h/2 from the first/last row to ψ = 0
    boundary = np.zeros(len(node_ref))
    for d, ax in enumerate(axes):
        if ax.periodic:
            continue
        for end_kind, row, face in ((ax.ends[0], 0, ax.lo), (ax.ends[1], ax.n - 1, ax.hi)):
            if end_kind != "dirichlet":
                continue
            sel = node_ref[:, d] == row
            mid = [c[sel] for c in centres]
            mid[d] = 0.5 * (mid[d] + face)
            rootg, ginv = _inverse_metric(m, mid)
            boundary[sel] += rootg * ginv[:, d, d] * vol / (h[d] * (h[d] / 2))

    corners = _corners(m, axes, node_ref, h, vol)
    grid = ChartGrid(axes=axes, base=base, coords=np.stack(centres, -1), mass=mass,
                     edge_a=edge_a, edge_b=edge_b, edge_w=edge_w, edge_q=edge_q,
                     edge_dir=edge_dir, boundary=boundary, **corners)
    if not positivity:
        return grid
    grid.margin = _positivity_margin(grid)
    if grid.margin < POSITIVITY_MARGIN:
        raise Grid3dError(f"the chart is too far from orthogonal for the grid to stay "
                          f"positive (edge margin {grid.margin:.3g} < 1, see the grid3d "
                          f"notes): use coordinates closer to orthogonal")
    return grid


def _cell_volumes(m: Manifold, axes: tuple[ChartAxis, ...], ref: np.ndarray) -> np.ndarray:
    """∫√g over each cell, tensor Gauss–Legendre (exact to O(h^6) per cell)."""
    x, w = np.polynomial.legendre.leggauss(_GAUSS)
    total = np.zeros(len(ref))
    for i, j, k in np.ndindex(_GAUSS, _GAUSS, _GAUSS):
        pts = [ax.centre(ref[:, d]) + 0.5 * ax.h * x[(i, j, k)[d]]
               for d, ax in enumerate(axes)]
        total += w[i] * w[j] * w[k] * m.volume_element_at(*_wrap(m, pts))
    return total * np.prod([ax.h / 2 for ax in axes])


# the 8 centres round a corner, offsets o ∈ {0, 1}³, and the 12 edges (lower end A, upper
# end B, direction) between them
_OFFSETS = np.array([(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)])
_CORNER_EDGES = [(ia, ib, d) for d in range(3) for ia, oa in enumerate(_OFFSETS)
                 for ib, ob in enumerate(_OFFSETS)
                 if ob[d] - oa[d] == 1 and np.all(np.delete(ob - oa, d) == 0)]


def _corners(m: Manifold, axes: tuple[ChartAxis, ...], node_ref: np.ndarray, h: np.ndarray,
             vol: float) -> dict[str, np.ndarray]:
    """Cross-term elements at the interior vertices P = lower centre + h/2 (every node
    whose +1 neighbours exist along the closed axes)."""
    keep = np.ones(len(node_ref), bool)
    for d, ax in enumerate(axes):
        if not ax.periodic:
            keep &= node_ref[:, d] < ax.n - 1
    low = node_ref[keep]
    P = [ax.centre(low[:, d]) + 0.5 * ax.h for d, ax in enumerate(axes)]
    rootg, ginv = _inverse_metric(m, P)
    K = (rootg * vol)[:, None, None] * ginv
    gii = np.diagonal(ginv, axis1=1, axis2=2).copy()
    K[:, [0, 1, 2], [0, 1, 2]] = 0.0
    cross = np.any(np.abs(K) > 1e-14 * np.max(np.abs(ginv)) * np.max(rootg) * vol, axis=(1, 2))
    low, K, gii = low[cross], K[cross], gii[cross]
    P = [p[cross] for p in P]
    C = len(low)
    refs = low[:, None, :] + _OFFSETS[None, :, :]                    # (C, 8, 3)
    x = [ax.centre(refs[..., d]) for d, ax in enumerate(axes)]
    to_p = _transport(m, x, [p[:, None] for p in P])                  # (C, 8, 4)
    ref = np.empty((C, 24, 3), dtype=np.int64)
    q = np.empty((C, 24, 4))
    coef = np.empty((C, 24))
    row = np.empty((C, 24), dtype=np.int64)
    for e, (ia, ib, d) in enumerate(_CORNER_EDGES):
        xa = [c[:, ia] for c in x]
        xb = [c[:, ib] for c in x]
        u_ba = _transport(m, xb, xa)                                  # B → A
        ref[:, 2 * e], ref[:, 2 * e + 1] = refs[:, ib], refs[:, ia]
        q[:, 2 * e] = quaternion_multiply(to_p[:, ia], u_ba)          # B → A → P
        q[:, 2 * e + 1] = to_p[:, ia]
        coef[:, 2 * e], coef[:, 2 * e + 1] = 1 / (4 * h[d]), -1 / (4 * h[d])
        row[:, 2 * e] = row[:, 2 * e + 1] = d
    return {"corner_ref": ref, "corner_q": q, "corner_coef": coef, "corner_row": row,
            "corner_K": K, "corner_gii": gii}


def _positivity_margin(grid: ChartGrid) -> float:
    """min over edges of w_e / Σ_{P∋e} Λ_{P,i}/(4h_i²) (inf without cross terms)."""
    if len(grid.corner_K) == 0:
        return math.inf
    K, gii = grid.corner_K, grid.corner_gii
    # Λ_i = vol g^ii Σ_j |ρ_ij| = Σ_j |K_ij| √(g^ii / g^jj)
    ratio = np.sqrt(gii[:, :, None] / gii[:, None, :])
    lam = np.sum(np.abs(K) * ratio, axis=2)                           # (C, 3)
    h = np.array([ax.h for ax in grid.axes])
    key_n = np.prod([len(b) for b in grid.base])
    # the edge of each corner term: (node of its A end, direction), A = the −coef entry
    a_refs = grid.corner_ref[:, 1::2]                                # (C, 12, 3)
    dirs = grid.corner_row[:, 1::2]
    a_idx, _ = grid.flat(a_refs, np.zeros(3))
    bound = np.zeros(key_n * 3)
    np.add.at(bound, (a_idx * 3 + dirs).ravel(),
              (np.take_along_axis(lam, dirs, axis=1) / (4 * h[dirs] ** 2)).ravel())
    w = np.zeros(key_n * 3)
    e_idx, _ = grid.flat(grid.edge_a, np.zeros(3))
    np.add.at(w, e_idx * 3 + grid.edge_dir, grid.edge_w)
    sel = bound > 0
    return float(np.min(w[sel] / bound[sel])) if np.any(sel) else math.inf

"""Interference observables: the density along a curve, fringe spacing, visibility, and the
fringe shift between two runs with an error estimate.

Everything works on a *sampled density*: arc-length positions x_j along a :class:`Curve` and the
values I_j = |ψ|² there, so bundle states (grid, mesh) and the exact azimuthal-block propagator
are treated alike. Curves (:func:`parallel_curve`, :func:`geodesic_curve`,
:func:`polyline_curve`) are sampled uniformly in arc length; the density on them comes from

* a grid bundle: cubic-spline interpolation of the nodal density in the chart (error
  O(h⁴ ∂⁴I), fourth order; ``order=1``: bilinear, error ≤ (h₁²|∂₁²I| + h₂²|∂₂²I|)/8, which
  lifts the fringes' minima by ≈ (qh)²/16 of the maxima and so lowers the visibility;
  outside the outermost row of cell centres of a non-periodic chart the nearest row's value);
* a mesh bundle: a least-squares quadratic through the 18 nearest vertices, in the tangent
  plane of the nearest triangle (error O(h³), third order; ``order=1``: barycentric on that
  triangle, second order). The nearest triangle is sought among those at the point's eight
  nearest vertices: keep curves off the seam of a periodic chart's mesh, whose seam
  triangles join its far sides;
* the exact propagator (:class:`~.axisym_exact.AxisymExact`): ψ itself at the curve's points,
  by the block sums Σ_m g_m(t) e^{imφ}/√(2π) (:func:`density_exact`), no interpolation;
* any callable state ψ(T, P) (:func:`density_of_state`).

Fringes are fitted (:func:`fit_fringes`, in :mod:`.interference_fits`, re-exported here) by
least squares to

    I(x) = exp(−(x − x₀)²/(2σ²)) · [A + B cos(q(x − x_ref) − θ)],

started from the moments of I (x₀, σ), the peak of the zero-padded FFT of I − A·G refined by a
parabola through the log-spectrum's three top bins (q), and a linear solve (A, B, θ). Spacing
2π/q, visibility V = B/A (the envelope divided out: (I_max − I_min)/(I_max + I_min) of the
fringe at the envelope's centre), θ the phase at x_ref (a maximum at x_ref + θ/q). Errors
from the covariance s²(JᵀJ)⁻¹, s² the residual variance. The shift between two runs
(:func:`fringe_shift`) fits both with the same x_ref: Δθ/2π wrapped to (−½, ½] — positive when
the fringes moved toward increasing x — with an error from the two fits' covariances and from
the difference between the fits in two windows (±3σ and ±2σ about x₀).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from curvedspin.classical.geometry import Manifold

from .interference_fits import (
    FringeFit,
    FringeShift,
    InterferenceError,
    fit_fringes,
    fringe_shift,
)

__all__ = ["Curve", "parallel_curve", "geodesic_curve", "polyline_curve", "density_on_bundle",
           "density_exact", "density_of_state", "FringeFit", "fit_fringes", "FringeShift",
           "fringe_shift", "InterferenceError"]


@dataclass(frozen=True)
class Curve:
    """Points along a curve, uniform in arc length: ``arc`` (n,) from the start, ``xyz``
    (n, 3) in R³, ``coords`` (n, 2) chart points (None on a mesh file), ``kind``."""

    arc: np.ndarray
    xyz: np.ndarray
    coords: np.ndarray | None
    kind: str

    def to_dict(self) -> dict:
        """JSON record: kind, length, points."""
        return {"kind": self.kind, "length": float(self.arc[-1]), "points": len(self.arc)}


def _points(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 8:
        raise InterferenceError(f"a curve needs at least 8 points, got {n!r}")
    return int(n)


def parallel_curve(manifold: Manifold, t: float, phi: tuple[float, float] = (0.0, 2 * math.pi),
                   n: int = 512) -> Curve:
    """The parallel t = const from φ = phi[0] to phi[1] on a surface of revolution.

    Parameters
    ----------
    manifold : Manifold
        A surface of revolution (chart (t, φ)).
    t : float
        The parallel's t.
    phi : tuple of float
        Its φ range (phi[1] > phi[0]; at most 2π).
    n : int
        Points (the endpoint included).

    Returns
    -------
    Curve
        Arc length ∫√g_φφ dφ.
    """
    n = _points(n)
    lo, hi = (float(x) for x in phi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi <= lo + 2 * math.pi + 1e-12):
        raise InterferenceError(f"the parallel's phi range must be increasing, at most 2π, "
                                f"got ({lo:g}, {hi:g})")
    (t0, t1), _ = manifold.domain
    if not t0 <= t <= t1:
        raise InterferenceError(f"t = {t:g} is off the chart ({t0:g} ≤ t ≤ {t1:g})")
    P = np.linspace(lo, hi, n)
    T = np.full(n, float(t))
    rho = np.sqrt(np.asarray(manifold.metric_at(T, P), float)[:, 1, 1])
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (rho[1:] + rho[:-1]) * np.diff(P))])
    return Curve(arc, manifold.embed(T, P), np.stack([T, P], 1), "parallel")


def geodesic_curve(manifold: Manifold, start: Sequence[float], heading: float, length: float,
                   n: int = 512) -> Curve:
    """The geodesic arc of ``length`` from the chart point ``start`` along ``heading``
    (radians from e_1 toward e_2 there); to centre it on a point, start half a length back.

    Parameters
    ----------
    manifold : Manifold
        The surface.
    start : sequence of float
        The chart point.
    heading, length : float
        Direction and length (> 0).
    n : int
        Points.

    Returns
    -------
    Curve
        Chart points unwrapped on periodic charts (wrap them to read the chart's values).
    """
    from .packet_geodesics import geodesic_path

    n = _points(n)
    if not (math.isfinite(length) and length > 0 and math.isfinite(heading)):
        raise InterferenceError(f"the geodesic needs a finite heading and a length > 0, got "
                                f"{heading!r}, {length!r}")
    v = length * np.array([math.cos(heading), math.sin(heading)])
    g = geodesic_path(manifold, start, v, n=n)
    c = g["coords"]
    return Curve(g["lam"] * length, manifold.embed(c[:, 0], c[:, 1]), c, "geodesic")


def polyline_curve(manifold: Manifold | None, points: Sequence[Sequence[float]],
                   n: int = 512) -> Curve:
    """The polyline through chart ``points`` (straight in the chart between them), or through
    R³ points on a mesh file (``manifold`` None; chords), resampled uniformly in arc length.

    Parameters
    ----------
    manifold : Manifold or None
        The surface (None: points are x y z).
    points : sequence of sequence of float
        At least two vertices.
    n : int
        Points.

    Returns
    -------
    Curve
        Arc length from the metric (chart; 64 sub-steps per segment, midpoint rule) or chords.
    """
    n = _points(n)
    V = np.asarray(points, float)
    dim = 3 if manifold is None else 2
    if V.ndim != 2 or V.shape[1] != dim or len(V) < 2 or not np.all(np.isfinite(V)):
        raise InterferenceError(f"a polyline needs at least two finite points of {dim} "
                                "coordinates")
    if manifold is None:
        fine = V
        ds = np.linalg.norm(np.diff(V, axis=0), axis=1)
    else:
        s = np.linspace(0.0, 1.0, 65)
        fine = np.concatenate([V[i] + s[:-1, None] * (V[i + 1] - V[i])
                               for i in range(len(V) - 1)] + [V[-1:]])
        mid, du = 0.5 * (fine[1:] + fine[:-1]), np.diff(fine, axis=0)
        g = np.asarray(manifold.metric_at(mid[:, 0], mid[:, 1]), float)
        ds = np.sqrt(np.einsum("pi,pij,pj->p", du, g, du))
    cum = np.concatenate([[0.0], np.cumsum(ds)])
    if not cum[-1] > 0:
        raise InterferenceError("the polyline has zero length")
    arc = np.linspace(0.0, cum[-1], n)
    pts = np.stack([np.interp(arc, cum, fine[:, k]) for k in range(dim)], 1)
    if manifold is None:
        return Curve(arc, pts, None, "polyline")
    return Curve(arc, manifold.embed(pts[:, 0], pts[:, 1]), pts, "polyline")


# ------------------------------------------------------------------------ sampled densities
def _nodal_density(bundle, psi: np.ndarray) -> np.ndarray:
    psi = np.asarray(psi)
    dens = np.zeros(bundle.n_nodes)
    if len(psi) == bundle.n_nodes:
        dens[:] = np.abs(psi) ** 2
    elif bundle.dirichlet is not None and len(psi) == int(np.sum(~bundle.dirichlet)):
        dens[~bundle.dirichlet] = np.abs(psi) ** 2
    else:
        raise InterferenceError(f"the state has {len(psi)} values; the bundle has "
                                f"{bundle.n_nodes} nodes")
    return dens


def _grid_density(bundle, dens: np.ndarray, coords: np.ndarray, order: int) -> np.ndarray:
    """Spline interpolation (``order`` 1: bilinear, 3: cubic) of the cell-centred density in
    the chart: the array padded by whole cells (wrapped round periodic coordinates, the edge
    row repeated on a non-periodic one) so the spline's prefilter sees no false boundary."""
    from scipy.ndimage import map_coordinates

    n1, n2 = bundle.info["shape"]
    cc = bundle.info["coords"][: n1 * n2].reshape(n1, n2, 2)
    c1, c2 = cc[:, 0, 0], cc[0, :, 1]
    D = dens[: n1 * n2].reshape(n1, n2)
    h1, h2 = c1[1] - c1[0], c2[1] - c2[0]
    periodic1 = bool(bundle.info.get("periodic"))
    # the cubic prefilter's influence decays as 0.268^n: 12 cells leave < 1e-6 of it
    pad = 12
    D = np.pad(D, ((0, 0), (pad, pad)), mode="wrap")
    D = np.pad(D, ((pad, pad), (0, 0)), mode="wrap" if periodic1 else "edge")
    x1 = (coords[:, 0] - c1[0]) / h1
    x1 = np.mod(x1, n1) if periodic1 else np.clip(x1, 0.0, n1 - 1.0)
    x2 = np.mod((coords[:, 1] - c2[0]) / h2, n2)       # the second coordinate is periodic
    return map_coordinates(D, [x1 + pad, x2 + pad], order=order, mode="nearest")


def _mesh_density(bundle, dens: np.ndarray, xyz: np.ndarray, order: int) -> np.ndarray:
    """Order 1: barycentric on the nearest triangle among those at the eight nearest
    vertices. Order 2: a least-squares quadratic in the tangent plane of that triangle
    through the 18 nearest vertices (those within three of its edge lengths: not another
    sheet of the surface; barycentric where fewer than 9 remain)."""
    import scipy.sparse as sps
    from scipy.spatial import cKDTree

    from .packets import _closest_on_triangles

    faces = np.asarray(bundle.info["faces"])
    V = bundle.xyz
    nf = len(faces)
    # vertex -> incident faces, to find the candidate triangles without a scan of all faces
    inc = sps.csr_matrix((np.ones(3 * nf), (faces.ravel(), np.repeat(np.arange(nf), 3))),
                         shape=(len(V), nf))
    _, nearest = cKDTree(V).query(np.asarray(xyz, float), k=min(18, len(V)))
    out = np.empty(len(xyz))
    for k, p in enumerate(np.asarray(xyz, float)):
        cand = np.unique(inc[nearest[k, :8]].indices)
        X, W = _closest_on_triangles(p, *(V[faces[cand, c]] for c in range(3)))
        best = int(np.argmin(np.linalg.norm(X - p, axis=1)))
        f = faces[cand[best]]
        if order == 1:
            out[k] = W[best] @ dens[f]
            continue
        n = np.cross(V[f[1]] - V[f[0]], V[f[2]] - V[f[0]])
        n /= np.linalg.norm(n)
        e1 = V[f[1]] - V[f[0]]
        e1 -= (e1 @ n) * n
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        edge = float(np.max(np.linalg.norm(V[f] - V[np.roll(f, 1)], axis=1)))
        ring = nearest[k][np.linalg.norm(V[nearest[k]] - X[best], axis=1) <= 3 * edge]
        if len(ring) < 9:                   # too few neighbours for a stable quadratic
            out[k] = W[best] @ dens[f]
            continue
        q = (V[ring] - X[best]) @ np.stack([e1, e2], 1)
        h = float(np.max(np.linalg.norm(q, axis=1)))
        qs = q / h
        A = np.column_stack([np.ones(len(qs)), qs, qs[:, 0] ** 2, qs[:, 0] * qs[:, 1],
                             qs[:, 1] ** 2])
        out[k] = np.linalg.lstsq(A, dens[ring], rcond=None)[0][0]
    return out


def density_on_bundle(bundle, psi: np.ndarray, curve: Curve, order: int | None = None
                      ) -> np.ndarray:
    """|ψ|² of a bundle state interpolated along ``curve`` (module docstring).

    Parameters
    ----------
    bundle : DiscreteBundle
        A grid or mesh bundle.
    psi : numpy.ndarray
        The state on the unknowns (Dirichlet nodes removed) or on all nodes.
    curve : Curve
        Where to evaluate.
    order : int, optional
        Interpolation order: grid 1 (bilinear) or 3 (cubic spline, the default); mesh 1
        (barycentric) or 2 (local quadratic least squares, the default).

    Returns
    -------
    numpy.ndarray
        The density at the curve's points, (n,).
    """
    dens = _nodal_density(bundle, psi)
    method = bundle.info.get("method")
    if method == "grid":
        if curve.coords is None:
            raise InterferenceError("a grid bundle needs a curve in chart points")
        if order not in (None, 1, 3):
            raise InterferenceError(f"grid interpolation order is 1 or 3, got {order!r}")
        return _grid_density(bundle, dens, np.asarray(curve.coords, float), order or 3)
    if method == "mesh":
        if order not in (None, 1, 2):
            raise InterferenceError(f"mesh interpolation order is 1 or 2, got {order!r}")
        return _mesh_density(bundle, dens, curve.xyz, order or 2)
    raise InterferenceError(f"no interpolation for a bundle of method {method!r}")


def density_exact(propagator, time: float, curve: Curve, spin_structure: str = "pp"
                  ) -> np.ndarray:
    """|ψ(time)|² of an :class:`~.axisym_exact.AxisymExact` run at the curve's chart points,
    by the block sums (no interpolation).

    Parameters
    ----------
    propagator : AxisymExact
        The exact propagator.
    time : float
        The time.
    curve : Curve
        Chart points (t, φ).
    spin_structure : str
        The propagator's (periodic t, half-integer s: the sign round the t-loop).

    Returns
    -------
    numpy.ndarray
        The density, (n,).
    """
    if curve.coords is None:
        raise InterferenceError("the exact propagator needs a curve in chart points")
    ex = propagator
    t, phi = np.asarray(curve.coords, float).T
    tw, sign = ex._chart_t(t, spin_structure)
    # φ into the propagator's sample window, where its half-integer blocks are continuous
    phi = ex.phi[0] + np.mod(phi - ex.phi[0], 2 * math.pi)
    coef = ex.coefficients(float(time))
    psi = np.zeros(len(t), complex)
    for m in ex.ms:
        g = ex.spectrum.block_functions(float(m), tw) @ coef[m]
        psi += sign * g * np.exp(1j * float(m) * phi)
    return np.abs(psi) ** 2 / (2 * math.pi)


def density_of_state(state: Callable, curve: Curve) -> np.ndarray:
    """|ψ|² of a callable state ψ(T, P) (e.g. :func:`~.superposition.superposition_state`)
    at the curve's chart points."""
    if curve.coords is None:
        raise InterferenceError("a callable state needs a curve in chart points")
    c = np.asarray(curve.coords, float)
    return np.abs(np.asarray(state(c[:, 0], c[:, 1]))) ** 2

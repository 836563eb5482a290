"""Chart geodesics with a parallel-transported frame: the paths behind the phase anchoring of
:mod:`.superposition` and the geodesic arcs of :mod:`.interference`.

In the orthonormal chart frame the geodesic is u̇ = e_a v^a, v̇¹ = −ω(u̇) v², v̇² = ω(u̇) v¹
(ω = ω_12, from ∇e_b = e_a ω^a_b), and a parallel vector's angle from e_1 turns by
θ̇ = ω(u̇): one DOP853 integration carries both. :func:`geodesic_between` shoots from a to b
(Newton on the initial velocity, finite-difference Jacobian, damped steps).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from curvedspin.classical.geometry import Manifold

from .packet_specs import SuperpositionError
from .packets import check_centre

__all__ = ["geodesic_path", "geodesic_between", "crosses_seam"]


def _frame_rhs(manifold: Manifold) -> Callable:
    """dy/dλ for y = (u¹, u², v¹, v², θ): u̇ = e_a v^a, v̇^1 = −ω(u̇) v², v̇² = ω(u̇) v¹,
    θ̇ = ω(u̇) (ω = ω_12 = ω^1_2; a parallel vector's angle from e_1 turns by ω)."""
    def rhs(_lam: float, y: np.ndarray) -> np.ndarray:
        u1, u2 = np.array(y[0]), np.array(y[1])
        E = np.asarray(manifold.frame_at(u1, u2), float)           # [i, a]
        du = E @ y[2:4]
        om = float(np.asarray(manifold.connection_form_at(u1, u2), float)[0, 1] @ du)
        return np.array([du[0], du[1], -om * y[3], om * y[2], om])
    return rhs


def geodesic_path(manifold: Manifold, start: Sequence[float], velocity: Sequence[float],
                  n: int = 2, rtol: float = 1e-10) -> dict:
    """The geodesic u(λ), λ ∈ [0, 1], from the chart point ``start`` with initial velocity
    ``velocity`` (components in the orthonormal chart frame there, so its length is the
    geodesic's length), unwrapped on periodic charts.

    Parameters
    ----------
    manifold : Manifold
        A surface with a chart (``frame_at``, ``connection_form_at``).
    start, velocity : sequence of float
        The chart point and the frame components of u̇(0).
    n : int
        Points returned, equally spaced in λ (so in arc length).
    rtol : float
        Relative tolerance of the integrator (DOP853; absolute 1e-12 × the length).

    Returns
    -------
    dict
        ``coords`` (n, 2) chart points, ``velocity`` (n, 2) frame components of u̇, ``angle``
        (n,) the angle from e_1 of the start's e_1 transported along, ``lam`` (n,).
    """
    from scipy.integrate import solve_ivp

    y0 = np.array([*map(float, start), *map(float, velocity), 0.0])
    lam = np.linspace(0.0, 1.0, max(int(n), 2))
    scale = max(1.0, float(np.hypot(*y0[2:4])))
    sol = solve_ivp(_frame_rhs(manifold), (0.0, 1.0), y0, method="DOP853", t_eval=lam,
                    rtol=rtol, atol=1e-12 * scale)
    if not sol.success or not np.all(np.isfinite(sol.y)):
        raise SuperpositionError(f"the geodesic from ({y0[0]:g}, {y0[1]:g}) could not be "
                                 f"integrated: {sol.message}")
    return {"coords": sol.y[:2].T, "velocity": sol.y[2:4].T, "angle": sol.y[4], "lam": lam}


def _nearest_image(manifold: Manifold, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The image of b (shifted by whole periods of periodic coordinates) nearest a in the
    chart."""
    b = np.array(b, float)
    for i, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic, strict=True)):
        if per:
            L = hi - lo
            b[i] = a[i] + ((b[i] - a[i] + 0.5 * L) % L) - 0.5 * L
    return b


def _check_inside(manifold: Manifold, coords: np.ndarray, ua: np.ndarray, ub: np.ndarray
                  ) -> None:
    """Refuse a geodesic that leaves the chart through a non-periodic edge (past a pole,
    where the chart's frame is undefined, or a boundary)."""
    for i, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic, strict=True)):
        span = 1e-9 * max(1.0, hi - lo)
        if not per and (np.min(coords[:, i]) < lo - span or np.max(coords[:, i]) > hi + span):
            raise SuperpositionError(
                f"the geodesic from ({ua[0]:g}, {ua[1]:g}) to ({ub[0]:g}, {ub[1]:g}) leaves "
                f"the chart (u{i + 1} outside [{lo:g}, {hi:g}]: past a pole or an edge); "
                "choose a reference point on the packets' side")


def crosses_seam(manifold: Manifold, coords: np.ndarray) -> bool:
    """True if the (unwrapped) chart path ``coords`` leaves the chart's window of a periodic
    coordinate, i.e. crosses its seam.

    Parameters
    ----------
    manifold : Manifold
        The surface.
    coords : numpy.ndarray
        (n, 2) chart points along a path, unwrapped.

    Returns
    -------
    bool
    """
    for i, ((lo, hi), per) in enumerate(zip(manifold.domain, manifold.periodic, strict=True)):
        if per and (np.min(coords[:, i]) < lo or np.max(coords[:, i]) >= hi):
            return True
    return False


def geodesic_between(manifold: Manifold, a: Sequence[float], b: Sequence[float],
                     tol: float = 1e-9, max_iter: int = 15) -> dict:
    """The geodesic from chart point ``a`` to chart point ``b`` (the image of b nearest a on
    a periodic chart), by Newton's method on the initial velocity from the chart guess.

    Parameters
    ----------
    manifold : Manifold
        The surface.
    a, b : sequence of float
        Start and end chart points.
    tol : float
        Miss distance allowed at b, relative to the geodesic's length (chart norm).
    max_iter : int
        Newton iterations before refusing.

    Returns
    -------
    dict
        As :func:`geodesic_path` (65 points from a to b), plus ``length``.

    Raises
    ------
    SuperpositionError
        If the shooting does not converge (b beyond a conjugate point, off the chart ...) or
        the geodesic leaves the chart through a non-periodic edge (past a pole).
    """
    ua = np.array(check_centre(manifold, tuple(a)), float)
    ub = _nearest_image(manifold, ua, np.array(check_centre(manifold, tuple(b)), float))
    if np.allclose(ua, ub, rtol=0, atol=1e-14):
        return {"coords": np.array([ua, ub]), "velocity": np.zeros((2, 2)),
                "angle": np.zeros(2), "lam": np.array([0.0, 1.0]), "length": 0.0}
    mid = 0.5 * (ua + ub)
    v = np.asarray(manifold.coframe_at(*(np.array(x) for x in mid)), float) @ (ub - ua)
    scale = float(np.linalg.norm(ub - ua))

    def miss(w: np.ndarray) -> np.ndarray:
        return geodesic_path(manifold, ua, w)["coords"][-1] - ub

    for _ in range(max_iter):
        r = miss(v)
        if np.linalg.norm(r) <= tol * scale:
            path = geodesic_path(manifold, ua, v, n=65)
            _check_inside(manifold, path["coords"], ua, ub)
            path["length"] = float(np.linalg.norm(v))
            return path
        h = 1e-6 * max(1.0, float(np.linalg.norm(v)))
        J = np.column_stack([(miss(v + h * e) - miss(v - h * e)) / (2 * h) for e in np.eye(2)])
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            break
        # damped: a full Newton step may overshoot on strongly curved charts
        v = v + step * min(1.0, 0.5 * max(float(np.linalg.norm(v)), scale)
                           / max(float(np.linalg.norm(step)), 1e-300))
    raise SuperpositionError(f"no geodesic found from ({ua[0]:g}, {ua[1]:g}) to "
                             f"({ub[0]:g}, {ub[1]:g}): move the reference point nearer the "
                             "packets")

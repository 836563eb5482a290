"""The integrators of a trajectory, and the loop that steps them through the charts.

``"dop853"`` (default)
    The adaptive 8th-order Dormand–Prince pair with tight tolerances (rtol = atol = 1e-12 by
    default; ~2.5e-14 is the practical floor): scipy's DOP853 stepped by hand
    (:class:`_DOP853`), so that the chart can change between steps.
``"gauss"``
    The 3-stage Gauss–Legendre collocation (order 6, fixed step, :class:`_Gauss`), which is
    symplectic for the Hamilton form and conserves every quadratic invariant exactly — for
    the Papapetrou form the energy m|v|²/2 and |S|² — so it has no secular drift on long runs.

:func:`_run` steps either one, samples the state at the requested times, and, where the state
leaves its chart's good region (:func:`_margin`, :func:`_crossing`; the charts are
:mod:`curvedspin.classical.charts`), cuts the step at the crossing and continues in the best
chart. The samples are the raw (chart, phase-space state) pairs; expressing them in the
surface's own chart is :mod:`curvedspin.classical.trajectory`'s job.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .charts import (
    SINGULAR_QUALITY,
    SWITCH_QUALITY,
    Atlas,
    Chart,
    _transfer,
    atlas,
    frame_quality,
)
from .forms import TrajectoryError, system_for
from .geometry import Manifold

if TYPE_CHECKING:
    from .fields import SurfaceFields

__all__ = ["METHODS"]

METHODS = ("dop853", "gauss")


class _DOP853:
    """scipy's DOP853 stepped by hand (so that charts can change between steps)."""

    def __init__(self, fun: Callable, t0: float, y0: np.ndarray, t_end: float, rtol: float,
                 atol: float, first_step: float | None) -> None:
        from scipy.integrate import DOP853

        self.solver = DOP853(fun, t0, y0, t_end, rtol=rtol, atol=atol,
                             first_step=first_step)

    @property
    def t(self) -> float:
        return self.solver.t

    @property
    def y(self) -> np.ndarray:
        return self.solver.y

    @property
    def t_old(self) -> float:
        return self.solver.t_old

    @property
    def nfev(self) -> int:
        return self.solver.nfev

    @property
    def last_step(self) -> float | None:
        h = self.solver.t - self.solver.t_old if self.solver.t_old is not None else None
        return h if h else None

    def step(self) -> None:
        msg = self.solver.step()
        if self.solver.status == "failed":
            raise TrajectoryError(f"the integration failed at t = {self.solver.t:.6g}: {msg}")

    def dense(self) -> Callable[[float | np.ndarray], np.ndarray]:
        return self.solver.dense_output()


# 3-stage Gauss–Legendre collocation (order 6)
_R15 = math.sqrt(15.0)
_GL_A = np.array([[5 / 36, 2 / 9 - _R15 / 15, 5 / 36 - _R15 / 30],
                  [5 / 36 + _R15 / 24, 2 / 9, 5 / 36 - _R15 / 24],
                  [5 / 36 + _R15 / 30, 2 / 9 + _R15 / 15, 5 / 36]])
_GL_B = np.array([5 / 18, 4 / 9, 5 / 18])
_GL_C = np.array([0.5 - _R15 / 10, 0.5, 0.5 + _R15 / 10])
# the stage rates of the next step predicted from the last step's collocation polynomial:
# K_next[:, j] = Σ_i K[:, i] L_i(1 + c_j), L_i the Lagrange basis on the nodes c
_GL_EXTRAPOLATE = np.array([[np.prod([(1 + cj - ck) / (ci - ck) for k, ck in enumerate(_GL_C)
                                      if k != i]) for cj in _GL_C]
                            for i, ci in enumerate(_GL_C)])


class _Gauss:
    """Fixed-step Gauss–Legendre (symplectic, exact for quadratic invariants).

    The implicit stage equations K = f(z + h K Aᵀ) are solved by fixed-point iteration to
    rounding (the quadratic invariants are only exact for converged stages). Steps end on
    the grid i·h (a step cut short for a chart change is followed by one that realigns),
    so that samples placed on the grid are hit exactly.
    """

    def __init__(self, fun_many: Callable[[np.ndarray], np.ndarray], t0: float, h: float,
                 y0: np.ndarray, t_end: float) -> None:
        self.fun_many, self.h = fun_many, h
        self.t, self.y = float(t0), np.array(y0, dtype=float)
        self.t_end = t_end
        self.nfev = 0
        self.t_old: float | None = None
        self.y_old: np.ndarray | None = None
        self._K: np.ndarray | None = None

    @property
    def last_step(self) -> float:
        return self.h

    def step(self) -> None:
        """One step to the next grid time (or to t_end)."""
        nxt = (math.floor(self.t / self.h * (1 + 1e-12) + 1e-9) + 1) * self.h
        self._advance(min(nxt, self.t_end))

    def retake(self, t_target: float) -> None:
        """Undo the last step and step from its start to ``t_target`` instead."""
        self.t, self.y, self._K = self.t_old, self.y_old, None
        self._advance(t_target)

    def _advance(self, t_target: float) -> None:
        h, y = t_target - self.t, self.y
        if self._K is not None and abs(h - self.h) <= 1e-9 * self.h:
            K = self._K @ _GL_EXTRAPOLATE
        else:
            K = np.repeat(self.fun_many(y[:, None]), 3, axis=1)
        tol = 4 * np.finfo(float).eps * (1 + np.abs(y))
        prev = np.inf
        for _ in range(100):
            K_new = self.fun_many(y[:, None] + h * K @ _GL_A.T)
            self.nfev += 3
            if not np.all(np.isfinite(K_new)):
                raise TrajectoryError(f"the Gauss-Legendre step failed at t = {self.t:.6g} "
                                      "(non-finite rates): use a smaller step")
            change = float(np.max(np.abs(K_new - K) * abs(h) / tol[:, None], initial=0.0))
            K = K_new
            if change <= 1 or (change >= prev and change < 1e3):
                break       # converged to rounding: more sweeps only shuffle the last bits
            prev = change
        else:
            raise TrajectoryError(f"the Gauss-Legendre stages did not converge at t = "
                                  f"{self.t:.6g}: use a smaller step")
        self.t_old, self.y_old = self.t, y
        self.y = y + h * K @ _GL_B
        self.t = t_target
        self._K = K

    def dense(self) -> Callable[[float], np.ndarray]:
        """Cubic Hermite interpolation over the last step (samples normally hit steps)."""
        t0, t1, y0, y1 = self.t_old, self.t, self.y_old, self.y
        f0 = self.fun_many(y0[:, None])[:, 0]
        f1 = self.fun_many(y1[:, None])[:, 0]
        dt = t1 - t0

        def at(t: float) -> np.ndarray:
            x = (t - t0) / dt
            h00, h10 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x
            h01, h11 = -2 * x**3 + 3 * x**2, x**3 - x**2
            return h00 * y0 + h10 * dt * f0 + h01 * y1 + h11 * dt * f1

        return at



def _margin(at: Atlas, chart: Chart, y: np.ndarray, n: int) -> float | None:
    """How far the state is from where the chart must be left (< 0: left), or None if the
    chart is good everywhere.

    It is the smallest of: the distance to the ends of the non-periodic coordinate ranges
    (in units of the range), and either sinθ − ½ (spherical-angle charts with a partner)
    or the frame's aspect ratio − 10⁻⁴ (a chart with a singular end and no partner). Each
    term changes by at most about the coordinate change, which :func:`_run` uses to decide
    when a step must be searched for an interior crossing.
    """
    M = chart.manifold
    if M.domain is None:
        return None
    u = y[:n]
    m = math.inf
    for x, (lo, hi), per in zip(u, M.domain, M.periodic, strict=True):
        if not per:
            m = min(m, (x - lo) / (hi - lo), (hi - x) / (hi - lo))
    if len(at) > 1:
        m = min(m, chart.quality(u) - SWITCH_QUALITY)
    elif at.singular_boundary:
        m = min(m, frame_quality(M, u) - SINGULAR_QUALITY)
    return None if m == math.inf else m


def _crossing(at: Atlas, chart: Chart, n: int, t_old: float, t_new: float, g_old: float,
              g_new: float, moved: float, dense: Callable | None
              ) -> tuple[float, float] | None:
    """A bracket (a, b) with margin(a) ≥ 0 > margin(b) for the first exit in the step, or None.

    The margin is checked at the step's end and, when the step moved the coordinates by more
    than the margins at its ends allow (it could have dipped below zero and come back — e.g.
    a straight line over a pole, which a high-order method crosses in one step), at interior
    points of the dense output.
    """
    if g_new < 0 and moved <= 0.5 * g_old:
        return (t_old, t_new)
    if g_new >= 0 and moved <= 0.5 * min(g_old, g_new):
        return None
    ts = np.linspace(t_old, t_new, 17)
    prev = t_old
    for tk in ts[1:]:
        g = _margin(at, chart, np.asarray(dense(tk), dtype=float), n) if tk < t_new else g_new
        if g < 0:
            return (prev, tk)
        prev = tk
    return None


class _Lazy:
    """A step's dense output, built at the first call."""

    def __init__(self, make: Callable[[], Callable]) -> None:
        self.make, self.f = make, None

    def __call__(self, t: float) -> np.ndarray:
        if self.f is None:
            self.f = self.make()
        return self.f(t)


def _run(manifold: Manifold, ci: int, z: np.ndarray, t0: float, times: np.ndarray, form: str,
         mass: float, method: str, rtol: float, atol: float, step: float | None,
         callback: Callable[[float], None] | None, fields: SurfaceFields | None = None
         ) -> dict:
    """The integration loop: step, sample, and change charts where a chart degenerates.

    Samples are ``times[1:]`` (``times[0]`` = t0 is the start). A step that leaves the
    chart's good region is cut at the crossing (DOP853: the root of the margin on the dense
    output; Gauss: the step is retaken up to the bracket's end); the state there is carried
    into the best chart and the integration restarts from it. ``fields`` (a charge in a
    magnetic field, a potential: :mod:`curvedspin.classical.fields`) adds its terms to each
    chart's equations and its gauge to the chart transfer.
    """
    from scipy.optimize import brentq

    at = atlas(manifold)
    n = manifold.dim
    t_end = float(times[-1])
    states: list[tuple[int, np.ndarray]] = [(ci, np.array(z, dtype=float))]
    segment = [0]
    k = 1
    nfev = switches = 0
    t = t0
    first_step = None
    while True:
        chart = at.chart(ci)
        sysm = (system_for(chart.manifold, form) if fields is None
                else fields.system(ci, form))
        if method == "dop853":
            stepper = _DOP853(lambda _t, y, _s=sysm: _s.rhs(y, mass), t, z, t_end, rtol, atol,
                              first_step)
        else:
            # the stages one by one: the scalar (math) path is far cheaper than numpy's
            # for the few components of a state
            stepper = _Gauss(lambda Z, _s=sysm: np.column_stack([_s.rhs(c, mass)
                                                                 for c in Z.T]),
                             t, step, z, t_end)
        g_old = _margin(at, chart, stepper.y, n)
        cut: tuple[float, np.ndarray] | None = None
        while stepper.t < t_end * (1 - 1e-14) and cut is None:
            y_old = stepper.y
            stepper.step()
            t_old, t_new = stepper.t_old, stepper.t
            dense = _Lazy(stepper.dense)     # DOP853's costs 3 more evaluations: on demand
            g_new = _margin(at, chart, stepper.y, n)
            if g_new is not None:
                moved = float(np.max(np.abs(stepper.y[:n] - y_old[:n])))
                bracket = _crossing(at, chart, n, t_old, t_new, g_old, g_new, moved, dense)
                if bracket is not None:
                    if method == "dop853":
                        a, b = bracket
                        t_cut = brentq(lambda s, _c=chart, _d=dense:
                                       _margin(at, _c, np.asarray(_d(s), dtype=float), n),
                                       a, b, xtol=1e-15 * max(1.0, abs(b)))
                        y_cut = np.asarray(dense(t_cut), dtype=float)
                    else:
                        if bracket[1] < t_new:
                            stepper.retake(bracket[1])
                        t_cut, y_cut = stepper.t, stepper.y.copy()
                    cut = (t_cut, y_cut)
                g_old = g_new
            # samples up to the cut belong to this chart; the last one may differ from
            # t_end by rounding of the step grid
            t_last = t_new if cut is None else cut[0]
            limit = t_last + 1e-12 * max(1.0, abs(t_last)) if cut is None else t_last
            while k < len(times) and times[k] <= limit:
                if abs(times[k] - stepper.t) <= 1e-12 * max(1.0, abs(stepper.t)):
                    yk = stepper.y.copy()
                else:
                    yk = np.asarray(dense(times[k]), dtype=float)
                states.append((ci, yk))
                segment.append(switches)
                k += 1
            if callback is not None:
                callback(min(1.0, (t_last - t0) / (t_end - t0)))
        nfev += stepper.nfev
        if cut is None:
            break
        t, y_cut = cut
        if len(at) == 1:
            names = ", ".join(map(str, manifold.coords))
            where = ", ".join(f"{x:.6g}" for x in y_cut[:n])
            raise TrajectoryError(f"at time {t:.6g} the trajectory reaches ({names}) = "
                                  f"({where}), where the chart is singular or the surface "
                                  "ends, and there is no other chart to continue in")
        cj = at.best(chart.embed(y_cut[:n]))
        z = (_transfer(y_cut, form, mass, chart, at.chart(cj)) if fields is None
             else fields.transfer(y_cut, form, mass, ci, cj))
        ci = cj
        switches += 1
        first_step = min(stepper.last_step, t_end - t) if stepper.last_step else None
        first_step = first_step if first_step and first_step > 0 else None
    return {"states": states, "segment": segment, "nfev": nfev, "switches": switches}

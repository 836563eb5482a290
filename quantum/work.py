"""The work a request will take, estimated before it starts, and the refusal of an absurd one.

The memory estimate (:mod:`curvedspin.quantum.memory`) stops what would not fit; this stops
what would fit but run for minutes or hours: the axisym solver at k = 10⁴, a Bloch-reduced 3D
grid of 10⁸ nodes, a classical path over 10⁴ time units, a sweep of thousands of jobs. Each
solver's cost model counts **operations**, computed from the same quantities the solver will
use (its block count and basis size, its grid shape, its step count), and
:func:`check_work` refuses, with the numbers, a request above the budget
(:class:`WorkLimitError`, an :class:`~curvedspin.classical.errors.InputError`).

The unit. One operation is one floating-point operation of a compiled kernel (LAPACK's
eigen-decompositions, numpy's array arithmetic); a Python-level step, such as one evaluation
of a trajectory's right-hand side, is counted as the operations that take as long
(:data:`RHS_SURFACE`). On the 2-core development VM one core does about 5·10⁹ of them a
second (measured below, model against wall time), so the default budget
:data:`DEFAULT_WORK_LIMIT` = 10¹² is of the order of 3 minutes: a constant, not a timer, so a
refusal does not depend on the machine's load, and ``CURVEDSPIN_WORK_LIMIT`` (operations, like
``2e12``) overrides it for a faster machine or a patient user, with the same validation as
``CURVEDSPIN_MEMORY_LIMIT``. The models are estimates within about a factor of two of the
measured work, never a bound on the solver's result; every request of the test suite, the
README and the docs is orders of magnitude below the budget.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from curvedspin.classical.errors import InputError

if TYPE_CHECKING:
    import numpy as np

    from curvedspin.classical.geometry import Manifold
    from curvedspin.classical.revolution import RevolutionProfile

__all__ = ["WorkLimitError", "WORK_ENV", "DEFAULT_WORK_LIMIT", "work_limit", "check_work",
           "axisym_operations", "bloch_grid_operations", "trajectory_operations",
           "ensemble_operations", "spectrum_operations", "SWEEP_RUNS", "SWEEP_JOB_RUNS",
           "RHS_SURFACE",
           "RHS_FIELDS", "RHS_SPACE", "MEMBER_EVALUATION", "check_trajectory_work"]

WORK_ENV = "CURVEDSPIN_WORK_LIMIT"
DEFAULT_WORK_LIMIT = 1e12
# a sweep is a resumable batch on a cluster: its total may be this many single runs' budget,
# and one of its jobs, run on a worker with no one waiting on it, SWEEP_JOB_RUNS
SWEEP_RUNS = 1000
SWEEP_JOB_RUNS = 10


class WorkLimitError(InputError):
    """A request whose estimated work exceeds the budget (estimated before any work)."""


def work_limit() -> float:
    """The budget in operations: ``CURVEDSPIN_WORK_LIMIT`` if set (a positive number; anything
    else is an InputError, as for the memory variable), else :data:`DEFAULT_WORK_LIMIT`."""
    from .memory import positive_variable

    value = positive_variable(WORK_ENV, "operations", "1e12")
    return DEFAULT_WORK_LIMIT if value is None else value


def check_work(operations: float, what: str, *, params: Sequence[str] = (),
               advice: str = "a smaller request", budget: float = 1.0) -> float:
    """Refuse, with the numbers, ``operations`` above ``budget`` times the work limit;
    returns the estimate. ``what`` names the request, ``advice`` what to lower."""
    limit = budget * work_limit()
    if not operations <= limit:
        raise WorkLimitError(
            f"{what}: about {operations:.2g} operations of work, more than the "
            f"{limit:.2g} allowed ({WORK_ENV} raises it): {advice}", params=tuple(params))
    return float(operations)


# --------------------------------------------------------------------------- axisym
# The axisym solver (:mod:`curvedspin.quantum.discretisations.axisym`) solves one dense
# generalised eigenproblem of n basis functions per azimuthal block; n starts at 48 and is
# doubled while the eigenvectors keep a coefficient tail (to 768), and every pass solves every
# block again. The model predicts the blocks and n from Weyl's law, λ_k ≈ 4πk/A (A the area,
# λ the levels of D*D): blocks |m − σ| ≤ ρ_max√λ_k (the block bound (m − σ)²/ρ² ≤ λ), plus the
# core |m| ≤ max|σ| + 1 the solver always solves; block m = σ holds N₀ ≈ (L/π)√λ_k levels below
# λ_k (L the meridian length, WKB), and the solver's tail converges once n ≥ 2N₀ (measured: the
# chosen n over N₀ was 1.52 → doubled, 2.2 → kept, on the sphere at k = 10², 10³, 3·10³, 10⁴
# and the torus at 3·10³, every pass predicted). The eigen-decomposition with vectors costs
# about 8n³ (LAPACK sygvd: Cholesky and reduction 4/3·n³ + 4/3·n³, tridiagonal reduction
# 4/3·n³, back-transformation 2n³, rounded up), and the k eigenfunctions are evaluated on the
# 48 × 96 sample grid (2kn per t-node, 8 per complex value). Measured: the unit sphere, s = 1,
# k = 10⁴: 203 blocks (model 203), n = 384 (model 384), 16.8 s alone ≈ 8·10¹⁰ at 5·10⁹/s;
# model 1.2·10¹¹. k = 3000: 2.2 s; model 7·10⁹.
# With a magnetic field every block's matrices hold the charge's A_φ(t) on a finer quadrature:
# the sphere, s = 1, flux 499, k = 2000: 1005 blocks (model 1090) of n = 96 (model 96) in 24 s
# (loaded machine) against the field-free model's 4.7 s; the factor 5 covers it
AXISYM_FIELD_FACTOR = 5.0
AXISYM_START, AXISYM_TOP = 48, 768
AXISYM_TAIL_FACTOR = 2.0
EIGH_FACTOR = 8.0
_SAMPLE_T, _SAMPLE_PHI = 48, 96


def _profile_numbers(profile: RevolutionProfile) -> tuple[float, float, float, float]:
    """(area, meridian length, ρ_max, max|ω_φ|) of a RevolutionProfile, by the midpoint rule
    on 4096 points (the solver's own sampling of the profile)."""
    import numpy as np

    (t0, t1), (p0, p1) = profile.domain
    t = t0 + (t1 - t0) * (np.arange(4096) + 0.5) / 4096
    with np.errstate(all="ignore"):
        rho, sg, omega = (np.abs(np.asarray(v, dtype=float)) for v in profile.at(t))
    dt = (t1 - t0) / 4096
    ok = np.isfinite(rho) & np.isfinite(sg)
    area = float(np.sum(rho[ok] * sg[ok]) * dt * (p1 - p0))
    length = float(np.sum(sg[ok]) * dt)
    rho_max = float(np.max(rho[ok], initial=0.0))
    w = omega[np.isfinite(omega)]
    return area, length, rho_max, float(np.max(w, initial=0.0))


def axisym_operations(profile: RevolutionProfile, spin: float, k: int,
                      resolution: int | None = None, *, charge_range: float = 0.0
                      ) -> tuple[float, int, int]:
    """(operations, blocks, basis size) of the axisym solve of the k lowest levels.

    ``profile`` is the surface's :class:`~curvedspin.classical.revolution.RevolutionProfile`
    (what the solver reads), ``spin`` s, ``resolution`` the fixed basis size (None: the
    solver's doubling from 48), ``charge_range`` the range of (q/ħ)A_φ of a field (|N| for
    a uniform flux of N quanta): the azimuthal charge σ = sω_φ + (q/ħ)A_φ widens the core.
    """
    area, length, rho_max, omega_max = _profile_numbers(profile)
    if not (area > 0 and length > 0):
        return 0.0, 0, 0
    lam = 4 * math.pi * k / area
    sigma = abs(float(spin)) * omega_max + abs(charge_range)
    blocks = int(2 * rho_max * math.sqrt(lam) + 2 * sigma + 1)
    if resolution is not None:
        passes = [int(resolution)]
    else:
        need = AXISYM_TAIL_FACTOR * length / math.pi * math.sqrt(lam)
        passes = [AXISYM_START]
        while passes[-1] < need and passes[-1] < AXISYM_TOP:
            passes.append(min(2 * passes[-1], AXISYM_TOP))
    n = passes[-1]
    ops = sum(blocks * EIGH_FACTOR * p**3 for p in passes)
    if charge_range:
        ops *= AXISYM_FIELD_FACTOR
    ops += k * _SAMPLE_T * (2 * n + 8 * _SAMPLE_PHI)
    return float(ops), blocks, n


# ------------------------------------------------------------------- 3D Bloch grids
# The Bloch-reduced grid (:mod:`curvedspin.quantum.discretisations.grid3d_bloch`) solves small
# dense blocks, but it touches every node of the whole grid several times: the lower bound of
# every block (one per Bloch number, each over the reduced axis's nodes and the 2j + 1
# weights), the coordinates of all nodes, their points in space (the Hopf map on S³) and the
# masses. That is linear in the whole grid's unknowns, at about 1900 operations each:
# measured on S³, j = 1, k = 2, at resolutions 48 / 80 / 100 (5.3·10⁶ / 2.5·10⁷ / 4.8·10⁷
# unknowns): 4.1 / 7.5 / 17.9 s, i.e. about 4 / 1.5 / 1.9 ·10³ operations per unknown at
# 5·10⁹/s (the first includes the ~1.5 s of set-up). The blocks solved add 8(n_r·d)³ each,
# at least k/(n_r·d) of them.
BLOCH_PER_UNKNOWN = 1900.0


def bloch_grid_operations(shape: Sequence[int], reduced: Sequence[int], dim: int, k: int
                          ) -> float:
    """Operations of a Bloch-reduced 3D grid solve: ``shape`` the cells per axis,
    ``reduced`` the axes split into Bloch blocks, ``dim`` = 2j + 1, k the levels."""
    unknowns = math.prod(int(n) for n in shape) * dim
    block = math.prod(int(n) for d, n in enumerate(shape) if d not in reduced) * dim
    solved = max(1, math.ceil(k / max(block, 1)))
    return BLOCH_PER_UNKNOWN * unknowns + solved * EIGH_FACTOR * float(block) ** 3


# ----------------------------------------------------------------- classical paths
# A classical path (:mod:`curvedspin.classical.integrators`) is a Python-level loop: its work
# is its right-hand side evaluations. The fixed-step Gauss–Legendre integrator takes exactly
# ceil(t_end/h) steps of the step h it is given, at GAUSS_EVALUATIONS per step (its
# fixed-point stage solve: measured 16 on the sphere, 8 assumed: a lower estimate). The
# adaptive DOP853 (12 evaluations a step) at rtol = 1e-12 takes a step count proportional to
# the angle the motion turns through, ω·t_end (ω the characteristic rate the Gauss step is set
# from): measured 7.8 steps per radian on the sphere, 4.6 on the torus, 8.8 with a flux and
# 8.4 with a potential on the sphere; 6 is taken (the model's evaluations were 0.77–0.96 of
# the counted ones), growing like rtol^(−1/8) for an 8th-order method. The cost of one
# evaluation, in operations at 5·10⁹/s (measured on the unit sphere, s = 1, |v| = 1):
# RHS_SURFACE 7·10⁴ (1.88·10⁶ evaluations in 27 s, t = 10⁴: 14 µs); RHS_FIELDS 8·10⁵ with a
# charge in a field or a potential (180 µs with --flux 3, 140 µs with --potential z); and
# RHS_SPACE 8·10⁵ per *modelled* evaluation on a 3D space (S³, t = 10³: 243,405 evaluations
# at 47 µs where the model gives 72,000: its atlas's chart switches shorten the steps).
# An ensemble integrated as one batched system adds MEMBER_EVALUATION per member and
# evaluation (compare on the sphere, k = 5, t = 1: 8,192 → 65,536 members, +7.3 s: 0.3 µs).
RHS_SURFACE = 7e4
RHS_EVALUATION = RHS_SURFACE
RHS_FIELDS = 8e5
RHS_SPACE = 8e5
MEMBER_EVALUATION = 1.5e3
GAUSS_EVALUATIONS = 8
DOP853_EVALUATIONS = 12
DOP853_STEPS_PER_RADIAN = 6.0


def trajectory_operations(method: str, t_end: float, rate: float, *, step: float | None = None,
                          rtol: float = 1e-12, evaluation: float = RHS_SURFACE,
                          members: int = 0, member_cost: float = MEMBER_EVALUATION) -> float:
    """Operations of a classical integration to ``t_end``: ``rate`` the motion's
    characteristic angular rate ω (the one the Gauss–Legendre step is derived from),
    ``step`` the fixed step of ``method="gauss"``, ``evaluation`` the cost of one right-hand
    side (RHS_SURFACE, RHS_FIELDS, RHS_SPACE), and ``members`` further paths integrated
    with it as one batched system at ``member_cost`` each per evaluation (an ensemble)."""
    if method == "gauss":
        steps = math.ceil(t_end / step) if step and step > 0 else math.inf
        evaluations = GAUSS_EVALUATIONS * steps
    else:
        per_radian = DOP853_STEPS_PER_RADIAN * (max(rtol, 1e-16) / 1e-12) ** (-1 / 8)
        evaluations = DOP853_EVALUATIONS * max(1.0, per_radian * rate * t_end)
    return float(evaluations * (evaluation + max(int(members), 0) * member_cost))


def check_trajectory_work(manifold: Manifold, velocity: Sequence[float],
                          spin: float | np.ndarray, t_end: float, samples: int, method: str,
                          mass: float, *, fields: dict | None = None, members: int = 0,
                          what: str = "a classical path") -> float:
    """Refuse, with the numbers, an integration whose work is absurd, before it starts:
    :func:`trajectory_operations` on the integrator's own rate (the
    one its Gauss–Legendre step comes from, fields included) and, for ``gauss``, the step
    :func:`~curvedspin.classical.trajectory.integrate` will take. Returns the estimate."""
    import numpy as np

    from curvedspin.classical.mechanics import spin_tensor
    from curvedspin.classical.trajectory import _time_scale

    v = np.asarray(velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    compiled = None
    evaluation = RHS_SURFACE if manifold.dim == 2 else RHS_SPACE
    if fields and any(value is not None for key, value in fields.items() if key != "hbar"):
        evaluation = RHS_FIELDS if manifold.dim == 2 else RHS_SPACE
        if manifold.dim == 2:
            from curvedspin.classical.fields import field_spec, surface_fields

            compiled = surface_fields(manifold, field_spec(None, **fields))
    rate = _time_scale(manifold, spin_tensor(spin, manifold.dim), speed, mass, compiled)
    step = None
    if method == "gauss":
        # integrate's default step: a characteristic period over 200, fitted to the samples
        step = 2 * math.pi / (rate * 200)
        dt = t_end / (samples - 1)
        step = dt / math.ceil(dt / step * (1 - 1e-12))
    ops = trajectory_operations(method, t_end, rate, step=step, evaluation=evaluation,
                                members=members)
    steps = (f"{math.ceil(t_end / step):,} fixed steps" if step
             else f"about {rate * t_end:.3g} radians of motion at rate {rate:.3g}")
    return check_work(ops, f"{what} to t = {t_end:g} ({method}: {steps})",
                      params=("t_end", "ensemble"),
                      advice="fewer ensemble members or a shorter t_end" if members
                      else "a shorter t_end")


# A comparison's recorded samples: each output time costs the packet's observables and the
# ensemble's means there, about 0.9 ms (compare on the sphere, k = 5, t = 1, 512 members:
# 201 → 20,001 samples, 5.2 → 23.7 s), 5·10⁶ operations; plus a few per member and number.
SAMPLE_OPERATIONS = 5e6


def ensemble_operations(members: int, samples: int, unknowns: int = 3) -> float:
    """Operations of recording ``members`` paths at ``samples`` times (``unknowns`` numbers
    each) and of the comparison's observables at each of those times (SAMPLE_OPERATIONS)."""
    return samples * (SAMPLE_OPERATIONS + 10.0 * members * unknowns)


# ---------------------------------------------------------- sparse (grid and mesh) solves
# A sparse solve of k pairs with N unknowns: the nested-dissection factor (∝ N^{3/2} on a
# surface, 400 N^{3/2} taken) and the iterations, (k + 16)·N·log₂N at 65 operations each for
# block Lanczos on a mesh and 360 for the latitude-longitude grid, which ARPACK solves; all
# of it 4 times over for a complex operator (s ≠ 0: complex arithmetic). Fitted to: the
# icosphere level 7, s = 0, k = 30, 7.1 s (less ~1.5 s of start-up) ≈ 3.5·10¹⁰, model
# 3.5·10¹⁰; level 6, s = 1, k = 50, 3.9 s ≈ 1.9·10¹⁰, model 2.4·10¹⁰; grid 128 / 256, s = 1,
# k = 20, 32,768 / 131,072 unknowns: 8.4 / 37.6 s ≈ 3.5·10¹⁰ / 1.8·10¹¹, model 3.5·10¹⁰ /
# 1.9·10¹¹.
SPARSE_FACTOR_OPS = 400.0
SPARSE_ITERATION_OPS = {"mesh": 65.0, "grid": 360.0}
COMPLEX_FACTOR = 4.0


def spectrum_operations(dof: int, k: int, method: str = "mesh", *,
                        complex_valued: bool = True) -> float:
    """Operations of a grid or mesh eigen-solve of k pairs with ``dof`` unknowns (a sweep's
    job; ``method`` grid or mesh; ``complex_valued`` for s ≠ 0)."""
    n = max(int(dof), 2)
    per = SPARSE_ITERATION_OPS.get(method, SPARSE_ITERATION_OPS["mesh"])
    ops = SPARSE_FACTOR_OPS * n**1.5 + per * (k + 16) * n * math.log2(n)
    return ops * (COMPLEX_FACTOR if complex_valued else 1.0)

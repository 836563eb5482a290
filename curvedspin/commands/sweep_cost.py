"""The cost of a sweep before it starts: each job's estimated work and the refusal of a sweep
whose heaviest job or whose total is absurd (:mod:`curvedspin.quantum.work`), and the
per-process cache of the surfaces its jobs are built on (shared with the workers' jobs).
Apart from :mod:`.sweep` to keep that module under 500 lines.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from functools import lru_cache
from typing import TYPE_CHECKING

from curvedspin.classical.errors import CurvedspinError

if TYPE_CHECKING:
    from .sweep import Job

__all__ = ["job_operations", "check_sweep_work"]


@lru_cache(maxsize=32)
def _manifold(surface: str, params: tuple[tuple[str, str], ...]):
    """The surface, built once per worker process: its symbolic geometry (sympy) costs
    about a second, more than a small job's solve."""
    from curvedspin.classical.surfaces import make_surface

    return make_surface(surface, dict(params))


def job_operations(job: Job) -> float:
    """The estimated work of one job (:mod:`curvedspin.quantum.work`): the axisym cost model
    on the surface's profile, the sparse solve's on the unknowns of its grid or mesh; 0 for
    a job the solver refuses at once anyway (a resolution out of range, a surface that is
    not one of revolution), which becomes its error row."""
    from curvedspin.quantum.work import axisym_operations, spectrum_operations

    try:
        if job.method == "axisym":
            from curvedspin.classical.surfaces import resolve_params, surface_profile
            from curvedspin.quantum.discretisations.axisym_basis import revolution_profile

            profile = surface_profile(job.surface, resolve_params(job.surface,
                                                                  dict(job.params)))
            if profile is None:
                profile = revolution_profile(_manifold(job.surface, job.params))
            return axisym_operations(profile, float(Fraction(job.spin)), job.k,
                                     job.resolution)[0]
        from curvedspin.quantum.discretisations import (
            _MAX_RESOLUTION,
            _icosphere_surface,
            default_resolution,
            estimate_dof,
        )

        manifold = _manifold(job.surface, job.params)
        res = job.resolution or default_resolution(manifold, job.method)
        kind = ("mesh-structured" if job.method == "mesh" and not _icosphere_surface(manifold)
                else job.method)
        if res is None or not 1 <= res <= _MAX_RESOLUTION[kind]:
            return 0.0
        return spectrum_operations(estimate_dof(manifold, job.method, res), job.k, job.method,
                                   complex_valued=Fraction(job.spin) != 0)
    except CurvedspinError:
        return 0.0


def check_sweep_work(jobs: Sequence[Job]) -> float:
    """Refuse, with the numbers, a sweep with a job whose estimated work exceeds SWEEP_JOB_RUNS
    times the limit of one run (a job runs on a worker, no one waiting on its line), or whose
    total exceeds SWEEP_RUNS runs (a sweep is a resumable batch); before any job starts.
    Returns the total."""
    from curvedspin.quantum.work import SWEEP_JOB_RUNS, SWEEP_RUNS, check_work

    total, worst, worst_job = 0.0, -1.0, None
    for job in jobs:
        ops = job_operations(job)
        total += ops
        if ops > worst:
            worst, worst_job = ops, job
    if worst_job is not None:
        # the job's key holds "k=": the message names the flags itself
        check_work(worst, f"sweep job {worst_job.key}", budget=SWEEP_JOB_RUNS,
                   advice="lower --k or --resolution")
    return check_work(total, f"the sweep's {len(jobs):,} jobs", budget=SWEEP_RUNS,
                      advice="fewer values on its axes")

"""The convenience functions of the public API: one call per task, each returning a result
object (``to_dict()`` for JSON, ``save(path)`` or ``arrays()`` for npz).

They are thin: each resolves a catalogue name into its surface and calls the library's
reusable pieces (:mod:`curvedspin.quantum.solve`, :mod:`curvedspin.classical.trajectory`,
:mod:`curvedspin.quantum.packet_evolution`, :mod:`curvedspin.quantum.semiclassical`), which a
caller can also use directly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold
    from curvedspin.classical.revolution import RevolutionProfile
    from curvedspin.classical.trajectory import Trajectory
    from curvedspin.quantum.packet_evolution import EvolutionResult
    from curvedspin.quantum.semiclassical import Comparison
    from curvedspin.quantum.solve import SpectrumResult

__all__ = ["spectrum", "trajectory", "evolve", "compare", "EvolutionResult"]


def _manifold(space: str | Manifold, params: Mapping[str, Any] | None) -> Manifold:
    from curvedspin.classical.errors import InputError
    from curvedspin.classical.surfaces import make_surface

    if isinstance(space, str):
        return make_surface(space, params)
    if params:
        raise InputError("params apply to a catalogue name, not to a Manifold")
    return space


def spectrum(space: str | Manifold | RevolutionProfile = "sphere", *,
             params: Mapping[str, Any] | None = None, spin: str | float | Fraction = 0,
             method: str = "auto", resolution: int | None = None, k: int = 20,
             mesh: str | Path | None = None, hbar: float = 1.0, mass: float = 1.0,
             spin_structure: str | None = None, solver: str = "auto",
             threads: int | None = None, fields: Any = None) -> SpectrumResult:
    """The k lowest levels of Ĥ = (ħ²/2m) D*D, D = d − isω, for spin weight s — or, on a
    three-dimensional space, of Ĥ = (ħ²/2m) ∇*∇ for spin j (:func:`curvedspin.solve_space`).

    Parameters
    ----------
    space
        A catalogue name (``"sphere"``, ``"spheroid"``, ``"torus"``, ``"revolution"``,
        ``"graph"``: :data:`curvedspin.SURFACES`; ``"s3"``, ``"berger"``, ``"s2xs1"``,
        ``"t3"``, ``"conformal"``, ``"metric"``: :data:`curvedspin.SPACES`), a
        :class:`~curvedspin.Manifold`, or a numeric revolution profile (axisym only).
    params
        The catalogue surface's parameters, e.g. ``{"radius": 2}``; formulas as text.
    spin
        The spin weight s, integer or half-integer (``1``, ``"1/2"``, ``-1.5``).
    method
        ``"auto"`` (axisym on surfaces of revolution, else mesh), ``"axisym"``, ``"grid"``
        or ``"mesh"``; on a 3D space ``"spectral"`` (exact) or ``"grid"`` (auto: spectral
        where it exists).
    resolution, k
        The discretisation's resolution (None: its default) and the number of levels.
    mesh
        A triangle mesh file (OBJ, OFF, PLY, STL) instead of ``space``.
    hbar, mass
        Units (default 1): the energies are eigenvalues of Ĥ.
    spin_structure
        ``"pp"``, ``"pa"``, ``"ap"`` or ``"aa"`` on torus-like surfaces (half-integer s);
        one letter per periodic coordinate on a 3D space.
    solver, threads
        The sparse eigen-solver of grid and mesh and its threads.
    fields
        External fields and the ordering (:class:`curvedspin.Fields` or a mapping such as
        ``{"flux": 2}``, ``{"potential": "cos(theta)"}``, ``{"ordering": "dacosta"}``,
        ``{"xi": 0.25}``): D = d − i(sω + qA/ħ), plus V and the ordering terms.

    Returns
    -------
    SpectrumResult
        ``energies``, ``multiplets``, ``exact`` (where known), ``vectors`` on the nodes
        ``xyz`` with areas ``weights``, ``info``; ``to_dict()`` and ``save(path)``.

    Examples
    --------
    >>> import curvedspin as cs
    >>> r = cs.spectrum("sphere", spin=1, k=8)
    >>> r.multiplets[0].multiplicity
    3
    >>> cs.spectrum("s3", spin="1/2", k=4).multiplets[0].multiplicity
    4
    """
    from curvedspin.quantum.solve import solve_spectrum

    if isinstance(space, str) and mesh is None:
        from curvedspin.classical.spaces import SPACES

        if space in SPACES:
            from curvedspin.quantum.solve3d import solve_space

            return solve_space(space, params=params, spin=spin, method=method,
                               resolution=resolution, k=k, hbar=hbar, mass=mass,
                               spin_structure=spin_structure, solver=solver,
                               threads=threads, fields=fields)

    return solve_spectrum(space, params=params, spin=spin, method=method,
                          resolution=resolution, k=k, mesh=mesh, hbar=hbar, mass=mass,
                          spin_structure=spin_structure, solver=solver, threads=threads,
                          fields=fields)


def trajectory(space: str | Manifold = "sphere", *, params: Mapping[str, Any] | None = None,
               spin: float = 0.0, at: Sequence[float], heading: float = 0.0,
               speed: float = 1.0, t_end: float, samples: int = 1001,
               form: str = "hamilton", integrator: str = "dop853",
               mass: float = 1.0, fields: Any = None) -> Trajectory:
    """The classical spinning particle (the paper's Hamiltonian (17) or Papapetrou's form).

    Parameters
    ----------
    space, params
        As for :func:`spectrum` (any dimension for a Manifold).
    spin
        The physical spin s on a surface (Σ_12 = s, the paper's S^12 = s/2).
    at, heading, speed
        Start point in the chart, direction (radians from e_1 toward e_2) and |v|.
    t_end, samples
        Output at ``samples`` equal times from 0 to ``t_end`` inclusive.
    form, integrator, mass
        ``"hamilton"`` or ``"papapetrou"``; ``"dop853"`` (rtol 1e-12) or ``"gauss"``
        (fixed-step, symplectic for the Hamilton form); m.
    fields
        A charge in a magnetic field and a potential on a surface (as for :func:`spectrum`;
        the ordering terms are quantum only): m Dv/dt = −(sK + qB) J v − ∇V.
    """
    from curvedspin.classical.trajectory import check_start, initial_velocity, integrate

    manifold = _manifold(space, params)
    start = check_start(manifold, at)
    return integrate(manifold, start, initial_velocity(heading, speed), spin, t_end,
                     samples=samples, form=form, mass=mass, method=integrator, fields=fields)


def evolve(space: str | Manifold = "sphere", *, params: Mapping[str, Any] | None = None,
           mesh: str | Path | None = None, spin: str | float | Fraction = 0,
           at: Sequence[float], heading: float = 0.0, wavenumber: float = 0.0,
           width: float, t_end: float, dt: float | None = None, samples: int = 101,
           snapshots: int = 5, method: str = "auto", resolution: int | None = None,
           propagator: str = "cn", spin_structure: str | None = None, hbar: float = 1.0,
           mass: float = 1.0, quiet: bool = True,
           progress: Callable[[float], None] | None = None,
           fields: Any = None) -> EvolutionResult:
    """A Gaussian wave packet evolved by iħMψ̇ = Hψ: see
    :func:`curvedspin.quantum.packet_evolution.evolve_packet` for the parameters."""
    from curvedspin.quantum.packet_evolution import evolve_packet

    return evolve_packet(space, params=params, mesh=mesh, spin=spin, at=at, heading=heading,
                         wavenumber=wavenumber, width=width, t_end=t_end, dt=dt,
                         samples=samples, snapshots=snapshots, method=method,
                         resolution=resolution, propagator=propagator,
                         spin_structure=spin_structure, hbar=hbar, mass=mass, quiet=quiet,
                         progress=progress, fields=fields)


def compare(space: str | Manifold = "sphere", *, params: Mapping[str, Any] | None = None,
            spin: str | float | Fraction = 0, at: Sequence[float], heading: float = 0.0,
            wavenumber: float, width: float, t_end: float, samples: int = 201,
            method: str | None = None, propagator: str = "chebyshev",
            resolution: int | None = None, ensemble: int = 512, seed: int = 0,
            hbar: float = 1.0, mass: float = 1.0, spin_structure: str = "pp",
            snapshots: int = 1, quiet: bool = True,
            progress: Callable[[float], None] | None = None,
            fields: Any = None) -> Comparison:
    """The packet and the classical particle launched together from the same point and
    heading (speed ħk/m, spin ħs), with a Wigner ensemble: see
    :func:`curvedspin.quantum.semiclassical.compare` for the parameters."""
    from curvedspin.quantum.semiclassical import compare as _compare

    return _compare(_manifold(space, params), spin, at, heading, wavenumber, width, t_end,
                    samples=samples, method=method, propagator=propagator,
                    resolution=resolution, ensemble=ensemble, seed=seed, hbar=hbar,
                    mass=mass, spin_structure=spin_structure, snapshots=snapshots,
                    quiet=quiet, progress=progress, fields=fields)


def __getattr__(name: str):
    if name == "EvolutionResult":
        from curvedspin.quantum.packet_evolution import EvolutionResult

        return EvolutionResult
    raise AttributeError(name)

"""curvedspin: the quantum and classical mechanics of a spinning particle in curved spaces.

The public API lives here; everything importable from ``curvedspin`` itself is stable.
Subpackages: :mod:`curvedspin.quantum` (discretisations, eigen-solvers, propagators) and
:mod:`curvedspin.classical` (geometry and classical mechanics). Importing this package is
cheap and has no side effects: the names below are loaded when first used (PEP 562), so
``import curvedspin`` imports neither numpy's solvers, sympy nor matplotlib.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

# Imported from a source checkout (``python -c ...`` run in the repository's root, where this
# folder holds only the face) rather than from an installed copy: the subpackages are the
# checkout's quantum/ and classical/ beside it, as setuptools' package-dir maps them. The
# installed package has them inside and is left alone.
if not (Path(__file__).parent / "quantum").is_dir():
    __path__.append(str(Path(__file__).resolve().parent.parent))  # noqa: F821 — the package's

# public name -> module that defines it
_API = {
    # convenience functions and their results
    "spectrum": "curvedspin.api",
    "trajectory": "curvedspin.api",
    "evolve": "curvedspin.api",
    "compare": "curvedspin.api",
    "SpectrumResult": "curvedspin.quantum.solve",
    "Trajectory": "curvedspin.classical.trajectory",
    "Comparison": "curvedspin.quantum.semiclassical",
    "EvolutionResult": "curvedspin.quantum.packet_evolution",
    # geometry
    "Manifold": "curvedspin.classical.geometry",
    "make_surface": "curvedspin.classical.surfaces",
    "SURFACES": "curvedspin.classical.surfaces",
    "sphere": "curvedspin.classical.surfaces",
    "spheroid": "curvedspin.classical.surfaces",
    "torus": "curvedspin.classical.surfaces",
    "revolution": "curvedspin.classical.surfaces",
    "graph": "curvedspin.classical.surfaces",
    "capped_cone": "curvedspin.classical.capped_cone",
    "capped_cone_profile": "curvedspin.classical.capped_cone",
    "CappedCone": "curvedspin.classical.capped_cone",
    "SPACES": "curvedspin.classical.spaces",
    "make_space": "curvedspin.classical.spaces",
    "space_spin_structures": "curvedspin.classical.spaces",
    "solve_space": "curvedspin.quantum.solve3d",
    "evolve_space_packet": "curvedspin.quantum.evolution3d",
    "SpaceEvolutionResult": "curvedspin.quantum.evolution3d",
    "compare_space": "curvedspin.quantum.compare3d",
    "SpaceComparison": "curvedspin.quantum.compare3d",
    "spin_from_vector": "curvedspin.classical.killing",
    "spin_vector": "curvedspin.classical.killing",
    "trajectory_invariants": "curvedspin.classical.killing",
    "killing_fields": "curvedspin.classical.killing",
    # discretisation and operators
    "DiscreteBundle": "curvedspin.quantum.bundle",
    "assemble": "curvedspin.quantum.bundle",
    "discretise": "curvedspin.quantum.discretisations",
    "TriangleMesh": "curvedspin.quantum.discretisations.mesh",
    "icosphere": "curvedspin.quantum.discretisations.mesh",
    "read_mesh": "curvedspin.quantum.discretisations.meshfiles",
    "write_mesh": "curvedspin.quantum.discretisations.meshfiles",
    "geodesic_sphere": "curvedspin.quantum.discretisations.mesh",
    # eigen-solver
    "lowest_eigenpairs": "curvedspin.quantum.spectrum",
    "group_multiplets": "curvedspin.quantum.spectrum",
    # evolution
    "CrankNicolson": "curvedspin.quantum.evolution",
    "Chebyshev": "curvedspin.quantum.evolution",
    "Krylov": "curvedspin.quantum.evolution",
    "gaussian_packet": "curvedspin.quantum.packets",
    # coherent superpositions of packets and interference observables
    "PacketSpec": "curvedspin.quantum.packet_specs",
    "PacketSuperposition": "curvedspin.quantum.superposition",
    "superposed_packets": "curvedspin.quantum.superposition",
    "superposition_state": "curvedspin.quantum.superposition",
    "superposition_from_options": "curvedspin.quantum.superposition",
    "anchor_phases": "curvedspin.quantum.superposition",
    "wall_distances": "curvedspin.quantum.superposition",
    "dirichlet_distances": "curvedspin.quantum.superposition",
    "parse_packet_option": "curvedspin.quantum.packet_specs",
    "read_packet_file": "curvedspin.quantum.packet_specs",
    "check_packet_clearance": "curvedspin.quantum.packet_specs",
    "geodesic_path": "curvedspin.quantum.packet_geodesics",
    "geodesic_between": "curvedspin.quantum.packet_geodesics",
    "Curve": "curvedspin.quantum.interference",
    "parallel_curve": "curvedspin.quantum.interference",
    "geodesic_curve": "curvedspin.quantum.interference",
    "polyline_curve": "curvedspin.quantum.interference",
    "density_on_bundle": "curvedspin.quantum.interference",
    "density_exact": "curvedspin.quantum.interference",
    "density_of_state": "curvedspin.quantum.interference",
    "FringeFit": "curvedspin.quantum.interference_fits",
    "fit_fringes": "curvedspin.quantum.interference_fits",
    "FringeShift": "curvedspin.quantum.interference_fits",
    "fringe_shift": "curvedspin.quantum.interference_fits",
    # references and the pieces the example notebooks use
    "sphere_levels": "curvedspin.quantum.exact",
    "sphere_eigenvalues": "curvedspin.quantum.exact",
    "flat_torus_eigenvalues": "curvedspin.quantum.exact",
    "haldane_sphere_levels": "curvedspin.quantum.exact",
    "haldane_sphere_eigenvalues": "curvedspin.quantum.exact",
    "landau_torus_levels": "curvedspin.quantum.exact",
    "landau_torus_eigenvalues": "curvedspin.quantum.exact",
    "BoundaryLevel": "curvedspin.quantum.exact_boundary",
    "cone_annulus_levels": "curvedspin.quantum.exact_boundary",
    "cone_annulus_eigenvalues": "curvedspin.quantum.exact_boundary",
    "capped_cone_block_levels": "curvedspin.quantum.exact_boundary",
    "hemisphere_eigenvalues": "curvedspin.quantum.exact_boundary",
    "Fields": "curvedspin.quantum.fields",
    "FieldSpec": "curvedspin.classical.fields",
    "peter_weyl_spectrum": "curvedspin.quantum.peter_weyl",
    "dirac_block": "curvedspin.quantum.peter_weyl",
    "frame_scales": "curvedspin.quantum.peter_weyl",
    "richardson_spectrum": "curvedspin.quantum.extrapolate",
    "s3_levels": "curvedspin.quantum.peter_weyl",
    "berger_scalar_levels": "curvedspin.quantum.peter_weyl",
    "exact_levels": "curvedspin.quantum.exact3d",
    "s2xs1_levels": "curvedspin.quantum.exact3d",
    "t3_levels": "curvedspin.quantum.exact3d",
    "initial_velocity": "curvedspin.classical.trajectory",
    "integrate": "curvedspin.classical.trajectory",
    "measure_period": "curvedspin.classical.trajectory",
    "grad_curvature_drift": "curvedspin.classical.papapetrou",
    "rotation_sense": "curvedspin.classical.papapetrou",
    "AxisymExact": "curvedspin.quantum.axisym_exact",
    "packet_at_points": "curvedspin.quantum.packets",
    "axisym_m_max": "curvedspin.quantum.semiclassical",
    "drift_rate": "curvedspin.quantum.paths",
    "EBK_SPHERE_SHIFT": "curvedspin.quantum.quantisation",
    "ebk_sphere_levels": "curvedspin.quantum.quantisation",
    "compare_levels": "curvedspin.quantum.quantisation",
    # errors
    "CurvedspinError": "curvedspin.classical.errors",
    "InputError": "curvedspin.classical.errors",
    "ConvergenceError": "curvedspin.classical.errors",
    "MemoryLimitError": "curvedspin.classical.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("curvedspin")
        except PackageNotFoundError:  # pragma: no cover - run from an uninstalled checkout
            return "0+unknown"
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'curvedspin' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])

"""One call from a surface and a spin to its spectrum: the library's front door.

>>> from quantum import solve_spectrum
>>> res = solve_spectrum("sphere", spin=1, method="grid", resolution=32, k=8)
>>> res.multiplets[0].multiplicity
3
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.revolution import RevolutionProfile
from curvedspin.classical.surfaces import make_surface, resolve_params, surface_profile

from .discretisations import METHODS, default_resolution, discretise
from .discretisations.axisym import axisym_spectrum, is_axisymmetric
from .exact import flat_torus_eigenvalues, sphere_eigenvalues
from .fields import (
    Fields,
    check_field_flux,
    check_mesh_field_flux,
    discretisation_args,
    make_fields,
)
from .memory import check_fits
from .spectrum import DENSE_LIMIT, Multiplet, group_multiplets, lowest_eigenpairs
from .spin import parse_spin

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    from .bundle import DiscreteBundle

# Imports: this module is the library's front door and its axisym path must start without
# sympy. Everything above is numpy/scipy only (curvedspin.classical.surfaces imports sympy only
# when a symbolic Manifold is built); bundle, grid and mesh modules are imported where used.

__all__ = ["SpectrumResult", "solve_spectrum", "resolve_method", "GROUP_RTOL",
           "MESH_OPERATORS"]

MESH_OPERATORS = ("intrinsic", "given")

# multiplet tolerance per method: above the O(h²) splitting a grid or mesh leaves in a
# degenerate level at the default resolutions (≲ 1e-3), at rounding level for axisym (whose
# exact degeneracies hold to 1e-14, and whose distinct levels can be 0.75% apart on a torus)
GROUP_RTOL = {"grid": 2e-3, "mesh": 2e-3, "axisym": 1e-8}
_SAMPLE_GRID = (48, 96)     # (t, φ) nodes on which axisym eigenfunctions are returned


@dataclass
class SpectrumResult:
    """Eigenvalues E_n of Hψ = E Mψ (sorted), eigenvectors on nodes, multiplets, exact levels.

    ``eigenvectors[:, n]`` holds ψ_n at the nodes ``xyz``; ``areas`` are the node areas,
    so Σ areas·|ψ_n|² = 1 (grid and mesh: exactly, M-orthonormal; axisym: the continuum
    eigenfunction sampled on a (t, φ) grid, to quadrature accuracy). ``exact`` and
    ``exact_l`` are None where no exact spectrum is known. ``info`` carries method extras:
    the azimuthal numbers ``m`` (axisym), ``euler_characteristic`` and ``total_holonomy``
    (mesh), ``spin_structure``.
    """

    surface: str
    params: dict[str, float | str]
    spin: Fraction
    method: str
    resolution: int | None
    dof: int
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    xyz: np.ndarray
    areas: np.ndarray
    multiplets: list[Multiplet]
    bundle: DiscreteBundle | None = None
    faces: np.ndarray | None = None
    exact: np.ndarray | None = None
    exact_l: np.ndarray | None = None
    timings: dict[str, float] = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def relative_error(self) -> np.ndarray | None:
        """|E − E_exact| / max(|E_exact|, E_scale) with E_scale the first nonzero exact level
        (so that an exact zero mode, s = 0, has an absolute error in level units)."""
        if self.exact is None:
            return None
        scale = np.min(self.exact[self.exact > 0]) if np.any(self.exact > 0) else 1.0
        return np.abs(self.eigenvalues - self.exact) / np.maximum(np.abs(self.exact), scale)

    @property
    def weights(self) -> np.ndarray:
        """The node areas under their earlier name (``areas``; on a bundle ``weights`` are
        the edge conductances, hence the rename)."""
        return self.areas

    @property
    def energies(self) -> np.ndarray:
        """The levels E_n (the same array as ``eigenvalues``)."""
        return self.eigenvalues

    @property
    def vectors(self) -> np.ndarray:
        """ψ_n at the nodes ``xyz``, one column each (the same array as ``eigenvectors``)."""
        return self.eigenvectors

    def to_dict(self) -> dict:
        """A JSON-ready summary; ``curvedspin eigs --json`` prints exactly this object, and
        its keys are a contract for scripts: ``surface, params, spin, method, resolution,
        dof, eigenvalues, exact, multiplets [{energy, multiplicity}], timings,
        spin_structure, dimension`` (2 or 3), plus ``euler_characteristic,
        total_holonomy`` and ``mesh_report`` (mesh files), ``m`` (axisym), or ``space``,
        ``shape`` and
        ``reduced_axes`` (a 3D space; ``surface`` holds its name too); on surfaces also
        ``charge, flux, field, potential, ordering, xi`` (:class:`~.fields.Fields`)."""
        info = self.info
        return {
            "surface": self.surface, "params": self.params, "spin": str(self.spin),
            "method": self.method, "resolution": self.resolution, "dof": self.dof,
            "eigenvalues": self.eigenvalues.tolist(),
            "exact": self.exact.tolist() if self.exact is not None else None,
            "multiplets": [{"energy": m.energy, "multiplicity": m.multiplicity}
                           for m in self.multiplets],
            "timings": {key: round(val, 6) for key, val in self.timings.items()},
            "spin_structure": info.get("spin_structure"),
            "dimension": info.get("dimension", 2),
            **({"space": self.surface} if info.get("dimension", 2) == 3 else {}),
            **{key: info[key] for key in ("euler_characteristic", "total_holonomy")
               if key in info},
            **({"m": [float(x) for x in info["m"]]} if "m" in info else {}),
            **info.get("fields", {}),
            **({"mesh_report": info["mesh_report"]} if "mesh_report" in info else {}),
            **{key: list(info[key]) for key in ("shape", "reduced_axes") if key in info
               and info.get("dimension", 2) == 3},
        }

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays :meth:`save` writes (the npz keys of ``curvedspin eigs --out`` are a
        contract): ``eigenvalues, eigenvectors, xyz, mass`` (node areas: Σ mass·|ψ|² = 1),
        ``exact`` (empty where unknown), ``spin``, and ``m`` (axisym)."""
        payload = {"eigenvalues": self.eigenvalues,
                   "eigenvectors": np.asarray(self.eigenvectors),
                   "xyz": self.xyz, "mass": self.areas, "spin": float(self.spin),
                   "exact": self.exact if self.exact is not None else np.array([])}
        if "m" in self.info:
            payload["m"] = self.info["m"]
        if self.info.get("dimension", 2) == 3:
            # 3D: ψ node-major with 2j+1 components (m = j … −j) per node, the nodes'
            # coordinates, and the cell shape they are ordered by (C order)
            payload["components"] = int(self.info["components"])
            payload["coords"] = np.asarray(self.info["sample_coords"])
            payload["shape"] = np.array(self.info["sample_shape"])
            if "bloch" in self.info:
                payload["bloch"] = np.asarray(self.info["bloch"])
        return payload

    def save(self, path: str | Path) -> None:
        """Write :meth:`arrays` to ``path`` (.npz), atomically: a failure leaves no file."""
        from curvedspin.files import save_npz

        save_npz(Path(path), self.arrays())


def resolve_method(method: str, manifold: Manifold | RevolutionProfile | None) -> str:
    """``auto``: axisym on surfaces of revolution, otherwise mesh (always mesh for files;
    always axisym for a numeric RevolutionProfile, which only that method can use)."""
    if method not in ("auto", *METHODS):
        raise InputError(f"unknown method {method!r} (known: auto, {', '.join(METHODS)})")
    if manifold is None:
        if method not in ("auto", "mesh"):
            raise InputError(f"a mesh file is solved by the mesh method, not {method}")
        return "mesh"
    if isinstance(manifold, RevolutionProfile):
        if method not in ("auto", "axisym"):
            raise InputError(f"a RevolutionProfile is solved by the axisym method, not "
                                  f"{method} (give a Manifold)")
        return "axisym"
    if method == "auto":
        return "axisym" if is_axisymmetric(manifold) else "mesh"
    return method


def _check_positive_int(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value}")
    return int(value)


def solve_spectrum(surface: str | Manifold | RevolutionProfile = "sphere", *,
                   params: Mapping[str, str | float] | None = None,
                   spin: str | float | Fraction = 1, method: str = "auto",
                   resolution: int | None = None, k: int = 20, hbar: float = 1.0,
                   mass: float = 1.0, spin_structure: str | None = None,
                   mesh: str | Path | None = None,
                   group_rtol: float | None = None, solver: str = "auto",
                   memory_report=None, threads: int | None = None,
                   fields: Fields | Mapping | None = None,
                   mesh_operator: str = "intrinsic") -> SpectrumResult:
    """The k lowest levels of Ĥ = (ħ²/2m) D*D (+ fields and ordering terms) for spin s.

    ``surface`` is a catalogue name (parameters in ``params``), a Manifold, or a numeric
    RevolutionProfile (axisym only); ``mesh`` a triangle mesh file instead (OBJ, OFF, PLY,
    STL). A catalogue surface of revolution with closed forms (sphere, spheroid, torus) solved
    by ``axisym`` or ``auto`` never builds its symbolic Manifold: the solver needs only its
    numeric profile (:func:`curvedspin.classical.surfaces.surface_profile`), exact to rounding.
    ``spin_structure`` ("pp", "pa", "ap", "aa") chooses the spinor periodicity round the two
    coordinate loops of a torus-like surface (default "pp"); surfaces with poles have only
    one. ``solver`` picks the sparse eigen-solver of grid and mesh (auto, lanczos, arpack,
    dense, slepc: see :mod:`curvedspin.quantum.spectrum`); ``memory_report``, a callable, receives a
    one-line memory estimate before a large solve (see
    :func:`curvedspin.quantum.memory.check_fits`); ``threads``, the block Lanczos threads
    (default :func:`curvedspin.quantum.threads.thread_budget`). ``fields``
    (:class:`~curvedspin.quantum.fields.Fields` or a mapping of its attributes): a charge in a
    magnetic flux or field, a potential, and the ordering terms (ξR, da Costa); D becomes
    d − i(sω + qA/ħ). ``exact`` is filled where a reference exists: Haldane's sphere (uniform
    flux), ξR on the sphere (the squared Dirac spectrum at s = ½, ξ = ¼), Landau levels on a
    flat torus. ``mesh_operator`` (mesh files): ``intrinsic`` (default: the cotan operator of
    the intrinsic Delaunay triangulation of the same vertices, non-negative weights) or
    ``given`` (the mesh's own triangles); ``info["mesh_report"]`` describes the mesh, and a
    suspect one (folded triangles, …) is named in a warning.
    """
    s = parse_spin(spin)
    if mesh_operator not in MESH_OPERATORS:
        raise InputError(f"unknown mesh operator {mesh_operator!r} (known: "
                         f"{', '.join(MESH_OPERATORS)})", params=("mesh_operator",))
    fields = make_fields(fields)
    k = _check_positive_int("k", k)
    if resolution is not None:
        resolution = _check_positive_int("resolution", resolution)
    if threads is not None:
        threads = _check_positive_int("threads", threads)
    if not (math.isfinite(hbar) and math.isfinite(mass) and hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive numbers")
    t0 = time.perf_counter()
    if mesh is not None:
        manifold, name, values = None, Path(mesh).name, {}
    elif not isinstance(surface, str):     # a Manifold or a RevolutionProfile
        manifold, name, values = surface, surface.name, dict(surface.params)
    else:
        values = resolve_params(surface, params)
        name = surface
        # the axisym solver reads only ρ, √g_tt, ω_φ: closed forms where the catalogue has
        # them, otherwise the symbolic Manifold (sympy: ~0.5 s of set-up for the sphere)
        manifold = surface_profile(surface, values) if method in ("auto", "axisym") else None
        if manifold is None:
            manifold = make_surface(surface, values)
    meth = resolve_method(method, manifold)
    if manifold is not None:
        # a varying field's flux bounded as a uniform one's, before any solve (a mesh
        # file's is checked on its triangles once read)
        check_field_flux(fields, manifold, hbar=hbar)
    if meth == "axisym":
        res = _solve_axisym(manifold, s, k, resolution, hbar, mass, spin_structure, t0,
                            fields)
    else:
        res = _solve_bundle(manifold, mesh, meth, s, k, resolution, hbar, mass,
                            spin_structure, t0, solver, memory_report, threads, fields,
                            mesh_operator)
    res.surface, res.params = name, values
    rtol = GROUP_RTOL[meth] if group_rtol is None else group_rtol
    res.multiplets = group_multiplets(res.eigenvalues, rtol)
    res.info["fields"] = fields.to_dict()
    if mesh is None:
        res.exact, res.exact_l = _exact_levels(name, values, s, k, hbar, mass, fields,
                                               res.info.get("spin_structure", "pp"))
    return res


def _exact_levels(name: str, values: Mapping, s: Fraction, k: int, hbar: float,
                  mass: float, fields: Fields, spin_structure: str
                  ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The exact levels (and angular numbers l) where a closed form is known, else None.

    Sphere: l(l+1) − s² (Bochner), with a uniform flux Haldane's l(l+1) − Q², Q = s + N/2;
    ξR shifts every level by ħ²ξ·2/(2mR²); da Costa vanishes (H² = K). Flat graph: the
    flat-torus levels, or with a uniform flux the Landau levels ħω_c(n + ½), each N-fold
    (neither ξR nor da Costa acts: K = H = 0). A potential or a field formula: none.
    """
    if fields.potential is not None or fields.field is not None:
        return None, None
    flux = fields.flux if fields.magnetic else None
    if name == "sphere":
        R = float(values["radius"])
        if flux is None:
            E, l = sphere_eigenvalues(s, k, radius=R, hbar=hbar, mass=mass)
        else:
            from .exact import haldane_sphere_eigenvalues

            E, l = haldane_sphere_eigenvalues(s, flux, k, radius=R, hbar=hbar, mass=mass,
                                              charge=fields.charge)
        return E + hbar**2 * fields.xi * 2 / (2 * mass * R**2), l
    if name == "graph" and _is_flat_graph(values["h"]):
        if flux is None:
            return flat_torus_eigenvalues(s, k, Lx=values["Lx"], Ly=values["Ly"],
                                          spin_structure=spin_structure,
                                          hbar=hbar, mass=mass), None
        from .exact import landau_torus_eigenvalues

        return landau_torus_eigenvalues(flux, k, Lx=values["Lx"], Ly=values["Ly"],
                                        hbar=hbar, mass=mass, charge=fields.charge), None
    return None, None


def _is_flat_graph(height: str) -> bool:
    """Whether the height field of a graph surface is identically constant (a flat torus)."""
    import sympy as sp

    from curvedspin.classical.formula import parse_formula

    x, y = sp.symbols("x y", real=True)
    h = parse_formula(height, [x, y])
    return sp.diff(h, x) == 0 and sp.diff(h, y) == 0


def _solve_bundle(manifold: Manifold | None, mesh: str | Path | None, method: str,
                  s: Fraction, k: int, resolution: int | None, hbar: float, mass: float,
                  spin_structure: str | None, t0: float, solver: str = "auto",
                  memory_report=None, threads: int | None = None,
                  fields: Fields | None = None,
                  mesh_operator: str = "intrinsic") -> SpectrumResult:
    from .bundle import assemble
    from .discretisations.mesh import mesh_bundle, total_holonomy

    info: dict = {}
    timings: dict[str, float] = {}
    if mesh is not None:
        from .discretisations.meshfiles import read_mesh

        if resolution is not None:
            raise InputError("resolution does not apply to a mesh file",
                             params=("resolution",))
        if spin_structure not in (None, "pp"):
            raise InputError("spin_structure applies to catalogue surfaces; a mesh "
                             "file gets the spin structure of its dual spanning tree",
                             params=("spin_structure",))
        tr = time.perf_counter()
        surface_mesh = read_mesh(mesh)
        timings["read_s"] = time.perf_counter() - tr
        check_fits(None, "mesh", None, k, dof=surface_mesh.n_vertices, spin=s,
                   report=memory_report, faces=len(surface_mesh.faces),
                   intrinsic=mesh_operator == "intrinsic")
        check_mesh_field_flux(fields, surface_mesh, hbar=hbar)
        bundle = mesh_bundle(surface_mesh, **discretisation_args(fields, hbar, mass),
                             intrinsic=mesh_operator == "intrinsic")
        res = None
        report = bundle.info.get("mesh_report")
        if report is not None:
            info["mesh_report"] = report.to_dict()
            line = report.warning()
            if line:
                import warnings

                warnings.warn(line, UserWarning, stacklevel=3)
    else:
        res = default_resolution(manifold, method) if resolution is None else resolution
        check_fits(manifold, method, res, k, spin=s, report=memory_report)
        bundle = discretise(manifold, method, res, spin_structure,
                            **discretisation_args(fields, hbar, mass))
    if method == "mesh":
        info["euler_characteristic"] = bundle.info["euler_characteristic"]
        info["total_holonomy"] = total_holonomy(bundle)
        info["closed"] = bundle.info["closed"]
    info["spin_structure"] = bundle.info.get("spin_structure", spin_structure or "pp")
    ta = time.perf_counter()
    H, M = assemble(bundle, s, hbar=hbar, mass=mass)
    if k > H.shape[0]:
        raise InputError(f"k = {k} exceeds the {H.shape[0]} unknowns of this resolution")
    t1 = time.perf_counter()
    timings["bundle_s"] = ta - t0 - timings.get("read_s", 0.0)
    timings["matrices_s"] = t1 - ta
    free = slice(None) if bundle.dirichlet is None else ~bundle.dirichlet
    solve_info: dict = {}
    if solver == "auto" and method == "grid" and H.shape[0] > DENSE_LIMIT:
        # the latitude-longitude grid's polar cells make M badly conditioned: block Lanczos
        # stalls near a 1e-8 residual there (grid 128, k = 30: 13.7 s) where ARPACK takes 1.9 s
        solver = "arpack"
    # Weyl's law, N(E) ≈ m·A·E/(2πħ²): the mean level spacing that lets the solver shift
    # into the spectrum (checked there by the factorisation's inertia)
    spacing = 2 * math.pi * hbar**2 / (mass * float(np.sum(bundle.mass[free])))
    # the solvers' shifts assume a spectrum starting near 0 (H = (ħ²/2m)L is PSD); with a
    # potential, H − V_min·M is PSD again, and V_min comes back on the levels
    floor = 0.0 if bundle.potential is None else float(np.min(bundle.potential[free]))
    w, v = lowest_eigenpairs(H - floor * M if floor else H, M, k, solver=solver,
                             coords=bundle.xyz[free], level_spacing=spacing,
                             threads=threads, info=solve_info)
    w = w + floor
    t2 = time.perf_counter()
    for key in ("factor_s", "iterate_s", "rayleigh_ritz_s"):
        if key in solve_info:
            timings[key] = solve_info[key]
    info["solver"] = {key: val for key, val in solve_info.items() if not key.endswith("_s")}
    return SpectrumResult(
        surface="", params={}, spin=s, method=method, resolution=res, dof=H.shape[0],
        eigenvalues=w, eigenvectors=v, xyz=bundle.xyz[free], areas=bundle.mass[free],
        multiplets=[], bundle=bundle,
        faces=_drawable_faces(bundle),
        timings={"assemble_s": t1 - t0, "solve_s": t2 - t1, **timings}, info=info,
    )


def _drawable_faces(bundle: DiscreteBundle) -> np.ndarray | None:
    """The faces to draw the nodes with: none where Dirichlet nodes were dropped, and on a
    mesh developed across seams (a periodic height field) only the faces that do not cross
    one, which would otherwise be drawn spanning the whole domain."""
    faces = bundle.info.get("faces")
    if faces is None or bundle.dirichlet is not None:
        return None
    offsets = bundle.info.get("corner_offsets")
    return faces if offsets is None else faces[~np.any(offsets != 0, axis=(1, 2))]


def _solve_axisym(manifold: Manifold | RevolutionProfile, s: Fraction, k: int,
                  resolution: int | None, hbar: float, mass: float,
                  spin_structure: str | None, t0: float,
                  fields: Fields | None = None) -> SpectrumResult:
    _check_axisym_work(manifold, s, k, resolution, fields, hbar)
    t1 = time.perf_counter()
    ax = axisym_spectrum(manifold, s, k, hbar=hbar, mass=mass, resolution=resolution,
                         spin_structure=spin_structure or "pp",
                         **({} if fields is None or fields.trivial else {"fields": fields}))
    t2 = time.perf_counter()
    # eigenfunctions on a (t, φ) grid of cell centres, with their quadrature areas; ψ is
    # f(t)e^{imφ}, so the basis is evaluated on the nt values of t only (evaluate_grid)
    profile = ax.profile
    (a, b), (c, d) = profile.domain
    nt, nphi = _SAMPLE_GRID
    tt = a + (b - a) * (np.arange(nt) + 0.5) / nt
    pp = c + (d - c) * (np.arange(nphi) + 0.5) / nphi
    T, P = np.meshgrid(tt, pp, indexing="ij")
    vec = ax.evaluate_grid(tt, pp)
    area = np.repeat(profile.volume_element_at(tt) * ((b - a) * (d - c) / (nt * nphi)), nphi)
    return SpectrumResult(
        surface="", params={}, spin=s, method="axisym", resolution=ax.resolution,
        # the blocks' own basis sizes: with spectral elements (a C¹ joint) they are not n
        dof=sum(int(np.shape(v[1])[0]) for v in ax.blocks.values()),
        eigenvalues=ax.eigenvalues, eigenvectors=vec,
        xyz=profile.embed(T, P).reshape(-1, 3), areas=area, multiplets=[],
        timings={"assemble_s": t1 - t0, "solve_s": t2 - t1},
        info={"m": ax.m, "blocks": len(ax.blocks), "spin_structure": ax.spin_structure},
    )


def _check_axisym_work(manifold: Manifold | RevolutionProfile, s: Fraction, k: int,
                       resolution: int | None, fields: Fields | None, hbar: float) -> None:
    """Refuse, with the numbers, an axisym solve whose work is absurd (k = 10⁴ and beyond:
    the block count and basis size grow like √k, the work like k²): the cost model of
    :func:`curvedspin.quantum.work.axisym_operations`, on the profile the solver reads."""
    from .discretisations.axisym_basis import revolution_profile
    from .fields import field_flux_estimate
    from .work import axisym_operations, check_work

    try:
        profile = revolution_profile(manifold)
    except InputError:
        return                        # not a surface of revolution: the solver says so
    charge = 0.0
    if fields is not None and fields.magnetic:
        charge = field_flux_estimate(fields, profile, hbar=hbar)[2]
    ops, blocks, n = axisym_operations(profile, s, k, resolution, charge_range=charge)
    check_work(ops, f"axisym with k = {k} (about {blocks:,} azimuthal blocks of {n} basis "
               "functions)", params=("k", "resolution"), advice="lower k or resolution")

"""One call from a three-dimensional space and a spin j to its spectrum.

>>> from curvedspin import solve_space
>>> res = solve_space("s3", spin="1/2", method="spectral", k=6)
>>> [m.multiplicity for m in res.multiplets]
[4, 2]

Methods:

* ``spectral`` — exact: Peter–Weyl blocks on S³ and the Berger spheres
  (:mod:`curvedspin.quantum.peter_weyl`), separation of variables on S² × S¹ and T³
  (:mod:`curvedspin.quantum.exact3d`); levels to rounding, with multiplicities.
* ``grid`` — the finite-volume bundle on the space's coordinate chart
  (:mod:`.discretisations.grid3d`), any metric; solved block by block where the grid is
  translation invariant along periodic axes (:mod:`.discretisations.grid3d_bloch`, the same
  discrete spectrum), else as one sparse problem (shift-invert block Lanczos). Second order;
  resolution N = cells across the first coordinate, the others in proportion to the longest
  coordinate lines (cells close to cubes where the chart is widest).

The result is a :class:`~curvedspin.quantum.solve.SpectrumResult` with ``dimension`` 3 in its
``info``: ``eigenvectors`` hold the 2j+1 frame components of ψ at each node (node-major, the
spin index m = j, j−1, …, −j fastest), ``areas`` the cell volumes (Σ areas·|ψ|² = 1), ``xyz``
the nodes' embedding (R⁴ for S³ and the Berger spheres, see
:mod:`curvedspin.classical.spaces`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError, MemoryLimitError

from .eigensolver.multiplets import group_multiplets
from .memory import available_memory
from .solve import SpectrumResult
from .spin import parse_spin

__all__ = ["solve_space", "SPACE_METHODS", "DEFAULT_RESOLUTION_3D", "grid3d_shape",
           "default_resolution_3d",
           "estimate_grid3d_memory"]

SPACE_METHODS = ("spectral", "grid")
SPECTRAL_SPACES = ("s3", "berger", "s2xs1", "t3")
DEFAULT_RESOLUTION_3D = 48           # Bloch-reduced grids
DEFAULT_RESOLUTION_SPARSE = 16       # grids solved as one sparse problem
# multiplet tolerance: above the O(h²) splitting the grid leaves in a degenerate level at the
# default resolution (≲ 2e-3 relative, measured), rounding level for the exact spectra
GROUP_RTOL_3D = {"grid": 3e-3, "spectral": 1e-9}
_LARGE = 200_000              # unknowns above which a memory estimate is reported


def grid3d_shape(manifold, n: int) -> tuple[int, int, int]:
    """Cells per axis: n across the first coordinate, n·r_d across the others with r_d ≥ 1
    the smallest integer at least the ratio of the longest coordinate lines (sampled on a
    9 × 9 × 65 grid per axis), so no cell is longer than the first axis's: integer ratios keep
    every h_d proportional to 1/n, which Richardson extrapolation over a ladder of n needs."""
    lengths = []
    for d in range(3):
        grids = []
        for k in range(3):
            lo, hi = manifold.domain[k]
            count = 65 if k == d else 9
            grids.append(lo + (np.arange(count) + 0.5) * (hi - lo) / count)
        pts = np.meshgrid(*grids, indexing="ij")
        g = manifold.metric_at(*pts)
        line = np.sqrt(np.abs(g[..., d, d]))
        lo, hi = manifold.domain[d]
        lengths.append(float(np.max(np.mean(line, axis=d))) * (hi - lo))
    return tuple(max(3, n * max(1, math.ceil(L / lengths[0] - 1e-6))) for L in lengths)


def estimate_grid3d_memory(nodes: int, dim: int, k: int) -> int:
    """Bytes of one sparse 3D solve: the process itself (~200 MiB), the bundle's element
    arrays and their assembly (≤ 12 kB per unknown: 660 MiB measured at 49k unknowns, j = 1),
    H (≤ 27 blocks of d² per node), the nested-dissection factor, whose fill grows as
    n^{4/3} in 3D (≈ 60 n^{4/3} measured on this machine for a 3-component 7-point operator,
    ×2 for the cross terms' wider stencil), and the Lanczos basis (≈ 3k vectors). Complex
    entries, 16 bytes + 4 for an index. Measured peak / estimate (benchmarks/grid3d.py):
    ≤ 1 from 2.6k to 110k unknowns once the first two terms are counted."""
    n = nodes * dim
    fill = 120.0 * n ** (4.0 / 3.0)
    return int((200 << 20) + 12_000 * n + 20 * (27 * dim * n + fill)
               + 16 * n * 3 * max(k, 10))


def solve_space(space: str = "s3", *, params: Mapping[str, str | float] | None = None,
                spin: str | float | Fraction = 0, method: str = "auto",
                resolution: int | None = None, k: int = 20, hbar: float = 1.0,
                mass: float = 1.0, spin_structure: str | None = None,
                solver: str = "auto", threads: int | None = None,
                memory_report: Callable[[str], None] | None = None,
                fields=None) -> SpectrumResult:
    """The k lowest levels of Ĥ = (ħ²/2m) ∇*∇ (+ V + (ħ²/2m)ξR) for spin j on a 3D space.

    Parameters
    ----------
    space, params
        A name of :data:`curvedspin.classical.spaces.SPACES` (``s3``, ``berger``, ``s2xs1``,
        ``t3``, ``conformal``, ``metric``) and its parameters (strings are parsed safely).
    spin
        j ≥ 0, integer or half-integer: ψ has 2j+1 components.
    method
        ``spectral`` (exact; s3, berger, s2xs1, t3), ``grid``, or ``auto`` (spectral where
        it exists, else grid).
    resolution
        grid: cells across the first coordinate; default 48 where Bloch blocks solve the
        grid (S³, Berger, S² × S¹, T³), 16 where it is one sparse problem (a 3D direct
        factorisation grows as n^{4/3}: 16 is ~10 s, 48 would need ~30 GiB).
    spin_structure
        One letter p/a per periodic coordinate loop (see
        :func:`curvedspin.classical.spaces.space_spin_structures`); default all 'p'.
    solver, threads, memory_report
        As :func:`curvedspin.quantum.solve.solve_spectrum` (the sparse path only).
    fields
        :class:`~curvedspin.quantum.fields.Fields` (or a mapping): in 3D a ``potential``
        (a formula in the space's coordinates; grid method, whose Bloch reduction it
        turns off) and ``xi`` (ħ²/2m)ξR, R the scalar curvature (a constant shift on the
        homogeneous spaces, every method; node values on the grid otherwise). A magnetic
        field and the da Costa term (which needs an embedded surface) are refused.
    """
    from .fields import make_fields
    from .fields3d import check_space_fields, node_terms, xi_shift

    fields = make_fields(fields)
    check_space_fields(fields)
    from curvedspin.classical.spaces import resolve_space_params

    j = parse_spin(spin)
    if j < 0:
        raise InputError(f"the spin of a 3D field is j ≥ 0 (2j+1 components), got {j}",
                         params=("spin",))
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"k must be a positive integer, got {k}", params=("k",))
    if resolution is not None and (isinstance(resolution, bool) or not isinstance(
            resolution, int | np.integer) or resolution < 3):
        raise InputError(f"resolution must be an integer ≥ 3, got {resolution}",
                         params=("resolution",))
    if not (math.isfinite(hbar) and math.isfinite(mass) and hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive numbers")
    values = resolve_space_params(space, params)
    _check_sizes(space, values)
    if method == "auto":
        method = "spectral" if space in SPECTRAL_SPACES else "grid"
    if method not in SPACE_METHODS:
        raise InputError(f"unknown method {method!r} for a 3D space (known: auto, "
                         f"{', '.join(SPACE_METHODS)})", params=("method",))
    _check_spin_structure(space, values, spin_structure)
    t0 = time.perf_counter()
    scale = hbar ** 2 / (2 * mass)
    if method == "spectral":
        if space not in SPECTRAL_SPACES:
            raise InputError(f"no spectral method for {space!r} (it has one for "
                             f"{', '.join(SPECTRAL_SPACES)}): use method grid",
                             params=("method",))
        if resolution is not None:
            raise InputError("resolution does not apply to the spectral method",
                             params=("resolution",))
        if fields.potential is not None:
            raise InputError("the spectral basis takes no potential: use method grid",
                             params=("method", "potential"))
        res = _solve_spectral(space, values, j, k, spin_structure, scale)
        shift = xi_shift(space, values, fields, res.info["sample_coords"], scale)
        res.eigenvalues = res.eigenvalues + shift
        res.exact = res.exact + shift
    else:
        manifold = _space(space, tuple(sorted(values.items())))
        res = _solve_grid(manifold, j, k, resolution, spin_structure, scale, solver,
                          threads, memory_report, node_terms(space, fields, scale))
        from curvedspin.classical.spaces import SPACES

        res.xyz = _points(space, values, res.info["sample_coords"])
        res.info["coordinates"] = SPACES[space].coords
        exact = _exact(space, values, j, k, spin_structure)
        shift = res.info.pop("xi_shift", None)
        res.exact = None if exact is None or shift is None else scale * exact + shift
    res.info["fields"] = fields.to_dict()
    res.surface, res.params = space, values
    res.multiplets = group_multiplets(res.eigenvalues, GROUP_RTOL_3D[method])
    res.timings["total_s"] = time.perf_counter() - t0
    return res


# the geometry's numbers (radii, lengths, the squashing), as ħ and m on the command line:
# beyond these their squares and inverses, which set the levels, leave the float range
# (radius = 1e-300: 1/R² divided by zero)
_SIZE_RANGE = (1e-100, 1e100)


def _check_sizes(space: str, values: Mapping) -> None:
    """Refuse a numeric parameter of the space outside ±1e-100 … 1e100 (zero is the
    parameter checks' to judge)."""
    lo, hi = _SIZE_RANGE
    for key, value in values.items():
        if isinstance(value, int | float) and not isinstance(value, bool) and value != 0 \
                and not lo <= abs(value) <= hi:
            raise InputError(f"{space}: parameter {key} = {value:g} must be between {lo:g} "
                             f"and {hi:g} in size", params=("params",))


def _space(name: str, items: tuple):
    """The catalogue space, built once per parameter set (:mod:`.space_cache`)."""
    from .space_cache import cached_space

    return cached_space(name, items)


def _check_spin_structure(space: str, values: dict, spin_structure: str | None) -> None:
    from curvedspin.classical.spaces import space_spin_structures

    allowed = space_spin_structures(space, values)
    if spin_structure is not None and spin_structure not in allowed:
        raise InputError(f"spin structure {spin_structure!r} is not one of {space}'s "
                         f"({', '.join(allowed)})", params=("spin_structure",))


def _exact(space: str, values: dict, j: Fraction, k: int,
           spin_structure: str | None) -> np.ndarray | None:
    """∇*∇ eigenvalues of the exact reference (None where there is none)."""
    from .exact3d import exact_levels

    return exact_levels(space, values, j, spin_structure, k)


def _solve_spectral(space: str, values: dict, j: Fraction, k: int,
                    spin_structure: str | None, scale: float) -> SpectrumResult:
    from curvedspin.classical.spaces import SPACES

    from .spectral3d import SAMPLE_SHAPE, spectral_eigenpairs

    t0 = time.perf_counter()
    levels = _exact(space, values, j, k, spin_structure)
    lam, vec, coords, weights = spectral_eigenpairs(space, values, j, k, spin_structure,
                                                    lazy=True)
    t1 = time.perf_counter()
    if np.max(np.abs(lam - levels)) > 1e-9 * max(1.0, float(np.max(np.abs(levels)))):
        raise RuntimeError("the sampled eigenfunctions and the exact levels disagree (a bug)")
    E = scale * np.asarray(levels, dtype=float)
    return SpectrumResult(
        surface=space, params=values, spin=j, method="spectral", resolution=None,
        dof=len(E), eigenvalues=E,
        eigenvectors=LazyVectors((len(weights) * (int(2 * j) + 1), len(E)), full=vec),
        xyz=_points(space, values, coords), areas=weights, multiplets=[], exact=E.copy(),
        timings={"assemble_s": 0.0, "solve_s": t1 - t0},
        info={"dimension": 3, "spin_structure": spin_structure, "components": int(2 * j) + 1,
              "sample_shape": SAMPLE_SHAPE[space], "sample_coords": coords,
              "coordinates": SPACES[space].coords,
              "frame": "chart"})


def _solve_grid(manifold, j: Fraction, k: int, n: int | None, spin_structure: str | None,
                scale: float, solver: str, threads: int | None,
                memory_report: Callable[[str], None] | None, terms=None) -> SpectrumResult:
    from .discretisations.grid3d import chart_axes
    from .discretisations.grid3d_bloch import (
        bloch_operator,
        bloch_spectrum,
        grid3d_bundle,
        invariant_axes,
    )

    t0 = time.perf_counter()
    # a potential (or a varying curvature term) breaks the translation invariance the
    # Bloch reduction rests on; a constant ξR is added to the levels instead
    reduced = _probe_invariance(manifold, spin_structure)
    if terms is not None and reduced:
        coarse = chart_axes(manifold, grid3d_shape(manifold, 6), spin_structure)
        if terms(manifold, _all_centres(coarse))[1] is None:
            reduced = ()
    if n is None:
        n = DEFAULT_RESOLUTION_3D if reduced else DEFAULT_RESOLUTION_SPARSE
    shape = grid3d_shape(manifold, n)
    dim = int(2 * j) + 1
    if reduced:
        from .work import bloch_grid_operations, check_work

        # before the axes are built: the blocks' memory is small, but every node of the
        # whole grid is visited (the probe's axes: the invariant ones are among them)
        check_work(bloch_grid_operations(shape, reduced, dim, k),
                   f"grid {shape[0]}x{shape[1]}x{shape[2]} ({math.prod(shape) * dim:,} "
                   "unknowns, Bloch-reduced)", params=("resolution",),
                   advice="lower resolution")
    axes = chart_axes(manifold, shape, spin_structure)
    if reduced:
        reduced = invariant_axes(manifold, axes)
    info: dict = {"dimension": 3, "components": dim, "shape": shape,
                  "spin_structure": spin_structure, "reduced_axes": list(reduced),
                  "lifts": [ax.sign for ax in axes if ax.periodic]}
    nodes = int(np.prod(shape))
    if reduced:
        from .threads import one_blas_thread

        # many small dense eigh calls: threaded BLAS made them 1.5–17x slower here
        with one_blas_thread():
            op = bloch_operator(manifold, axes, reduced, j)
            t1 = time.perf_counter()
            bs = bloch_spectrum(op, k)
            t2 = time.perf_counter()
        info.update(blocks_solved=bs.blocks_solved, blocks=bs.info["blocks"],
                    positivity_margin=op.grid.margin)
        info.setdefault("xi_shift", 0.0)
        vectors = BlochVectors(op, bs)
        coords = _all_centres(axes)
        E = scale * bs.eigenvalues
        if terms is not None:
            shift = terms(manifold, coords)[1]
            if shift is None:
                raise RuntimeError("a varying term on a Bloch-reduced grid (a bug)")
            E = E + shift
            info["xi_shift"] = shift
        info["bloch"] = bs.bloch
        mass = _full_mass(op.grid, axes, reduced)
    else:
        from .bundle import assemble
        from .spectrum import lowest_eigenpairs

        need = estimate_grid3d_memory(nodes, dim, k)
        limit = int(0.8 * available_memory())
        what = f"grid {shape[0]}x{shape[1]}x{shape[2]} ({nodes * dim:,} unknowns), k = {k}"
        if memory_report is not None and nodes * dim > _LARGE:
            memory_report(f"memory estimate: {what}: about {need / 2**30:.1f} GiB of "
                          f"{limit / 2**30:.1f} GiB available")
        if need > limit:
            raise MemoryLimitError(f"{what} needs about {need / 2**30:.1f} GiB, more than "
                                   f"the {limit / 2**30:.1f} GiB available: lower the "
                                   "resolution or k", params=("resolution", "k"))
        bundle = grid3d_bundle(manifold, axes)
        potential = None
        if terms is not None:
            V, info["xi_shift"] = terms(manifold, bundle.xyz)
            potential = V / scale           # H is assembled as L and scaled below
        else:
            info["xi_shift"] = 0.0
        H, M = assemble(bundle, j, mass=0.5, potential=potential)      # H = L: scaled below
        if k > H.shape[0]:
            raise InputError(f"k = {k} exceeds the {H.shape[0]} unknowns of this grid",
                             params=("k",))
        t1 = time.perf_counter()
        solve_info: dict = {}
        # the solvers assume a PSD H (spectrum from 0): shift by the potential's minimum
        floor = 0.0 if potential is None else float(np.min(potential))
        w, v = lowest_eigenpairs(H - floor * M if floor else H, M, k, solver=solver,
                                 threads=threads, coords=np.repeat(bundle.xyz, dim, axis=0),
                                 info=solve_info)
        w = w + floor
        t2 = time.perf_counter()
        info["solver"] = {key: val for key, val in solve_info.items()
                          if not key.endswith("_s")}
        info["positivity_margin"] = bundle.info["positivity_margin"]
        E, vectors, coords, mass = scale * w, v, bundle.xyz, bundle.mass
    info["volume"] = float(np.sum(mass))
    info["sample_shape"], info["sample_coords"], info["frame"] = shape, coords, "chart"
    return SpectrumResult(
        surface="", params={}, spin=j, method="grid", resolution=n, dof=nodes * dim,
        eigenvalues=E, eigenvectors=vectors, xyz=coords, areas=mass,
        multiplets=[], timings={"assemble_s": t1 - t0, "solve_s": t2 - t1}, info=info)


def _probe_invariance(manifold, spin_structure: str | None = None) -> tuple[int, ...]:
    """The translation-invariant axes, found on a coarse grid (6 cells across)."""
    from .discretisations.grid3d import chart_axes
    from .discretisations.grid3d_bloch import invariant_axes

    return invariant_axes(manifold, chart_axes(manifold, grid3d_shape(manifold, 6),
                                               spin_structure))


def default_resolution_3d(space: str, params: Mapping[str, str | float] | None = None) -> int:
    """The grid's default resolution on a catalogue space: 48 where Bloch blocks solve it,
    16 where it is one sparse problem."""
    from curvedspin.classical.spaces import resolve_space_params

    values = resolve_space_params(space, params)
    reduced = _probe_invariance(_space(space, tuple(sorted(values.items()))))
    return DEFAULT_RESOLUTION_3D if reduced else DEFAULT_RESOLUTION_SPARSE


def _all_centres(axes) -> np.ndarray:
    grids = np.meshgrid(*[ax.centre(np.arange(ax.n)) for ax in axes], indexing="ij")
    return np.stack([g.ravel() for g in grids], -1)


def _full_mass(grid, axes, reduced) -> np.ndarray:
    """Cell volumes on the whole grid from the reduced block's (they do not depend on the
    reduced coordinates)."""
    shape = [1 if d in reduced else ax.n for d, ax in enumerate(axes)]
    block = grid.mass.reshape(shape)
    return np.broadcast_to(block, tuple(ax.n for ax in axes)).ravel().copy()


def _points(space: str, values: dict, coords: np.ndarray) -> np.ndarray:
    """Node positions in the space's embedding (R⁴ for S³ and Berger; its coordinates
    where it has none)."""
    from curvedspin.classical.spaces import space_points

    return space_points(space, list(np.asarray(coords).T), values)


class LazyVectors:
    """Eigenvectors (nodes·(2j+1), k) computed when first used: ``full()`` builds them all
    (then cached), or ``column(n)`` one at a time. ``vectors[:, n]`` takes one column,
    ``np.asarray(vectors)`` every column (arrays at the default 3D resolutions run to
    hundreds of MB, which a run that only prints levels never builds)."""

    def __init__(self, shape: tuple[int, int], *, full=None, column=None) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self.dtype = np.dtype(complex)
        self.ndim = 2
        self._full, self._column, self._cache = full, column, None

    def column(self, n: int) -> np.ndarray:
        if self._column is not None and self._cache is None:
            return self._column(n)
        return np.asarray(self)[:, n]

    def __getitem__(self, key):
        if isinstance(key, tuple) and len(key) == 2 and isinstance(key[1], int | np.integer):
            return self.column(int(key[1]))[key[0]]
        return np.asarray(self)[key]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        if self._cache is None:
            self._cache = (self._full() if self._full is not None else
                           np.stack([self._column(n) for n in range(self.shape[1])], 1))
        return self._cache if dtype is None else self._cache.astype(dtype)

    def __len__(self) -> int:
        return self.shape[0]


class BlochVectors(LazyVectors):
    """The eigenvectors of a Bloch-reduced grid on the whole grid, expanded on demand:
    ψ(i) = φ(i_rest) e^{iκ·i_red}/√(Π N_red) (M-orthonormal like the block's φ). Columns
    are built when indexed (``vectors[:, n]``) or all at once by ``np.asarray``; the
    array of every column can be large (nodes × (2j+1) × k complex numbers)."""

    def __init__(self, op, spectrum) -> None:
        self._op, self._bs = op, spectrum
        axes = op.grid.axes
        self._shape = tuple(ax.n for ax in axes)
        self.dim = op.dim
        super().__init__((int(np.prod(self._shape)) * self.dim, len(spectrum.eigenvalues)),
                         column=self._expand)

    def _expand(self, n: int) -> np.ndarray:
        op, bs = self._op, self._bs
        axes = op.grid.axes
        red = op.reduced
        norm = 1.0 / math.sqrt(float(np.prod([axes[d].n for d in red])))
        block_shape = [1 if d in red else ax.n for d, ax in enumerate(axes)]
        phi = bs.vectors[:, n].reshape(*block_shape, self.dim)
        wave = np.ones(1, dtype=complex)
        out = phi * norm
        for col, d in enumerate(red):
            shape = [1] * 4
            shape[d] = axes[d].n
            wave = np.exp(1j * bs.kappa[n, col] * np.arange(axes[d].n)).reshape(shape)
            out = out * wave
        return np.broadcast_to(out, (*self._shape, self.dim)).reshape(-1).copy()

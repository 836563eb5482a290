"""Spectral azimuthal-block solver for surfaces of revolution.

A surface of revolution in its chart (t, φ) has the metric g = g_tt(t) dt² + ρ(t)² dφ², the
frame e_1 = ∂_t/√g_tt, e_2 = ∂_φ/ρ (the frame of every other method here) and the connection
ω = ω_φ(t) dφ with ω_φ = −ρ'/√g_tt (unit sphere: −cosθ). Nothing depends on φ, so ψ = f(t)e^{imφ}
reduces Ĥ = (ħ²/2m) D*D, D = d − isω, exactly to one 1D problem per azimuthal number m:

    E ∫ |f|² ρ√g_tt dt = (ħ²/2m) ∫ [ |f'|²/g_tt + (m − sω_φ)² |f|²/ρ² ] ρ√g_tt dt.

External fields (:mod:`curvedspin.quantum.fields`) that keep the rotation a symmetry enter
each block (:mod:`.axisym_fields`): a charge's (q/ħ)A_φ(t) adds to the azimuthal charge,
m − sω_φ → m − σ(t), σ = sω_φ + (q/ħ)A_φ, and a scalar term W(t) = (2m/ħ²)V + 2ξK − [da
Costa](H² − K) adds ∫ W |f|² ρ√g_tt dt to the right-hand side.

The blocks themselves — which m exist (the spin structure), the checked profile, the Jacobi
pole basis and the Fourier basis, the quadrature and the block matrices — are in
:mod:`.axisym_basis`; this module chooses the blocks, solves them and keeps the result
(:class:`AxisymSpectrum`). The exact propagator in this eigenbasis is
:class:`curvedspin.quantum.axisym_exact.AxisymExact`. The names of :mod:`.axisym_basis` stay
importable from here.


**Which blocks (the m-range guarantee).** The kinetic term is ≥ 0, so every eigenvalue of
block m is ≥ B(m) = (ħ²/2m) min_t (m − sω_φ)²/ρ². For |m| > |s|·max|ω_φ| every factor
(m − sω_φ)² grows with |m|, so B is monotone outward. All blocks with |m| ≤ |s|max|ω_φ| + 1
are solved, then m is stepped outward on each side until 0.99·B(m) exceeds the current k-th
lowest eigenvalue E_k. Galerkin eigenvalues are upper bounds (Rayleigh–Ritz), so E_k only falls
as blocks are added and never lies below the true k-th level: every later block lies wholly
above E_k and no level below it is missed. The minimum is taken over 4096 samples of the
profile; the 1 % discount covers the sampling error (relative O(10⁻⁶) for smooth profiles).
With fields, sω_φ is σ and B(m) = (ħ²/2m)(min_t [(m − σ)²/ρ² + W − W_low] + W_low), W_low a
lower bound of W (its sampled minimum less 10⁻³ of its range): still monotone outward for
|m| > max|σ|, and the 1 % discount applies to the nonnegative joint minimum. Walls do not
change the argument: with a Dirichlet or a Neumann wall the kinetic form ∫|f'|²/g_tt is still
≥ 0 (the Neumann condition is the weak form's natural one, no boundary term), so B(m) bounds
block m's levels there too; on the capped cone's flat part (m − sω_φ)²/ρ² = ν²/r², which
the samples see up to the outer wall.

**Geometry.** The solver reads the surface only through a
:class:`~curvedspin.classical.revolution.RevolutionProfile` (ρ, √g_tt, ω_φ as functions of t):
given a Manifold, it checks that the chart is one of revolution and evaluates the profile from its
lambdified metric and connection (:func:`.axisym_basis.revolution_profile`); the catalogue's
sphere, spheroid, torus and capped cone give closed forms directly
(:func:`curvedspin.classical.surfaces.surface_profile`), which needs no sympy at all.


**Resolution.** n basis functions per block (n = 48 by default). With ``resolution=None`` the
solve is repeated with n doubled while an eigenvector of the k lowest levels keeps a
coefficient tail (the norm of its last n/8 coefficients) above 10⁻⁸ (eigenvalue errors go like
the tail squared: ≲ 10⁻¹⁴), up to n = 768. The catalogue surfaces converge at n = 48
(tests: doubling changes the 40 lowest levels by < 10⁻¹⁰ relative; measured ≲ 10⁻¹⁴). On a
profile with breaks n is the number of polynomials on the longest element (a shorter one gets
proportionally fewer, :mod:`.axisym_elements`), and the tail is taken per element. The capped
cone out to r = 4 converges at n = 16 already (the 40 lowest levels change by < 10⁻¹³ relative
up to n = 192, measured); one polynomial across its joint instead stalls at 10⁻⁵–10⁻⁹
(measured, n = 16 … 96): the reason for the elements.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla

from curvedspin.classical.revolution import RevolutionProfile

from ..fields import Fields, make_fields
from ..spin import parse_spin
from ..threads import one_blas_thread
from .axisym_basis import (
    SPIN_STRUCTURES,
    AxisymError,
    _check_spin_structure,
    _Coupling,
    _FourierBasis,
    _lattice,
    _lower_bound,
    _m_offset,
    _make_basis,
    _Profile,
    allowed_m,
    block_lower_bound,
    block_matrices,
    is_axisymmetric,
)
from .axisym_basis import revolution_profile as revolution_profile
from .axisym_elements import PolynomialBasis
from .axisym_fields import GAUGES, FieldCoupling, make_coupling

if TYPE_CHECKING:
    from curvedspin.classical.geometry import Manifold

    Surface = Manifold | RevolutionProfile

__all__ = ["AxisymError", "AxisymSpectrum", "SPIN_STRUCTURES", "DEFAULT_RESOLUTION", "GAUGES",
           "is_axisymmetric", "axisym_spectrum", "block_matrices", "block_lower_bound",
           "allowed_m"]

DEFAULT_RESOLUTION = 48
MAX_RESOLUTION = 768
TAIL_TOLERANCE = 1e-8
_BOUND_SAFETY = 0.99
_MAX_BLOCKS = 20000
_BATCH_ELEMENTS = 1 << 20  # basis values (blocks × n × nodes) evaluated together, 8 MiB each


# ---------------------------------------------------------------------------- solver
@dataclass
class AxisymSpectrum:
    """The k lowest levels of a surface of revolution, block by block.

    Attributes
    ----------
    eigenvalues : (k,) sorted energies.
    m : (k,) the azimuthal number of each level (ψ_n ∝ e^{i m φ}).
    index : (k,) the position of each level inside its block.
    blocks : m → (block eigenvalues (N,), coefficients (N, N)), every block computed, N the
        basis size (n, or with spectral elements their polynomials and vertices); column j
        is the j-th eigenfunction's coefficients in the block's basis, normalised so that
        ∫ |f|² ρ√g_tt dt = 1 (ψ = f e^{imφ}/√(2π) then has unit norm: ``evaluate``).
    resolution : basis functions per block (n; with spectral elements, polynomials on the
        longest element).
    tail : the largest coefficient tail of the k returned eigenvectors (convergence gauge).
    info : what was used: ``fields`` (:meth:`Fields.to_dict`) and ``gauge``, and with a
        magnetic field ``flux_quanta`` (q∮B dA/2πħ) and ``pole_charges`` (σ at the ends).
    charge_potential : t ↦ (q/ħ)A_φ(t) in the gauge used (A = A_φ dφ), or None.
    """

    eigenvalues: np.ndarray
    m: np.ndarray
    index: np.ndarray
    blocks: Mapping[Fraction, tuple[np.ndarray, np.ndarray]]
    resolution: int
    spin: Fraction
    spin_structure: str
    hbar: float
    mass: float
    tail: float
    m_max: float
    _basis: PolynomialBasis | _FourierBasis = field(repr=False)
    info: dict = field(default_factory=dict)
    charge_potential: Callable[[np.ndarray], np.ndarray] | None = field(default=None,
                                                                       repr=False)

    @property
    def k(self) -> int:
        return len(self.eigenvalues)

    @property
    def profile(self) -> RevolutionProfile:
        """The surface's numeric profile (domain, area element, embedding)."""
        return self._basis.profile.surface

    def block_functions(self, m: float, t: np.ndarray) -> np.ndarray:
        """f_j(t) of every eigenfunction of block m: shape (len(t), n), ∫|f_j|²ρ√g_tt dt = 1."""
        key = Fraction(m).limit_denominator(2)
        if key not in self.blocks:
            raise AxisymError(f"block m = {m} was not computed")
        F, _ = self._basis.values(key, self._basis.to_x(np.ravel(t)))
        return F @ self.blocks[key][1]

    def block_functions_many(self, ms: list[float], t: np.ndarray) -> list[np.ndarray]:
        """``block_functions`` of several blocks at the same t, their bases evaluated
        together in batches of bounded size."""
        return list(self.iter_block_functions(ms, t))

    def iter_block_functions(self, ms: list[float], t: np.ndarray) -> Iterator[np.ndarray]:
        """``block_functions_many`` one block at a time (a caller filling its own array
        then holds one copy of them, not two).

        Parameters
        ----------
        ms
            The blocks' azimuthal numbers (computed blocks).
        t
            Points of the chart's t.

        Yields
        ------
        numpy.ndarray
            f_j(t) of block m, shape (len(t), N), in the order of ``ms``.
        """
        keys = [Fraction(m).limit_denominator(2) for m in ms]
        missing = [k for k in keys if k not in self.blocks]
        if missing:
            raise AxisymError(f"block m = {missing[0]} was not computed")
        x = self._basis.to_x(np.ravel(t))
        size = max(1, _BATCH_ELEMENTS // (self._basis.size * max(len(x), 1)))
        for i in range(0, len(keys), size):
            chunk = keys[i:i + size]
            for key, (F, _) in zip(chunk, self._basis.values_many(chunk, x), strict=True):
                yield F @ self.blocks[key][1]

    def evaluate(self, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """ψ_n(t, φ) = f_n(t) e^{imφ}/√(2π) at the points, shape (npoints, k).

        Unit norm: ∫|ψ_n|² dA = 1, dA = ρ√g_tt dt dφ. The gauge is the frame e_1 ∥ ∂_t,
        e_2 ∥ ∂_φ (as in the grid method); for half-integer m, ψ is antiperiodic in φ, so φ
        is taken as the chart value (e.g. in [0, 2π)), not modulo 2π.
        """
        t, phi = np.broadcast_arrays(np.asarray(t, float), np.asarray(phi, float))
        t, phi = t.ravel(), phi.ravel()
        x = self._basis.to_x(t)
        out = np.empty((t.size, self.k), dtype=complex)
        for key, sel, F in self._block_values(x):
            f = F @ self.blocks[key][1][:, self.index[sel]]
            out[:, sel] = f * (np.exp(1j * float(key) * phi) / math.sqrt(2 * math.pi))[:, None]
        return out

    def evaluate_grid(self, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """ψ_n on the tensor grid t × φ: shape (len(t)·len(φ), k), rows in (t, φ) order.

        The same values as ``evaluate(T, P)`` on ``meshgrid(t, φ, indexing="ij")``, but the
        separation ψ = f(t) e^{imφ}/√(2π) is used: the basis is evaluated at the len(t)
        values of t only, not at every grid point.
        """
        t, phi = np.ravel(np.asarray(t, float)), np.ravel(np.asarray(phi, float))
        x = self._basis.to_x(t)
        f = np.empty((self.k, t.size))                                   # f_n(t)
        for key, sel, F in self._block_values(x):
            f[sel] = (F @ self.blocks[key][1][:, self.index[sel]]).T
        wave = np.exp(1j * np.multiply.outer(self.m, phi)) / math.sqrt(2 * math.pi)
        # one pass over the k·len(t)·len(φ) values, level-major (each ψ_n one contiguous
        # slab), returned as the transposed view: column n is ψ_n
        out = f[:, :, None] * wave[:, None, :]
        return out.reshape(self.k, t.size * phi.size).T

    def _block_values(self, x: np.ndarray) -> Iterator[tuple[Fraction, np.ndarray, np.ndarray]]:
        """(m, positions of the returned levels in block m, basis values at x) for every
        block with levels; the bases of several blocks are evaluated together, in batches of
        bounded size."""
        keys = sorted(set(Fraction(v).limit_denominator(2) for v in self.m))
        size = max(1, _BATCH_ELEMENTS // (self._basis.size * max(len(x), 1)))
        for i in range(0, len(keys), size):
            chunk = keys[i:i + size]
            for key, (F, _) in zip(chunk, self._basis.values_many(chunk, x), strict=True):
                yield key, np.flatnonzero(self.m == float(key)), F


def _solve_blocks(basis: PolynomialBasis | _FourierBasis, ms: list[Fraction],
                  shift: Callable[[Fraction], float]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Eigenvalues (ascending) and M-orthonormal coefficient vectors of the blocks ms, their
    bases evaluated in batches (at n = 48 the cost of a block's basis is mostly the
    recurrence's Python-level steps, which a batch shares)."""
    if not ms:
        return []
    size = max(1, _BATCH_ELEMENTS // (basis.size * max(basis.quadrature_nodes(m) for m in ms)))
    out = []
    for i in range(0, len(ms), size):
        chunk = ms[i:i + size]
        out += [_block_eigenpairs(K, V, M, shift(m))
                for m, (K, V, M) in zip(chunk, basis.matrices_many(chunk), strict=True)]
    return out


def _block_eigenpairs(K: np.ndarray, V: np.ndarray, M: np.ndarray, shift: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and M-orthonormal eigenvectors of (K + V) c = E M c.

    The pencil is solved inverted, M v = μ (A + σM) v with E = 1/μ − σ, after scaling the
    basis to unit diagonal of A + σM. A = K + V has eigenvalues up to ∼n⁴, so the direct
    eigh(A, M) has absolute errors ∼ε·n⁴ (4·10⁻¹² relative on the unit sphere at n = 48);
    the scaled A + σM is well conditioned (κ ≲ 10³ measured) and the low levels, the large μ, come
    out to a few ε relative at every n.
    """
    A = K + V + shift * M
    d = 1.0 / np.sqrt(np.diag(A))
    A *= np.multiply.outer(d, d)
    Ms = M * np.multiply.outer(d, d)
    mu, v = sla.eigh(Ms, A)
    mu, v = mu[::-1], v[:, ::-1]
    c = d[:, None] * v / np.sqrt(mu)     # vᵀAv = 1 → cᵀMc = 1
    return 1.0 / mu - shift, c


def _tail(c: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Norm of the coefficients ``rows`` of each column (default the last n/8, ≥ 2: the
    highest degrees of a one-element basis), relative to the column."""
    if rows is None:
        n = c.shape[0]
        rows = np.arange(n - max(2, n // 8), n)
    return np.linalg.norm(c[rows], axis=0) / np.linalg.norm(c, axis=0)


def axisym_spectrum(manifold: Surface, spin: str | float | Fraction, k: int, *,
                    hbar: float = 1.0, mass: float = 1.0, resolution: int | None = None,
                    spin_structure: str = "pp", m_max: float | None = None,
                    fields: Fields | Mapping | None = None, gauge: str = "north"
                    ) -> AxisymSpectrum:
    """The k lowest levels of Ĥ = (ħ²/2m) D*D (+ fields) on a surface of revolution (module
    doc).

    ``resolution`` is the number of basis functions per block (None: 48, doubled while the
    eigenvectors are not converged). ``m_max`` fixes the blocks to |m| ≤ m_max instead of the
    automatic, guaranteed range (for checks). ``spin_structure`` (torus-like surfaces,
    half-integer s): "pp" (default), "pa", "ap", "aa" — t-letter then φ-letter, 'a' =
    antiperiodic in the frame (e_t, e_φ); "aa" is the one induced from R³.

    ``fields`` (:class:`~curvedspin.quantum.fields.Fields`): a charge in a magnetic field
    invariant under the rotation (a uniform ``flux`` N or a ``field`` formula B(t)) adds
    (q/ħ)A_φ(t) to the azimuthal charge, sω_φ → sω_φ + (q/ħ)A_φ, and the potential, ξR and
    da Costa terms are added to the blocks (:mod:`.axisym_fields`). Haldane's sphere:
    ħ²[l(l + 1) − Q²]/(2mR²), Q = s + N/2 (s > 0 and N > 0 add), l = |Q|, |Q| + 1, …,
    (2l + 1)-fold, to rounding. ``gauge`` "north" (A_φ = 0 at the first end, default) or
    "south" (at the last): the same spectrum, m shifted by N. None or trivial fields run the
    field-free code unchanged (bit-identical results).
    """
    s = parse_spin(spin)
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise AxisymError(f"k must be a positive integer, got {k}")
    k = int(k)
    if not (np.isfinite(hbar) and np.isfinite(mass) and hbar > 0 and mass > 0):
        raise AxisymError("hbar and mass must be positive numbers")
    if resolution is not None and (isinstance(resolution, bool) or int(resolution) != resolution
                                   or not 2 <= resolution <= 4096):
        raise AxisymError(f"resolution must be an integer between 2 and 4096, got {resolution}")
    if isinstance(spin_structure, str):
        spin_structure = spin_structure.strip().lower()
    profile = _Profile(manifold)
    _check_spin_structure(profile, s, spin_structure)
    fields = None if fields is None else make_fields(fields)
    coupling = make_coupling(profile, s, fields, gauge=gauge, hbar=hbar, mass=mass)
    info = {"fields": (fields or Fields()).to_dict(), "gauge": gauge}
    if coupling is not None:
        info.update(coupling.info)
        info["pole_charges"] = [str(c) for c in coupling.pole_charges]
    n = DEFAULT_RESOLUTION if resolution is None else int(resolution)
    with one_blas_thread():
        while True:
            result = _solve(profile, s, k, n, spin_structure, m_max, hbar, mass, coupling)
            if resolution is not None or result.tail <= TAIL_TOLERANCE or n >= MAX_RESOLUTION:
                result.info = info
                if coupling is not None and coupling.fields.magnetic:
                    # t ↦ (q/ħ)A_φ(t) of the gauge used, for states built elsewhere (packets)
                    result.charge_potential = coupling.charge_potential
                return result
            n = min(2 * n, MAX_RESOLUTION)


def _solve(profile: _Profile, s: Fraction, k: int, n: int, spin_structure: str,
           m_max: float | None, hbar: float, mass: float,
           field_coupling: FieldCoupling | None = None) -> AxisymSpectrum:
    coupling = _Coupling(profile, s) if field_coupling is None else field_coupling
    basis = _make_basis(profile, s, spin_structure, n, coupling)
    offset = _m_offset(profile, s, spin_structure)
    blocks: dict[Fraction, tuple[np.ndarray, np.ndarray]] = {}
    # a lower bound of the scalar term W (0 without one): block m's levels are ≥ B(m) + w_low
    # (B the joint minimum of (m − σ)²/ρ² + W − w_low), so the pencils are shifted by −w_low
    # more to stay positive definite
    w_low = coupling.w_low

    def shift(m: Fraction) -> float:
        if field_coupling is None:
            return profile.sigma0 + _lower_bound(profile, coupling, m)
        return profile.sigma0 + _lower_bound(profile, coupling, m) - w_low

    def kth() -> float:
        vals = np.concatenate([w for w, _ in blocks.values()]) if blocks else np.empty(0)
        return float(np.partition(vals, k - 1)[k - 1]) if len(vals) >= k else math.inf

    def add(ms: list[Fraction]) -> None:
        blocks.update(zip(ms, _solve_blocks(basis, ms, shift), strict=True))

    if m_max is not None:
        add(_lattice(offset, float(m_max)))
        if sum(len(w) for w, _ in blocks.values()) < k:
            raise AxisymError(f"|m| ≤ {m_max} gives fewer than k = {k} levels")
    else:
        # the core |m| ≤ max|σ| + 1 (σ = sω_φ + qA_φ/ħ), beyond which B(m) grows
        # monotonically outward
        edge = coupling.sigma_max
        add(_lattice(offset, edge + 1))
        open_side = {1: True, -1: True}
        while open_side[1] or open_side[-1]:
            if len(blocks) > _MAX_BLOCKS:
                raise AxisymError("too many azimuthal blocks: k is too large")
            # one step outward on both open sides, both tested against the current E_k:
            # it only falls as blocks are added, so this may solve a block more than testing
            # them one after the other would, never one fewer
            bound, step = kth(), []
            for side, m in ((1, max(blocks) + 1), (-1, min(blocks) - 1)):
                if not open_side[side]:
                    continue
                low = _BOUND_SAFETY * _lower_bound(profile, coupling, m) + w_low
                if abs(float(m)) > edge and low > bound:
                    open_side[side] = False
                else:
                    step.append(m)
            add(step)
    keys = sorted(blocks)
    allw = np.concatenate([blocks[m][0] for m in keys])
    allm = np.concatenate([np.full(len(blocks[m][0]), float(m)) for m in keys])
    alli = np.concatenate([np.arange(len(blocks[m][0])) for m in keys])
    order = np.argsort(allw, kind="stable")[:k]
    scale = hbar**2 / (2 * mass)
    rows = basis.tail_rows()
    tails = [float(np.max(_tail(blocks[m][1][:, alli[order][allm[order] == float(m)]], rows)))
             for m in keys if np.any(allm[order] == float(m))]
    scaled = {m: (scale * w, c) for m, (w, c) in blocks.items()}
    return AxisymSpectrum(
        eigenvalues=scale * allw[order], m=allm[order], index=alli[order], blocks=scaled,
        resolution=n, spin=s, spin_structure=spin_structure, hbar=hbar, mass=mass,
        tail=max(tails), m_max=float(max(abs(min(keys)), abs(max(keys)))), _basis=basis,
    )

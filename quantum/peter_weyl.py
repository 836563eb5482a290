"""Exact spin-j spectra on S³ and the Berger spheres: the Peter–Weyl blocks of SU(2).

S³ = SU(2) as unit quaternions q, with the left-invariant fields X_a(q) = q x_a,
(x_1, x_2, x_3) = (i, j, k), so [X_a, X_b] = 2ε_abc X_c. The Berger sphere of radius R and
squashing ε has the orthonormal frame E_a = c_a X_a, c = (1/R, 1/R, 1/(εR)), i.e. the metric
g = R²(σ₁² + σ₂² + ε²σ₃²) (ε = 1: the round sphere of radius R; the Hopf fibres along X_3).

Conventions (as on surfaces, docs "Physics"): the connection coefficients of the frame are
Γ_abc = g(∇_{E_a}E_b, E_c) (Koszul: Γ_abc = ½(C_abc − C_bca + C_cab), C_abc = g([E_a, E_b],
E_c) = 2ε_abc c_a c_b / c_c, constants), and a spin-j field ψ (values in C^{2j+1},
components in the frame) has

    D_a ψ = E_a ψ − (i/2) Γ_abc Σ^bc ψ,   Σ^bc = ε_bcd J_d (the spin-j generators):

the spin-j representation of the frame's Levi-Civita connection matrix (derived: the
connection acts on frame components as (Ω_a)_pq = Γ_aqp = Σ_k θ_k (L_k)_pq with the real
generators (L_k)_pq = −ε_kpq, θ_k = ½ε_kbc Γ_abc, and the representation takes L_k to
−iJ_k; for j = 1 in the Cartesian basis, J_k = iL_k, it is the vector's own connection).
With dθ^a = −ω^a_b∧θ^b the paper's γ_abc = ω_bc(E_a) = −Γ_abc, so D_a = E_a +
(i/2)γ_abc Σ^bc, and the paper's Ŝ^bc (bracket (13) with its ½) is Σ^bc/2. On a product
with a surface the J_3 = m component has D = d + imω there, i.e. surface spin weight s = −m
(the set of weights −j … j is symmetric, so the spectra agree). Getting the sign of Γ wrong
gives plausible levels (round S³, j = ½: 0.75, 2.75, … instead of 0.75, 4.75, …): the tests
check the exact spectrum and the Lichnerowicz identity. The group is unimodular
(Σ_a ∇_{E_a}E_a = 0), so ∇*∇ = −Σ_a D_a D_a.

Peter–Weyl: the matrix coefficients ⟨u, ρ_a(q) v⟩ of the spin-a representation span the
functions on SU(2); X_a acts on v as −2iJ_a^{(a)} and not on u. So on C^{2a+1} ⊗ C^{2j+1}
every D_a is a finite matrix, ∇*∇ restricted to the block of spin a is Hermitian of size
(2a+1)(2j+1), and each of its eigenvalues is (2a+1)-fold (the u's). An exact spectral
method, as the azimuthal blocks are on surfaces of revolution.

Exact references (ħ = m = 1: energies are half the eigenvalues of ∇*∇), tested:
round S³: [2a(a+1) + 2b(b+1) − j(j+1)]/R², b ∈ a ⊗ j, multiplicity (2a+1)(2b+1)
(:func:`s3_levels`); Berger, j = 0: [4a(a+1) + 4(ε⁻² − 1)m²]/R² (:func:`berger_scalar_levels`);
any ε, j = ½: the Lichnerowicz identity 𝒟² = ∇*∇ + scal/4, scal = (8 − 2ε²)/R².
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError

from .spin import parse_spin, so3_generators, spin_matrices

__all__ = ["frame_scales", "connection_coefficients", "covariant_derivatives",
           "block_laplacian", "dirac_block", "scalar_curvature", "PeterWeylSpectrum",
           "peter_weyl_spectrum", "peter_weyl_eigenfunctions", "coherent_column", "s3_levels",
           "berger_scalar_levels"]

_EPS3 = np.zeros((3, 3, 3))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS3[_a, _b, _c], _EPS3[_b, _a, _c] = 1.0, -1.0


def frame_scales(radius: float = 1.0, eps: float = 1.0) -> np.ndarray:
    """c with E_a = c_a X_a: (1/R, 1/R, 1/(εR)); refuses R, ε that are not positive."""
    for name, value in (("radius", radius), ("eps", eps)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive number, got {value}")
    return np.array([1.0, 1.0, 1.0 / eps]) / radius


def connection_coefficients(c: np.ndarray) -> np.ndarray:
    """Γ_abc = g(∇_{E_a}E_b, E_c) of the frame E_a = c_a X_a (constants, Koszul)."""
    c = np.asarray(c, float)
    C = _structure_constants(c)
    return 0.5 * (C - np.einsum("bca->abc", C) + np.einsum("cab->abc", C))


def _structure_constants(c: np.ndarray) -> np.ndarray:
    """C_abc = g([E_a, E_b], E_c) = 2ε_abc c_a c_b / c_c ([X_a, X_b] = 2ε_abc X_c)."""
    c = np.asarray(c, float)
    return 2 * _EPS3 * c[:, None, None] * c[None, :, None] / c[None, None, :]


def scalar_curvature(c: np.ndarray) -> float:
    """The scalar curvature of the frame's metric from its Γ (constant on the group):
    R_abcd from Γ and C, contracted; (8 − 2ε²)/R² for the Berger sphere."""
    G = connection_coefficients(c)
    C = _structure_constants(c)
    # R(E_a, E_b)E_c = ∇_a∇_b E_c − ∇_b∇_a E_c − ∇_[a,b] E_c, with ∇_a E_b = Γ_abd E_d
    # and constant Γ: component along E_d
    R = (np.einsum("bce,aed->abcd", G, G) - np.einsum("ace,bed->abcd", G, G)
         - np.einsum("abe,ecd->abcd", C, G))
    # Ric_bc = Σ_a g(R(E_a, E_b)E_c, E_a) (sectional curvatures g(R(X, Y)Y, X) > 0 on the
    # round sphere), scal = Σ_b Ric_bb
    return float(np.einsum("abba->", R))


def _dims(a: Fraction, j: Fraction) -> tuple[int, int]:
    return int(2 * a) + 1, int(2 * j) + 1


def covariant_derivatives(a: Fraction | float | str, j: Fraction | float | str,
                          c: np.ndarray) -> np.ndarray:
    """D_a (a = 1, 2, 3) on the Peter–Weyl block of spin ``a``: (3, n, n) with
    n = (2a+1)(2j+1), the left factor the block's C^{2a+1}, the right one the fibre."""
    a, j = parse_spin(a), parse_spin(j)
    if a < 0 or j < 0:
        raise InputError(f"the spins of a block must be ≥ 0, got a = {a}, j = {j}")
    da, dj = _dims(a, j)
    Ja = spin_matrices(a)
    sigma = so3_generators(j)                       # Σ^bc = ε_bcd J_d
    G = connection_coefficients(c)
    out = np.empty((3, da * dj, da * dj), dtype=complex)
    for k in range(3):
        fibre = -0.5j * np.einsum("bc,bcpq->pq", G[k], sigma)
        out[k] = c[k] * np.kron(-2j * Ja[k], np.eye(dj)) + np.kron(np.eye(da), fibre)
    return out


def block_laplacian(a: Fraction | float | str, j: Fraction | float | str,
                    c: np.ndarray) -> np.ndarray:
    """∇*∇ = −Σ_a D_a D_a on the block of spin ``a`` (Hermitian, positive semi-definite)."""
    D = covariant_derivatives(a, j, c)
    L = -sum(d @ d for d in D)          # (BLAS: einsum's loop took 0.2 s per block at j = 8)
    return 0.5 * (L + L.conj().T)


def dirac_block(a: Fraction | float | str, c: np.ndarray) -> np.ndarray:
    """The Dirac operator 𝒟 = i Σ_a γ^a D_a (γ^a = σ_a on the spin-½ fibre) on the block of
    spin ``a``: Hermitian, with 𝒟² = ∇*∇ + scal/4 (Lichnerowicz) for the right connection."""
    a = parse_spin(a)
    D = covariant_derivatives(a, Fraction(1, 2), c)
    da = int(2 * a) + 1
    pauli = [2 * m for m in spin_matrices(Fraction(1, 2))]
    return 1j * sum(np.kron(np.eye(da), pauli[k]) @ D[k] for k in range(3))


@dataclass
class PeterWeylSpectrum:
    """The lowest levels of a spin-j particle on a Berger sphere (ε = 1: round S³).

    ``energies`` (with multiplicity, ascending) are ħ²/2m times the eigenvalues of ∇*∇;
    ``block_spins`` the Peter–Weyl spin a of each; ``blocks`` the spins solved;
    ``copies`` the index u of each level's left factor and ``coefficients`` its block
    eigenvector c (length (2a+1)(2j+1), unit norm): the eigenfunction is
    ψ_σ(q) = √((2a+1)/Vol) Σ_v D^a(q)_{uv} c_{vσ} in the left-invariant frame
    (:func:`peter_weyl_eigenfunctions`).
    """

    j: Fraction
    radius: float
    eps: float
    energies: np.ndarray
    block_spins: np.ndarray
    blocks: list[Fraction] = field(default_factory=list)
    copies: np.ndarray | None = None
    coefficients: list[np.ndarray] = field(default_factory=list)

    def multiplets(self, rtol: float = 1e-9) -> list[tuple[float, int]]:
        """(energy, multiplicity) of the distinct levels, the top one possibly cut."""
        out: list[tuple[float, int]] = []
        for E in self.energies:
            if out and abs(E - out[-1][0]) <= rtol * max(abs(E), 1.0):
                out[-1] = (out[-1][0], out[-1][1] + 1)
            else:
                out.append((float(E), 1))
        return out


def peter_weyl_spectrum(j: Fraction | float | str, k: int, *, radius: float = 1.0,
                        eps: float = 1.0, hbar: float = 1.0,
                        mass: float = 1.0) -> PeterWeylSpectrum:
    """The k lowest levels (with multiplicity) of Ĥ = (ħ²/2m)∇*∇ for spin j on the Berger
    sphere (radius R, squashing ε), exact to rounding: blocks a = 0, ½, 1, … are solved
    until a lower bound on every further block exceeds the k-th level found.

    The bound: D = E + A with E the block's left-invariant part and A the fibre's constant
    connection, so ‖Dψ‖ ≥ (√μ_a − ‖A‖)‖ψ‖, μ_a = min_m 4[a(a+1) − m² + m²/ε²]/R² the
    scalar block's lowest eigenvalue (increasing in a) and ‖A‖² ≤ Σ_a ‖A_a‖².
    """
    j = parse_spin(j)
    if j < 0:
        raise InputError(f"the spin j must be ≥ 0, got {j}")
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise InputError(f"k must be a positive integer, got {k}")
    if not (hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive")
    c = frame_scales(radius, eps)
    dj = int(2 * j) + 1
    sigma = so3_generators(j)
    G = connection_coefficients(c)
    a_norm = math.sqrt(sum(np.linalg.norm(-0.5j * np.einsum("bc,bcpq->pq", G[q], sigma),
                                          2) ** 2 for q in range(3)))
    scale = hbar**2 / (2 * mass)
    values: list[np.ndarray] = []
    spins: list[np.ndarray] = []
    copies: list[np.ndarray] = []
    vectors: list[np.ndarray] = []
    blocks: list[Fraction] = []
    a = Fraction(0)
    while True:
        m = float(a) - np.arange(int(2 * a) + 1)
        mu = float(np.min(4 * (float(a) * (float(a) + 1) - m**2 + m**2 / eps**2))) / radius**2
        if len(blocks) and sum(len(v) for v in values) >= k:
            kth = np.sort(np.concatenate(values))[k - 1]
            bound = max(math.sqrt(max(mu, 0.0)) - a_norm, 0.0) ** 2 * scale
            if bound > kth * (1 + 1e-12):
                break
        w, V = np.linalg.eigh(block_laplacian(a, j, c))
        w = w * scale
        mult = int(2 * a) + 1
        values.append(np.repeat(w, mult))
        spins.append(np.full(len(w) * mult, float(a)))
        copies.append(np.tile(np.arange(mult), len(w)))
        vectors.extend(V[:, i] for i in range(len(w)) for _ in range(mult))
        blocks.append(a)
        a += Fraction(1, 2)
        if len(blocks) > 4 * k + 8 * dj:        # the bound always stops it long before
            raise InputError("the Peter–Weyl blocks did not bound the spectrum (a bug)")
    E = np.concatenate(values)
    order = np.argsort(E, kind="stable")[:k]
    return PeterWeylSpectrum(j=j, radius=float(radius), eps=float(eps), energies=E[order],
                             block_spins=np.concatenate(spins)[order], blocks=blocks,
                             copies=np.concatenate(copies)[order],
                             coefficients=[vectors[i] for i in order])


def peter_weyl_eigenfunctions(spectrum: PeterWeylSpectrum, q: np.ndarray) -> np.ndarray:
    """The eigenfunctions of a :class:`PeterWeylSpectrum` at the unit quaternions ``q``
    (P, 4) of S³ = SU(2): (P·(2j+1), k), node-major, components in the left-invariant frame
    E_a (basis |j, m⟩, m = j … −j), L²-normalised on the Berger sphere of the spectrum
    (∫|ψ|² dV = 1, Vol = 2π²R³ε; Schur orthogonality ∫|D^a_uv|² = Vol/(2a+1))."""
    from .spin import su2_representation

    q = np.asarray(q, dtype=float)
    dj = int(2 * spectrum.j) + 1
    vol = 2 * math.pi**2 * spectrum.radius**3 * spectrum.eps
    out = np.empty((len(q) * dj, len(spectrum.energies)), dtype=complex)
    cache: dict[float, np.ndarray] = {}
    for n, (a, u, c) in enumerate(zip(spectrum.block_spins, spectrum.copies,
                                      spectrum.coefficients, strict=True)):
        if a not in cache:
            cache[a] = su2_representation(Fraction(a).limit_denominator(2), q)
        da = int(round(2 * a)) + 1
        rows = cache[a][:, u, :]                                   # (P, 2a+1)
        psi = rows @ c.reshape(da, dj) * math.sqrt(da / vol)       # (P, 2j+1)
        out[:, n] = psi.reshape(-1)
    return out


def coherent_column(j: Fraction, q: np.ndarray) -> np.ndarray:
    """D^j(q)|j, j⟩ (…, 2j+1), closed form: component m = √C(2j, j−m) u^{j+m} v^{j−m},
    (u, v) = (w − iz, y − ix) = U|↑⟩ (:func:`~.spin.su2_representation`'s column to 1e-14
    without its eigen-decomposition per point: ~100× faster)."""
    from scipy.special import comb

    w, x, y, z = np.moveaxis(np.asarray(q, float), -1, 0)
    u, v, n = (w - 1j * z)[..., None], (y - 1j * x)[..., None], np.arange(int(2 * j) + 1)
    return np.sqrt(comb(int(2 * j), n)) * u ** (int(2 * j) - n) * v**n


def s3_levels(j: Fraction | float | str, k: int, radius: float = 1.0) -> np.ndarray:
    """The k lowest eigenvalues of ∇*∇ (with multiplicity) for spin j on the round S³ of
    radius R: [2a(a+1) + 2b(b+1) − j(j+1)]/R² over a, b ∈ {0, ½, 1, …}, |a − b| ≤ j ≤ a + b,
    a + b − j an integer, each (2a+1)(2b+1)-fold."""
    j = parse_spin(j)
    vals: list[float] = []
    top = int(2 * (math.isqrt(k) + float(j) + 2))    # a, b up to top/2 cover the lowest k
    for ta in range(top + 1):
        for tb in range(top + 1):
            A, B = Fraction(ta, 2), Fraction(tb, 2)
            if abs(A - B) <= j <= A + B and (A + B - j).denominator == 1:
                lam = float(2 * A * (A + 1) + 2 * B * (B + 1) - j * (j + 1)) / radius**2
                vals += [lam] * ((ta + 1) * (tb + 1))
    vals.sort()
    if len(vals) < k:      # pragma: no cover - the range above is ample
        raise InputError("s3_levels: enlarge the range")
    return np.array(vals[:k])


def berger_scalar_levels(k: int, radius: float = 1.0, eps: float = 1.0) -> np.ndarray:
    """The k lowest eigenvalues of the scalar Laplacian on the Berger sphere:
    [4a(a+1) + 4(ε⁻² − 1)m²]/R², m = −a … a, each (2a+1)-fold per m."""
    vals: list[float] = []
    ta = 0
    while True:
        a = ta / 2
        m = a - np.arange(ta + 1)
        lam = (4 * a * (a + 1) + 4 * (eps**-2 - 1) * m**2) / radius**2
        vals += list(np.repeat(lam, ta + 1))
        low = 4 * (a * (a + 1) - a**2 * max(0.0, 1 - eps**-2)) / radius**2
        if len(vals) >= k and low > sorted(vals)[k - 1] and ta > 2:
            break
        ta += 1
    return np.sort(vals)[:k]

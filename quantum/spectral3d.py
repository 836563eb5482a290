"""Exact eigenfunctions of the 3D spectral method, sampled on a grid of cell centres.

Every one is a matrix element of an SU(2) representation, evaluated by
:func:`curvedspin.quantum.spin.su2_representation`:

* S³ and Berger spheres — Peter–Weyl, ψ_σ(q) = √((2a+1)/Vol) Σ_v D^a(q)_{uv} c_{vσ}
  (:func:`~curvedspin.quantum.peter_weyl.peter_weyl_eigenfunctions`) on the left-invariant
  Berger metric, carried to the Hopf chart's (right-invariant) one by the isometry
  q = r p̄ r̄ and rotated into the chart frame
  (:func:`curvedspin.quantum.packets3d.peter_weyl_on_grid`): components in the same frame
  as the grid method's, and eigenvectors of the grid's H to O(h²). (Evaluating at the Hopf
  point p itself, as a first version did, gives the right levels only on the round S³ and
  with the frame's handedness reversed.)
* S² × S¹ — the component of weight J₃ = m (basis index j − m) in the chart frame
  (e_θ, e_φ, e_z) is a surface field of spin weight s = −m, and
  ψ = e^{iμφ} d^l_{μ,m}(θ) e^{ik z} (μ ∈ m + ℤ, |μ| ≤ l, l − |m| ∈ ℕ) solves
  −(1/sinθ)∂_θ sinθ ∂_θ f + (μ − m cosθ)²/sin²θ f = (l(l+1) − m²) f — the Wigner equation for
  d^l_{μ,m}(θ) = ⟨l μ|e^{−iθJ_y}|l m⟩; k = 2π(n + δ)/L.
* T³ — plane waves e^{ik·x} in each component.

Levels are ∇*∇ eigenvalues (times ħ²/2m by the caller); vectors are normalised so that
Σ mass·|ψ|² ≈ 1 on the sample grid (quadrature accuracy).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .spin import parse_spin, quaternion_from_rotvec, su2_representation

__all__ = ["SAMPLE_SHAPE", "spectral_eigenpairs"]

SAMPLE_SHAPE = {"s3": (12, 48, 48), "berger": (12, 48, 48), "s2xs1": (24, 48, 32),
                "t3": (24, 24, 24)}


def _centres(domain: list[tuple[float, float]], shape: tuple[int, ...]
             ) -> tuple[list[np.ndarray], float]:
    axes = [lo + (np.arange(n) + 0.5) * (hi - lo) / n
            for (lo, hi), n in zip(domain, shape, strict=True)]
    cell = float(np.prod([(hi - lo) / n for (lo, hi), n in zip(domain, shape, strict=True)]))
    return [g.ravel() for g in np.meshgrid(*axes, indexing="ij")], cell


def spectral_eigenpairs(space: str, values: dict, j: Fraction, k: int,
                        spin_structure: str | None, *, lazy: bool = False):
    """(levels (k,), vectors (P·(2j+1), k), coordinates (P, 3), masses (P,)) of the exact
    spectrum of ``space``, sampled on :data:`SAMPLE_SHAPE` cell centres. With ``lazy``,
    ``vectors`` is a function that computes them (sampling is the slow part)."""
    j = parse_spin(j)
    if space in ("s3", "berger"):
        out = _peter_weyl(values, j, k)
    elif space == "s2xs1":
        out = _s2xs1(values, j, k, spin_structure or "pp")
    else:
        out = _t3(values, j, k, spin_structure or "ppp")
    return out if lazy else (out[0], out[1](), *out[2:])


def _peter_weyl(values: dict, j: Fraction, k: int):
    from .peter_weyl import peter_weyl_spectrum

    R = float(values["radius"])
    eps = float(values.get("eps", 1.0))
    spec = peter_weyl_spectrum(j, k, radius=R, eps=eps, hbar=1.0, mass=0.5)
    (eta, x1, x2), cell = _centres([(0, math.pi / 2), (0, 2 * math.pi), (0, 2 * math.pi)],
                                   SAMPLE_SHAPE["s3"])
    q = np.stack([np.cos(eta) * np.cos(x1), np.cos(eta) * np.sin(x1),
                  np.sin(eta) * np.cos(x2), np.sin(eta) * np.sin(x2)], -1)
    mass = R**3 * eps * np.sin(eta) * np.cos(eta) * cell
    del q

    def vectors() -> np.ndarray:
        from .discretisations.grid3d import chart_axes
        from .discretisations.grid3d_bloch import grid3d_bundle
        from .packets3d import peter_weyl_on_grid
        from .space_cache import cached_space as _space

        space = "s3" if eps == 1.0 and "eps" not in values else "berger"
        items = tuple(sorted(values.items()))
        manifold = _space(space, items)
        bundle = grid3d_bundle(manifold, chart_axes(manifold, SAMPLE_SHAPE["s3"]))
        return peter_weyl_on_grid(spec, bundle, manifold)

    return spec.energies, vectors, np.stack([eta, x1, x2], -1), mass


def _shift(letter: str, j: Fraction) -> float:
    return 0.5 if letter == "a" and j.denominator == 2 else 0.0


def _s2xs1(values: dict, j: Fraction, k: int, spin_structure: str):
    R, L = float(values["radius"]), float(values["length"])
    dz = _shift(spin_structure[1], j)
    jf = float(j)
    l_top = int(math.isqrt(k)) + int(jf) + 2
    n_top = 2
    while True:      # widen until no state left out can lie below the k-th kept
        states = []
        for m in np.arange(jf, -jf - 1, -1):
            for l in np.arange(abs(m), l_top + 1):
                for mu in np.arange(-l, l + 1):
                    for n in range(-n_top, n_top + 1):
                        kz = 2 * math.pi * (n + dz) / L
                        states.append(((l * (l + 1) - m * m) / R**2 + kz**2, m, l, mu, kz))
        states.sort(key=lambda s: s[0])
        left_out = min(((l_top + 1) * (l_top + 2) - jf * jf) / R**2,
                       (2 * math.pi * (n_top + 1 - dz) / L) ** 2)
        if len(states) >= k and states[k - 1][0] <= left_out:
            break
        l_top, n_top = l_top + 2, 2 * n_top
    states = states[:k]
    (th, ph, z), cell = _centres([(0, math.pi), (0, 2 * math.pi), (0, L)],
                                 SAMPLE_SHAPE["s2xs1"])
    dim = int(2 * j) + 1

    def vectors() -> np.ndarray:
        vec = np.zeros((len(th), dim, len(states)), dtype=complex)
        cache: dict[float, np.ndarray] = {}
        for c, (_, m, l, mu, kz) in enumerate(states):
            if l not in cache:
                rot = quaternion_from_rotvec(np.stack([0 * th, th, 0 * th], -1))  # e^{−iθJ_y}
                cache[l] = su2_representation(Fraction(l).limit_denominator(2), rot)
            d = cache[l][:, int(round(l - mu)), int(round(l - m))]
            norm = math.sqrt((2 * l + 1) / (4 * math.pi * R**2 * L))
            vec[:, int(round(jf - m)), c] = norm * d * np.exp(1j * (mu * ph + kz * z))
        return vec.reshape(-1, len(states))

    mass = R**2 * np.sin(th) * cell
    levels = np.array([s[0] for s in states])
    return levels, vectors, np.stack([th, ph, z], -1), mass


def _t3(values: dict, j: Fraction, k: int, spin_structure: str):
    lengths = [float(values[key]) for key in ("Lx", "Ly", "Lz")]
    shifts = [_shift(c, j) for c in spin_structure]
    dim = int(2 * j) + 1
    top = int(math.ceil(k ** (1 / 3))) + 1
    while True:      # widen until no state left out can lie below the k-th kept
        states = []
        for n in np.ndindex(2 * top + 1, 2 * top + 1, 2 * top + 1):
            kv = [2 * math.pi * (ni - top + sh) / Lz
                  for ni, sh, Lz in zip(n, shifts, lengths, strict=True)]
            for comp in range(dim):
                states.append((sum(x * x for x in kv), comp, kv))
        states.sort(key=lambda s: (s[0], s[1]))
        left_out = (2 * math.pi * (top + 0.5) / max(lengths)) ** 2
        if states[k - 1][0] <= left_out:
            break
        top *= 2
    states = states[:k]
    pts, cell = _centres([(0, Lz) for Lz in lengths], SAMPLE_SHAPE["t3"])
    X = np.stack(pts, -1)
    vol = float(np.prod(lengths))

    def vectors() -> np.ndarray:
        vec = np.zeros((len(X), dim, len(states)), dtype=complex)
        for c, (_, comp, kv) in enumerate(states):
            vec[:, comp, c] = np.exp(1j * (X @ np.array(kv))) / math.sqrt(vol)
        return vec.reshape(-1, len(states))

    return np.array([s[0] for s in states]), vectors, X, np.full(len(X), cell)

"""The exact propagator on a surface of revolution: the azimuthal-block eigenbasis of the
axisym method (:mod:`curvedspin.quantum.discretisations.axisym`), any time, near machine
precision. The bundle propagators (Crank–Nicolson, Chebyshev, Krylov) are in
:mod:`curvedspin.quantum.evolution`.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from curvedspin.classical.revolution import RevolutionProfile

__all__ = ["AxisymExact"]


class AxisymExact:
    """Exact propagation on a surface of revolution by its azimuthal-block eigenbasis.

    The initial state ψ(t, φ) (a callable on chart points, components in the coordinate frame
    e_1 ∥ ∂_t, e_2 ∥ ∂_φ) is sampled on an n_t × n_φ grid — Gauss–Legendre in t (uniform on a
    periodic t), uniform in φ — and projected: FFT-like sums in φ give g_m(t) for every
    computed block m (m ∈ s + ℤ on sphere-like surfaces), then a_mn = ∫ f̄_mn g_m ρ√g_tt dt
    with the block eigenfunctions f_mn of :func:`axisym_spectrum`. Evolution multiplies
    a_mn by e^{−iE_mn t/ħ}: exact to the accuracy of the block spectra (≲ 1e-13 relative on
    the catalogue surfaces), at any time. ``projection_loss`` = 1 − Σ|a|²/∫|ψ|² measures how
    much of ψ the blocks |m| ≤ m_max, n basis functions, do not capture.

    Surfaces with boundary (a profile whose ends are walls, :mod:`.discretisations.axisym_elements`:
    Dirichlet or Neumann, e.g. the capped cone) work alike: the block functions carry the wall
    conditions, and on a profile with breaks (spectral elements) the t samples are Gauss
    nodes on each element: n_t on each if given, else 2n_k + 2m_max + 64 on an element of
    n_k polynomials. ``manifold`` may be a Manifold or a numeric RevolutionProfile.

    ``spin_structure`` (torus-like surfaces, half-integer s) is passed to
    :func:`axisym_spectrum`. For half-integer m the block functions are antiperiodic in φ
    (and in t for an antiperiodic t-loop), so a state that is smooth on the surface has a
    sign jump at the chart's seam; the sample windows are therefore centred on
    ``phi_center`` (φ ∈ [φ_c − π, φ_c + π)) and ``t_center`` (periodic t only): put them at
    a localised packet's centre and its samples are continuous (the seam sits where the
    packet vanishes). The defaults φ_c = π, t_c = mid-domain reproduce the chart's own
    windows [0, 2π) and [t_0, t_1).

    ``fields`` and ``gauge`` are passed to :func:`axisym_spectrum` (a magnetic field,
    potential or ordering term): the state's components are then read in that gauge of A —
    unless ``packet_centre`` (a chart point) is given: the state is then a packet about it
    in the radial gauge of the charge's connection, carried to the blocks' gauge
    (:func:`~.packet_gauge.to_axisym_gauge`).

    ``prune`` > 0 drops the blocks (outside a contiguous m-range) whose weight is below it
    after projection; ``pruned_weight`` is what they carried (the state is not renormalised).

    :meth:`moments` gives ⟨x⟩ and the spread from the block amplitudes alone (the φ
    integrals done analytically), without the (n_t, n_φ) grid: the cheap path for long,
    finely sampled runs with many blocks.
    """

    name = "exact"

    def __init__(self, manifold, spin, state, *, m_max: float, hbar: float = 1.0,
                 mass: float = 1.0, resolution: int = 48, n_t: int | None = None,
                 n_phi: int | None = None, spin_structure: str = "pp",
                 phi_center: float = math.pi, t_center: float | None = None,
                 prune: float = 0.0, fields=None, gauge: str = "north",
                 packet_centre=None) -> None:
        from .discretisations.axisym import axisym_spectrum
        from .discretisations.axisym_basis import gauss_legendre

        self.manifold, self.hbar = manifold, float(hbar)
        self.pruned_weight = 0.0
        self.spectrum = spec = axisym_spectrum(manifold, spin, 1, hbar=hbar, mass=mass,
                                               resolution=resolution, m_max=m_max,
                                               spin_structure=spin_structure,
                                               fields=fields, gauge=gauge)
        self.ms = sorted(spec.blocks)
        (t0, t1), _ = manifold.domain
        n_t_given = bool(n_t)
        n_t = n_t or 2 * resolution + 2 * int(m_max) + 64
        n_phi = n_phi or 2 * (2 * int(m_max) + 32)
        if manifold.periodic[0]:
            L = t1 - t0
            tc = 0.5 * (t0 + t1) if t_center is None else float(t_center)
            self.t = tc - 0.5 * L + L * np.arange(n_t) / n_t
            wt = np.full(n_t, L / n_t)
        else:
            # n_t Gauss nodes on each spectral element (one without breaks): across a joint
            # where ρ'' jumps one Gauss rule would converge only algebraically
            breaks = spec.profile.breaks
            edges = np.array([t0, *breaks, t1])
            if not breaks:
                x, w = np.polynomial.legendre.leggauss(n_t)
                self.t, wt = t0 + 0.5 * (t1 - t0) * (x + 1), 0.5 * (t1 - t0) * w
            else:
                # by default as many nodes per element as its polynomials need (the basis
                # gives a short element fewer, .axisym_elements)
                sizes = ([n_t] * (len(edges) - 1) if n_t_given else
                         [2 * nk + 2 * int(m_max) + 64 for nk in spec._basis.n_k])
                ts, ws = [], []
                for lo, hi, nk in zip(edges[:-1], edges[1:], sizes, strict=True):
                    x, w = gauss_legendre(nk)
                    ts.append(lo + 0.5 * (hi - lo) * (x + 1))
                    ws.append(0.5 * (hi - lo) * w)
                self.t, wt = np.concatenate(ts), np.concatenate(ws)
        self.phi = float(phi_center) - math.pi + 2 * math.pi * np.arange(n_phi) / n_phi
        T, P = np.meshgrid(self.t, self.phi, indexing="ij")
        if isinstance(manifold, RevolutionProfile):
            vol = manifold.volume_element_at(self.t)
        else:
            vol = np.asarray(manifold.volume_element_at(self.t, np.zeros_like(self.t)), float)
        self._wt = wt * vol * np.ones_like(self.t)                  # ρ√g_tt dt weights
        self.weights = self._wt[:, None] * np.full((1, n_phi), 2 * math.pi / n_phi)
        self.xyz = manifold.embed(T, P)                                   # (n_t, n_phi, 3)
        self.offset = float(self.ms[0] - math.floor(self.ms[0]))
        psi0 = np.asarray(state(T, P), dtype=complex)
        if spec.charge_potential is not None and packet_centre is not None:
            psi0 = self._to_gauge(psi0, T, P, packet_centre, fields, hbar)
        self._phase = np.exp(-1j * np.outer(np.array([float(m) for m in self.ms]), self.phi))
        tw, sign = self._chart_t(self.t, spin_structure)
        # one (n_m, n_t, n) array, filled in place; self.F holds views of it (no second
        # copy by a stack: 335 MB at n = 217, 201 blocks and 960 samples)
        Fs = None
        for i, f in enumerate(spec.iter_block_functions([float(m) for m in self.ms], tw)):
            if Fs is None:
                Fs = np.empty((len(self.ms), *f.shape), dtype=f.dtype)
            np.multiply(sign[:, None], f, out=Fs[i])
        self.F = {m: Fs[i] for i, m in enumerate(self.ms)}
        self.E = {m: spec.blocks[m][0] for m in self.ms}
        self.a = self._project(psi0)
        total = float(np.sum(self.weights * np.abs(psi0) ** 2))
        self.projection_loss = 1.0 - self.norm(self.a) / total
        self._scale = 1.0 / math.sqrt(self.norm(self.a))
        self.a = {m: c * self._scale for m, c in self.a.items()}
        if prune > 0:
            # drop blocks that carry (almost) none of the state: their cost, not their weight
            keep = [m for m in self.ms if np.sum(np.abs(self.a[m]) ** 2) > prune]
            if len(keep) < len(self.ms):
                self.pruned_weight = 1.0 - self.norm({m: self.a[m] for m in keep})
                lo, hi = self.ms.index(keep[0]), self.ms.index(keep[-1])
                keep = self.ms[lo:hi + 1]        # contiguous: moments pairs m with m − 1
                self._phase = self._phase[lo:hi + 1]
                self.ms = keep
                Fs = Fs[lo:hi + 1]
                self.F = {m: self.F[m] for m in keep}
                self.E = {m: self.E[m] for m in keep}
                self.a = {m: self.a[m] for m in keep}
        self._Fs = Fs                                                   # (n_m, n_t, n)
        self._Es = np.stack([self.E[m] for m in self.ms])               # (n_m, n)
        self._As = np.stack([self.a[m] for m in self.ms])               # (n_m, n)
        self._profile = self._profile_of(manifold)

    def _to_gauge(self, psi0, T, P, centre, fields, hbar) -> np.ndarray:
        """A packet given in the radial gauge of the charge's connection, in the
        axisymmetric gauge of the blocks (:func:`~.packet_gauge.to_axisym_gauge`)."""
        from .fields import make_fields
        from .packet_gauge import charge_field, to_axisym_gauge
        from .packets import chart_centre, normal_coordinates

        xyz = np.asarray(self.xyz, float).reshape(-1, 3)
        b = charge_field(make_fields(fields), self.manifold,
                         np.stack([T.ravel(), P.ravel()], 1), xyz,
                         float(np.sum(self.weights)), hbar)
        c = chart_centre(self.manifold, centre)
        root = int(np.argmin(np.linalg.norm(xyz - c.xyz, axis=1)))
        return to_axisym_gauge(psi0, T, P, normal_coordinates(c, xyz), root,
                               self.spectrum.charge_potential, b)

    def _chart_t(self, t: np.ndarray, spin_structure: str) -> tuple[np.ndarray, np.ndarray]:
        """t wrapped into the chart's domain (periodic t), and the sign that continues a
        t-antiperiodic block function (half-integer s, structure "a?") across the wrap."""
        (t0, t1), _ = self.manifold.domain
        if not self.manifold.periodic[0]:
            return t, np.ones_like(t)
        L = t1 - t0
        wraps = np.floor((t - t0) / L)
        anti = self.offset_t_antiperiodic(spin_structure)
        sign = np.where(anti & (np.mod(wraps, 2) == 1), -1.0, 1.0)
        return t - wraps * L, sign

    def offset_t_antiperiodic(self, spin_structure: str) -> bool:
        """True when the block functions are antiperiodic round the t-loop."""
        half = Fraction(self.spectrum.spin).denominator == 2
        return bool(half and str(spin_structure).strip().lower()[:1] == "a")

    def _profile_of(self, manifold) -> tuple[np.ndarray, np.ndarray] | None:
        """(ρ(t), z(t)) on the t samples if the embedding is (ρ cosφ, ρ sinφ, z), else None
        (then :meth:`moments` falls back to the grid)."""
        X = self.xyz
        rho, z = np.hypot(X[:, 0, 0], X[:, 0, 1]), X[:, 0, 2]
        want = np.stack([rho[:, None] * np.cos(self.phi)[None, :],
                         rho[:, None] * np.sin(self.phi)[None, :],
                         np.broadcast_to(z[:, None], X.shape[:2])], axis=-1)
        scale = float(np.max(np.abs(X))) or 1.0
        if np.max(np.abs(want - X)) > 1e-10 * scale:
            return None
        return rho, z

    def _project(self, psi: np.ndarray) -> dict:
        n_phi = len(self.phi)
        g = (math.sqrt(2 * math.pi) / n_phi) * (psi @ self._phase.T)        # (n_t, n_m)
        wg = self._wt[:, None] * g
        # real block functions: two real products instead of a complex copy of each F
        return {m: (self.F[m].T @ wg[:, i].real + 1j * (self.F[m].T @ wg[:, i].imag))
                if np.isrealobj(self.F[m]) else self.F[m].conj().T @ wg[:, i]
                for i, m in enumerate(self.ms)}

    @staticmethod
    def norm(a: dict) -> float:
        return float(sum(np.sum(np.abs(c) ** 2) for c in a.values()))

    def coefficients(self, t: float) -> dict:
        """a_mn(t) = a_mn e^{−iE_mn t/ħ}."""
        return {m: c * np.exp(-1j * self.E[m] * t / self.hbar) for m, c in self.a.items()}

    def overlap(self, t: float) -> complex:
        """⟨ψ(0)|ψ(t)⟩."""
        at = self.coefficients(t)
        return complex(sum(np.vdot(self.a[m], at[m]) for m in self.ms))

    def energy(self) -> float:
        return float(sum(np.sum(self.E[m] * np.abs(c) ** 2) for m, c in self.a.items())
                     / self.norm(self.a))

    def _blocks_at(self, t: float) -> np.ndarray:
        """g_m(t_j) = Σ_n f_mn(t_j) a_mn(t): shape (n_t, n_m), columns in ``self.ms`` order."""
        at = (self._As * np.exp(-1j * self._Es * (t / self.hbar)))[:, :, None]
        if np.isrealobj(self._Fs):          # real block functions: two real batched products
            G = (self._Fs @ at.real)[..., 0] + 1j * (self._Fs @ at.imag)[..., 0]
        else:
            G = (self._Fs @ at)[..., 0]
        return G.T

    def evaluate(self, t: float) -> np.ndarray:
        """ψ(t) on the (t, φ) grid, shape (n_t, n_φ)."""
        return (self._blocks_at(t) @ self._phase.conj()) / math.sqrt(2 * math.pi)

    def centroid(self, psi: np.ndarray) -> np.ndarray:
        p = self.weights * np.abs(psi) ** 2
        return np.einsum("ab,abk->k", p, self.xyz) / np.sum(p)

    def moments(self, t: float) -> tuple[np.ndarray, float]:
        """(⟨x⟩ in R³, spread √⟨|x − ⟨x⟩|²⟩) at time t.

        With ψ = Σ_m g_m(t') e^{imφ}/√(2π) and x + iy = ρ e^{iφ}, the φ integrals are
        ∫|ψ|² dφ = Σ_m |g_m|² and ∫|ψ|² e^{iφ} dφ = Σ_m ḡ_m g_{m−1}: O(n_t n_m) work, exact
        (no φ grid). Falls back to the grid if the embedding is not of that form.
        """
        if self._profile is None:
            psi = self.evaluate(t)
            c = self.centroid(psi)
            p = self.weights * np.abs(psi) ** 2
            r2 = np.einsum("ab,abk->", p, (self.xyz - c) ** 2) / np.sum(p)
            return c, float(math.sqrt(max(r2, 0.0)))
        rho, z = self._profile
        G = self._blocks_at(t)
        dens = np.sum(np.abs(G) ** 2, axis=1)                            # ∫|ψ|² dφ per t
        w = self._wt
        norm = float(w @ dens)
        # consecutive blocks differ by 1 in m: pair column i with column i − 1
        cross = np.sum(np.conj(G[:, 1:]) * G[:, :-1], axis=1)
        xy = complex(w @ (rho * cross)) / norm
        c = np.array([xy.real, xy.imag, float(w @ (z * dens)) / norm])
        r2 = float(w @ ((rho**2 + z**2) * dens)) / norm - float(c @ c)
        return c, float(math.sqrt(max(r2, 0.0)))

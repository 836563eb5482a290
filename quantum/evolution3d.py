"""A spin-j Gaussian packet on a three-dimensional space, evolved by iħ∂_tψ = Ĥψ.

:func:`evolve_space_packet` launches the packet of :mod:`curvedspin.quantum.packets3d` and
records, at each sample time, its norm, energy ⟨H⟩, position centroid and spin ⟨Ŝ⟩ = ħ⟨J⟩:

* ``spectral`` (S³, Berger) — exact: the packet is projected onto the Peter–Weyl blocks
  a ≤ a_max (:class:`PeterWeylBasis`; each is Ĥ-invariant, so e^{−iEt/ħ} on its
  eigen-coefficients is exact), a_max the smallest capturing 1 − 1e-6 of the norm. Overlaps
  are integrals over the chart: Gauss–Legendre in cos 2η times the trapezoid rule in ξ1, ξ2
  (by FFT), with D^a(Φ(p)) = A D̃(p)† A†, D̃ = e^{−i(m+m')ξ1 − i(m−m')ξ2} d^a_{mm'}(2η) (the
  Hopf chart's Euler angles). The rule is exact for the kept functions' products
  (orthonormal to 1e-14, tested) and spectrally accurate for the packet (coefficients
  within 4e-10 of a 1.5× finer rule's, measured).
* ``grid`` — the finite-volume bundle (:func:`~.discretisations.grid3d_bloch.grid3d_bundle`)
  with ``bloch`` (exact in time where the grid is translation invariant along periodic
  axes — S³, Berger, S² × S¹, T³: Bloch blocks, each diagonalised once, memory ~ blocks ×
  (block size)²) or ``cn``, ``chebyshev``, ``krylov`` on the whole grid, whose sparse LU is
  costly in 3D: S³, resolution 8 (8 × 32 × 32), j = 1: 24,576 unknowns, 10 s; resolution 12:
  82,944, 83 s (2 vCPUs); ``bloch`` takes seconds.

Observables: norm; ⟨H⟩; the centroid in the embedding (R⁴ on S³/Berger, else the points of
:func:`~curvedspin.classical.spaces.space_points`, periodic coordinates by circular mean);
⟨Ŝ⟩ = ħ∫ψ†Jψ in the global Peter–Weyl frame F on S³/Berger (``spin_frame``
"right-invariant"), elsewhere in the chart frame, summed untransported (exact on T³).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError, MemoryLimitError

from . import packets3d as p3
from .packet_evolution import RecordedRun
from .packets3d import HOPF_SPACES, SpacePacket
from .spin import quaternion_from_rotvec, spin_matrices, su2_representation

__all__ = ["SpaceEvolutionResult", "evolve_space_packet", "PeterWeylBasis",
           "peter_weyl_packet", "SPACE_PROPAGATORS", "DEFAULT_RESOLUTION", "CAPTURE_TOL"]

SPACE_PROPAGATORS = ("auto", "bloch", "cn", "chebyshev", "krylov")
DEFAULT_RESOLUTION = 12
CAPTURE_TOL = 1e-6


@dataclass
class SpaceEvolutionResult(RecordedRun):
    """The recorded evolution of a packet on a 3D space: ``data`` the arrays (``t, norm,
    energy, centroid, spin_expectation`` per sample; ``at, wavevector, spin_direction, spin,
    dof``), ``info`` the method's (``spin_frame``; spectral: ``captured_norm, a_max,
    basis_size, quadrature``; grid: ``shape, reduced_axes``)."""

    space: str
    params: dict
    spin: Fraction
    method: str
    propagator: str
    resolution: int | None
    dof: int
    t_end: float
    samples: int
    dt: float | None
    data: dict
    info: dict = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The JSON summary of ``curvedspin evolve --space`` (its keys are a contract)."""
        d = self.data
        return {
            "surface": self.space, "space": self.space, "dimension": 3,
            "params": self.params, "spin": str(self.spin), **self._run_keys(),
            "final_centroid": [float(x) for x in d["centroid"][-1]],
            "initial_spin": [float(x) for x in d["spin_expectation"][0]],
            "final_spin": [float(x) for x in d["spin_expectation"][-1]],
            **self.info, "timings": {k: round(v, 6) for k, v in self.timings.items()},
        }


# ------------------------------------------------------------------- the spectral basis
class PeterWeylBasis:
    """The Peter–Weyl blocks a ≤ a_max of spin j on S³/Berger (radius R, squashing ε) with
    the quadrature of the chart that integrates their products exactly (module docstring).

    ``coords`` (P, 3) and ``weights`` (P,) are the quadrature points (η, ξ1, ξ2) and
    weights (Σ = 2π²R³ε); a state is a list of block coefficients b[a] (2a+1, (2a+1)(2j+1))
    (row u: the copy; column v·(2j+1) + σ), ψ_σ(p) = Σ √((2a+1)/Vol) b[a]_{u,vσ} D^a(Φ(p))_uv
    in the Peter–Weyl frame; ``energies[a]``, ``vectors[a]`` the block's eigenpairs of
    Ĥ = (ħ²/2m)∇*∇.
    """

    def __init__(self, radius: float, eps: float, j: Fraction, a_max: Fraction, n_x: int,
                 n_xi: int, *, hbar: float = 1.0, mass: float = 1.0) -> None:
        from .peter_weyl import block_laplacian, frame_scales

        self.radius, self.eps, self.j = float(radius), float(eps), Fraction(j)
        self.dj = int(2 * j) + 1
        self.spins = [Fraction(t, 2) for t in range(int(2 * a_max) + 1)]
        if n_x < 2 * a_max + 2 or n_xi < 4 * a_max + 4:
            raise InputError("the Peter–Weyl quadrature is too coarse for its blocks (a bug)")
        self.n_x, self.n_xi = int(n_x), int(n_xi)
        x, wx = np.polynomial.legendre.leggauss(self.n_x)
        eta = 0.5 * np.arccos(x)
        xi = 2 * np.pi * np.arange(self.n_xi) / self.n_xi
        grid = np.meshgrid(eta, xi, xi, indexing="ij")
        self.coords = np.stack([g.ravel() for g in grid], -1)
        self.volume = 2 * np.pi**2 * self.radius**3 * self.eps
        self._wx = wx * (2 * np.pi / self.n_xi) ** 2 * self.radius**3 * self.eps / 4
        self.weights = np.repeat(self._wx, self.n_xi**2)
        c = frame_scales(self.radius, self.eps)
        half = np.stack([np.cos(eta), 0 * eta, np.sin(eta), 0 * eta], -1)   # e^{jη}
        self._tables = []
        self.energies, self.vectors = [], []
        for a in self.spins:
            m = float(a) - np.arange(int(2 * a) + 1)
            k1 = np.rint(m[:, None] + m[None, :]).astype(int) % self.n_xi
            k2 = np.rint(m[:, None] - m[None, :]).astype(int) % self.n_xi
            W = su2_representation(a, quaternion_from_rotvec([0.0, math.pi / 2, 0.0]))
            A = su2_representation(a, p3._R_PHI) @ W
            d = np.real(su2_representation(a, half))                         # (n_x, m, m')
            self._tables.append((k1, k2, A, d, math.sqrt((2 * a + 1) / self.volume)))
            w, V = np.linalg.eigh(block_laplacian(a, self.j, c))
            self.energies.append(hbar**2 / (2 * mass) * w)
            self.vectors.append(V)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` blocks (a ≤ a_max − (len − n)/2)."""
        del self.spins[n:], self._tables[n:], self.energies[n:], self.vectors[n:]

    @property
    def size(self) -> int:
        """K: the number of eigenfunctions kept, Σ (2a+1)²(2j+1)."""
        return sum((int(2 * a) + 1) ** 2 for a in self.spins) * self.dj

    def analyse(self, f: np.ndarray) -> list[np.ndarray]:
        """Block coefficients of the field f (P, 2j+1) (Peter–Weyl frame components)."""
        F = np.fft.fft2(np.asarray(f).reshape(self.n_x, self.n_xi, self.n_xi, self.dj),
                        axes=(1, 2))
        out = []
        for k1, k2, A, d, norm in self._tables:
            Tt = np.einsum("i,imn,imns->mns", self._wx, d, F[:, k1, k2, :])   # ∫ D̃_mm' f
            G = np.einsum("um,nms,vn->uvs", A.conj(), Tt, A, optimize=True)   # ∫ conj(D∘Φ) f
            out.append(norm * G.reshape(len(A), -1))
        return out

    def synthesise(self, blocks: Sequence[np.ndarray]) -> np.ndarray:
        """The field (P, 2j+1) of block coefficients (the inverse of :meth:`analyse`)."""
        acc = np.zeros((self.n_x, self.n_xi, self.n_xi, self.dj), dtype=complex)
        for (k1, k2, A, d, norm), b in zip(self._tables, blocks, strict=True):
            S = norm * b.reshape(len(A), len(A), self.dj)
            K = np.einsum("un,uvs,vm->mns", A, S, A.conj(), optimize=True)
            acc[:, k1, k2, :] += d[..., None] * K[None]
        return (np.fft.ifft2(acc, axes=(1, 2)) * self.n_xi**2).reshape(-1, self.dj)


def peter_weyl_packet(packet: SpacePacket, *, tol: float = CAPTURE_TOL, hbar: float = 1.0,
                      mass: float = 1.0) -> tuple[PeterWeylBasis, list[np.ndarray], float]:
    """(basis, block coefficients, captured norm) of the packet on S³/Berger: the smallest
    a_max whose blocks hold ≥ 1 − ``tol`` of its norm; coefficients renormalised to 1.

    The packet is sampled on the basis' quadrature (its Fourier content reaches
    p = |k| + 6/w, where exp(−w²(p − |k|)²) < e^{−36}); the first guess of a_max is
    R·max(1, ε)(|k| + 4/w)/2 (|p| ≈ 2a/R), widened by half until the norm is captured.
    """
    from .memory import available_memory

    R, eps = packet.radius_eps
    scale = R * max(1.0, eps)
    reach = scale * (np.linalg.norm(packet.wavevector) + 6 / packet.width)
    a_try = Fraction(math.ceil(scale * (np.linalg.norm(packet.wavevector)
                                        + 4 / packet.width)) + 2, 2)
    for _ in range(4):
        n_xi = int(2 * math.ceil((max(4 * a_try + 4, 2 * a_try + reach + 8)) / 2))
        n_x = max(int(2 * a_try) + 2, math.ceil(reach) + 8)
        if 128 * packet.dim * n_x * n_xi**2 > available_memory() // 2:    # ~8 arrays
            raise MemoryLimitError(f"the packet is too narrow for the spectral basis ({n_x} x "
                                   f"{n_xi}² points): widen it, or use the grid method",
                                   params=("width",))
        basis = PeterWeylBasis(R, eps, packet.spin, a_try, n_x, n_xi, hbar=hbar, mass=mass)
        f, _ = p3.hopf_packet(packet, p3.peter_weyl_points(basis.coords))
        total = float(np.sum(basis.weights[:, None] * np.abs(f) ** 2))
        blocks = basis.analyse(f / math.sqrt(total))
        kept = np.cumsum([float(np.sum(np.abs(b) ** 2)) for b in blocks])
        enough = np.flatnonzero(kept >= 1 - tol)
        if len(enough):
            n = int(enough[0]) + 1
            basis.truncate(n)    # the same quadrature, exact for fewer blocks too
            captured = float(kept[n - 1])
            return basis, [b / math.sqrt(captured) for b in blocks[:n]], captured
        a_try = Fraction(math.ceil(3 * a_try), 2)
    raise InputError(f"the Peter–Weyl blocks up to a = {a_try} capture only {kept[-1]:.8f} "
                     "of the packet's norm: widen the packet", params=("width",))


def _run_spectral(p: SpacePacket, times: np.ndarray, hbar: float, mass: float,
                  progress, quiet: bool) -> dict:
    from curvedspin.progress import steps

    t0 = time.perf_counter()
    basis, blocks, captured = peter_weyl_packet(p, hbar=hbar, mass=mass)
    coef = [b @ V.conj() for b, V in zip(blocks, basis.vectors, strict=True)]
    J = np.stack(spin_matrices(p.spin))
    R, _ = p.radius_eps
    points = R * p3.hopf_quaternions(basis.coords)
    setup = time.perf_counter() - t0
    rec: dict[str, list] = {"norm": [], "energy": [], "centroid": [], "spin_expectation": []}
    t1 = time.perf_counter()
    with steps(len(times), progress, quiet=quiet, desc="Peter–Weyl") as bar:
        for t in times:
            now = [(c * np.exp(-1j * E * t / hbar)) @ V.T
                   for c, E, V in zip(coef, basis.energies, basis.vectors, strict=True)]
            norm = sum(float(np.sum(np.abs(c) ** 2)) for c in coef)
            rec["norm"].append(norm)
            rec["energy"].append(sum(float(np.sum(E * np.abs(c) ** 2)) for c, E in
                                     zip(coef, basis.energies, strict=True)) / norm)
            spin = sum(np.einsum("uvs,kst,uvt->k", b.reshape(len(b), len(b), -1).conj(), J,
                                 b.reshape(len(b), len(b), -1), optimize=True) for b in now)
            rec["spin_expectation"].append(hbar * np.real(spin) / norm)
            dens = basis.weights * np.sum(np.abs(basis.synthesise(now)) ** 2, axis=1)
            rec["centroid"].append(dens @ points / np.sum(dens))
            bar.update()
    info = {"spin_frame": "right-invariant", "captured_norm": captured, "basis_size": basis.size,
            "a_max": str(basis.spins[-1]), "quadrature": [basis.n_x, basis.n_xi, basis.n_xi]}
    return {"rec": rec, "dof": basis.size, "dt": None, "propagator": "eigenbasis",
            "resolution": None, "info": info,
            "timings": {"setup_s": setup, "evolve_s": time.perf_counter() - t1}}


def evolve_space_packet(space: str = "s3", params: Mapping | None = None, *,
                        spin: str | float | Fraction = 0, at: Sequence[float],
                        wavenumber: Sequence[float], spin_direction: Sequence[float] = (0, 0, 1),
                        width: float, t_end: float, samples: int = 101, method: str = "auto",
                        resolution: int | None = None, propagator: str = "auto",
                        dt: float | None = None, spin_structure: str | None = None,
                        hbar: float = 1.0, mass: float = 1.0, quiet: bool = True,
                        progress=None, fields=None) -> SpaceEvolutionResult:
    """Evolve the spin-coherent Gaussian packet of :func:`~.packets3d.space_packet`.

    Parameters
    ----------
    space, params
        A 3D catalogue space (``s3``, ``berger``, ``s2xs1``, ``t3``, ``conformal``,
        ``metric``) and its parameters.
    spin
        j ≥ 0 (integer or half-integer).
    at, wavenumber, spin_direction, width
        The centre u0 (chart coordinates), the wave vector k (3 components in the
        orthonormal chart frame at u0: the packet moves along it at ħk/m), the spin
        direction n̂ (same frame) and the width w.
    t_end, samples
        Observables at ``samples`` equal times from 0 to ``t_end``.
    method
        ``spectral`` (exact, S³ and Berger), ``grid``, or ``auto`` (spectral where it
        exists).
    resolution, propagator, dt, spin_structure
        grid only: cells across the first coordinate (default 12), ``auto`` (``bloch``
        where the grid is translation invariant, else ``cn``), ``bloch``, ``cn``,
        ``chebyshev`` or ``krylov``; the Crank–Nicolson step (default ⟨E⟩dt/ħ = 0.02);
        one letter p/a per periodic coordinate.
    hbar, mass, quiet, progress
        Units; progress reporting as :func:`~.packet_evolution.evolve_packet`.
    fields
        :class:`~curvedspin.quantum.fields.Fields` (or a mapping): a ``potential`` (grid
        only; it turns the Bloch reduction off) and ``xi`` ((ħ²/2m)ξR: a constant energy
        shift on the homogeneous spaces, node values otherwise), as
        :func:`~.solve3d.solve_space`; a magnetic field and da Costa are refused.

    Returns
    -------
    SpaceEvolutionResult
        The sampled observables (``data``), the method's details (``info``), timings.
    """
    from .evolution import check_times
    from .fields import make_fields
    from .fields3d import check_space_fields, node_terms, xi_shift
    from .solve3d import _check_spin_structure
    from .threads import one_blas_thread

    fields = make_fields(fields)
    check_space_fields(fields)

    if not (math.isfinite(hbar) and math.isfinite(mass) and hbar > 0 and mass > 0):
        raise InputError("hbar and mass must be positive numbers")
    times = check_times(t_end, dt, samples)
    if method not in ("auto", "spectral", "grid"):
        raise InputError(f"unknown method {method!r} for a 3D space (known: auto, spectral, "
                         "grid)", params=("method",))
    if propagator not in SPACE_PROPAGATORS:
        raise InputError(f"unknown propagator {propagator!r} for a 3D space (known: "
                         f"{', '.join(SPACE_PROPAGATORS)})", params=("propagator",))
    if method == "spectral" or (method == "auto" and space in HOPF_SPACES):
        if space not in HOPF_SPACES:
            raise InputError(f"no spectral basis for packets on {space!r} (there is one on "
                             f"{', '.join(HOPF_SPACES)}): use method grid", params=("method",))
        for name, value in (("resolution", resolution), ("dt", dt)):
            if value is not None:
                raise InputError(f"{name} does not apply to the spectral method",
                                 params=(name,))
        if propagator != "auto":
            raise InputError("the spectral method evolves exactly in its eigenbasis: the "
                             "propagator does not apply", params=("propagator",))
        if fields.potential is not None:
            raise InputError("the spectral basis takes no potential: use method grid",
                             params=("method", "potential"))
        method = "spectral"
    else:
        method = "grid"
        if resolution is not None and (isinstance(resolution, bool) or not isinstance(
                resolution, int | np.integer) or resolution < 3):
            raise InputError(f"resolution must be an integer ≥ 3, got {resolution}",
                             params=("resolution",))
    p = p3.space_packet(space, params, spin=spin, at=at, wavevector=wavenumber,
                     spin_direction=spin_direction, width=width)
    _check_spin_structure(space, p.params, spin_structure)
    t0 = time.perf_counter()
    scale = hbar**2 / (2 * mass)
    with one_blas_thread():     # many small dense problems: threaded BLAS is 15x slower
        if method == "spectral":
            out = _run_spectral(p, times, hbar, mass, progress, quiet)
            pts = np.asarray(p.at, float)[None, :] + np.array([[0.0] * 3, [0.1, 0.2, 0.3],
                                                               [0.3, 0.1, 0.2]])
            shift = xi_shift(space, p.params, fields, pts, scale)
            out["rec"]["energy"] = [e + shift for e in out["rec"]["energy"]]
        else:
            from .evolution3d_grid import run_grid

            out = run_grid(p, times, resolution or DEFAULT_RESOLUTION, propagator, dt,
                            spin_structure, hbar, mass, progress, quiet,
                            node_terms(space, fields, scale))
    out["info"].update(fields.to_dict())
    out["timings"]["total_s"] = time.perf_counter() - t0
    data = {"t": times, **{k: np.array(v) for k, v in out["rec"].items()},
            "at": p.at, "wavevector": p.wavevector, "spin_direction": p.direction,
            "spin": float(p.spin), "dof": int(out["dof"])}
    if p.hopf:      # n̂ in the frame F of spin_expectation
        rot = p3.hopf_frame_rotation(p.manifold, p.at)[0]
        out["info"]["spin_direction_frame"] = [float(x) for x in rot.T @ p.direction]
    return SpaceEvolutionResult(space=space, params=p.params, spin=p.spin, method=method,
                                propagator=out["propagator"], resolution=out["resolution"],
                                dof=int(out["dof"]), t_end=float(t_end), samples=int(samples),
                                dt=out["dt"], data=data, info=out["info"],
                                timings=out["timings"])

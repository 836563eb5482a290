"""The grid path of :func:`~.evolution3d.evolve_space_packet`: the finite-volume bundle of a
3D space evolved by the Bloch blocks (exact in time where the grid is translation invariant)
or by Crank–Nicolson, Chebyshev or Krylov on the whole grid; a potential (or a varying ξR) at
the nodes, when given, turns the Bloch reduction off. Split from :mod:`.evolution3d` (one job
per module: its spectral path stays there).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError

from . import packets3d as p3
from .packets3d import SpacePacket
from .spin import spin_matrices

__all__ = ["run_grid"]

_BLOCH_MEMORY = 2 * 2**30          # bytes of Bloch eigenvectors refused above


class _Bloch:
    """Exact evolution on a grid that is translation invariant along the periodic axes
    ``reduced``: ψ(i) = Σ_κ φ_κ(i_rest) e^{iκ·i_red}/√N (κ = 2π(n + δ)/N, δ = ½ on an
    antiperiodic lift for half-integer j, as :class:`~.solve3d.BlochVectors`); each block's
    generalised eigenproblem L(κ)v = λMv is solved once (batched), blocks without weight
    (< 1e-30 of the norm) are skipped."""

    def __init__(self, manifold, axes, reduced: tuple[int, ...], j: Fraction,
                 psi0: np.ndarray, hbar: float, mass: float) -> None:
        from .discretisations.grid3d_bloch import bloch_operator

        op = bloch_operator(manifold, axes, reduced, j)
        self.hbar, self.dim, self.reduced = hbar, op.dim, reduced
        self.shape = tuple(ax.n for ax in axes)
        sizes = [self.shape[d] for d in reduced]
        self.delta = np.array([0.5 if axes[d].sign == -1 and j.denominator == 2 else 0.0
                               for d in reduced])
        phi = self._forward(psi0)                                  # (blocks, n_b)
        weight = np.real(np.sum(np.conj(phi) * op.mass * phi, axis=1))
        self.keep = np.flatnonzero(weight > 1e-30 * np.sum(weight))
        need = 32 * len(self.keep) * phi.shape[1] ** 2
        if need > _BLOCH_MEMORY:
            raise InputError(f"the Bloch blocks of this grid need {need / 2**30:.1f} GiB: "
                             "lower the resolution", params=("resolution",))
        numbers = np.stack(np.unravel_index(self.keep, sizes), -1)
        phases = np.exp(1j * op.kappa(numbers) @ np.array(op.offsets, float).T)   # (B, O)
        A = np.tensordot(phases, np.stack(op.terms), axes=(1, 0))
        r = 1.0 / np.sqrt(op.mass)
        A = r[:, None] * (0.5 * (A + np.conj(np.swapaxes(A, 1, 2)))) * r[None, :]
        lam, V = np.linalg.eigh(A)
        self.V = V * r[None, :, None]                              # M-orthonormal
        self.E = hbar**2 / (2 * mass) * lam
        self.c = np.einsum("bxn,bx->bn", np.conj(self.V), op.mass * phi[self.keep])
        self.energy = float(np.sum(np.abs(self.c) ** 2 * self.E) / np.sum(np.abs(self.c) ** 2))
        self.n_blocks, self.block_size = phi.shape

    def _twist(self, sign: float) -> np.ndarray:
        """e^{±2πiδ·i/N} over the reduced axes' indices (the antiperiodic lifts)."""
        grids = np.meshgrid(*[np.arange(self.shape[d]) / self.shape[d] for d in self.reduced],
                            indexing="ij")
        return np.exp(sign * 2j * np.pi * sum(dl * g for dl, g in zip(self.delta, grids,
                                                                       strict=True)))

    def _forward(self, psi: np.ndarray) -> np.ndarray:
        R = len(self.reduced)
        x = np.moveaxis(psi.reshape(*self.shape, self.dim), self.reduced, range(R))
        x = x * self._twist(-1.0).reshape(*x.shape[:R], *([1] * (x.ndim - R)))
        x = np.fft.fftn(x, axes=range(R)) / math.sqrt(np.prod(x.shape[:R]))
        return x.reshape(int(np.prod(x.shape[:R])), -1)

    def state(self, t: float) -> np.ndarray:
        """ψ(t) on the whole grid (node-major)."""
        R = len(self.reduced)
        phi = np.zeros((self.n_blocks, self.block_size), dtype=complex)
        phi[self.keep] = np.einsum("bxn,bn->bx", self.V,
                                   self.c * np.exp(-1j * self.E * t / self.hbar))
        sizes = [self.shape[d] for d in self.reduced]
        rest = [n for d, n in enumerate(self.shape) if d not in self.reduced]
        x = phi.reshape(*sizes, *rest, self.dim)
        x = np.fft.ifftn(x, axes=range(R)) * math.sqrt(np.prod(sizes))
        x = x * self._twist(1.0).reshape(*sizes, *([1] * (x.ndim - R)))
        return np.moveaxis(x, range(R), self.reduced).reshape(-1)


def _centroid(p: SpacePacket, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Σ w x / Σ w per embedding component, the circular mean on those that are periodic
    coordinates (every periodic axis of a box; z on S² × S¹; none on S³/Berger)."""
    out = weights @ points / np.sum(weights)
    m = p.manifold
    for d, ((lo, hi), per) in enumerate(zip(m.domain, m.periodic, strict=True)):
        col = 3 if p.space == "s2xs1" else d
        if per and not p.hopf and (p.space != "s2xs1" or d == 2):
            z = weights @ np.exp(2j * np.pi * (points[:, col] - lo) / (hi - lo))
            out[col] = lo + (np.angle(z) / (2 * np.pi) % 1.0) * (hi - lo)
    return out


def run_grid(p: SpacePacket, times: np.ndarray, resolution: int, propagator: str,
              dt: float | None, spin_structure: str | None, hbar: float, mass: float,
              progress, quiet: bool, terms=None) -> dict:
    from curvedspin.classical.spaces import space_points
    from curvedspin.progress import steps

    from .bundle import assemble
    from .discretisations.grid3d import chart_axes
    from .discretisations.grid3d_bloch import grid3d_bundle, invariant_axes
    from .evolution import Chebyshev, CrankNicolson, Krylov
    from .packet_evolution import KRYLOV_TOL, spectrum_floor
    from .packets3d import grid_packet
    from .solve3d import grid3d_shape

    t0 = time.perf_counter()
    m, dim = p.manifold, p.dim
    shape = grid3d_shape(m, resolution)
    axes = chart_axes(m, shape, spin_structure)
    bundle = grid3d_bundle(m, axes)
    # a potential (or a varying ξR) at the nodes breaks the translation invariance of the
    # Bloch blocks; a constant ξR only shifts the energy (solve3d._node_terms)
    V, shift = (None, 0.0) if terms is None else terms(m, bundle.xyz)
    varying = shift is None
    reduced = invariant_axes(m, axes) if propagator in ("auto", "bloch") and not varying \
        else ()
    if propagator == "bloch" and varying:
        raise InputError("a potential breaks the Bloch reduction: use cn, chebyshev or "
                         "krylov", params=("propagator", "potential"))
    if propagator == "auto":
        propagator = "bloch" if reduced else "cn"
    if propagator == "bloch" and not reduced:
        raise InputError(f"the {p.space} grid has no translation-invariant periodic axis "
                         "for the bloch propagator: use cn, chebyshev or krylov",
                         params=("propagator",))
    if propagator != "cn" and dt is not None:
        raise InputError(f"dt applies to the cn propagator, not {propagator}", params=("dt",))
    psi = grid_packet(p, bundle)
    if varying:
        bundle = replace(bundle, potential=V)
    shift = 0.0 if varying else shift
    if propagator == "bloch":
        prop = _Bloch(m, axes, reduced, p.spin, psi, hbar, mass)
        H = M = None
    else:
        H, M = assemble(bundle, p.spin, hbar=hbar, mass=mass)
        coords = np.repeat(bundle.xyz, dim, axis=0)
        E0 = float(np.real(np.vdot(psi, H @ psi)))
        interval, t_end = float(times[1] - times[0]), float(times[-1])
        # the propagators assume a spectrum from 0: run on H − V_min·M (only |ψ|² and ⟨H⟩
        # are recorded, so the global phase e^{−iV_min t/ħ} needs no restoring)
        floor = spectrum_floor(bundle)
        Hp = H - floor * M if floor else H
        if propagator == "cn":
            step = dt if dt is not None else min(0.02 * hbar / max(E0 - floor, 1e-300),
                                                 t_end / 100)
            dt = interval / max(1, math.ceil(interval / step - 1e-9))
            prop = CrankNicolson(Hp, M, dt, hbar=hbar, coords=coords)
        elif propagator == "chebyshev":
            dt, prop = None, Chebyshev(Hp, M, hbar=hbar)
        else:
            dt, prop = None, Krylov(Hp, M, psi, t_end, hbar=hbar, tol=KRYLOV_TOL,
                                    coords=coords)
    points = space_points(p.space, list(bundle.xyz.T), p.params)
    rot = p3.hopf_frame_rotation(m, bundle.xyz) if p.hopf else None
    J = np.stack(spin_matrices(p.spin))
    rec: dict[str, list] = {"norm": [], "energy": [], "centroid": [], "spin_expectation": []}

    def record(t: float, state: np.ndarray) -> None:
        f = state.reshape(-1, dim)
        dens = bundle.mass * np.sum(np.abs(f) ** 2, axis=1)
        norm = float(np.sum(dens))
        rec["norm"].append(norm)
        rec["energy"].append(shift + (prop.energy if H is None else
                                      float(np.real(np.vdot(state, H @ state))) / norm))
        rec["centroid"].append(_centroid(p, points, dens))
        s = np.real(np.einsum("pa,kab,pb->pk", f.conj(), J, f))
        if rot is not None:
            s = np.einsum("pab,pa->pb", rot, s)                  # to the frame F
        rec["spin_expectation"].append(hbar * (bundle.mass @ s) / norm)

    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    if H is None:
        with steps(len(times), progress, quiet=quiet, desc="Bloch") as bar:
            for t in times:
                record(float(t), prop.state(float(t)))
                bar.update()
    else:
        prop.run(psi, times, record, quiet=quiet, progress=progress)
    return {"rec": rec, "dof": bundle.n_nodes * dim, "dt": dt, "propagator": propagator,
            "resolution": int(resolution),
            "info": {"spin_frame": "right-invariant" if p.hopf else "chart",
                     "shape": list(shape), "reduced_axes": list(reduced)},
            "timings": {"setup_s": setup, "evolve_s": time.perf_counter() - t1}}

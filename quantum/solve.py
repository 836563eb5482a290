"""One call from a surface and a spin to its spectrum: the library's front door.

>>> from quantum import solve_spectrum
>>> res = solve_spectrum("sphere", spin=1, method="grid", resolution=32, k=8)
>>> res.multiplets[0].multiplicity
3
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from classical.errors import CurvedspinError
from classical.geometry import Manifold
from classical.surfaces import make_surface, resolve_params

from .bundle import DiscreteBundle, assemble
from .discretisations import DEFAULT_RESOLUTION, METHODS, check_fits, discretise
from .exact import sphere_eigenvalues
from .spectrum import Multiplet, group_multiplets, lowest_eigenpairs
from .spin import parse_spin

__all__ = ["SpectrumResult", "solve_spectrum", "resolve_method"]


@dataclass
class SpectrumResult:
    """Eigenvalues E_n of Hψ = E Mψ (sorted), eigenvectors, multiplets and the exact levels.

    ``eigenvectors[:, n]`` holds ψ_n on the nodes ``xyz`` (M-orthonormal: ψ*Mψ = 1).
    ``exact`` and ``exact_l`` are None where no exact spectrum is known.
    """

    surface: str
    params: dict[str, float]
    spin: Fraction
    method: str
    resolution: int
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    multiplets: list[Multiplet]
    bundle: DiscreteBundle
    exact: np.ndarray | None = None
    exact_l: np.ndarray | None = None
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        return self.eigenvectors.shape[0]

    @property
    def relative_error(self) -> np.ndarray | None:
        """|E − E_exact| / max(|E_exact|, E_scale) with E_scale the first nonzero exact level
        (so that an exact zero mode, s = 0, has an absolute error in level units)."""
        if self.exact is None:
            return None
        scale = np.min(self.exact[self.exact > 0]) if np.any(self.exact > 0) else 1.0
        return np.abs(self.eigenvalues - self.exact) / np.maximum(np.abs(self.exact), scale)


def resolve_method(method: str, manifold: Manifold) -> str:
    """``auto`` picks grid on charts it handles (orthogonal, periodic second coordinate),
    otherwise mesh."""
    if method == "auto":
        return "grid" if manifold.domain is not None and manifold.periodic[1] else "mesh"
    if method not in METHODS:
        raise CurvedspinError(f"unknown method {method!r} (known: auto, {', '.join(METHODS)})")
    return method


def solve_spectrum(surface: str | Manifold = "sphere", *,
                   params: Mapping[str, str | float] | None = None,
                   spin: str | float | Fraction = 1, method: str = "auto",
                   resolution: int | None = None, k: int = 20, hbar: float = 1.0,
                   mass: float = 1.0, group_rtol: float = 1e-2) -> SpectrumResult:
    """The k lowest levels of Ĥ = (ħ²/2m) D*D for spin weight s on a catalogue surface.

    ``surface`` is a catalogue name (parameters in ``params``) or a Manifold.
    """
    s = parse_spin(spin)
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise CurvedspinError(f"k must be a positive integer, got {k}")
    if not (hbar > 0 and mass > 0 and np.isfinite(hbar) and np.isfinite(mass)):
        raise CurvedspinError("hbar and mass must be positive numbers")
    t0 = time.perf_counter()
    if isinstance(surface, Manifold):
        manifold, name, values = surface, surface.name, dict(surface.params)
    else:
        values = resolve_params(surface, params)
        manifold, name = make_surface(surface, values), surface
    meth = resolve_method(method, manifold)
    res = DEFAULT_RESOLUTION[meth] if resolution is None else resolution
    if isinstance(res, bool) or int(res) != res or res < 1:
        raise CurvedspinError(f"resolution must be a positive integer, got {res}")
    check_fits(meth, int(res), int(k))
    bundle = discretise(manifold, meth, int(res))
    H, M = assemble(bundle, s, hbar=hbar, mass=mass)
    if k > H.shape[0]:
        raise CurvedspinError(f"k = {k} exceeds the {H.shape[0]} unknowns of this resolution")
    t1 = time.perf_counter()
    w, v = lowest_eigenpairs(H, M, int(k))
    t2 = time.perf_counter()
    exact = exact_l = None
    if name == "sphere":
        exact, exact_l = sphere_eigenvalues(s, int(k), radius=values["radius"],
                                            hbar=hbar, mass=mass)
    return SpectrumResult(
        surface=name, params=values, spin=s, method=meth, resolution=int(res),
        eigenvalues=w, eigenvectors=v, multiplets=group_multiplets(w, group_rtol),
        bundle=bundle, exact=exact, exact_l=exact_l,
        timings={"assemble_s": t1 - t0, "solve_s": t2 - t1},
    )

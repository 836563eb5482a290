"""A scalar potential on a space of three (or more) dimensions: the force −∇V of the top.

m Dv/dt = R(v, S) − ∇V, DS/dt = 0 (Papapetrou: m v̇^a gains −e_a(V), the frame derivative);
Hamilton: ṗ_i gains −∂_iV. The energy is m|v|²/2 + V. V is a safe formula
(:func:`~curvedspin.classical.formula.parse_formula`) in the space's own coordinates, the
chart of :data:`~curvedspin.classical.spaces.SPACES`. In that chart (the first of the atlas)
V and ∂_iV are exact (sympy, lambdified); where the motion runs in another chart (S³, the
Berger spheres and S² × S¹ have two, :mod:`~curvedspin.classical.atlas3d`) V is read through
the first chart's coordinates of the same point and ∂_iV by central differences (step
1e-5 per coordinate: error ~1e-10 relative, far below the integrator's tolerances' effect on
the energy). A magnetic field on a 3D space is a 2-form there, not offered here.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from .charts import _transfer, atlas
from .forms import TrajectoryError, system_for
from .formula import FormulaError, parse_formula
from .geometry import Manifold

__all__ = ["SpacePotential", "space_potential"]

_FD_STEP = 1e-5


class SpacePotential:
    """A potential compiled on an n-dimensional space, n ≥ 3 (module docstring); the
    interface the integrators take from :class:`~curvedspin.classical.fields.SurfaceFields`:
    ``system``, ``transfer``, ``rate``."""

    magnetic = False

    def __init__(self, manifold: Manifold, spec) -> None:
        self.manifold, self.spec = manifold, spec
        self.at = atlas(manifold)
        u = list(manifold.coords)
        try:
            V = parse_formula(spec.potential, u)
        except FormulaError as exc:
            raise TrajectoryError(f"potential: {exc}", params=("potential",)) from None
        self._f = sp.lambdify(u, [V, *(sp.diff(V, c) for c in u)], modules="numpy")
        self._scale = self._check_finite()

    def _values0(self, U: np.ndarray) -> np.ndarray:
        """(V, ∂_1V, …, ∂_nV) at first-chart points U (n, k): shape (n + 1, k)."""
        with np.errstate(all="ignore"):
            out = self._f(*U)
        return np.array([np.broadcast_to(np.asarray(x, float), U.shape[1:]) for x in out])

    def _check_finite(self) -> np.ndarray:
        M = self.manifold
        n = M.dim
        if M.domain is None:
            raise TrajectoryError("potential: the space has no coordinate domain to check "
                                  "the formula on", params=("potential",))
        axes = [lo + (hi - lo) * (np.arange(9) + 0.5) / 9 for lo, hi in M.domain]
        U = np.array([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
        vals = self._values0(U)
        bad = ~np.all(np.isfinite(vals), axis=0)
        if bad.any():
            k = int(np.argmax(bad))
            where = ", ".join(f"{c} = {x:.6g}" for c, x in zip(M.coords, U[:, k], strict=True))
            raise TrajectoryError(f"potential: the formula is not finite on the space at "
                                  f"({where})", params=("potential",))
        E = np.asarray(M.frame_at(*U), float)                  # e_a^i
        E = E if E.shape[0] == U.shape[1] else np.moveaxis(E, -1, 0)
        return np.einsum("kia,ik->ak", E, vals[1:n + 1])       # e_a(V) on the probe

    def local(self, ci: int, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(V, ∂_iV) at points u (n,) or (n, k) of chart ``ci``."""
        u = np.asarray(u, float)
        flat = u.reshape(len(u), -1)
        if ci == 0:
            vals = self._values0(flat)
            return vals[0].reshape(u.shape[1:]), vals[1:].reshape(u.shape)
        ch, c0 = self.at.chart(ci), self.at.chart(0)

        def V(points: np.ndarray) -> np.ndarray:
            U0 = np.array([c0.coords_of(ch.embed(p)) for p in points.T]).T
            return self._values0(U0)[0]

        v = V(flat)
        grad = np.empty_like(flat)
        for i in range(len(u)):
            h = _FD_STEP * np.maximum(1.0, np.abs(flat[i]))
            d = np.zeros_like(flat)
            d[i] = h
            grad[i] = (V(flat + d) - V(flat - d)) / (2 * h)
        return v.reshape(u.shape[1:]), grad.reshape(u.shape)

    def rate(self, mass: float, speed: float) -> float:
        """The turning rate max|∇V|/(m|v|) on the probe grid (for the Gauss step)."""
        return float(np.max(np.linalg.norm(self._scale, axis=0), initial=0.0)) / (mass * speed)

    def system(self, ci: int, form: str) -> _PotentialSystem:
        return _PotentialSystem(system_for(self.at.chart(ci).manifold, form), self, ci, form)

    def transfer(self, z: np.ndarray, form: str, mass: float, ci: int, cj: int) -> np.ndarray:
        """A potential leaves the momenta alone: the plain change of chart."""
        return _transfer(np.asarray(z, float), form, mass, self.at.chart(ci), self.at.chart(cj))


class _PotentialSystem:
    """The equations of one chart with −∇V added (state layout of the base system)."""

    def __init__(self, base, pot: SpacePotential, ci: int, form: str) -> None:
        self.base, self.pot, self.ci, self.form = base, pot, ci, form
        self.manifold, self.dim, self.state_size = base.manifold, base.dim, base.state_size
        self._frame = base.manifold.frame_at

    def rhs(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        z = np.asarray(z, float)
        n = self.dim
        out = np.array(self.base.rhs(z, mass), dtype=float)
        _, dV = self.pot.local(self.ci, z[:n])
        if self.form == "hamilton":
            out[n:2 * n] -= dV                               # ṗ_i −= ∂_iV
        else:
            E = np.asarray(self._frame(*z[:n]), float)       # e_a^i
            out[n:2 * n] -= (E.T @ dV) / mass                # m v̇^a −= e_a(V)
        return out

    def energy(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        z = np.asarray(z, float)
        return self.base.energy(z, mass) + self.pot.local(self.ci, z[:self.dim])[0]

    def state(self, coords, velocity, spin, mass: float = 1.0) -> np.ndarray:
        return self.base.state(coords, velocity, spin, mass)

    def velocity(self, z: np.ndarray, mass: float = 1.0) -> np.ndarray:
        return self.base.velocity(z, mass)


def space_potential(manifold: Manifold, spec) -> SpacePotential | None:
    """The compiled potential of ``spec`` on a space of dimension ≥ 3 (None without one);
    refuses a magnetic field (a surface's)."""
    if spec is None or spec.trivial:
        return None
    if spec.magnetic:
        raise TrajectoryError("a magnetic field is a surface's here; a 3D space takes a "
                              "potential", params=("flux", "field"))
    return SpacePotential(manifold, spec)

"""The classical ensemble of a wave packet: drawn from its Wigner function, then propagated.

The packet ψ ∝ exp(−|ξ|²/(4Δ²) + ikξ·ĥ) e^{isβ} (radial gauge about the centre, normal
coordinates ξ) has the Wigner function of a minimum-uncertainty Gaussian: ξ ~ N(0, Δ²) and
canonical momentum p ~ ħk ĥ + N(0, (ħ/(2Δ))²) per direction, independent. The Wigner
function is used (not the Husimi function) because its marginals are the packet's exact
position and momentum densities, so the ensemble starts with the packet's first and second
moments, and Liouville transport of it is exact to O(ħ²) (Moyal). The classical velocity
is the kinetic momentum: in the radial gauge ω = (K/2)(ξ¹dξ² − ξ²dξ¹) + O(ξ³) (dω = Kθ¹∧θ²,
ω(∂_r) = 0), so π = p − ħsω gives π = ħkĥ + ħη − (ħsK/2)Jξ with J the +90° rotation — the
symmetric-gauge vector potential of a charge s in the field B = K. (At s = 200 on the torus
this correlation is as large as the momentum spread itself; leaving it out overestimates
the packet's energy spread.) Each sample is placed by geodesic shooting: exp_c(ξ), with π
parallel-transported along the radial geodesic (in 2D transport keeps the angle to the
geodesic's tangent). Samples are propagated as one batched ODE system (DOP853, rtol 1e-10):
in R³ on round spheres (no chart poles), in the chart elsewhere.

:func:`wigner_ensemble` draws the weighted initial conditions (an :class:`Ensemble`),
:func:`propagate_ensemble` moves them; :func:`curvedspin.quantum.semiclassical.compare`
averages them against the quantum centroid. :class:`SemiclassicalError` (the input error of
the semiclassical modules) and the packet as a function of chart points (``_packet_state``)
live here, the lowest module that needs them; both are re-exported by
:mod:`curvedspin.quantum.semiclassical`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from curvedspin.classical.errors import InputError
from curvedspin.classical.geometry import Manifold

from .paths import _round_sphere

__all__ = ["SemiclassicalError", "Ensemble", "wigner_ensemble", "propagate_ensemble"]


class SemiclassicalError(InputError):
    """Bad input for a semiclassical comparison (one-line message)."""


# ------------------------------------------------------------------------------ ensemble
@dataclass
class Ensemble:
    """Initial conditions of a classical ensemble: chart points (N, 2) and frame velocities
    (N, 2) in the frame at each point; ``xyz``, ``velocity_xyz`` (N, 3) the same in R³;
    ``weights`` (N,) summing to 1 (ensemble averages are weighted)."""

    coords: np.ndarray
    velocity: np.ndarray
    xyz: np.ndarray
    velocity_xyz: np.ndarray
    weights: np.ndarray


def _chart_rhs(manifold: Manifold, spin: float, mass: float, fields=None
               ) -> tuple[Callable, float]:
    """The batched Papapetrou right-hand side in the chart, z (5, N) → ż (5, N) flattened
    (x¹, x², v¹, v², S_12 per member), and S_12 = s/2 of the physical spin s; with
    ``fields`` (a compiled :class:`~curvedspin.classical.fields.SurfaceFields`) the Lorentz
    force and −∇V are added."""
    from curvedspin.classical.fields import chart_system
    from curvedspin.classical.mechanics import paper_spin
    from curvedspin.classical.papapetrou import papapetrou_system

    ps = papapetrou_system(manifold) if fields is None else \
        chart_system(manifold, 0, "papapetrou", fields)
    S12 = float(paper_spin(spin, 2)[0])

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        z = y.reshape(5, -1)
        return np.asarray(ps.rhs(z, mass), float).reshape(-1)

    return rhs, S12


def _shoot(manifold: Manifold, centre: Sequence[float], xi: np.ndarray) -> tuple:
    """Geodesic shooting from the centre along frame vectors ξ (N, 2): the points exp_c(ξ)
    (coords (N, 2), xyz (N, 3)), the unit tangent of the radial geodesic there (frame
    components (N, 2)), and along it the Jacobi field G(r) (G'' + KG = 0, G(0) = 0,
    G'(0) = 1: the metric of geodesic polar coordinates is dr² + G²dϑ²) and the radial-gauge
    connection f(r) = ∫_0^r K G dr' (ω = f dϑ), both at r = |ξ|, and ∫_0^r G dr' (the
    area of the geodesic disk over 2π: a uniform field's radial gauge A = B∫G dr dϑ)."""
    from scipy.integrate import solve_ivp

    from curvedspin.classical.papapetrou import papapetrou_system

    n = len(xi)
    L = np.linalg.norm(xi, axis=1)
    ps = papapetrou_system(manifold)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        z = y.reshape(9, n)
        dz = np.empty_like(z)
        dz[:5] = np.asarray(ps.rhs(z[:5], 1.0), float)
        K = np.asarray(manifold.gaussian_curvature_at(z[0], z[1]), float) * np.ones(n)
        dz[5] = L * z[6]
        dz[6] = -L * K * z[5]
        dz[7] = L * K * z[5]
        dz[8] = L * z[5]
        return dz.ravel()

    z0 = np.vstack([np.full(n, centre[0]), np.full(n, centre[1]), xi[:, 0], xi[:, 1],
                    np.zeros(n), np.zeros(n), np.ones(n), np.zeros(n), np.zeros(n)])
    sol = solve_ivp(rhs, (0.0, 1.0), z0.ravel(), method="DOP853", rtol=1e-11, atol=1e-12)
    if not sol.success:
        raise SemiclassicalError(f"geodesic shooting failed: {sol.message}")
    z = sol.y[:, -1].reshape(9, n)
    u, v = z[:2].T, z[2:4].T
    tangent = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
    # ξ = 0: the tangent is the centre's own direction of ξ (any; the sample is the centre)
    tangent[L == 0] = np.array([1.0, 0.0])
    return u, _embed_many(manifold, u), tangent, z[5], z[7], z[8]


def _embed_many(manifold: Manifold, u: np.ndarray) -> np.ndarray:
    X = np.asarray(manifold.embed(u[:, 0], u[:, 1]), float)
    return X if X.shape == (len(u), 3) else X.T


def _frames_many(manifold: Manifold, u: np.ndarray) -> np.ndarray:
    """E_a in R³ at chart points u (N, 2): shape (N, 3, 2)."""
    E = np.asarray(manifold.frame_vectors_at(u[:, 0], u[:, 1]), float)
    return E if E.shape == (len(u), 3, 2) else np.moveaxis(E, -1, 0)


def _local_momentum(manifold: Manifold, spin, at, heading, wavenumber, width,
                    u: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """The packet's local kinetic wavevector π/ħ = ∇S − sω in the orthonormal frame at chart
    points u (N, 2) (central differences of the phase, ω the connection form), and |ψ|²."""
    state = _packet_state(manifold, spin, at, heading, wavenumber, width)
    psi = state(u[:, 0], u[:, 1])
    grad = np.empty((len(u), 2))
    for i in range(2):
        du = np.zeros(2)
        du[i] = eps
        ratio = state(u[:, 0] + du[0], u[:, 1] + du[1]) / state(u[:, 0] - du[0], u[:, 1] - du[1])
        grad[:, i] = np.angle(ratio) / (2 * eps)
    om = np.asarray(manifold.connection_form_at(u[:, 0], u[:, 1]), float)
    om = om[..., 0, 1, :] if om.shape[-3:] == (2, 2, 2) else np.moveaxis(om, -1, 0)[:, 0, 1, :]
    pi_coord = grad - float(spin) * om                       # covector components π_i
    E = np.asarray(manifold.frame_at(u[:, 0], u[:, 1]), float)
    E = E if E.shape == (len(u), 2, 2) else np.moveaxis(E, -1, 0)
    return np.einsum("pia,pi->pa", E, pi_coord), np.abs(psi) ** 2


def _normal_points(n: int, dim: int, seed: int) -> np.ndarray:
    """n standard normal points in R^dim from a scrambled Sobol sequence (quasi-Monte Carlo:
    the error of ensemble means falls nearly like 1/n instead of 1/√n)."""
    import warnings

    from scipy.special import ndtri
    from scipy.stats import qmc

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # balance is best at powers of 2, fine otherwise
        u = qmc.Sobol(dim, scramble=True, seed=seed).random(n)
    return ndtri(np.clip(u, 1e-12, 1 - 1e-12))


def wigner_ensemble(manifold: Manifold, spin: Fraction | float, at: Sequence[float],
                    heading: float, wavenumber: float, width: float, size: int, *,
                    seed: int = 0, hbar: float = 1.0, mass: float = 1.0,
                    fields=None) -> Ensemble:
    """``size`` weighted initial conditions drawn from the packet's Wigner function.

    Positions: ξ ~ N(0, Δ²) in the tangent plane at the centre, placed at exp_c(ξ) by geodesic
    shooting, with importance weights |ψ(x)|² (G/r) / N(ξ; Δ²) (G/r the area element of
    geodesic polar coordinates), so weighted averages are over the packet's exact density.
    Momenta: the packet's local kinetic momentum ħ(∇S − sω) at x (from the packet itself,
    so the radial gauge's −(ħsK/2)Jξ and the curvature of the phase fronts are included),
    plus ħη, η ~ N(0, 1/(4Δ²)) per direction: the Wigner function of a Gaussian amplitude of
    width Δ about its local wavevector (isotropic, so its transport from the centre is
    immaterial). Scrambled Sobol points and antithetic pairs (ξ, η), (−ξ, −η) keep the
    sampling noise low (use a power of 2 for ``size``/2). ``fields``
    (:class:`~curvedspin.classical.fields.FieldSpec`): in a magnetic field the packet, built
    in the radial gauge of the charge's connection too, has kinetic momentum
    −qA_rad = −qB(∫_0^r G dr'/G) e_ϑ more (B at the centre: exact for a uniform field).
    """
    from curvedspin.classical.trajectory import check_start

    if int(size) != size or size < 2:
        raise SemiclassicalError(f"the ensemble needs at least 2 members, got {size}")
    u0 = check_start(manifold, at)
    half = (int(size) + 1) // 2
    g = _normal_points(half, 4, seed)
    xi, eta = width * g[:, :2], g[:, 2:] / (2 * width)
    xi, eta = np.vstack([xi, -xi])[:size], np.vstack([eta, -eta])[:size]
    L = np.linalg.norm(xi, axis=1)
    R = _round_sphere(manifold)
    if R is not None:
        # great circles of the round sphere
        E0 = _frames_many(manifold, u0[None, :])[0]
        X0 = _embed_many(manifold, u0[None, :])[0]
        dirs = xi / np.maximum(L, 1e-300)[:, None]
        X = np.cos(L / R)[:, None] * X0 + R * np.sin(L / R)[:, None] * (dirs @ E0.T)
        u = np.array([_sphere_coords(manifold, x) for x in X])
        G = R * np.sin(L / R)
        disk = R**2 * (1 - np.cos(L / R))                  # ∫_0^r G dr'
        # the radial geodesic's unit tangent at X, in the frame there
        T = (-np.sin(L / R)[:, None] * X0 / R
             + np.cos(L / R)[:, None] * (dirs @ E0.T))
        tangent = np.einsum("pka,pk->pa", _frames_many(manifold, u), T)
        tangent[L == 0] = np.array([1.0, 0.0])
    else:
        u, X, tangent, G, _, disk = _shoot(manifold, u0, xi)
    if np.any(G <= 0):
        raise SemiclassicalError("the packet is too wide: a radial geodesic reached a "
                                 "conjugate point within the sampled widths")
    kvec, dens = _local_momentum(manifold, spin, u0, heading, wavenumber, width, u)
    w = dens * np.where(L > 0, G / np.maximum(L, 1e-300), 1.0) \
        * np.exp(np.sum(xi**2, axis=1) / (2 * width**2))
    vel = hbar * (kvec + eta) / mass
    qB = _centre_charge_field(manifold, u0, fields)
    if qB:
        # −qA_rad along e_ϑ = J (radial tangent): A_rad = B (∫G dr / G) e_ϑ
        e_theta = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
        scale = np.where(L > 0, disk / np.maximum(G, 1e-300), 0.0)
        vel = vel - (qB * scale)[:, None] * e_theta / mass
    E = _frames_many(manifold, u)
    return Ensemble(u, vel, X, np.einsum("pka,pa->pk", E, vel), w / np.sum(w))


def _compiled(manifold: Manifold, fields):
    """The classical fields compiled on the surface (None without fields)."""
    if fields is None or fields.trivial:
        return None
    from curvedspin.classical.fields import surface_fields

    return surface_fields(manifold, fields)


def _centre_charge_field(manifold: Manifold, u0: np.ndarray, fields) -> float:
    """qB at the chart point u0 (0 without a magnetic field)."""
    sf = _compiled(manifold, fields)
    if sf is None or not sf.magnetic:
        return 0.0
    if sf.uniform_qB is not None:
        return float(sf.uniform_qB)
    return float(np.asarray(sf.chart(0).local(np.asarray(u0, float)))[0])


def _sphere_coords(manifold: Manifold, X: np.ndarray) -> np.ndarray:
    from curvedspin.classical.trajectory import atlas

    return atlas(manifold).chart(0).coords_of(X)


def propagate_ensemble(manifold: Manifold, spin: Fraction | float, ensemble: Ensemble,
                       times: np.ndarray, *, hbar: float = 1.0, mass: float = 1.0,
                       rtol: float = 1e-10, fields=None) -> np.ndarray:
    """Positions in R³ of every member at ``times``: shape (len(times), N, 3).

    One batched DOP853 system (the members are independent, so the step control is shared
    but the accuracy is per component). Round spheres are integrated in R³ — m Ẍ =
    −(σħs/R³) X × Ẋ − m|Ẋ|²X/R² (σ = ±1 as e_1×e_2 is outward or inward: the force −ħsKJv,
    J = n×) — so no member meets a chart pole; other surfaces in their chart (Papapetrou
    form), which must then have no singular point on the members' paths. ``fields``
    (:class:`~curvedspin.classical.fields.FieldSpec`): a uniform flux on a round sphere adds
    qBR² to ħs in the R³ equation (the Lorentz force −qBJv next to −ħsKJv); any other field
    or a potential is integrated in the chart with its forces.
    """
    from scipy.integrate import solve_ivp

    times = np.asarray(times, float)
    n = len(ensemble.xyz)
    s = float(spin) * hbar
    R = _round_sphere(manifold)
    sf = _compiled(manifold, fields)
    if R is not None and (sf is None or (sf.uniform_qB is not None
                                          and sf.spec.potential is None)):
        qBR2 = 0.0 if sf is None else float(sf.uniform_qB) * R**2
        u0 = ensemble.coords[0]
        E0 = _frames_many(manifold, u0[None, :])[0]
        sigma = 1.0 if np.cross(E0[:, 0], E0[:, 1]) @ ensemble.xyz[0] > 0 else -1.0
        c = sigma * (s + qBR2) / (mass * R**3)

        def rhs(_t: float, y: np.ndarray) -> np.ndarray:
            X, V = y[:3 * n].reshape(n, 3), y[3 * n:].reshape(n, 3)
            A = -c * np.cross(X, V) - (np.sum(V * V, axis=1) / R**2)[:, None] * X
            return np.concatenate([V.ravel(), A.ravel()])

        y0 = np.concatenate([ensemble.xyz.ravel(), ensemble.velocity_xyz.ravel()])
        sol = solve_ivp(rhs, (times[0], times[-1]), y0, method="DOP853", t_eval=times,
                        rtol=rtol, atol=rtol * R)
        if not sol.success:
            raise SemiclassicalError(f"the ensemble integration failed: {sol.message}")
        X = sol.y[:3 * n].T.reshape(len(times), n, 3)
        return R * X / np.linalg.norm(X, axis=2, keepdims=True)
    from curvedspin.classical.trajectory import frame_quality

    rhs, S12 = _chart_rhs(manifold, s, mass, sf)
    z0 = np.vstack([ensemble.coords.T, ensemble.velocity.T, np.full(n, S12)])
    sol = solve_ivp(rhs, (times[0], times[-1]), z0.ravel(), method="DOP853", t_eval=times,
                    rtol=rtol, atol=rtol)
    if not sol.success:
        raise SemiclassicalError(f"the ensemble integration failed: {sol.message}")
    z = sol.y.reshape(5, n, len(times))
    u = np.moveaxis(z[:2], 0, -1)                         # (n, T, 2)
    worst = min(frame_quality(manifold, u[i, j]) for i in range(0, n, max(1, n // 16))
                for j in range(0, len(times), max(1, len(times) // 16)))
    if worst < 1e-3:
        raise SemiclassicalError("an ensemble member came close to a singular point of the "
                                 "chart (a pole): the batched ensemble needs a chart without "
                                 "poles on the paths (spheres are integrated in R³)")
    X = _embed_many(manifold, u.reshape(-1, 2)).reshape(n, len(times), 3)
    return np.moveaxis(X, 1, 0)


# ------------------------------------------------------------------------------- packet
def _packet_state(manifold: Manifold, spin, at, heading, wavenumber, width) -> Callable:
    from .packets import packet_at_points
    from .spin import parse_spin

    spin = parse_spin(spin)

    def state(T: np.ndarray, P: np.ndarray) -> np.ndarray:
        E = manifold.frame_vectors_at(T, P)
        nrm = np.cross(E[..., 0], E[..., 1])
        return packet_at_points(manifold, spin, tuple(at), heading, wavenumber, width,
                                manifold.embed(T, P).reshape(-1, 3), E[..., 0].reshape(-1, 3),
                                nrm.reshape(-1, 3)).reshape(T.shape)

    return state

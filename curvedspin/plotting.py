"""Figures (matplotlib, imported lazily, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_spectrum", "plot_space_spectrum", "plot_space_trajectory", "mode_density",
           "face_values"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def mode_density(result, n: int = 0) -> np.ndarray:
    """|ψ_n|² at the nodes ``result.xyz`` (summed over components where a node has several:
    a spin-weighted field has one complex component per node)."""
    v = np.asarray(result.eigenvectors)[:, n]
    return np.sum(np.abs(v.reshape(len(result.xyz), -1)) ** 2, axis=1)


def face_values(node_values: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A node field on triangles: the mean of each face's three vertex values."""
    return np.asarray(node_values)[np.asarray(faces)].mean(axis=1)


def _levels_panel(fig, result, title: str, dof: str):
    """The left panel of a spectrum figure: the computed levels against the exact ones."""
    ax = fig.add_subplot(1, 2, 1)
    n = np.arange(len(result.eigenvalues))
    ax.plot(n, result.eigenvalues, "o", ms=5, label=f"{result.method} (dof {dof})")
    if result.exact is not None:
        ax.plot(n, result.exact, "_", ms=14, mew=2, color="k", label="exact")
    ax.set_xlabel("index n")
    ax.set_ylabel("E")
    ax.set_title(title)
    ax.legend()
    return ax


def _save(plt, fig, path: str | Path) -> None:
    """Write the figure in the format of the file's suffix, and close it."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(path, format=fmt, dpi=110)
    plt.close(fig)


def plot_spectrum(result, path: str | Path) -> None:
    """Two panels: the computed levels against the exact ones (where known), and |ψ|² of
    the lowest mode on the surface. The format follows the file suffix."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 4.8))
    _levels_panel(fig, result, f"{result.surface}, s = {result.spin}", f"{result.dof}")
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    xyz = result.xyz
    density = mode_density(result, 0)
    faces = result.faces
    if faces is not None:
        tri = ax3.plot_trisurf(xyz[:, 0], xyz[:, 1], xyz[:, 2], triangles=faces,
                               cmap="viridis", linewidth=0, antialiased=False)
        # plot_trisurf colours by the faces' mean z and scales its norm to that range;
        # replacing the array alone leaves the z range (−R … R) on the colour bar and
        # squeezes |ψ|² into a few colours: rescale the norm to the density's own range
        tri.set_array(face_values(density, faces))
        tri.autoscale()
        fig.colorbar(tri, ax=ax3, shrink=0.6, label="|ψ₀|²")
    else:
        sc = ax3.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], c=density, s=4, cmap="viridis")
        fig.colorbar(sc, ax=ax3, shrink=0.6, label="|ψ₀|²")
    ax3.set_box_aspect(np.ptp(xyz, axis=0) + 1e-12)
    ax3.set_title(f"|ψ|² of the lowest mode, E = {result.eigenvalues[0]:.6g}")
    fig.tight_layout()
    _save(plt, fig, path)


def plot_space_spectrum(result, path: str | Path) -> None:
    """A 3D space: the levels against the exact ones (where known), and |ψ|² of one mode
    (the first of the second multiplet, or the lowest) on the coordinate slice through the
    middle of the last coordinate — for Hopf coordinates the (η, ξ₁) half-plane, on
    S² × S¹ the sphere at z = L/2, on a box the (x, y) plane — summed over the 2j+1
    components."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 4.8))
    _levels_panel(fig, result, f"{result.surface}, j = {result.spin}", f"{result.dof:,}")
    ax2 = fig.add_subplot(1, 2, 2)
    mode = result.multiplets[1].start if len(result.multiplets) > 1 else 0
    shape = tuple(result.info["sample_shape"])
    dim = int(result.info["components"])
    psi = np.asarray(result.eigenvectors[:, mode]).reshape(*shape, dim)
    density = np.sum(np.abs(psi[:, :, shape[2] // 2]) ** 2, axis=-1)
    coords = np.asarray(result.info["sample_coords"]).reshape(*shape, 3)
    c0, c1 = coords[:, :, shape[2] // 2, 0], coords[:, :, shape[2] // 2, 1]
    mesh = ax2.pcolormesh(c1, c0, density, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax2, label="|ψ|² (Σ over components)")
    names = result.info.get("coordinates", ("u1", "u2", "u3"))
    ax2.set_xlabel(names[1])
    ax2.set_ylabel(names[0])
    ax2.set_title(f"mode {mode}, E = {result.eigenvalues[mode]:.6g}, "
                  f"{names[2]} = {coords[0, 0, shape[2] // 2, 2]:.3g}")
    fig.tight_layout()
    _save(plt, fig, path)


def plot_space_trajectory(traj, path: str | Path) -> None:
    """A 3D trajectory: S³ and the Berger spheres in the stereographic projection from
    (−R, 0, 0, 0) ∈ R⁴ to R³, Y = R X_{1..3}/(R + X_0); S² × S¹ as the sphere's point scaled
    by e^{z/L} (nested spheres, one turn of the circle from 1 to e); the box spaces in their
    coordinates. The spin vector is drawn along the orbit (frame components pushed into the
    picture by the chart's frame and the projection's differential)."""
    from curvedspin.classical.charts import atlas
    from curvedspin.classical.killing import spin_vector

    plt = _pyplot()
    M = traj.manifold
    name = M.name
    at = atlas(M)
    c0 = at.chart(0)

    def project(X: np.ndarray) -> np.ndarray:
        if name in ("s3", "berger"):
            R = float(np.linalg.norm(X[0]))
            return R * X[:, 1:] / (R + X[:, :1])
        if name == "s2xs1":
            L = float(M.params.get("length", 2 * np.pi))
            return X[:, :3] * np.exp(X[:, 3:] / L)
        return X

    s = spin_vector(traj.spin)
    if traj.xyz is not None and len(at) > 1:
        X = np.asarray(traj.xyz)
        E = np.asarray(c0.frame_vectors(traj.coords))
        T = np.einsum("kia,ka->ki", E, s)
        h = 1e-6
        P, dP = project(X), (project(X + h * T) - project(X - h * T)) / (2 * h)
    else:
        P, dP = np.asarray(traj.coords), s
    fig = plt.figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot(projection="3d")
    ax.plot(P[:, 0], P[:, 1], P[:, 2], lw=1.2, label="orbit")
    step = max(1, len(P) // 24)
    # arrows of one length (the projection stretches lengths by orders of magnitude)
    unit = dP / np.maximum(np.linalg.norm(dP, axis=1, keepdims=True), 1e-300)
    scale = 0.06 * float(np.max(np.ptp(P, axis=0)))
    ax.quiver(P[::step, 0], P[::step, 1], P[::step, 2], *(scale * unit[::step].T),
              color="C3", label="spin direction")
    ax.scatter(*P[0], color="k", s=20, label="start")
    ax.set_box_aspect(np.ptp(P, axis=0) + 1e-12)
    ax.set_title(f"{name}: t = 0 … {traj.t[-1]:g}")
    ax.legend(loc="upper left")
    fig.tight_layout()
    _save(plt, fig, path)

"""Figures (matplotlib, imported lazily, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_spectrum", "plot_space_spectrum", "mode_density", "face_values"]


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


def plot_spectrum(result, path: str | Path) -> None:
    """Two panels: the computed levels against the exact ones (where known), and |ψ|² of
    the lowest mode on the surface. The format follows the file suffix."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1)
    n = np.arange(len(result.eigenvalues))
    ax.plot(n, result.eigenvalues, "o", ms=5, label=f"{result.method} (dof {result.dof})")
    if result.exact is not None:
        ax.plot(n, result.exact, "_", ms=14, mew=2, color="k", label="exact")
    ax.set_xlabel("index n")
    ax.set_ylabel("E")
    ax.set_title(f"{result.surface}, s = {result.spin}")
    ax.legend()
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
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(path, format=fmt, dpi=110)
    plt.close(fig)


def plot_space_spectrum(result, path: str | Path) -> None:
    """A 3D space: the levels against the exact ones (where known), and |ψ|² of one mode
    (the first of the second multiplet, or the lowest) on the coordinate slice through the
    middle of the last coordinate — for Hopf coordinates the (η, ξ₁) half-plane, on
    S² × S¹ the sphere at z = L/2, on a box the (x, y) plane — summed over the 2j+1
    components."""
    plt = _pyplot()
    fig = plt.figure(figsize=(11, 4.8))
    ax = fig.add_subplot(1, 2, 1)
    n = np.arange(len(result.eigenvalues))
    ax.plot(n, result.eigenvalues, "o", ms=5, label=f"{result.method} (dof {result.dof:,})")
    if result.exact is not None:
        ax.plot(n, result.exact, "_", ms=14, mew=2, color="k", label="exact")
    ax.set_xlabel("index n")
    ax.set_ylabel("E")
    ax.set_title(f"{result.surface}, j = {result.spin}")
    ax.legend()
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
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(path, format=fmt, dpi=110)
    plt.close(fig)

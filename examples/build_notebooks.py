"""Write the example notebooks (``python examples/build_notebooks.py``).

The notebooks are generated from the cell texts below, stored without outputs, so that they
diff cleanly and the test suite (``tests/integration/test_notebooks.py``) can check that the
files in the repository are exactly what this script writes. Edit the cells here, then rerun
the script.

Every notebook starts with the same setup cell: ``CURVEDSPIN_FAST=1`` selects small
resolutions (the test suite sets it), ``CURVEDSPIN_FIGURES`` the directory the figures are
written to (default ``figures/`` beside the notebook, which is git-ignored).
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

SETUP = '''\
# CURVEDSPIN_FAST=1 (the test suite sets it) selects small resolutions: the same physics,
# coarser numbers. Without it the notebook runs at the resolutions of the published figures.
FAST = os.environ.get("CURVEDSPIN_FAST", "0") not in ("", "0")
FIGURES = Path(os.environ.get("CURVEDSPIN_FIGURES", "figures"))
FIGURES.mkdir(parents=True, exist_ok=True)
np.set_printoptions(precision=6, suppress=False)


def save(fig, name):
    """Write the figure to FIGURES/name (PNG)."""
    fig.savefig(FIGURES / name, dpi=110, bbox_inches="tight")
    print("wrote", FIGURES / name)
'''


def header(stdlib: tuple[str, ...] = (), local: tuple[str, ...] = ()) -> str:
    """The first code cell: the imports (isort order, as ruff checks it), then SETUP."""
    def order(lines):
        return sorted(lines, key=lambda s: (s.startswith("from"), s.split()[1]))

    def wrap(line: str) -> str:
        # isort's style (ruff checks it) for an import longer than the line length
        if len(line) <= 100 or not line.startswith("from "):
            return line
        head, names = line.split(" import ")
        return head + " import (\n" + "".join(f"    {n.strip()},\n" for n in
                                              names.split(",")) + ")"

    local = tuple(wrap(line) for line in local)
    std = order(("import os", "from pathlib import Path", *stdlib))
    third = ["import matplotlib.pyplot as plt", "import numpy as np"]
    blocks = [std, third] + ([order(local)] if local else [])
    return "\n\n".join("\n".join(b) for b in blocks) + "\n\n" + SETUP + "\n"


# ------------------------------------------------------------------------------------- 01
NB01 = [
    ("md", r"""
# 01 — The spectrum on the sphere

A *tangent rigid body* (Turakulov) of spin weight $s$ moving on a Riemannian surface is
quantised by replacing the momentum with the covariant momentum

$$\hat P_i = -i\partial_i + e_i^a\gamma_{abc}\hat S^{bc}, \qquad
\hat H = g^{ij}\hat P_i\hat P_j .$$

On a surface the spin couples only through the Levi-Civita connection one-form $\omega$
($d\omega = K\,\theta^1\wedge\theta^2$): $\hat P = -i\hbar D$ with $D = d - is\omega$, and
curvedspin solves $\hat H = \frac{\hbar^2}{2m}D^*D$ (the self-adjoint ordering). The spin is a
charge $s$ in the "magnetic field" $B = K$ of the Gaussian curvature.

On the unit sphere ($K = 1$, $\omega = -\cos\theta\,d\phi$) the eigenfunctions are the
spin-weighted spherical harmonics ${}_sY_{lm}$ and, with $\hbar = m = R = 1$,

$$E_l = \tfrac12\bigl(l(l+1) - s^2\bigr), \qquad l = |s|, |s|+1, \dots, \qquad
\text{multiplicity } 2l+1 .$$

This notebook checks the three discretisations against that formula: the spectral `axisym`
method (exact up to rounding), and the finite-volume `grid` and the triangle `mesh`, which
converge at second order in the spacing $h$.
"""),
    ("code", header(local=("from curvedspin import spectrum, sphere, sphere_levels",)) + '''
S2 = sphere(1.0)          # built once: the symbolic geometry is derived here
'''),
    ("md", r"""
## Levels and multiplicities

`spectrum` groups the computed eigenvalues into multiplets. For each spin we compare
$2E$ with $l(l+1) - s^2$ and the multiplet size with $2l + 1$. Half-integer $s$ is a spinor:
it is antiperiodic in $\phi$ in the frame $(e_\theta, e_\phi)$, so its azimuthal numbers are
$m \in s + \mathbb Z$ and $l$ is half-integer too.
"""),
    ("code", '''
spins = ["0", "1/2", "1", "2", "3"]
spectra = {s: spectrum(S2, spin=s, k=40) for s in spins}   # method "auto" -> axisym
for s, res in spectra.items():
    exact = sphere_levels(res.spin, len(res.multiplets) - 1)
    print(f"s = {s:>3}  ({res.method})")
    for mult, lev in zip(res.multiplets, exact, strict=False):
        print(f"   l = {str(lev.l):>4}   2E = {2 * mult.energy:10.6f}   "
              f"l(l+1) - s^2 = {float(2 * lev.energy):7.3f}   "
              f"multiplicity {mult.multiplicity:2d} (2l+1 = {lev.multiplicity})")
        assert mult.multiplicity == lev.multiplicity
        assert abs(mult.energy - lev.energy) <= 1e-12 * max(1.0, lev.energy)
'''),
    ("md", r"""
The ground level $l = |s|$ has $E = |s|/2$ and $2|s| + 1$ states: the lowest Landau level of
a charge $s$ in the uniform field $B = K = 1$, whose degeneracy is the number of flux quanta
$\frac{1}{2\pi}\int |s|K\,dA = 2|s|$ plus one (Riemann–Roch on the sphere). The spectrum is
even in $s$:
"""),
    ("code", '''
minus = spectrum(S2, spin=-2, k=40)
print("max |E(s=-2) - E(s=2)| =", np.max(np.abs(minus.eigenvalues - spectra["2"].eigenvalues)))
assert np.allclose(minus.eigenvalues, spectra["2"].eigenvalues, rtol=1e-13, atol=1e-13)

fig, ax = plt.subplots(figsize=(7, 4.5))
for i, (s, res) in enumerate(spectra.items()):
    sv = float(res.spin)
    ls = np.array([float(sv) + n for n in range(len(res.multiplets))])
    ll = np.linspace(abs(sv), ls[-1], 200)
    ax.plot(ll, ll * (ll + 1) - sv**2, color=f"C{i}", lw=0.8)
    ax.plot(ls, [2 * m.energy for m in res.multiplets], "o", color=f"C{i}", label=f"s = {s}")
    for x, m in zip(ls[:3], res.multiplets[:3], strict=False):
        ax.annotate(str(m.multiplicity), (x, 2 * m.energy), textcoords="offset points",
                    xytext=(4, -10), fontsize=7, color=f"C{i}")
ax.set_xlabel("l")
ax.set_ylabel("2E  (lines: l(l+1) - s²)")
ax.set_title("Unit sphere: axisym levels (dots, with multiplicities) and the exact formula")
ax.legend()
save(fig, "01_levels.png")
'''),
    ("md", r"""
## Convergence of the grid and the mesh

The grid is a finite-volume discretisation on the $(\theta, \phi)$ chart, the mesh a cotan
Laplacian with Levi-Civita transports on a subdivided icosahedron. Both are instances of one
discrete spin bundle, $\langle\psi, \hat H\psi\rangle = \frac{\hbar^2}{2m}\sum_{ij} w_{ij}
|\psi_i - e^{is\rho_{ij}}\psi_j|^2$, and both should converge at order 2 in the spacing
$h \propto \mathrm{dof}^{-1/2}$. We take $s = 1$ and the 15 lowest states ($l = 1, 2, 3$),
and fit the slope of $\log(\text{max relative error})$ against $\log h$.
"""),
    ("code", '''
ladders = {"grid": (16, 32, 48) if FAST else (12, 24, 48, 96),
           "mesh": (2, 3, 4) if FAST else (2, 3, 4, 5)}
conv = {}
for method, ladder in ladders.items():
    rows = []
    for n in ladder:
        res = spectrum(S2, spin=1, method=method, resolution=n, k=15)
        h = np.sqrt(4 * np.pi / res.dof)         # mean node spacing on the unit sphere
        rows.append((res.dof, h, float(np.max(res.relative_error))))
    dof, h, err = map(np.array, zip(*rows, strict=True))
    slope = np.polyfit(np.log(h), np.log(err), 1)[0]
    conv[method] = (dof, h, err, slope)
    print(f"{method}: dof {dof.tolist()}  max rel. error {np.round(err, 6).tolist()}  "
          f"order {slope:.3f}")
    assert 1.7 < slope < 2.3, "second-order convergence expected"

fig, ax = plt.subplots(figsize=(6, 4.5))
for method, (_dof, h, err, slope) in conv.items():
    ax.loglog(h, err, "o-", label=f"{method}: slope {slope:.2f}")
ref = conv["mesh"][1]
ax.loglog(ref, 0.5 * conv["mesh"][2][0] * (ref / ref[0]) ** 2, "k--", lw=0.8, label="h²")
ax.set_xlabel("h = (4π / dof)^½")
ax.set_ylabel("max relative error, 15 lowest levels")
ax.set_title("s = 1 on the unit sphere")
ax.legend()
save(fig, "01_convergence.png")
'''),
    ("md", r"""
The error grows like $l^4h^2$ along the spectrum, so higher levels need finer resolutions.

## The axisymmetric method at machine precision

On a surface of revolution $\psi = f(t)e^{im\phi}$ reduces $\hat H$ exactly to one radial
problem per azimuthal number $m$; `axisym` solves each with a Jacobi-polynomial Galerkin basis
that has the pole behaviour $f \sim r^{|m \mp s|}$ built in. On the sphere this basis contains
the exact eigenfunctions, and the 40 lowest levels come out to a few units of the machine
epsilon:
"""),
    ("code", '''
fig, ax = plt.subplots(figsize=(7, 4))
worst = 0.0
for i, (s, res) in enumerate(spectra.items()):
    err = res.relative_error
    worst = max(worst, float(np.max(err)))
    ax.semilogy(np.arange(len(err)), np.maximum(err, 1e-17), ".", color=f"C{i}",
                label=f"s = {s}")
ax.axhline(np.finfo(float).eps, color="k", lw=0.8, ls="--", label="machine epsilon")
ax.set_xlabel("level index n")
ax.set_ylabel("|E - E_exact| / E")
ax.set_ylim(1e-17, 1e-12)
ax.set_title("axisym on the unit sphere: 40 lowest levels (exact zeros on the bottom edge)")
ax.legend(ncol=3, fontsize=8)
save(fig, "01_axisym_precision.png")
print(f"largest relative error of axisym over s = 0 ... 3: {worst:.2e}")
assert worst < 1e-13
'''),
    ("md", r"""
What to see: the multiplicities are exactly $2l + 1$, the grid and mesh errors fall by a
factor 4 for each halving of $h$ (slope 2), and the spectral method sits at rounding level
($\lesssim 10^{-14}$), which is why it serves as the reference for the other surfaces of
revolution in notebook 02.
"""),
]

# ------------------------------------------------------------------------------------- 02
NB02 = [
    ("md", r"""
# 02 — Spheroids and the torus: curvature of both signs

With $\hat P = -i\hbar D$, $D = d - is\omega$ and $d\omega = K\,\theta^1\wedge\theta^2$, a
particle of spin weight $s$ is a charge $s$ in the magnetic field $B = K$. On a sphere the
field is uniform; on a spheroid it varies but keeps its sign; on a torus of revolution
($R = 2$, $r = 1$)

$$K = \frac{\cos\theta}{r\,(R + r\cos\theta)}$$

is positive on the outer half, negative on the inner half and zero on the top and bottom
circles $\theta = \pm\pi/2$. Gauss–Bonnet fixes the total flux, $\int K\,dA = 2\pi\chi$:
$4\pi$ for the spheroids, $0$ for the torus.

The sign matters through a Weitzenböck identity for the line bundle of weight $s$,

$$D^*D = 2\,\bar\partial_s^*\bar\partial_s + sK \quad (s > 0),$$

so on a surface with $K > 0$ every level obeys $E \ge \frac{\hbar^2}{2m}|s|K_{\min}$, with
equality for the $2|s|+1$ holomorphic states of the sphere (notebook 01). Where $K$ changes
sign there is no such bound: the lowest states of a large spin gather where the field
vanishes, and their energy grows more slowly than $|s|$ (like $|s|^{2/3}$ for a field that
vanishes linearly across a curve). All levels below come from the `axisym` method
($\hbar = m = 1$).
"""),
    ("code", header(stdlib=("from fractions import Fraction",),
                    local=("from curvedspin import spectrum, spheroid, torus",)) + """
surfaces = {"oblate spheroid (a = 1, c = 1/2)": spheroid(1.0, 0.5),
            "prolate spheroid (a = 1, c = 2)": spheroid(1.0, 2.0),
            "torus (R = 2, r = 1)": torus(2.0, 1.0)}
curvature = {}
for name, M in surfaces.items():
    (t0, t1), _ = M.domain
    n = 4000                                     # midpoint rule in t, exact in phi
    t = t0 + (t1 - t0) * (np.arange(n) + 0.5) / n
    K = np.asarray(M.gaussian_curvature_at(t, 0 * t), float)
    dA = np.asarray(M.volume_element_at(t, 0 * t), float) * (t1 - t0) / n * 2 * np.pi
    curvature[name] = (t, K)
    chi = np.sum(K * dA) / (2 * np.pi)
    print(f"{name:34s} K in [{K.min():+.4f}, {K.max():+.4f}]   "
          f"(1/2pi) int K dA = {chi:+.6f}")
    assert abs(chi - (0 if "torus" in name else 2)) < 1e-6      # Gauss-Bonnet
"""),
    ("md", r"""
## Spectra against the spin

The lowest eight levels for $s = 0, \tfrac12, 1, \dots, 4$ (half-integer spin on the torus
in its default spin structure "pp"). The dashed line is the sphere's ground level
$E_0 = |s|/2$ for comparison.
"""),
    ("code", """
spins = [Fraction(n, 2) for n in range(0, 9)]
levels = {name: np.array([spectrum(M, spin=s, k=8).eigenvalues for s in spins])
          for name, M in surfaces.items()}

fig, axes = plt.subplots(1, 3, figsize=(13, 4))
x = np.array([float(s) for s in spins])
for ax, (name, E) in zip(axes, levels.items(), strict=True):
    ax.plot(np.repeat(x, E.shape[1]), E.ravel(), "o", ms=3)
    ax.plot(x, x / 2, "k--", lw=0.8, label="sphere: |s|/2")
    Kmin = curvature[name][1].min()
    if Kmin > 0:
        ax.plot(x, x * Kmin / 2, "k:", lw=1, label="bound |s| K_min / 2")
    ax.set_title(name, fontsize=10)
    ax.set_xlabel("s")
    ax.set_ylim(bottom=-0.05 * E.max())
    ax.legend(fontsize=8)
axes[0].set_ylabel("E (8 lowest levels)")
save(fig, "02_spectra_vs_s.png")
for name, E in levels.items():
    print(f"{name:34s} E_0(s) = {np.round(E[:, 0], 4).tolist()}")
"""),
    ("md", r"""
## Large spin: where the sign of $K$ shows

For the spheroids $E_0/|s|$ stays above $K_{\min}/2$ (the Weitzenböck bound) and approaches
it as $s$ grows: the ground state settles where the field is weakest — the poles of the oblate
spheroid, the equator of the prolate one — and $E_0 - |s|K_{\min}/2$ tends to a constant (the
zero-point energy of the field's variation about its minimum). On the torus $K_{\min} < 0$,
$E_0/|s|$ keeps falling, and $E_0/|s|^{2/3}$ levels off instead. (The local exponent
$d\log E_0/d\log s$ alone does not separate the two cases at these spins: the oblate
spheroid's constant is large, so its exponent is still well below 1.)
"""),
    ("code", """
big = [1, 2, 4, 8] if FAST else [1, 2, 4, 8, 16, 32]
E0 = {name: np.array([spectrum(M, spin=s, k=2).eigenvalues[0] for s in big])
      for name, M in surfaces.items()}
sb = np.array(big, float)
fig, ax = plt.subplots(figsize=(6.5, 4.5))
for i, (name, E) in enumerate(E0.items()):
    ax.loglog(sb, E / sb, "o-", color=f"C{i}", label=name)
    Kmin = curvature[name][1].min()
    if Kmin > 0:
        ax.axhline(Kmin / 2, color=f"C{i}", ls=":", lw=1)
        assert np.all(E >= sb * Kmin / 2 * (1 - 1e-9)), "Weitzenbock bound violated"
    print(f"{name}\\n   E_0/s         = {np.round(E / sb, 4).tolist()}   "
          f"K_min/2 = {Kmin / 2:+.4f}")
    if Kmin > 0:
        print(f"   E_0 - sK_min/2 = {np.round(E - sb * Kmin / 2, 4).tolist()}")
    else:
        print(f"   E_0 / s^(2/3) = {np.round(E / sb ** (2 / 3), 4).tolist()}")
ax.loglog(sb, 0.17 * sb ** (-1 / 3), "k--", lw=0.8, label="0.17 s^(-1/3)")
ax.set_xlabel("s")
ax.set_ylabel("E_0 / s   (dotted: K_min / 2, 1/8 for both spheroids)")
ax.legend(fontsize=8)
save(fig, "02_ground_level_large_s.png")
tor = E0["torus (R = 2, r = 1)"] / sb ** (2 / 3)
assert abs(tor[-1] / tor[-2] - 1) < 0.1, "E_0 ∝ s^(2/3) on the torus at large s"
"""),
    ("md", r"""
## Eigenmodes on the surface

$|\psi_0|^2$ of the ground state for $s = 8$ (top), and its $\phi$-average against the
chart coordinate together with $K$ (bottom). The eigenfunctions are $f(t)e^{im\phi}$, so
each density is axially symmetric; degenerate partners ($m \leftrightarrow -m$) sit on the
mirror images — the two poles of the oblate spheroid, the two zero-curvature circles of the
torus.
"""),
    ("code", """
s_mode = 8
nt, nphi = 48, 96                    # the grid on which spectrum() samples axisym modes
fig = plt.figure(figsize=(14, 8))
for i, (name, M) in enumerate(surfaces.items()):
    res = spectrum(M, spin=s_mode, k=2)
    xyz = res.xyz.reshape(nt, nphi, 3)
    dens = (np.abs(res.eigenvectors[:, 0]) ** 2).reshape(nt, nphi)
    X, D = np.concatenate([xyz, xyz[:, :1]], axis=1), np.concatenate([dens, dens[:, :1]], 1)
    ax = fig.add_subplot(2, 3, i + 1, projection="3d")
    ax.plot_surface(X[..., 0], X[..., 1], X[..., 2], facecolors=plt.cm.viridis(D / D.max()),
                    rstride=1, cstride=1, linewidth=0, antialiased=False, shade=False)
    ax.set_box_aspect(np.ptp(xyz.reshape(-1, 3), axis=0))
    top = xyz.reshape(-1, 3)[np.argmax(dens)][2] >= 0
    ax.view_init(elev=30 if top else -30)        # look at the side where the mode sits
    ax.set_axis_off()
    ax.set_title(f"{name}\\ns = {s_mode}, E_0 = {res.eigenvalues[0]:.5f}, m = "
                 f"{res.info['m'][0]:g}", fontsize=9)
    (t0, t1), _ = M.domain
    tt = t0 + (t1 - t0) * (np.arange(nt) + 0.5) / nt
    prof = dens.mean(axis=1)
    ax2 = fig.add_subplot(2, 3, i + 4)
    ax2.plot(tt, prof / prof.max(), label="|ψ_0|² (φ-average)")
    t, K = curvature[name]
    ax2.plot(t, K / np.abs(K).max(), "k--", lw=0.8, label="K / max|K|")
    ax2.axhline(0, color="0.7", lw=0.5)
    ax2.set_xlabel(str(M.coords[0]))
    ax2.legend(fontsize=8)
    peak = tt[np.argmax(prof)]
    where = {"oblate": min(peak, np.pi - peak),          # distance to a pole
             "prolate": abs(peak - np.pi / 2),           # distance to the equator
             "torus": abs(abs(np.angle(np.exp(1j * peak))) - np.pi / 2)}   # to K = 0
    key = name.split()[0]
    print(f"{name:34s} density peak at {M.coords[0]} = {peak:.3f}: "
          f"{where[key]:.3f} from where |K| is smallest")
    assert where[key] < 0.35
save(fig, "02_eigenmodes.png")
"""),
    ("md", r"""
What to see: on positively curved surfaces the spectrum climbs linearly in $|s|$ with slope
between $K_{\min}/2$ and $K_{\max}/2$ (the sphere's $1/2$ lies in between for both
spheroids), and large-spin ground states sit at the curvature minimum. On the torus the
field changes sign; the ground states are pinned to the circles $K = 0$, come in degenerate
pairs, and their energy grows sub-linearly. Notebook 03 shows the classical counterpart: the
gyration of a charge in the field $K$ and its drift along the level lines of $K$.
"""),
]

# ------------------------------------------------------------------------------------- 03
NB03 = [
    ("md", r"""
# 03 — Classical orbits: geodesics and spinning particles

The classical tangent rigid body has the Hamiltonian (17) of the paper,

$$H = \frac{1}{2m}\,\delta^{ab}\,(p_a - \gamma_{acd}S^{cd})(p_b - \gamma_{bcd}S^{cd}),$$

and its Hamilton equations coincide with Papapetrou's,
$m\,\frac{D\dot x^a}{dt} = R^a{}_{bcd}\,\dot x^b S^{cd}$, $\frac{DS_{ab}}{dt} = 0$. On a
surface, with $S^{12} = s/2$, the force is that of a charge $s$ in the field $B = K$:

$$m\,\frac{Dv}{dt} = -sK\,Jv, \qquad |v| \text{ conserved},$$

($J$ the rotation by $+90^\circ$ in the tangent plane). The path has geodesic curvature
$\kappa_g = -sK/(m|v|)$. On the unit sphere that makes every orbit a circle of angular
radius $\rho$ with

$$\cot\rho = \frac{s}{m|v|}, \qquad T = \frac{2\pi m}{\sqrt{m^2|v|^2 + s^2}},$$

turning clockwise (seen from outside, about $e_1\times e_2$) for $s > 0$; $s = 0$ gives
the great circles. On the torus a small gyration (Larmor radius $r_L = m|v|/|sK|$) drifts
along the level lines of $K$, like a charge in a weak field gradient:
$v_d = \frac{m|v|^2}{2sK^2}\,J\nabla K$.
"""),
    ("code", header(stdlib=("import math",),
                    local=("from curvedspin import grad_curvature_drift, initial_velocity, "
                           "integrate, measure_period, rotation_sense, sphere, torus",)) + """
S2 = sphere(1.0)
"""),
    ("md", r"""
## Geodesics versus spinning particles on the sphere

Start on the equator ($\theta = \pi/2$, $\phi = 0$) heading east (heading $\pi/2$ from
$e_1 = e_\theta$) at $|v| = 1$ and integrate one period for several spins. The circle's
centre $n$ is the mean position over a period, and $\rho$ the angle between $n$ and the
points; the sense of rotation is the sign of $(x\times\dot x)\cdot n$.
"""),
    ("code", """
speed = 1.0
orbits = {}
print("   s    rho (measured)   arccot(s/v)     T (measured)    2 pi/sqrt(v^2+s^2)   sense")
for s in (0.0, 0.5, 1.0, 2.0, 4.0):
    T = 2 * math.pi / math.sqrt(speed**2 + s**2)
    n = 200 if FAST else 1000                        # samples per period
    # a quarter period more than one turn, so that measure_period sees the return
    tr = integrate(S2, [math.pi / 2, 0.0], initial_velocity(math.pi / 2, speed), s, 1.25 * T,
                   samples=n + n // 4 + 1, form="hamilton")
    X, V = tr.xyz[:n], tr.velocity_xyz[:n]            # one period, equally spaced
    centre = X.mean(axis=0)
    if np.linalg.norm(centre) < 1e-9:                 # a great circle: its pole
        centre = np.cross(X[0], V[0])
    centre /= np.linalg.norm(centre)
    rho = float(np.mean(np.arccos(np.clip(X @ centre, -1, 1))))
    sense = int(np.sign(np.mean(np.cross(X, V) @ centre)))
    period = measure_period(tr)                       # first return in phase space
    orbits[s] = tr
    print(f"{s:4.1f}   {rho:.12f}   {math.atan2(speed, s):.12f}   {period:.12f}   "
          f"{T:.12f}      {sense:+d}")
    assert abs(rho - math.atan2(speed, s)) < 1e-9
    assert abs(period - T) < 1e-9 * T
    if s > 0:
        # clockwise about the circle's centre seen from outside; the centre lies to the
        # right of the heading (toward -J v) for s > 0
        assert sense == -1 == rotation_sense(s)
"""),
    ("md", r"""
For $s > 0$ the circle's centre is on the right of the initial heading and the particle
turns clockwise about it (the library's `rotation_sense`); $s \to -s$ mirrors the orbit.
The radius shrinks as the spin grows: $\rho \to m|v|/s$, the Larmor radius of the uniform
field $K = 1$.
"""),
    ("code", """
fig = plt.figure(figsize=(6.5, 6))
ax = fig.add_subplot(projection="3d")
u, v = np.meshgrid(np.linspace(0, np.pi, 40), np.linspace(0, 2 * np.pi, 80), indexing="ij")
ax.plot_surface(np.sin(u) * np.cos(v), np.sin(u) * np.sin(v), np.cos(u), color="0.9",
                alpha=0.3, linewidth=0)
for i, (s, tr) in enumerate(orbits.items()):
    ax.plot(*tr.xyz.T, color=f"C{i}", lw=1.5,
            label=f"s = {s:g}: cot ρ = {s / speed:g}" if s else "s = 0: great circle")
ax.scatter([1], [0], [0], color="k", s=20)
ax.quiver(1, 0, 0, 0, 0.35, 0, color="k", lw=1)       # the initial heading (east)
ax.set_box_aspect((1, 1, 1))
ax.view_init(elev=10, azim=20)
ax.set_title("unit sphere, |v| = 1, start on the equator heading east", fontsize=10)
ax.legend(fontsize=8, loc="upper left")
save(fig, "03_sphere_orbits.png")
"""),
    ("md", r"""
## The curvature-gradient drift on the torus

On the torus $R = 2$, $r = 1$ we start at $\theta_0 = 0.8$ (where $K > 0$) with $s = 1$ and a
small speed, so that the Larmor radius is small compared with the scale of $K$. The guiding
centre $x_{gc} = x - \frac{m}{sK}Jv$ removes the gyration; its $\phi$ advances at a steady
rate that we compare with `grad_curvature_drift`. The formula is the small-$r_L$ limit, so
the agreement improves like $r_L^2 \propto |v|^2$; reversing the spin reverses the drift.
"""),
    ("code", """
T2 = torus(2.0, 1.0)
R, r, theta0 = 2.0, 1.0, 0.8
K0 = math.cos(theta0) / (r * (R + r * math.cos(theta0)))
gyrations = 10 if FAST else 20


def drift(s, speed):
    period = 2 * math.pi / abs(s * K0)
    tr = integrate(T2, [theta0, 0.0], initial_velocity(0.0, speed), s, gyrations * period,
                   samples=40 * gyrations + 1, form="papapetrou")
    th, ph = tr.coords.T
    v1, v2 = tr.velocity.T
    K = np.asarray(T2.gaussian_curvature_at(th, ph))
    phi_gc = ph - v1 / (s * K) / (R + r * np.cos(th))        # x - (m/sK) J v, in (theta, phi)
    theta_gc = th + v2 / (s * K) / r
    rate = np.polyfit(tr.t, phi_gc, 1)[0]
    tm = float(theta_gc.mean())
    formula = grad_curvature_drift(T2, [tm, 0.0], s, speed)[1] / (R + r * math.cos(tm))
    return tr, phi_gc, rate, formula


runs = {}
print("   s   |v|    r_L     d(phi_gc)/dt     formula        relative error")
for s, speed in ((1.0, 0.02), (1.0, 0.04), (1.0, 0.08), (-1.0, 0.04)):
    tr, phi_gc, rate, formula = drift(s, speed)
    runs[(s, speed)] = (tr, phi_gc)
    print(f"{s:+.0f}   {speed:.2f}   {speed / abs(s * K0):.3f}   {rate:+.6e}   {formula:+.6e}"
          f"   {rate / formula - 1:+.4f}")
    assert np.sign(rate) == np.sign(formula) == -np.sign(s)
    if speed <= 0.04:
        assert abs(rate / formula - 1) < 0.08
"""),
    ("md", r"""
What to see: at $|v| = 0.02$ the measured drift agrees with the formula to about 1%, the
error grows roughly fourfold per doubling of $|v|$ (the $r_L^2$ correction), and $s = -1$
drifts the other way at exactly the same rate. For $s = 1$ at $\theta_0 = 0.8$ the drift is
toward decreasing $\phi$. Notebook 05 launches a quantum packet on the same torus and
follows its centroid against this guiding centre.
"""),
    ("code", """
fig = plt.figure(figsize=(13, 5))
ax = fig.add_subplot(1, 2, 1, projection="3d")
uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 50), np.linspace(0, 2 * np.pi, 100),
                     indexing="ij")
rr = R + r * np.cos(uu)
ax.plot_surface(rr * np.cos(vv), rr * np.sin(vv), r * np.sin(uu), color="0.9", alpha=0.25,
                linewidth=0)
tr, _ = runs[(1.0, 0.08)]
ax.plot(*tr.xyz.T, color="C3", lw=0.8, label="s = 1, |v| = 0.08")
ax.set_box_aspect((1, 1, 0.35))
ax.set_axis_off()
ax.legend(fontsize=8)
ax.set_title("gyration and drift on the torus R = 2, r = 1", fontsize=10)
ax2 = fig.add_subplot(1, 2, 2)
for i, ((s, speed), (tr, phi_gc)) in enumerate(runs.items()):
    ax2.plot(tr.t, tr.coords[:, 1], color=f"C{i}", lw=0.5, alpha=0.6)
    ax2.plot(tr.t, phi_gc, color=f"C{i}", lw=1.5, label=f"s = {s:+g}, |v| = {speed:g}")
ax2.set_xlabel("t")
ax2.set_ylabel("φ (thin) and guiding-centre φ (thick)")
ax2.legend(fontsize=8)
save(fig, "03_torus_drift.png")
"""),
]

# ------------------------------------------------------------------------------------- 04
NB04 = [
    ("md", r"""
# 04 — A wave packet against the Papapetrou orbit on the sphere

Launch a Gaussian packet of spin weight $s$ and the classical tangent rigid body from the
same point, with the same heading and spin, and the speed $v = \hbar k/m$. The packet,

$$\psi \propto e^{-|\xi|^2/4\Delta^2}\,e^{ik\,\xi\cdot\hat h}\,e^{is\beta},$$

(normal coordinates $\xi$ about the centre, $\beta$ the angle of the centre frame carried to
each point: the radial gauge) evolves under $\hat H = \frac{\hbar^2}{2m}D^*D$; the particle
under Papapetrou's $m\,Dv/dt = -sK\,Jv$. On the unit sphere the classical orbit is a circle
with $\cot\rho = s/(mv)$ and period $T = 2\pi m/\sqrt{m^2v^2 + s^2}$ (notebook 03).

Take $s = 5$, $k = 20$ ($\cot\rho = 1/4$), $\Delta = 0.3$. The centroid $\langle x\rangle$,
projected onto the sphere, should run round the classical circle with the classical period,
inside the packet's own spread; the mean of a classical ensemble drawn from the packet's
Wigner function follows the centroid more closely still (Ehrenfest's theorem holds for the
Liouville ensemble, not for one orbit). Quantum mechanics adds what no orbit has: the exact
levels $E_l = \frac12(l(l+1) - s^2)$ make $e^{-iE_l t}$ the same phase $e^{i\pi s^2}$ for every
$l$ at $t = 2\pi$, so the spreading packet reassembles exactly (a revival).

`curvedspin.quantum.semiclassical.compare` runs the pair: exact propagation in the azimuthal
eigenbasis (`axisym`), the Papapetrou orbit (DOP853), and the Wigner ensemble.
"""),
    ("code", header(stdlib=("import math",),
                    local=("from curvedspin import AxisymExact, axisym_m_max, compare, "
                           "packet_at_points, sphere",)) + """
S2 = sphere(1.0)
s, k, width = 5, 20.0, 0.3
at, heading = (math.pi / 2, 0.0), math.pi / 2        # on the equator, heading east
T = 2 * math.pi / math.sqrt(k**2 + s**2)
rho = math.atan2(k, s)
print(f"classical circle: cot(rho) = s/(m v) = {s / k:g}, rho = {rho:.6f}, T = {T:.6f}")
"""),
    ("code", """
turns = 1.5 if FAST else 3.0
runs = {}
for spin in (s, -s):
    runs[spin] = compare(S2, spin=spin, at=at, heading=heading, wavenumber=k, width=width,
                         t_end=turns * T, samples=int(120 * turns) + 1,
                         ensemble=200 if FAST else 2000, snapshots=1)
c = runs[s]
print(f"max distance to the orbit over the first period   {c.max_distance_first_period:.4f}")
print(f"max distance to the ensemble mean (first period)   "
      f"{c.max_distance_ensemble_first_period:.4f}")
print(f"initial spread of the packet                        {c.spread[0]:.4f}")
print(f"period: quantum {c.period_quantum:.6f}   classical {c.period_classical:.6f}   "
      f"2 pi / sqrt(k^2 + s^2) = {T:.6f}")
print(f"Ehrenfest time (distance > spread)                  {c.ehrenfest_time}")
assert c.max_distance_first_period <= 0.08
assert abs(c.period_quantum / T - 1) < 0.01
assert abs(c.period_classical / T - 1) < 1e-9
# the ensemble mean is a Monte-Carlo estimate (noise ~ spread / sqrt(members))
assert c.max_distance_ensemble_first_period < 0.5 * c.max_distance_first_period
"""),
    ("md", r"""
## The sense of rotation

For $s > 0$ the orbit turns clockwise seen from outside (notebook 03), for $s < 0$
counter-clockwise. The quantum centroid must agree: a sign error in the connection, the packet
or the propagator would reverse it.
"""),
    ("code", """
def sense(xyz, t, centre):
    v = np.gradient(xyz, t, axis=0)
    return int(np.sign(np.mean(np.cross(xyz, v) @ centre)))


for spin, run in runs.items():
    first = run.t < run.period_classical
    centre = run.classical_xyz[first].mean(axis=0)
    centre /= np.linalg.norm(centre)
    q, cl = sense(run.quantum_xyz, run.t, centre), sense(run.classical_xyz, run.t, centre)
    print(f"s = {spin:+d}: quantum {q:+d}, classical {cl:+d}  (+1 counter-clockwise from outside)")
    assert q == cl == -int(np.sign(spin))
"""),
    ("code", """
# azimuthal-equidistant map about the circle's centre n: radius = angle from n
n_c = c.classical_xyz[c.t < c.period_classical].mean(axis=0)
n_c /= np.linalg.norm(n_c)
e1 = c.classical_xyz[0] - (c.classical_xyz[0] @ n_c) * n_c
e1 /= np.linalg.norm(e1)
e2 = np.cross(n_c, e1)


def polar(xyz):
    return np.arctan2(xyz @ e2, xyz @ e1), np.arccos(np.clip(xyz @ n_c, -1, 1))


fig = plt.figure(figsize=(13, 5.2))
ax = fig.add_subplot(1, 2, 1, projection="polar")
dens = c.density[-1]
keep = dens > 0.02 * dens.max()
ax.scatter(*polar(c.density_xyz[keep]), c=dens[keep], s=1, cmap="Greys", alpha=0.5)
ax.plot(*polar(c.classical_xyz), "k-", lw=1.2, label="Papapetrou orbit")
ax.plot(*polar(c.quantum_xyz), "C3.", ms=3, label="quantum centroid (projected)")
ax.plot(*polar(c.ensemble_xyz), "C0--", lw=1, label="ensemble mean")
ax.set_rmax(1.8)
ax.set_title(f"s = {s}, k = {k:g}, Δ = {width}; radius: angle from the circle's centre\\n"
             f"(grey: |ψ|² at t = {c.t[-1]:.3f})", fontsize=9)
ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(-0.15, -0.12))
ax2 = fig.add_subplot(1, 2, 2)
ax2.plot(c.t / T, c.distance, label="|centroid − orbit|")
ax2.plot(c.t / T, c.distance_ensemble, label="|centroid − ensemble mean|")
ax2.plot(c.t / T, c.spread, "k:", label="spread of the packet")
ax2.axhline(0.08, color="0.6", lw=0.6)
ax2.set_xlabel("t / T")
ax2.set_ylabel("chordal distance")
ax2.legend(fontsize=8)
save(fig, "04_packet_on_circle.png")
"""),
    ("md", r"""
## The revival at $T = 2\pi$

Between the classical returns the packet spreads along the circle (at $\hbar/(m\Delta)$) and
its overlap with the initial state decays. At $t = 2\pi$ every level has the phase
$e^{-iE_l 2\pi} = e^{i\pi s^2}$ ($l(l+1)$ is even), so $\langle\psi(0)|\psi(2\pi)\rangle =
e^{i\pi s^2} = -1$ for $s = 5$: the packet is back, exactly. (Half-integer spin needs $4\pi$.)
"""),
    ("code", """
m_max = axisym_m_max(S2, s, at, k, width)


def state(T_, P_):
    E = S2.frame_vectors_at(T_, P_)
    n = np.cross(E[..., 0], E[..., 1])
    return packet_at_points(S2, s, at, heading, k, width, S2.embed(T_, P_).reshape(-1, 3),
                            E[..., 0].reshape(-1, 3), n.reshape(-1, 3)).reshape(T_.shape)


ex = AxisymExact(S2, s, state, m_max=m_max, resolution=64)
times = np.linspace(0, 2 * np.pi + 0.4, 3000 if FAST else 20000)
overlap = np.array([ex.overlap(t) for t in times])
o2pi = ex.overlap(2 * np.pi)
print(f"<psi(0)|psi(2 pi)> = {o2pi.real:+.10f} {o2pi.imag:+.1e}i   (e^(i pi s^2) = "
      f"{math.cos(math.pi * s * s):+.0f})")
print(f"|<psi(0)|psi(T)>| at the first classical return: {abs(ex.overlap(c.period_quantum)):.4f}")
print(f"projection loss of the azimuthal blocks: {ex.projection_loss:.1e}")
assert abs(o2pi - np.exp(1j * math.pi * s * s)) < 1e-6

fig, ax = plt.subplots(figsize=(9, 3.8))
ax.plot(times, np.abs(overlap), lw=0.6)
for n in range(1, int(times[-1] / T) + 1):
    ax.axvline(n * T, color="0.85", lw=0.5, zorder=0)
ax.axvline(2 * np.pi, color="C3", ls="--", lw=1, label="t = 2π")
ax.set_xlabel("t   (grey: multiples of the classical period)")
ax.set_ylabel("|⟨ψ(0)|ψ(t)⟩|")
ax.legend()
save(fig, "04_revival.png")
"""),
    ("md", r"""
What to see: over the first period the centroid stays within $0.08$ of the classical point
(its projected mean falls slightly inside the circle because the packet spreads along the
orbit), the two senses of rotation agree for both signs of $s$, the quantum return time
matches $2\pi/\sqrt{k^2 + s^2}$ to better than 1% (it is slightly shorter: the packet's
energy $\langle H\rangle$ exceeds $k^2/2$), and the ensemble mean follows the centroid far more
closely than the single orbit does — after the first turn the distance to the orbit keeps
growing, the distance to the ensemble does not. By the stated criterion (distance above the
spread) the Ehrenfest time lies beyond this run: the spread grows faster than the distance.
The overlap decays within a few turns, fluctuates (partial revivals), and comes back to
modulus one at $t = 2\pi$.
"""),
]

# ------------------------------------------------------------------------------------- 05
NB05 = [
    ("md", r"""
# 05 — The torus: a packet drifting with the guiding centre

On the torus $R = 2$, $r = 1$ the field $B = K = \cos\theta/(r(R + r\cos\theta))$ is
non-uniform. A spinning particle gyrates with the cyclotron frequency $\omega_c = sK/m$ on a
circle of radius $r_L = m|v|/|sK|$, and the circle's centre drifts along the level lines of
$K$ — here along $\phi$ — at the $\nabla B$ drift velocity (notebook 03)

$$v_d = \frac{m|v|^2}{2sK^2}\,J\nabla K .$$

The semiclassical regime needs a large spin: a gyration radius well under $r$, and a gyration
energy of several $\hbar\omega_c$. We take $s = 200$, $k = 20$, starting at $\theta_0 = 0.8$
(where $K = 0.258$, so $\hbar\omega_c = 52$ against $mv^2/2 = 200$, $r_L = 0.39$), heading
along $e_1$ (poloidally), with the width $\Delta = 0.14 \approx 1/\sqrt{sK}$, the magnetic
length (a coherent state of the local Landau problem). The exact azimuthal-block propagator
makes the run cheap.

Two things to watch. The packet's centroid drifts along $\phi$ with the guiding centre; but
the gyration frequency $sK$ varies across the packet, so the packet smears round its gyration
circle within about one turn, and its centroid then stops gyrating while the single orbit
keeps on: that is where the two part. The mean of a classical ensemble drawn from
the packet's Wigner function smears the same way, and stays with the quantum centroid.
"""),
    ("code", header(stdlib=("import math",),
                    local=("from curvedspin import compare, drift_rate, grad_curvature_drift, "
                           "initial_velocity, integrate, torus",)) + """
T2 = torus(2.0, 1.0)
R, r = 2.0, 1.0
s, k, width, theta0 = 200, 20.0, 0.14, 0.8
K0 = math.cos(theta0) / (r * (R + r * math.cos(theta0)))
print(f"K(theta0) = {K0:.4f}   magnetic length 1/sqrt(sK) = {1 / math.sqrt(s * K0):.4f}   "
      f"r_L = {k / (s * K0):.4f}   gyration period = {2 * math.pi / (s * K0):.4f}   "
      f"(mv^2/2) / (hbar omega_c) = {k**2 / 2 / (s * K0):.2f}")
"""),
    ("code", """
t_end = 1.0                        # about eight gyrations
c = compare(T2, spin=s, at=(theta0, 0.0), heading=0.0, wavenumber=k, width=width,
            t_end=t_end, samples=101 if FAST else 401, ensemble=1000 if FAST else 4000,
            snapshots=1)                                       # the ensemble is cheap
print(f"projection loss of the azimuthal blocks: {c.info.get('projection_loss', float('nan')):.1e}")

# the classical guiding centre x - (m / sK) J v, sampled like the comparison
tr = integrate(T2, [theta0, 0.0], initial_velocity(0.0, k), s, t_end, samples=len(c.t),
               form="papapetrou")
th, ph = tr.coords.T
v1, v2 = tr.velocity.T
K = np.asarray(T2.gaussian_curvature_at(th, ph))
theta_gc = th + v2 / (s * K) / r
phi_gc = ph - v1 / (s * K) / (R + r * np.cos(th))
gc_xyz = np.asarray(T2.embed(theta_gc, phi_gc)).reshape(-1, 3)
tm = float(theta_gc.mean())
formula = grad_curvature_drift(T2, [tm, 0.0], s, k)[1] / (R + r * math.cos(tm))

rates = {"quantum centroid": drift_rate(c.t, c.quantum_xyz),
         "classical orbit": drift_rate(c.t, c.classical_xyz),
         "classical guiding centre": drift_rate(c.t, gc_xyz),
         "ensemble mean": drift_rate(c.t, c.ensemble_xyz),
         "formula v_d (at mean theta_gc)": formula}
for name, rate in rates.items():
    print(f"d phi / dt   {name:32s} {rate:+.4f}")
q, cl, ens = rates["quantum centroid"], rates["classical orbit"], rates["ensemble mean"]
print(f"quantum / single orbit = {q / cl:.3f}    quantum / ensemble = {q / ens:.3f}")
assert np.sign(q) == np.sign(cl) == np.sign(formula)
assert abs(q / cl - 1) < 0.2
assert abs(q / ens - 1) < 0.1          # Monte-Carlo noise of 1000 members: a few per cent
"""),
    ("md", r"""
The drift rates agree in sign and, within the stated 20%, in size. The single orbit drifts
slightly faster than the packet: the packet's spread in position and momentum samples drift
velocities $\propto |v|^2/K^2$ over a range of $K$ and $|v|$, and the mean of those is lower
than the value at the centre; the Wigner ensemble, which carries the same spread, accounts
for most of the difference. The guiding-centre formula is its small-$r_L$ limit; here
$r_L/r \approx 0.4$, so it is only indicative.

## Where the two part
"""),
    ("code", """
r_L = k / (s * K0)
part = np.flatnonzero(c.distance > 0.5 * r_L)
t_part = float(c.t[part[0]]) if part.size else None
print(f"distance to the single orbit first exceeds r_L / 2 = {0.5 * r_L:.3f} at t = {t_part}"
      f"  ({t_part / (2 * math.pi / (s * K0)):.1f} gyrations)" if t_part else "")
print(f"max distance to the ensemble mean over the run: {np.max(c.distance_ensemble):.4f}"
      f"   (to the single orbit: {np.max(c.distance):.4f})")
print(f"Ehrenfest time (distance > spread): {c.ehrenfest_time}")
assert np.max(c.distance_ensemble) < 0.5 * np.max(c.distance)


def chart(xyz):
    rho = np.hypot(xyz[:, 0], xyz[:, 1])
    return np.unwrap(np.arctan2(xyz[:, 1], xyz[:, 0])), np.arctan2(xyz[:, 2], rho - R)


fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
ax = axes[0]
for xyz, style, label in ((c.classical_xyz, "k-", "single orbit"),
                          (gc_xyz, "k--", "its guiding centre"),
                          (c.quantum_xyz, "C3.", "quantum centroid (projected)"),
                          (c.ensemble_xyz, "C0-", "ensemble mean")):
    ax.plot(*chart(xyz), style, lw=1, ms=3, label=label)
ax.set_xlabel("φ")
ax.set_ylabel("θ")
ax.set_title(f"torus R = 2, r = 1: s = {s}, k = {k:g}, Δ = {width}", fontsize=10)
ax.legend(fontsize=8)
ax = axes[1]
ax.plot(c.t, c.distance, label="|centroid − orbit|")
ax.plot(c.t, c.distance_ensemble, label="|centroid − ensemble mean|")
ax.plot(c.t, c.spread, "k:", label="spread of the packet")
ax.axhline(r_L, color="0.6", lw=0.6, label="r_L")
ax.set_xlabel("t")
ax.legend(fontsize=8)
save(fig, "05_torus_drift.png")
"""),
    ("code", """
fig = plt.figure(figsize=(7, 5))
ax = fig.add_subplot(projection="3d")
dens = c.density[-1]
keep = dens > 0.02 * dens.max()
uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 40), np.linspace(0, 2 * np.pi, 80),
                     indexing="ij")
ax.plot_surface((R + r * np.cos(uu)) * np.cos(vv), (R + r * np.cos(uu)) * np.sin(vv),
                r * np.sin(uu), color="0.9", alpha=0.15, linewidth=0)
ax.scatter(*c.density_xyz[keep].T, c=dens[keep], s=1, cmap="viridis")
ax.plot(*c.quantum_xyz.T, "C3-", lw=1.5, label="quantum centroid")
ax.plot(*c.classical_xyz.T, "k-", lw=0.6, label="single orbit")
ax.set_box_aspect((1, 1, 0.35))
ax.set_axis_off()
ax.view_init(elev=40, azim=-60)
ax.set_title(f"|ψ|² at t = {c.t[-1]:g}", fontsize=10)
ax.legend(fontsize=8)
save(fig, "05_torus_packet.png")
"""),
    ("md", r"""
What to see: within the first gyration the centroid already falls off the single orbit (the
distance passes $r_L/2$ after about 0.6 gyrations, then oscillates with the gyration and
grows): the gyration phase dephases across the packet, because $\omega_c = sK/m$ changes by a
factor two over the orbit ($\theta$ from 0.45 to 1.25). The packet then spreads into a band
round the tube (spread $\approx 2$ by $t = 1$); its centroid in $\mathbb R^3$ moves toward the
tube's core, so the $\theta$ of the projected centroid stops meaning much. Its azimuth still
drifts with the guiding centre: the rate agrees in sign and within 20% with the single
orbit's, and within a few per cent with that of the Wigner ensemble, which spreads the same
way (the distance to the ensemble mean stays below 0.1 throughout). By the criterion
"distance exceeds spread" there is no Ehrenfest time in this run — the spread outruns the
distance; the breakdown that matters is the loss of the gyration phase, not of the drift.
"""),
]

# ------------------------------------------------------------------------------------- 06
NB06 = [
    ("md", r"""
# 06 — The semiclassical limit

In units of the sphere ($R = m = 1$) the classical orbit depends only on the ratio
$s/(mv) = \cot\rho$ with $v = \hbar k/m$, while the wave packet knows $\hbar$ separately:
its minimum spread along the orbit grows at $\hbar/(m\Delta)$. Decreasing $\hbar$ at fixed
orbit is the same as increasing $k$ and $s$ together at fixed $s/k$, and the width that keeps
the packet narrowest over a period scales as $\Delta \propto \sqrt{\hbar} \propto 1/\sqrt k$.
So along the ladder

$$(k, s, \Delta) = (20, 5, 0.3) \to (40, 10, 0.3/\sqrt2) \to (80, 20, 0.15) \to \dots$$

the same circle ($\cot\rho = 1/4$) is traced by ever sharper packets, and the distance between
the quantum centroid and the classical point should shrink: by the issue's acceptance
criterion at least a factor 2 for the factor 4 in $k$ (a classical-ensemble estimate gives
about 4, i.e. distance $\propto \hbar$).

The spectrum has its own semiclassical limit: Einstein–Brillouin–Keller quantisation of the
classical actions, $J_\theta = \hbar(n + \frac12)$, $J_\phi = \hbar m$.
"""),
    ("code", header(stdlib=("import math",),
                    local=("from curvedspin import EBK_SPHERE_SHIFT, compare, compare_levels, "
                           "ebk_sphere_levels, sphere, sphere_levels, spheroid",)) + """
S2 = sphere(1.0)
"""),
    ("code", """
# fast mode: the acceptance pair only (the k = 80 packet is the expensive one). The ladder
# starts at k = 20: below it the width (0.42 at k = 10) exceeds the R/8 up to which the
# normal-coordinate packet of curvedspin.quantum.packets is accurate.
ladder = [(20, 5), (80, 20)] if FAST else [(20, 5), (40, 10), (80, 20), (160, 40)]
rows = []
print("   k      s     width   max distance   ensemble    spread(0)   T_q / T - 1")
for k, s in ladder:
    width = 0.3 * math.sqrt(20 / k)
    T = 2 * math.pi / math.sqrt(k**2 + s**2)
    c = compare(S2, spin=s, at=(math.pi / 2, 0.0), heading=math.pi / 2, wavenumber=k,
                width=width, t_end=1.1 * T, samples=111, ensemble=1000)
    rows.append((k, s, width, c.max_distance_first_period,
                 c.max_distance_ensemble_first_period, c.spread[0], c.period_quantum / T - 1))
    print(f"{k:4g}   {s:4g}   {width:.4f}   {rows[-1][3]:.5f}        {rows[-1][4]:.5f}"
          f"     {rows[-1][5]:.4f}      {rows[-1][6]:+.2e}")
k_, s_, w_, dist, dens, spread0, dT = map(np.array, zip(*rows, strict=True))
slope = np.polyfit(np.log(k_), np.log(dist), 1)[0]
ratio = dist[k_ == 20][0] / dist[k_ == 80][0]
print(f"distance ~ k^{slope:.2f};  (k, s) x 4 from (20, 5): distance / {ratio:.2f}")
assert ratio >= 2, "the semiclassical limit: the distance must shrink"
assert np.all(np.diff(np.abs(dT)) < 0), "the quantum period approaches the classical one"
"""),
    ("code", """
fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
ax = axes[0]
ax.loglog(k_, dist, "o-", label=f"|centroid − orbit| (slope {slope:.2f})")
ax.loglog(k_, dens, "s-", label="|centroid − ensemble mean|")
ax.loglog(k_, dist[0] * k_[0] / k_, "k--", lw=0.8, label="∝ 1/k ∝ ħ")
ax.set_xlabel("k   (s = k/4, Δ = 0.3 (20/k)^½)")
ax.set_ylabel("max distance over the first period")
ax.legend(fontsize=8)
ax = axes[1]
ax.loglog(k_, np.abs(dT), "o-")
ax.set_xlabel("k")
ax.set_ylabel("|T_quantum / T_classical − 1|")
fig.suptitle("the same classical circle (cot ρ = 1/4), decreasing ħ", fontsize=10)
save(fig, "06_distance_vs_hbar.png")
"""),
    ("md", r"""
## EBK levels on the sphere

The classical particle on the unit sphere (a charge $s$ in the monopole field $B = K = 1$)
has the azimuthal action $J_\phi = \hbar m$ and the meridian action
$J_\theta = J - \frac{\hbar}{2}(|m + s| + |m - s|)$, with $J$ the total angular momentum.
EBK ($J_\theta = \hbar(n + \frac12)$, two turning points) gives $J = \hbar(l + \frac12)$ and

$$E_{\rm EBK} = \frac{\hbar^2}{2mR^2}\Bigl((l + \tfrac12)^2 - s^2\Bigr)
= E_{\rm exact} + \frac{\hbar^2}{8mR^2},$$

a constant shift, the Langer term: $l(l+1) = (l + \frac12)^2 - \frac14$. The degeneracies
$2l + 1$ come out right. `bohr_sommerfeld_levels` quantises the numerical meridian action of
each azimuthal block, $J(E) = \frac1\pi\int\sqrt{2m(E - V_m)}\,\sqrt{g_{tt}}\,dt$ with
$V_m = \frac{\hbar^2}{2m}(m - s\omega_\phi)^2/\rho^2$, and reproduces the same shift.
"""),
    ("code", """
fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
for i, s in enumerate((0, 1, 2, 5)):
    exact = np.array([lev.energy for lev in sphere_levels(s, 8)])
    ebk = ebk_sphere_levels(s, 8)
    shift = ebk - exact
    blocks = compare_levels(S2, s, [s, s + 2], 4)
    bs_shift = max(float(np.max(np.abs(bs - ex - EBK_SPHERE_SHIFT))) for bs, ex in
                   blocks.values())
    print(f"s = {s}: E_EBK - E_exact = {np.round(shift, 12).tolist()}   "
          f"Bohr-Sommerfeld blocks: |shift - 1/8| <= {bs_shift:.1e}")
    assert np.allclose(shift, EBK_SPHERE_SHIFT, rtol=0, atol=1e-12) and EBK_SPHERE_SHIFT == 1 / 8
    assert bs_shift < 1e-3            # quadrature of the action on 4096 samples
    ls = abs(s) + np.arange(8)
    axes[0].plot(ls, exact, "o", color=f"C{i}", label=f"s = {s}: exact")
    axes[0].plot(ls, ebk, "_", ms=14, color=f"C{i}")
    axes[1].plot(ls, shift, "o-", color=f"C{i}", label=f"s = {s}")
axes[0].set_xlabel("l")
axes[0].set_ylabel("E   (dots exact, bars EBK)")
axes[0].legend(fontsize=8)
axes[1].axhline(1 / 8, color="k", ls="--", lw=0.8)
axes[1].set_ylim(0, 0.25)
axes[1].set_xlabel("l")
axes[1].set_ylabel("E_EBK − E_exact   (dashed: ħ²/8mR²)")
axes[1].legend(fontsize=8)
save(fig, "06_ebk_sphere.png")
"""),
    ("md", r"""
## Bohr–Sommerfeld on a spheroid

On the oblate spheroid ($a = 1$, $c = \frac12$) there is no closed formula. Per azimuthal
block the Bohr–Sommerfeld levels approach the exact (`axisym`) ones up the ladder: the
relative error falls as the action grows — not monotonically, from tens of per cent at
$n = 0$ to a few tenths of a per cent at $n = 5$ — as it must for a correction that is a
shrinking fraction of the level.
"""),
    ("code", """
M = spheroid(1.0, 0.5)
count = 6 if FAST else 10
levels = compare_levels(M, 1, [0, 1, 3], count)
fig, ax = plt.subplots(figsize=(6.5, 4.2))
for i, (m, (bs, exact)) in enumerate(levels.items()):
    rel = np.abs(bs - exact) / exact
    ax.semilogy(np.arange(count), rel, "o-", color=f"C{i}", label=f"block m = {m:g}")
    print(f"m = {m:g}: relative error {np.array2string(rel, precision=4)}")
    assert rel[-1] < rel[0] and rel[-1] < 0.02
ax.set_xlabel("n (meridian quantum number)")
ax.set_ylabel("|E_BS − E_axisym| / E_axisym")
ax.set_title("oblate spheroid a = 1, c = 1/2, s = 1", fontsize=10)
ax.legend(fontsize=8)
save(fig, "06_bohr_sommerfeld_spheroid.png")
"""),
    ("md", r"""
What to see: at fixed orbit the distance between the quantum centroid and the classical point
falls with $\hbar$ — by 2.7 from $(20, 5)$ to $(80, 20)$, i.e. about $k^{-0.7}$, steepening
toward $k^{-0.9}$ at $k = 160$ — the quantum return time converges to
the classical period (its deficit halves from $0.8\%$ to $0.4\%$ over the same step), and the
ensemble mean is closer still and converges much faster (the single-orbit distance is a
spreading effect the ensemble carries, what remains is the $O(\hbar^2)$ Moyal correction and
sampling noise). On the spectrum side EBK on the sphere is exact up to the constant
$\hbar^2/(8mR^2)$, and on the spheroid the Bohr–Sommerfeld error shrinks up each block's
ladder.
"""),
]

# ------------------------------------------------------------------------------------- 07
NB07 = [
    ("md", r"""
# 07 — Spin $j$ on the three-sphere and the Berger spheres

In three dimensions the spin of a tangent rigid body is no longer a single charge: the
wave function has $2j+1$ components in an orthonormal frame $E_a$, and the frame's
Levi-Civita connection acts on them through the spin-$j$ generators $J_d$,

$$D_a\psi = E_a\psi - \tfrac{i}{2}\,\Gamma_{abc}\,\Sigma^{bc}\psi, \qquad
\Gamma_{abc} = g(\nabla_{E_a}E_b, E_c), \qquad \Sigma^{bc} = \varepsilon_{bcd}J_d,$$

which is the paper's $\hat P_a = -iD_a$ with its $\gamma_{abc} = -\Gamma_{abc}$ and
$\hat S^{bc} = \Sigma^{bc}/2$. curvedspin solves $\hat H = \frac{\hbar^2}{2m}\nabla^*\nabla$,
$\nabla^*\nabla = -\sum_a D_aD_a$ on a unimodular group ($\hbar = m = 1$ below: $E = \lambda/2$
for the eigenvalues $\lambda$ of $\nabla^*\nabla$).

$S^3 = SU(2)$ has the left-invariant fields $X_a$ with $[X_a, X_b] = 2\varepsilon_{abc}X_c$.
The Berger sphere of radius $R$ and squashing $\varepsilon$ is
$g = R^2(\sigma_1^2 + \sigma_2^2 + \varepsilon^2\sigma_3^2)$, frame $E_a = c_aX_a$ with
$c = (1, 1, 1/\varepsilon)/R$: the Hopf fibres are scaled by $\varepsilon$, and
$\varepsilon = 1$ is the round sphere. By Peter–Weyl the matrix coefficients of the spin-$a$
representations span the functions on $SU(2)$, so $\nabla^*\nabla$ splits into finite Hermitian
blocks of size $(2a+1)(2j+1)$, each eigenvalue $(2a+1)$-fold: an exact spectral method (the
`spectral` method of `curvedspin.solve_space`), as the azimuthal blocks are on surfaces of
revolution. On the round sphere

$$\lambda = \frac{2a(a+1) + 2b(b+1) - j(j+1)}{R^2}, \qquad b \in a\otimes j, \qquad
\text{multiplicity } (2a+1)(2b+1),$$

and on the Berger sphere, for $j = 0$,
$\lambda = [4a(a+1) + 4(\varepsilon^{-2} - 1)m^2]/R^2$, $m = -a, \dots, a$, each $(2a+1)$-fold.
This notebook checks the spectral method against both, checks $j = \tfrac12$ against the Dirac
operator through the Lichnerowicz formula, and measures the second-order convergence of the
finite-volume `grid` on a Berger sphere, where the spectral levels are the reference.
"""),
    ("code", header(local=("import curvedspin as cs",)) + '''
K = 40                    # levels per spectrum
'''),
    ("md", r"""
## The round $S^3$: $j = 0, \tfrac12, 1, \tfrac32$

`cs.spectrum("s3", spin=j)` dispatches to `solve_space` (method `auto` is `spectral` on
$S^3$); its multiplets are compared with `cs.s3_levels`. For $j = 0$ the levels are
$l(l+2)/2$ with $l = 2a$ and multiplicity $(l+1)^2$; for $j = \tfrac12$ the pairs
$(a, b) = (0, \tfrac12), (\tfrac12, 0)$ give the ground level $\lambda = \tfrac34$, four-fold.
"""),
    ("code", '''
spins = ["0", "1/2", "1", "3/2"]
s3 = {j: cs.spectrum("s3", spin=j, k=K) for j in spins}
for j, res in s3.items():
    exact = cs.s3_levels(j, K) / 2                       # E = λ/2
    err = float(np.max(np.abs(res.energies - exact)))
    got = [(m.energy, m.multiplicity) for m in res.multiplets][:-1]   # the top may be cut
    want = [m.multiplicity for m in cs.group_multiplets(exact, 1e-9)][:-1]
    print(f"j = {j:>3} ({res.method}, {res.info['components']} components): "
          f"max |E - E_exact| = {err:.1e}")
    print("    E (multiplicity): " + ", ".join(f"{e:.4f} ({n})" for e, n in got))
    assert res.info["dimension"] == 3 and err < 1e-12
    assert [n for _, n in got] == want[:len(got)]

fig, ax = plt.subplots(figsize=(7, 4.5))
for i, (j, res) in enumerate(s3.items()):
    for m in res.multiplets[:-1]:
        ax.hlines(m.energy, i - 0.3, i + 0.3, color=f"C{i}")
        ax.annotate(str(m.multiplicity), (i + 0.32, m.energy), fontsize=7, va="center",
                    color=f"C{i}")
    exact = cs.s3_levels(j, K) / 2
    ax.plot(np.full(len(exact), i), exact, "k.", ms=3)
ax.set_xticks(range(len(spins)), [f"j = {j}" for j in spins])
ax.set_ylabel("E")
ax.set_title("unit S³: spectral multiplets (bars, with multiplicity) and s3_levels / 2 (dots)",
             fontsize=10)
save(fig, "07_s3_levels.png")
'''),
    ("md", r"""
## Lichnerowicz for $j = \tfrac12$

A spin-$\tfrac12$ field is a spinor, and the Dirac operator $\mathcal D = i\sigma^aD_a$ obeys
$\mathcal D^2 = \nabla^*\nabla + \mathrm{scal}/4$. On the unit $S^3$ the Dirac eigenvalues are
$\pm(k + \tfrac32)$, $k = 0, 1, \dots$, each sign $(k+1)(k+2)$-fold, and
$\mathrm{scal} = 6$, so

$$\lambda = \bigl(k + \tfrac32\bigr)^2 - \tfrac32, \qquad
E = \tfrac12\bigl(k + \tfrac32\bigr)^2 - \tfrac34, \qquad \text{multiplicity } 2(k+1)(k+2):$$

$E = 0.375\ (4),\ 2.375\ (12),\ 5.375\ (24),\ 9.375\ (40),\ 14.375\ (60),\ 20.375\ (84)$.
`cs.peter_weyl_spectrum` gives the same blocks without sampling the eigenfunctions, so it
reaches the 224 states of these six levels at no cost.
"""),
    ("code", '''
k = np.arange(6)
dirac = k + 1.5
mult = 2 * (k + 1) * (k + 2)
lich = dirac**2 / 2 - 0.75
pw = cs.peter_weyl_spectrum("1/2", int(mult.sum()))
levels = pw.multiplets()
for kk, (E, n), e, m in zip(k, levels, lich, mult, strict=True):
    print(f"k = {kk}: E = {E:.12f}   (k + 3/2)^2/2 - 3/4 = {e:.12f}   "
          f"multiplicity {n:3d} (2(k+1)(k+2) = {m})")
    assert abs(E - e) < 1e-12 and n == m
'''),
    ("md", r"""
## Berger spheres

For $j = 0$ the levels split with $m^2$, the fibre momentum: squashing the fibres
($\varepsilon < 1$) raises the states with $m \ne 0$, stretching them lowers them. For
$j = \tfrac12$ the Dirac spectrum of the Berger sphere is known in closed form (Hitchin 1974,
Bär 1992; $R = 1$):

$$\tfrac{\varepsilon}{2} + \tfrac{p}{\varepsilon}\ \ (2p\text{-fold}), \qquad
\tfrac{\varepsilon}{2} \pm \sqrt{4pq + (p - q)^2/\varepsilon^2}\ \ ((p+q)\text{-fold}),
\qquad p, q = 1, 2, \dots,$$

and the Berger scalar curvature is $\mathrm{scal} = (8 - 2\varepsilon^2)/R^2$. So
$\mathcal D^2 - \nabla^*\nabla$ must be the same constant $(8 - 2\varepsilon^2)/4$ for every
level: $1.875$, $1.68$ and $0.875$ for $\varepsilon = 0.5, 0.8, 1.5$. (The library checks the
same identity block by block with its own Dirac matrices; here only the closed formula and the
levels of `cs.spectrum` enter.)
"""),
    ("code", '''
def berger_dirac_squared(eps, count, top=40):
    """The count lowest squares of the Dirac eigenvalues on the Berger sphere (R = 1), with
    multiplicity (the closed formula above; p, q < top covers the lowest few hundred)."""
    vals, mult = [], []
    for p in range(1, top):
        vals.append(eps / 2 + p / eps)
        mult.append(2 * p)
        for q in range(1, top):
            r = np.sqrt(4 * p * q + (p - q) ** 2 / eps**2)
            vals += [eps / 2 + r, eps / 2 - r]
            mult += [p + q, p + q]
    return np.sort(np.repeat(np.square(vals), mult))[:count]


epsilons = (0.5, 0.8, 1.5)
for eps in epsilons:
    scalar = cs.spectrum("berger", params={"eps": eps}, spin=0, k=K)
    err0 = np.max(np.abs(scalar.energies - cs.berger_scalar_levels(K, eps=eps) / 2))
    spinor = cs.spectrum("berger", params={"eps": eps}, spin="1/2", k=K)
    shift = berger_dirac_squared(eps, K) - 2 * spinor.energies     # D² − ∇*∇, level by level
    scal = 8 - 2 * eps**2
    dev = float(np.max(np.abs(shift - scal / 4)))
    print(f"eps = {eps}: j = 0: max |E - E_exact| = {err0:.1e};  j = 1/2: D^2 - lambda = "
          f"{np.mean(shift):.12f} = scal/4 = {scal / 4:.4f} (max deviation {dev:.1e})")
    print("    j = 0:   " + ", ".join(f"{m.energy:.4f} ({m.multiplicity})"
                                       for m in scalar.multiplets[:6]))
    print("    j = 1/2: " + ", ".join(f"{m.energy:.4f} ({m.multiplicity})"
                                       for m in spinor.multiplets[:6]))
    assert err0 < 1e-12 and dev < 1e-11

# the lowest levels against eps: lines from the closed formulas, dots from the Peter-Weyl blocks
fine = np.linspace(0.4, 1.6, 121)
dots = np.linspace(0.4, 1.6, 13)
count = 24
fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
formulas = {"0": lambda e: cs.berger_scalar_levels(count, eps=e) / 2,
            "1/2": lambda e: (berger_dirac_squared(e, count) - (8 - 2 * e**2) / 4) / 2}
for ax, (j, formula) in zip(axes, formulas.items(), strict=True):
    ax.plot(fine, np.array([formula(e) for e in fine]), "k-", lw=0.6)
    ax.plot(dots, np.array([cs.peter_weyl_spectrum(j, count, eps=e).energies for e in dots]),
            "C0o", ms=3)
    for eps in epsilons:
        ax.axvline(eps, color="0.8", lw=0.6)
    ax.set_xlabel("ε")
    ax.set_title(f"Berger sphere R = 1, j = {j}: {count} lowest states", fontsize=10)
axes[0].set_ylabel("E   (lines: closed formulas; dots: Peter–Weyl blocks)")
axes[0].set_ylim(0, 8)
save(fig, "07_berger_levels.png")
'''),
    ("md", r"""
## The grid: second order, block by block

The `grid` method is a finite-volume discretisation on the Hopf chart
$(\eta, \xi_1, \xi_2) \in [0, \pi/2] \times [0, 2\pi)^2$ of the Berger metric, with SU(2)
parallel transports on the edges and corner cross terms for the off-diagonal
$g_{\xi_1\xi_2} = R^2(\varepsilon^2 - 1)\cos^2\eta\sin^2\eta$ (a positivity certificate is
computed for every grid: `info["positivity_margin"]` must exceed 1). Neither metric nor frame
depends on $\xi_1$, $\xi_2$, so the discrete operator commutes with shifts along both: Bloch's
theorem splits it exactly into one block per pair of wave numbers
(`info["reduced_axes"]`), each a problem on the $\eta$ line, and only the blocks a proven
lower bound cannot exclude are solved. The ladder below on $\varepsilon = 0.5$, $j = 1$ (whose
levels have no closed formula: the spectral ones are the reference) compares the 30 lowest
levels; $h \propto \mathrm{dof}^{-1/3}$.
"""),
    ("code", '''
berger = {"eps": 0.5}
ref = cs.spectrum("berger", params=berger, spin=1, method="spectral", k=30)
ladder = (8, 16, 32, 64) if FAST else (8, 16, 32, 64, 128)
rungs = {}
for n in ladder:
    res = cs.spectrum("berger", params=berger, spin=1, method="grid", resolution=n, k=30)
    rungs[n] = res
    err = np.abs(res.energies - ref.energies) / ref.energies
    print(f"N = {n:2d}: cells {res.info['shape']}, {res.dof:>9,} unknowns, Bloch axes "
          f"{res.info['reduced_axes']} ({res.info['blocks_solved']} of {res.info['blocks']} "
          f"blocks solved), margin {res.info['positivity_margin']:.3f}, "
          f"{res.timings['total_s']:.1f} s: max rel. error {err.max():.3e}")
    assert res.info["positivity_margin"] > 1 and res.info["reduced_axes"] == [1, 2]
dof = np.array([r.dof for r in rungs.values()], float)
h = dof ** (-1 / 3)
errors = np.array([np.abs(r.energies - ref.energies) / ref.energies for r in rungs.values()])
worst = errors.max(axis=1)
order = np.polyfit(np.log(h), np.log(worst), 1)[0]
local = np.log(worst[:-1] / worst[1:]) / np.log(h[:-1] / h[1:])
print(f"fitted order {order:.3f}; between rungs {np.round(local, 3).tolist()}")
assert 1.8 < order < 2.2 and 1.9 < local[-1] < 2.1

fig, ax = plt.subplots(figsize=(6, 4.5))
ax.loglog(h, errors, color="0.75", lw=0.6)
ax.loglog(h, worst, "o-", color="C3", label=f"max over 30 levels: slope {order:.2f}")
ax.loglog(h, worst[-1] * (h / h[-1]) ** 2, "k--", lw=0.8, label="h²")
ax.set_xlabel("h = dof^(-1/3)")
ax.tick_params(axis="x", which="minor", labelbottom=False)
ax.set_ylabel("|E_grid − E_spectral| / E_spectral")
ax.set_title("Berger ε = 0.5, j = 1: grid against the spectral levels (grey: each level)",
             fontsize=9)
ax.legend()
save(fig, "07_grid_convergence.png")
'''),
    ("md", r"""
## Richardson extrapolation

The error has an expansion in even powers of $h$, but a degenerate level is split by the
grid and its members have no smooth expansion; the *mean* of a multiplet does. Grouping the
30 levels by the spectral multiplets (the top one may be cut and is left out) and removing
$h^2$ and then $h^4$ from the three finest rungs, as `curvedspin eigs --extrapolate 3` does,
takes the largest error from the raw $3.6\times10^{-4}$ to $3.4\times10^{-8}$ over the rungs
16, 32, 64 (fast mode), and from $9.0\times10^{-5}$ to $5.1\times10^{-10}$ over 32, 64, 128.
"""),
    ("code", '''
mult = [m.multiplicity for m in ref.multiplets][:-1]
bounds = np.cumsum([0, *mult])


def means(E):
    return np.array([E[a:b].mean() for a, b in zip(bounds[:-1], bounds[1:], strict=True)])


use = ladder[-3:]
for n in use:                    # sorted-position matching needs separated clusters
    E = rungs[n].energies
    for a, b, c in zip(bounds[:-2], bounds[1:-1], bounds[2:], strict=True):
        assert E[b] - E[b - 1] > max(E[b - 1] - E[a], E[c - 1] - E[b])
tableau = [np.array([means(rungs[n].energies) for n in use])]
x = (np.array([r.dof for r in (rungs[n] for n in use)], float) ** (-1 / 3)) ** 2
for c in range(1, len(use)):
    prev = tableau[-1]
    tableau.append(prev[1:] + (prev[1:] - prev[:-1]) / ((x[:-c] / x[c:])[:, None] - 1))
exact = means(ref.energies)
rel = [np.abs(col[-1] - exact) / exact for col in tableau]
print(f"rungs {list(use)}; multiplets {mult}")
print(" mult       E_spectral      raw (finest)    once (h^4)      twice (h^6)")
for i, m in enumerate(mult):
    print(f"  {m:2d}   {exact[i]:.10f}     {rel[0][i]:.2e}        {rel[1][i]:.2e}"
          f"        {rel[2][i]:.2e}")
print(f"max relative error: raw {rel[0].max():.2e}, once {rel[1].max():.2e}, "
      f"twice {rel[2].max():.2e}")
assert rel[2].max() < (3e-7 if FAST else 1e-8) and rel[2].max() < 1e-3 * rel[0].max()
'''),
    ("md", r"""
What to see: on $S^3$ and the Berger spheres the spectral method reproduces the exact levels
to rounding, with the multiplicities $(2a+1)(2b+1)$ (for $j = \tfrac12$ on the unit sphere:
$2(k+1)(k+2)$, the Dirac multiplicities of both signs); for $j = \tfrac12$ on every Berger
sphere $\mathcal D^2 - \nabla^*\nabla$ is the constant $\mathrm{scal}/4 = (8 - 2\varepsilon^2)/4$ to
$10^{-14}$, a test of the connection's sign (with $\gamma$ in place of $-\gamma$ the levels
would look plausible and be wrong: $0.75, 2.75, \dots$ instead of $0.75, 4.75, \dots$ on the
round sphere). The grid converges at order 2 (1.92, 1.98, 1.99, 2.00 between the rungs 8 to
128); thanks to the Bloch blocks a rung of 7 million unknowns ($N = 64$) takes seconds
(37 blocks of 192 unknowns each are solved, out of 36,864), and two Richardson steps bring the
28 levels of the complete multiplets to $3\times10^{-8}$ (16, 32, 64) or $5\times10^{-10}$
(32, 64, 128).
"""),
]

# ------------------------------------------------------------------------------------- 08
NB08 = [
    ("md", r"""
# 08 — The spinning top on $S^3$: classical orbits and the quantum packet

A tangent rigid body on a three-dimensional space carries a spin vector $s$
($\Sigma_{ab} = \varepsilon_{abc}s_c$). Papapetrou's equations, $m\,Dv/dt = R(v, S)$,
$DS/dt = 0$, become on the round $S^3$ of radius $R$

$$m\,\frac{Dv}{dt} = \frac{v \times s}{R^2}:$$

a spin along the velocity leaves the orbit a great circle, a spin across it bends the orbit
into a small circle with $\cot\rho = |s|/(mR|v|)$. On a Berger sphere (squashed Hopf fibres)
the curvature is anisotropic and the orbit no longer closes. Both conserve the energy, the
Casimir $\tfrac12|s|^2$ and one charge per Killing field (`trajectory_invariants`).

On the quantum side the packet is a Gaussian with the spin-coherent fibre state $|j, \hat n\rangle$
($\langle \hat S\rangle = j\hbar\hat n$). Its classical counterpart has $s = -j\hbar\hat n$ — the
classical spin vector is minus the body's angular momentum — and the packet follows the
*ensemble* of classical tops drawn from its Wigner function (spins from the coherent
state's truncated-Wigner Gaussian), better as $j$ grows (`curvedspin.quantum.compare3d`).
"""),
    ("code", header(local=("import curvedspin as cs",
                           "from curvedspin.classical.killing import spin_from_vector, "
                           "trajectory_invariants",
                           "from curvedspin.quantum.compare3d import compare_space")) + '''
START = [np.pi / 4, 0.3, 0.2]          # on the Clifford torus: far from the chart's axes
'''),
    ("md", r"""
## Geodesics and spinning orbits

Speed 1, spin $|s| = 1$ across the motion ($\cot\rho = 1$: a circle of radius
$R\sin\rho = 1/\sqrt2$ in $\mathbb R^4$, period $2\pi\sin\rho$), on the unit $S^3$ and on the
Berger sphere $\varepsilon = 0.6$. The orbits are drawn in the $(x_1, x_2)$ and $(x_3, x_4)$
planes of $\mathbb R^4$.
"""),
    ("code", '''
spaces = {"S³": cs.make_space("s3", {"radius": 1.0}),
          "Berger ε = 0.6": cs.make_space("berger", {"radius": 1.0, "eps": 0.6})}
spins = {"geodesic": [0.0, 0.0, 0.0], "spin ⊥ v": [0.0, 0.0, 1.0],
         "spin ∥ v": [0.0, 1.0, 0.0]}
T = 2 * np.pi
fig, axes = plt.subplots(2, 2, figsize=(9, 8))
for row, (label, M) in zip(axes, spaces.items(), strict=True):
    for name, s in spins.items():
        tr = cs.integrate(M, START, [0.0, 1.0, 0.0], spin_from_vector(s), T, samples=801,
                          form="papapetrou")
        inv = trajectory_invariants(tr)
        print(f"{label:15s} {name:9s}: energy {inv['energy']:.6f}, casimir "
              f"{inv['casimir']:.3f}, {len(inv['killing'])} Killing charges, "
              f"max drift {inv['max_drift']:.1e}")
        assert inv["max_drift"] < 1e-8
        X = tr.xyz
        row[0].plot(X[:, 0], X[:, 1], label=name)
        row[1].plot(X[:, 2], X[:, 3], label=name)
    row[0].set(title=f"{label}: (x1, x2)", aspect="equal")
    row[1].set(title=f"{label}: (x3, x4)", aspect="equal")
    row[0].legend(fontsize=7)
fig.tight_layout()
save(fig, "08_classical_orbits.png")
'''),
    ("md", r"""
## The packet against the top, $j = \tfrac12, 2, 8$

$\hbar = m = 1$, wave vector $k = 4$ along $e_2$, spin along $e_3$, width $w = 0.35$, the
exact Peter–Weyl propagation, an ensemble of 4,096 tops (Sobol points) drawn from the
packet's Wigner function, their spins from the truncated-Wigner (TWA) Gaussian of the
coherent state: transverse components $N(0, j\hbar^2/2)$ on the sphere of the Casimir radius
$\sqrt{j(j+1)}\,\hbar$. Distances are chordal in $\mathbb R^4$ between the projected centroid
$R\langle X\rangle/|\langle X\rangle|$ and the ensemble's projected mean; spin angles between
$\langle\hat S\rangle$ and the ensemble's mean $-s$, both in the invariant frame of the
Peter–Weyl basis. The spin force grows with $j$ here ($\hbar$ fixed), and the packet's spin
direction follows the ensemble's ever closer (0.093, 0.066, 0.010 rad at $j = \tfrac12, 2, 8$
over half a spinless period); the positions stay within $0.05$–$0.08R$ of the ensemble's
(the single orbit: $0.55$–$0.7R$) at $kw = 1.4$, a packet that is barely one. The Husimi
spins of `spin_distribution="husimi"` have the right mean but twice the transverse
variance: 0.12–0.22$R$ and 0.55, 0.21, 0.07 rad.
"""),
    ("code", '''
t_end = (0.25 if FAST else 0.5) * 2 * np.pi / 4
runs = {}
for j in ("1/2", "2", "8"):
    runs[j] = compare_space("s3", {"radius": 1.0}, spin=j, at=START,
                            wavenumber=(0.0, 4.0, 0.0), spin_direction=(0, 0, 1), width=0.35,
                            t_end=t_end, samples=5 if FAST else 9, ensemble=4096)
    d = runs[j].to_dict()
    print(f"j = {j:>3}: {d['dof']:6d} functions; max distance to the ensemble "
          f"{d['max_distance_ensemble']:.3f} (to the single orbit {d['max_distance']:.3f}), "
          f"spin angle {d['max_spin_angle_ensemble']:.3f} rad, "
          f"{d['timings']['total_s']:.1f} s")
    assert d["norm_drift"] < 1e-10
angles = [runs[j].to_dict()["max_spin_angle_ensemble"] for j in runs]
assert angles[2] < angles[0]

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
for j, c in runs.items():
    ax1.plot(c.t, c.distance_ensemble, "-o", ms=3, label=f"j = {j}: ensemble")
    ax1.plot(c.t, c.distance, ":", color=ax1.lines[-1].get_color(), label=f"j = {j}: orbit")
    ax2.plot(c.t, c.spin_angle_ensemble, "-o", ms=3, label=f"j = {j}")
ax1.set(xlabel="t", ylabel="chordal distance in R⁴", title="centroid − classical")
ax2.set(xlabel="t", ylabel="angle (rad)", title="⟨S⟩ − ensemble spin")
ax1.legend(fontsize=7)
ax2.legend(fontsize=7)
fig.tight_layout()
save(fig, "08_quantum_vs_classical.png")
'''),
    ("md", r"""
## Halving $\hbar$ at a fixed classical orbit

With $j\hbar = 2$ and $\hbar k = 8$ fixed (the same classical top) and $w = 0.3\sqrt\hbar$ (the
packet equally coherent), $\hbar = 1 \to \tfrac12$ takes $j = 2 \to 4$ and $k = 8 \to 16$: the
quantum corrections alone change. Over one classical period the TWA ensemble's errors are
$O(\hbar^2)$ — factors near 4 per halving (3.6 and 4.5 here) — where the Husimi ensemble's
were $O(\hbar)$ (factors 2.2 and 2.8). tests/physics/test_compare3d.py asserts the same for
$j\hbar = 4$, $\hbar = 1 \to \tfrac12$: factors 3.74 and 3.97, and its $\hbar = \tfrac12$ member is
the $j = 8$ packet ($k = 16$, $w = 0.212$) that stays within $0.012R$ and $0.005$ rad of the
ensemble over the period.
"""),
    ("code", '''
T = 2 * np.pi * np.sin(np.arctan2(8.0, 2.0)) / 8.0      # the period: cot ρ = jħ/(mR|v|) = 1/4
family = {}
for hbar in (1.0, 0.5):
    c = compare_space("s3", {"radius": 1.0}, spin=2.0 / hbar, at=START,
                      wavenumber=(0.0, 8.0 / hbar, 0.0), spin_direction=(0, 0, 1),
                      width=0.3 * np.sqrt(hbar), t_end=1.02 * T, samples=11 if FAST else 21,
                      ensemble=4096, hbar=hbar)
    family[hbar] = c.to_dict()
    print(f"hbar = {hbar}: j = {family[hbar]['spin']}, {family[hbar]['dof']} functions; over "
          f"the period: distance {family[hbar]['max_distance_ensemble_first_period']:.4f} R, "
          f"spin angle {family[hbar]['max_spin_angle_ensemble_first_period']:.4f} rad")
factors = [family[1.0][key] / family[0.5][key] for key in
           ("max_distance_ensemble_first_period", "max_spin_angle_ensemble_first_period")]
print(f"halving hbar shrinks them by {factors[0]:.2f} and {factors[1]:.2f}")
assert all(2**1.5 <= f <= 2**2.5 for f in factors)      # O(ħ²)
'''),
    ("md", r"""
What to see: the spinning orbits of $S^3$ close (a small circle), those of the Berger sphere
precess; every invariant is conserved to $10^{-9}$ or better. The quantum packet's spin
follows the classical ensemble's closer as $j$ grows, and at fixed $j\hbar$ and $\hbar k$ halving
$\hbar$ (with $w \propto \sqrt\hbar$) shrinks both the centroid distance and the spin angle by
about 4: the ensemble misses the packet by $O(\hbar^2)$ only once its spins carry the coherent
state's own fluctuations (TWA), not the Husimi function's double ones.
"""),
]

# ------------------------------------------------------------------------------------- 09
NB09 = [
    ("md", r"""
# 09 — Fields and orderings: Haldane's sphere, Landau levels, da Costa, a cyclotron packet

A spinning particle on a surface is a charge $s$ in the "magnetic field" of the curvature:
$D = d - is\omega$ with $d\omega = K\,\theta^1\wedge\theta^2$. A real charge $q$ in a field $B$
adds to it in the same U(1) bundle, $D = d - i(s\omega + qA/\hbar)$, and on a closed surface
the bundle exists only for a quantised flux, $q\oint B\,dA = 2\pi\hbar N$. On the sphere the
two make one monopole of strength $Q = s + N/2$, with Haldane's levels
$\hbar^2[l(l+1) - Q^2]/2mR^2$, $l = |Q|, |Q|+1, \dots$, each $(2l+1)$-fold. The same
specification adds a potential and the ordering terms of the curved-space Hamiltonian,
$(\hbar^2/2m)\xi R$ and da Costa's thin-layer potential $-(\hbar^2/2m)(H^2 - K)$
(docs: "Fields and orderings").
"""),
    ("code", header(local=("from curvedspin import compare, haldane_sphere_eigenvalues, "
                           "landau_torus_eigenvalues, spectrum",)) + '''
fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
worst = 0.0
for ax, s in zip(axes, ("0", "1"), strict=True):
    for N in range(7):
        r = spectrum("sphere", spin=s, k=16, fields={"flux": N})
        exact, _ = haldane_sphere_eigenvalues(s, N, 16)
        worst = max(worst, float(np.max(np.abs(r.energies - exact))))
        ax.plot([N] * len(r.energies), r.energies, "o", ms=4, color="C0")
        ax.hlines(np.unique(np.round(exact, 12)), N - 0.3, N + 0.3, color="C1", lw=1)
    ax.set(xlabel="flux quanta N", title=f"s = {s}: Q = s + N/2")
axes[0].set_ylabel("E (ħ = m = R = 1)")
save(fig, "09_haldane_levels.png")
print(f"axisym against ħ²[l(l+1) − Q²]/2mR²: largest error {worst:.1e}")
assert worst < 1e-10
res = 16 if FAST else 32
g = spectrum("sphere", spin=1, k=9, method="grid", resolution=res, fields={"flux": 2})
print(f"grid {res}: the l = 2 level of Q = 2 at {g.energies[:5].mean():.5f} (exact 1), "
      f"split {np.ptp(g.energies[:5]):.1e}")
'''),
    ("md", r"""
## Landau levels on a flat torus

A `graph` surface of constant height is the flat torus $2\pi\times2\pi$. With $N = 4$ flux
quanta the levels are $\hbar\omega_c(n + \tfrac12)$, each $N$-fold, whatever the gauge (the
grid puts the Dirac string on one face); the grid converges to them at order 2.
"""),
    ("code", '''
levels = {}
for n in ((16, 32) if FAST else (32, 64)):
    levels[n] = spectrum("graph", params={"h": "0"}, spin=0, k=12, method="grid",
                         resolution=n, fields={"flux": 4}).energies
exact = landau_torus_eigenvalues(4, 12, Lx=2 * np.pi, Ly=2 * np.pi)
wc = 2 * exact[0]
for n, E in levels.items():
    print(f"grid {n}: E/ħω_c − ½ =", np.round(E / wc - 0.5, 4))
coarse, fine = levels.values()
order = np.log2(np.max(np.abs(coarse - exact)) / np.max(np.abs(fine - exact)))
print(f"N = 4: each level 4-fold; observed order {order:.2f}")
assert 1.8 < order < 2.2
'''),
    ("md", r"""
## The da Costa term on a torus and a spheroid

$-(\hbar^2/2m)(H^2 - K) = -(\hbar^2/2m)((\kappa_1 - \kappa_2)/2)^2$ is attractive and vanishes
on the sphere; it depends on the embedding, not only on the metric. axisym (spectral) and the
grid (order 2) agree within the grid's error.
"""),
    ("code", '''
fig, ax = plt.subplots(figsize=(7, 4))
for i, (surf, params) in enumerate((("torus", {"R": 2, "r": 1}),
                                    ("spheroid", {"a": 1, "c": 0.5}))):
    plain = spectrum(surf, params=params, spin=0, k=8)
    dc = spectrum(surf, params=params, spin=0, k=8, fields={"ordering": "dacosta"})
    n = 32 if FAST else 64
    grid = spectrum(surf, params=params, spin=0, k=8, method="grid", resolution=n,
                    fields={"ordering": "dacosta"})
    x = np.arange(8) + 0.25 * i
    ax.plot(x, plain.energies, "s", mfc="none", color=f"C{i}", label=f"{surf}, laplace")
    ax.plot(x, dc.energies, "o", color=f"C{i}", label=f"{surf}, da Costa")
    print(f"{surf}: da Costa moves the ground level by {dc.energies[0] - plain.energies[0]:.5f}; "
          f"grid {n} against axisym: {np.max(np.abs(grid.energies - dc.energies)):.1e}")
    assert np.all(dc.energies <= plain.energies + 1e-12)
ax.set(xlabel="level", ylabel="E")
ax.legend()
save(fig, "09_dacosta.png")
'''),
    ("md", r"""
## A packet on a cyclotron orbit

In $N = 10$ flux quanta on the unit sphere a spinless packet ($k = 20$, $\Delta = 0.3$) feels
$qB = N/2 = 5$: classically a circle of geodesic curvature $qB/(m|v|)$, period
$2\pi/\sqrt{k^2 + 25}$, exactly the orbit of a spin $s = 5$ without a field. Quantum mechanically
it is the same bundle ($Q = 5$), so the two packets coincide too, up to the construction of the
packet in the radial gauge of each connection.
"""),
    ("code", '''
T = 2 * np.pi / np.hypot(20, 5)
kw = dict(at=(1.2, 0.3), heading=0.4, wavenumber=20, width=0.3, t_end=1.02 * T,
          samples=41 if FAST else 103)
c = compare("sphere", spin=0, ensemble=256 if FAST else 1024, fields={"flux": 10}, **kw)
ref = compare("sphere", spin=5, ensemble=0, **kw)
print(f"classical period {c.period_classical:.6f} (2π/√(k² + 25) = {T:.6f})")
print(f"packet in N = 10 quanta against the ensemble: {c.max_distance_ensemble_first_period:.4f},"
      f" against the single orbit: {c.max_distance_first_period:.4f}")
print(f"the s = 5 packet without a field (the same bundle) differs by "
      f"{np.max(np.abs(c.quantum_centroid - ref.quantum_centroid)):.1e}")
fig = plt.figure(figsize=(5, 5))
ax = fig.add_subplot(projection="3d")
ax.plot(*c.classical_xyz.T, "k-", lw=1, label="classical orbit")
ax.plot(*c.ensemble_xyz.T, "C1--", lw=1, label="ensemble mean")
ax.plot(*c.quantum_xyz.T, "C0.", ms=3, label="quantum centroid")
ax.legend()
save(fig, "09_cyclotron.png")
assert c.max_distance_ensemble_first_period < 0.02
'''),
    ("md", r"""
What to see: axisym reproduces Haldane's levels to rounding for every flux, with $s$ and $N/2$
adding; the flat torus's Landau levels appear $N$-fold at order 2; the da Costa term pulls the
torus's and the spheroid's levels down (0.176 and 0.264 for the ground levels) and the grid
agrees with axisym within its error; the packet in a flux follows the classical cyclotron
orbit's ensemble as closely as a spinning packet follows its own, and — since spin and charge
are one bundle — as the $s = 5$ packet does.
"""),
]

# ------------------------------------------------------------------------------------- 10
NB10 = [
    ("md", r"""
# 10 — The curvature Aharonov–Bohm effect on a capped cone

A spinning particle of spin weight $s$ on a surface is a charge in the "magnetic field" of the
Gaussian curvature: $D = d - is\omega$ with $d\omega = K\,\theta^1\wedge\theta^2$, so
$B = sK$. On a *capped cone* — a spherical cap of radius $a = 1$ joined $C^1$ to a flat cone
of half-angle $\alpha$ — all the curvature sits in the cap,

$$\iint K\,dA = \delta = 2\pi(1 - \sin\alpha),$$

the cone's deficit angle, and the cone around it is flat. A particle that never enters the
cap feels no force (the Papapetrou force $m\,D\dot x/dt = R\,\dot x\,S$ vanishes where
$K = 0$), yet it feels the enclosed flux $s\delta$ through the holonomy: the Aharonov–Bohm
effect with curvature in place of a solenoid. The flux in units of the flux quantum is

$$\Phi = \frac{s\delta}{2\pi} = s(1 - \sin\alpha).$$

$r$ is the distance from the cone's virtual apex along the generator; the cap ends at
$r_0 = a\cot\alpha$. $\sin\alpha = 3/4$ gives $\delta = \pi/2$ ($\Phi = s/4$),
$\sin\alpha = 1/2$ gives $\delta = \pi$ ($\Phi = s/2$). Units $\hbar = m = 1$.
"""),
    ("md", r"""
## The annulus: levels that depend only on $\Phi$ mod 1

On the flat annulus $2 < r < 4$ (Dirichlet walls, `r_inner = 2` beyond $r_0 = 0.882$) the
particle never meets curvature. With $\psi = f(r)e^{im\phi}$ and $m \in s + \mathbb Z$ (the spin
structure that extends over the cap) the radial equation is Bessel's of order
$\nu_n = |n - \Phi|/\sin\alpha$, $n \in \mathbb Z$: the levels depend on $s$ only through
$\Phi$ mod 1 (and are even in $\Phi$). The whole capped cone to $r = 4$ has no such
periodicity: there the particle crosses the field $B = sK$ itself. The exact azimuthal-block
solver (`spectrum(..., method="auto")`) is compared with the Bessel roots
(`cone_annulus_eigenvalues`) and, on the whole cone, with the issue's reference values.
"""),
    ("code", header(stdlib=("from fractions import Fraction",), local=(
        "from curvedspin import AxisymExact, PacketSpec, PacketSuperposition, "
        "cone_annulus_eigenvalues, density_exact, fit_fringes, fringe_shift, make_surface, "
        "parallel_curve, spectrum, trajectory",)) + '''
SIN = {"pi/2": 0.75, "pi": 0.5}
ALPHA = {"pi/2": "asin(3/4)", "pi": "asin(1/2)"}
spins = [Fraction(n, 2) for n in range(17)]         # s = 0 … 8: Φ = 0 … 2 at δ = π/2
count = 6
annulus, bessel, whole, worst = {}, {}, {}, 0.0
for s in spins:
    annulus[s] = spectrum("capped_cone", params={"alpha": ALPHA["pi/2"], "r_inner": 2,
                                                 "r_outer": 4}, spin=str(s), k=count).energies
    bessel[s] = cone_annulus_eigenvalues(s, count, alpha=np.arcsin(0.75), r_inner=2, r_outer=4)
    worst = max(worst, float(np.max(np.abs(annulus[s] - bessel[s]))))
    whole[s] = spectrum("capped_cone", params={"alpha": ALPHA["pi/2"], "r_outer": 4},
                        spin=str(s), k=count).energies
print(f"annulus: axisym against the Bessel roots, largest error {worst:.1e}")
# Φ → Φ + 1 (s → s + 4) and Φ → −Φ (s → −s, the spectra's symmetry) map the annulus to itself
period = max(float(np.max(np.abs(annulus[s] - annulus[s + 4]))) for s in spins if s <= 4)
mirror = max(float(np.max(np.abs(annulus[s] - annulus[4 - s]))) for s in spins if s <= 4)
print(f"annulus: |E(Φ + 1) − E(Φ)| ≤ {period:.1e}, |E(1 − Φ) − E(Φ)| ≤ {mirror:.1e}")
for s, want in ((0, 1.219165), (Fraction(1, 2), 1.220781), (1, 1.225626), (2, 1.245001)):
    print(f"  s = {str(s):>3}: ground level {annulus[s][0]:.6f} (issue 25: {want})")
    assert abs(annulus[s][0] - want) < 5e-7                  # the issue's six decimals
jump = abs(whole[4][0] - whole[0][0])
print(f"whole capped cone: ground levels {whole[0][0]:.6f} (s = 0), {whole[1][0]:.6f} (s = 1), "
      f"and at Φ = 1 (s = 4) {whole[4][0]:.6f}: no periodicity")
assert worst < 1e-9 and period < 1e-9 and mirror < 1e-9
assert abs(whole[0][0] - 0.185260) < 5e-7 and abs(whole[1][0] - 0.208151) < 5e-7
assert jump > 0.1
# δ = π: s = 2 is Φ = 1, the s = 0 levels exactly
pi_levels = [spectrum("capped_cone", params={"alpha": ALPHA["pi"], "r_inner": 2,
                                             "r_outer": 4}, spin=s, k=count).energies
             for s in ("0", "2")]
print(f"δ = π annulus: s = 2 against s = 0, {np.max(np.abs(pi_levels[1] - pi_levels[0])):.1e}")
assert np.max(np.abs(pi_levels[1] - pi_levels[0])) < 1e-9

fig, axes = plt.subplots(1, 2, figsize=(10, 4))
flux = [float(s) * (1 - SIN["pi/2"]) for s in spins]
for j in range(count):
    axes[0].plot(flux, [bessel[s][j] for s in spins], "-", color="0.6", lw=1,
                 label="Bessel roots" if j == 0 else None)
for ax, levels, title in ((axes[0], annulus, "flat annulus 2 < r < 4"),
                          (axes[1], whole, "whole capped cone, r < 4")):
    for j in range(count):
        ax.plot(flux, [levels[s][j] for s in spins], "o", ms=3, color="C0",
                label="axisym" if j == 0 else None)
    ax.set(xlabel="Φ = sδ/2π (δ = π/2, s = 0 … 8)", ylabel="E", title=title)
    ax.legend(loc="upper left", fontsize=8)
save(fig, "10_levels_vs_flux.png")
'''),
    ("md", r"""
## Two packets round the cap

Two coherent Gaussian packets (wavenumber 15, width 1) start on either side of the cap and
head for the region behind it. In the *unfolded* plane of the cone (the apex at the origin,
the wedge of angle $\delta$ that the cone lacks cut out behind the apex) they travel in
straight lines; the identification of the wedge's edges turns one of them by $\delta$, so they
meet behind the cap at the angle $\delta$: at 90° for $\delta = \pi/2$ (packets from
$(-4, \pm4.5)$, the issue's layout, fringes on the arc $r = 6.36$ at $t = 8.5/15$), head-on for
$\delta = \pi$ (packets from $(-6.2, \pm6.5)$, a standing wave on the arc $r = 6.5$ at
$t = 6.2/15$). Both start at least six widths from the apex, from the seam and from the wall.

The packets are anchored to one reference point in front of the cap (`PacketSuperposition`'s
`reference`: each packet a piece of a plane wave whose phase vanishes there, its spin frame
carried there by parallel transport), so their relative phase at the meeting point differs
from the spinless one only by the holonomy $e^{is\delta}$ of the loop round the cap. The
exact propagator (`AxisymExact`, the azimuthal blocks of the capped cone with its outer wall)
evolves them; `fringe_shift` measures the fringes' displacement against $s = 0$ (positive
toward increasing $\phi$ along the arc): $-\Phi$ mod 1.
"""),
    ("code", '''
# (packets' unfolded start (x, ±y), arc radius, time of the meeting, outer wall, arc φ range)
LAYOUT = {"pi/2": ((-4.0, 4.5), 6.36, 8.5 / 15, 12.1, 0.9),
          "pi": ((-6.2, 6.5), 6.5, 6.2 / 15, 15.0, 0.5)}
# basis functions per block and |m| ≤ m_max: the fast mode's is about the least that holds
# the packets (wavenumber 15 along a meridian of length L needs ≳ 1.3·15L/π functions)
LEVEL = {"pi/2": (80, 100) if FAST else (160, 200), "pi": (100, 100) if FAST else (200, 200)}


def unfolded_to_chart(delta, x, y):
    """A point of the unfolded plane (seam φ = 0 behind the apex) → chart (t, φ); its angle."""
    sa = SIN[delta]
    t_c, r0 = np.pi / 2 - np.arcsin(sa), np.sqrt(1 - sa**2) / sa
    th = np.arctan2(y, x) % (2 * np.pi)
    return (t_c + np.hypot(x, y) - r0, np.pi + (th - np.pi) / sa), th


def run(delta, s):
    (x, y), r_arc, t_hit, r_outer, half = LAYOUT[delta]
    sa = SIN[delta]
    cone = make_surface("capped_cone", {"alpha": ALPHA[delta], "r_outer": r_outer})
    packets = []
    for yy in (y, -y):
        at, th = unfolded_to_chart(delta, x, yy)
        packets.append(PacketSpec(at, 1.0, heading=-th, wavenumber=15.0))
    sup = PacketSuperposition(tuple(packets), unfolded_to_chart(delta, x, 0.0)[0])
    t_c, r0 = np.pi / 2 - np.arcsin(sa), np.sqrt(1 - sa**2) / sa
    arc = parallel_curve(cone, t_c + r_arc - r0, (-half, half), n=721)
    res, m_max = LEVEL[delta]
    ex = AxisymExact(cone, s, sup.state(cone, s), m_max=m_max, resolution=res,
                     phi_center=np.pi)
    return arc, density_exact(ex, t_hit, arc), ex.projection_loss


def wrap(f):
    return 0.5 - ((0.5 - f) % 1.0)


results = {}
for delta in ("pi/2", "pi"):
    base = run(delta, 0)
    assert base[2] < 1e-2                   # the blocks hold the packets
    for s in (Fraction(1, 2), 1, 2):
        arc, dens, loss = run(delta, s)
        sh = fringe_shift(arc.arc, base[1], dens)
        flux = float(s) * (1 - SIN[delta])
        results[delta, s] = (flux, sh)
        print(f"δ = {delta:>4}, s = {str(s):>3}: shift {sh.shift:+.5f} ± {sh.error:.1e} "
              f"(−Φ mod 1 = {wrap(-flux):+.5f}), projection loss {loss:.1e}")
    f0 = fit_fringes(base[0].arc, base[1])
    results[delta, 0] = (0.0, None)
    print(f"δ = {delta}: s = 0 fringes, spacing {f0.spacing:.4f}, visibility {f0.visibility:.4f}")
    assert f0.visibility > 0.99
    if delta == "pi/2":
        fringes = (base, run(delta, 1))
worst = max(abs(wrap(sh.shift + flux)) for flux, sh in results.values() if sh is not None)
print(f"largest deviation from −Φ mod 1: {worst:.1e} fringe (the issue's bound: 0.01)")
assert worst < 0.01
'''),
    ("code", '''
fig, ax = plt.subplots(figsize=(8, 3.5))
for (arc, dens, _), s in zip(fringes, (0, 1), strict=True):
    ax.plot(arc.arc - arc.arc[-1] / 2, dens / dens.max(), lw=1, label=f"s = {s}")
ax.set(xlabel="arc length along r = 6.36 (from φ = 0)", ylabel="|ψ|² (scaled)",
       title="δ = π/2: the s = 1 fringes moved by −1/4 of a fringe", xlim=(-2.5, 2.5))
ax.legend()
save(fig, "10_fringes.png")

fig, ax = plt.subplots(figsize=(5, 4))
line = np.linspace(0, 1, 3)
ax.plot(line, line, "k-", lw=1, label="Φ = sδ/2π")
for delta, mark in (("pi/2", "o"), ("pi", "s")):
    pts = [(flux, 0.0 if sh is None else flux + wrap(-sh.shift - flux))
           for (d, _), (flux, sh) in results.items() if d == delta]
    ax.plot(*np.array(pts).T, mark, mfc="none", ms=8, label=f"measured, δ = {delta}")
ax.set(xlabel="Φ = sδ/2π", ylabel="−(fringe shift), unwrapped near Φ")
ax.legend()
save(fig, "10_fringe_shift.png")
'''),
    ("md", r"""
## The classical picture

The classical spinning particle obeys $m\,Dv/dt = -sK\,Jv$ on a surface: on the flat cone
$K = 0$ and it moves on geodesics, whatever its spin. `trajectory` integrates the paper's
Hamilton equations on the capped cone; drawn in the unfolded plane (here with the cut in front
of the cap, between the two starts, so that both paths are unbroken) the two paths from the
packets' starts are straight lines that cross at 90° behind the cap, and the $s = 2$ paths
coincide with the $s = 0$ ones. A path that crosses the cap is bent by the spin there, and
only there.
"""),
    ("code", '''
sa, t_c = SIN["pi/2"], np.pi / 2 - np.arcsin(SIN["pi/2"])
r0 = np.sqrt(1 - sa**2) / sa
kw = dict(params={"alpha": ALPHA["pi/2"], "r_outer": 40}, speed=15.0, t_end=1.0,
          samples=401 if FAST else 2001)


def unfold_front(coords):
    """Chart (t, φ) → the unfolded plane cut in front of the cap: r, angle sin α·φ, φ ∈ (−π, π]."""
    t, ph = np.asarray(coords).T
    psi = sa * (np.mod(ph + np.pi, 2 * np.pi) - np.pi)
    r = r0 + t - t_c
    return np.stack([r * np.cos(psi), r * np.sin(psi)], 1)


def launch(y, s):
    at, th = unfolded_to_chart("pi/2", -4.0, y)
    return trajectory("capped_cone", spin=s, at=at, heading=-th, **kw)


paths = {(y, s): launch(y, s) for y in (4.5, -4.5, 0.3) for s in (0, 2)}
fig, ax = plt.subplots(figsize=(6, 6))
dirs, worst_line, worst_spin = [], 0.0, 0.0
for y in (4.5, -4.5):
    P = unfold_front(paths[y, 0].coords)
    c = P.mean(0)
    _, _, vt = np.linalg.svd(P - c)
    worst_line = max(worst_line, float(np.max(np.abs((P - c) @ vt[1]))))
    dirs.append(vt[0])
    worst_spin = max(worst_spin, float(np.max(np.abs(paths[y, 2].coords - paths[y, 0].coords))))
    ax.plot(*P.T, "C0-", lw=2)
    ax.plot(*unfold_front(paths[y, 2].coords).T, "C1--", lw=1)
angle = np.degrees(np.arccos(abs(dirs[0] @ dirs[1])))
print(f"off-cap paths: largest distance from a straight line {worst_line:.1e}, "
      f"crossing angle {angle:.6f}°, s = 2 against s = 0 {worst_spin:.1e}")
# the integrator's rtol is 1e-12 over a path of length 15: 1e-7 leaves a wide margin and is
# far below the O(1) bending by the spin of the path through the cap
assert worst_line < 1e-7 and abs(angle - 90) < 1e-5 and worst_spin < 1e-7
through = [unfold_front(paths[0.3, s].coords) for s in (0, 2)]
bend = np.max(np.linalg.norm(through[1] - through[0], axis=1))
print(f"through the cap: the s = 2 path ends {bend:.2f} from the s = 0 one")
assert bend > 0.1
ax.plot(*through[0].T, "C2-", lw=1, label="through the cap, s = 0")
ax.plot(*through[1].T, "C3-", lw=1, label="through the cap, s = 2")
ax.plot([], [], "C0-", lw=2, label="round the cap, s = 0")
ax.plot([], [], "C1--", lw=1, label="round the cap, s = 2")
a = np.linspace(0, 2 * np.pi, 200)
ax.plot(r0 * np.cos(a), r0 * np.sin(a), "k:", lw=1, label="the cap's rim, r = r₀")
for edge in (np.pi * sa, -np.pi * sa):
    ax.plot([0, 12 * np.cos(edge)], [0, 12 * np.sin(edge)], "k-", lw=0.5)
ax.set(aspect="equal", xlim=(-8, 12), ylim=(-8, 8), title="the unfolded cone (cut in front)")
ax.legend(loc="lower left", fontsize=8)
save(fig, "10_classical_paths.png")
'''),
    ("md", r"""
What to see: on the annulus the levels are periodic in $\Phi$ with period 1 (and even in
$\Phi$): $s$ and $s + 4$ are the same particle at $\delta = \pi/2$, $s = 2$ and $s = 0$ at
$\delta = \pi$, to 1e-9 — while on the whole cone, where the particle meets the curvature,
they are not. The interference fringes behind the cap move by $-\Phi$ of a fringe (1/8, 1/4,
1/2 for $s = ½, 1, 2$ at $\delta = \pi/2$; nothing for $s = 2$ at $\delta = \pi$) although
classically the particle round the cap feels no force at all: its paths are the straight lines
of the unfolded cone, the same for every spin.
"""),
]

NOTEBOOKS = {
    "01_sphere_spectrum": NB01,
    "02_spheroids_and_torus": NB02,
    "03_classical_orbits": NB03,
    "04_packet_on_the_sphere": NB04,
    "05_torus_drift": NB05,
    "06_semiclassical_limit": NB06,
    "07_three_sphere": NB07,
    "08_spinning_top_on_S3": NB08,
    "09_fields_and_orderings": NB09,
    "10_curvature_aharonov_bohm": NB10,
}


def build(cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    """A notebook (no outputs) from (kind, source) pairs, kind "md" or "code"."""
    nb = new_notebook()
    nb.metadata = {"kernelspec": {"display_name": "Python 3", "language": "python",
                                  "name": "python3"},
                   "language_info": {"name": "python"}}
    for kind, text in cells:
        src = text.strip("\n")
        cell = new_markdown_cell(src) if kind == "md" else new_code_cell(src)
        cell.pop("id", None)          # ids would be random: keep the files reproducible
        nb.cells.append(cell)
    nb.nbformat, nb.nbformat_minor = 4, 4   # 4.4: the last minor version without cell ids
    return nb


def render(name: str) -> str:
    """The file text of notebook ``name``."""
    return nbformat.writes(build(NOTEBOOKS[name])) + "\n"


def main(argv: list[str]) -> int:
    names = argv or sorted(NOTEBOOKS)
    for name in names:
        path = HERE / f"{name}.ipynb"
        path.write_text(render(name), encoding="utf-8")
        print("wrote", path.relative_to(HERE.parent))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""The propagators against the exact propagator of the same bundle, auto's cost model, its
error estimate, the work limit.

"Exact" for a bundle propagator is the dense eigen-decomposition of that same bundle
(:class:`EigenDecomposition`): the azimuthal-block propagator AxisymExact is exact for the
continuum, whose H differs from the bundle's by the discretisation error (O(h²), 1e-3 and
more at these sizes), so agreement "to the propagator's tolerance" can only be asked of the
bundle's own eigenbasis; the last test compares with AxisymExact at discretisation error.

Reference accuracy: the dense eigh of a bundle with N unknowns and top eigenvalue λ puts
its phases off by about ε·λ·t/ħ (ε = 2.2e-16) and its vectors by ~N ε: below 1e-11 for every
problem here (λ·t ≤ 4e4, N ≤ 1,000), the slack SLACK added to the propagators' bounds.
"""

import math
import time

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.surfaces import make_surface, sphere
from curvedspin.quantum.bundle import assemble
from curvedspin.quantum.discretisations import discretise, grid_bundle, surface_mesh_bundle
from curvedspin.quantum.evolution import Chebyshev, EigenDecomposition, spectral_bound
from curvedspin.quantum.packet_evolution import evolve_packet
from curvedspin.quantum.packets import gaussian_packet
from curvedspin.quantum.propagators import (
    WORK_ENV,
    WorkLimitError,
    check_tolerance,
    plan_propagator,
)

pytestmark = pytest.mark.filterwarnings("ignore::curvedspin.quantum.packets.ResolutionWarning")

SLACK = 1e-11


def m_error(M, a, b) -> float:
    d = np.asarray(a) - np.asarray(b)
    return float(np.sqrt(np.real(np.vdot(d, M @ d))))


@pytest.fixture(scope="module")
def problems():
    """A grid bundle (s = 1) and an icosphere mesh bundle (s = 0), with a packet each."""
    S2 = sphere(1.0)
    out = {}
    b = grid_bundle(S2, 20)
    H, M = assemble(b, 1)
    out["grid"] = (H, M, gaussian_packet(b, S2, 1, (1.2, 0.5), 0.3, 4.0, 0.3))
    b = surface_mesh_bundle(S2, 3)
    H, M = assemble(b, 0)
    out["mesh"] = (H, M, gaussian_packet(b, S2, 0, (1.2, 0.5), 0.3, 4.0, 0.4))
    return {k: (*v, EigenDecomposition(v[0], v[1])) for k, v in out.items()}


@pytest.mark.parametrize("kind", ["grid", "mesh"])
@pytest.mark.parametrize("tol", [1e-6, 1e-10])
def test_chebyshev_run_within_its_bound(problems, kind, tol):
    """The blocked run (several samples from one recurrence) stays within the summed
    truncation bound of its expansions at every sample, and it took fewer products than
    restarting at every sample would (the point of blocking)."""
    H, M, psi, ref = problems[kind]
    times = np.linspace(0.0, 0.5, 41)
    ch = Chebyshev(H, M, tol=tol)
    p, nexp, products = ch.expansions(times)
    got = []
    ch.run(psi, times, lambda t, s: got.append(s))
    assert ch.terms == products
    errs = [m_error(M, g, ref.propagate(psi, t)) for g, t in zip(got, times, strict=True)]
    assert max(errs) <= ch.error_bound + SLACK
    assert ch.error_bound <= nexp * tol          # each expansion is cut at tol
    restart = Chebyshev(H, M, tol=tol, lam_max=ch.lam_max)
    restart.propagate(psi, 0.5 / 40)
    if p > 1:
        assert products < 40 * restart.terms


def test_spectral_bound_is_a_tight_upper_bound(problems):
    """Above the largest eigenvalue (the dense one), and within 1 % of it (Gershgorin alone
    is 1.5-2x loose on these bundles)."""
    import scipy.sparse as sps

    for H, M, _, ref in problems.values():
        r = 1 / np.sqrt(np.real(M.diagonal()))
        A = sps.csr_matrix(sps.diags(r) @ H @ sps.diags(r))
        top = float(ref.E.max())
        assert top <= spectral_bound(A) <= 1.01 * top


def _bundle_and_packet(name, method, res, spin, at, k, width, fields=None):
    manifold = make_surface(name)
    b = discretise(manifold, method, res, None)
    H, M = assemble(b, spin)
    return H, M, gaussian_packet(b, manifold, spin, at, 0.3, k, width)


@pytest.mark.parametrize("case", [
    # (surface, method, resolution, spin, tolerance, t_end)
    ("sphere", "grid", 20, 1, 1e-6, 0.8),
    ("sphere", "mesh", 3, 0, 1e-9, 0.5),
    ("torus", "grid", 16, 1, 1e-7, 0.4),
])
def test_auto_error_estimate_bounds_the_measured_error(case):
    """auto's error_estimate (the summed truncation bounds) bounds the measured error
    against the same bundle's eigenbasis at every sample, and stays within the tolerance."""
    name, method, res, spin, tol, t_end = case
    r = evolve_packet(name, at=(1.2, 0.5), heading=0.3, wavenumber=4.0, width=0.4,
                      spin=spin, method=method, resolution=res, t_end=t_end, samples=21,
                      tolerance=tol, save_states=True)
    H, M, psi = _bundle_and_packet(name, method, res, spin, (1.2, 0.5), 4.0, 0.4)
    assert np.array_equal(r.data["states"][0], psi)
    ref = EigenDecomposition(H, M)
    err = max(m_error(M, s, ref.propagate(psi, t))
              for s, t in zip(r.data["states"], r.data["t"], strict=True))
    d = r.to_dict()
    assert d["propagator_requested"] == "auto" and d["propagator"] == "chebyshev"
    assert err <= d["error_estimate"] + SLACK
    assert d["error_estimate"] <= tol + SLACK


def test_auto_takes_the_eigenbasis_for_a_long_run_on_a_small_bundle(problems):
    """The cost model: 642 unknowns over t = 2000 is ~1.7e5 Chebyshev products (~2.5e10
    flops-equivalent) against one dense diagonalisation (~3e9): auto takes the eigenbasis;
    for t = 0.5 (~80 products) it takes Chebyshev."""
    H, M, psi, _ = problems["mesh"]
    long = plan_propagator(H, M, psi, np.linspace(0, 2000, 11), "auto")
    short = plan_propagator(H, M, psi, np.linspace(0, 0.5, 11), "auto")
    assert long.name == "eigen" and short.name == "chebyshev"
    assert long.candidates["eigen"] < long.candidates["chebyshev"]


def test_work_limit_refuses_before_the_work(problems, monkeypatch):
    """Above CURVEDSPIN_WORK_LIMIT the plan is refused with the numbers, before any product,
    and fast (the estimate needs only a Lanczos bound)."""
    H, M, psi, _ = problems["grid"]
    monkeypatch.setenv(WORK_ENV, "1e7")
    t0 = time.perf_counter()
    with pytest.raises(WorkLimitError, match=r"products .* more than the limit 1e\+07"):
        plan_propagator(H, M, psi, np.linspace(0, 100, 11), "chebyshev")
    assert time.perf_counter() - t0 < 1.0
    monkeypatch.setenv(WORK_ENV, "lots")
    with pytest.raises(InputError, match=WORK_ENV):
        plan_propagator(H, M, psi, np.linspace(0, 1, 11), "auto")


@pytest.mark.parametrize("bad", [0.0, -1e-8, math.nan, math.inf, 1.0, 1e-20, True, "1e-8"])
def test_tolerance_that_cannot_be_used(bad):
    with pytest.raises(InputError, match="tolerance"):
        check_tolerance(bad)


def test_tolerance_and_cn_do_not_mix():
    with pytest.raises(InputError, match="tolerance"):
        evolve_packet("sphere", at=(1.2, 0.5), width=0.3, t_end=0.1, resolution=16,
                      propagator="cn", tolerance=1e-6)


def test_cn_is_unchanged_by_auto():
    """--propagator cn keeps its old default step ⟨E⟩dt/ħ = 0.02 (at most t_end/100, then
    a whole number of steps per sample interval), and auto with a dt runs cn."""
    kw = dict(at=(1.2, 0.5), heading=0.3, wavenumber=3.0, width=0.3, t_end=0.5,
              samples=6, resolution=16, spin=1)
    cn = evolve_packet("sphere", propagator="cn", **kw)
    E0 = cn.data["energy"][0]
    step = min(0.02 / E0, 0.5 / 100)
    interval = 0.1
    assert cn.dt == pytest.approx(interval / math.ceil(interval / step - 1e-9), rel=1e-12)
    assert cn.propagator == "cn" and cn.to_dict()["error_estimate"] > 0
    auto = evolve_packet("sphere", propagator="auto", dt=cn.dt, **kw)
    assert auto.propagator == "cn"
    assert np.array_equal(auto.data["centroid_xyz"], cn.data["centroid_xyz"])


@pytest.mark.filterwarnings("ignore:the azimuthal blocks capture")
def test_bundle_evolution_against_axisym_exact_at_discretisation_error():
    """The continuum's exact propagator (AxisymExact, propagator "exact") and auto on the
    grid bundle: their centroids differ by the discretisation error, which shrinks as the
    grid is refined (order 2: the error at 48 cells below half of that at 24, a factor 2
    of margin on the expected 4), while auto's own error is below its 1e-8 tolerance."""
    kw = dict(at=(1.2, 0.5), heading=0.3, wavenumber=3.0, width=0.4, t_end=0.6,
              samples=4, spin=1)
    exact = evolve_packet("sphere", propagator="exact", **kw).data["centroid_xyz"]
    errs = []
    for res in (24, 48):
        r = evolve_packet("sphere", propagator="auto", resolution=res, **kw)
        assert r.to_dict()["error_estimate"] <= 1e-8
        errs.append(float(np.max(np.linalg.norm(r.data["centroid_xyz"] - exact, axis=1))))
    assert errs[1] < errs[0] / 2


def test_a_spectral_bound_below_the_spectrum_is_caught_by_the_norm():
    """A Chebyshev series on an interval that misses the top of the spectrum grows there
    without bound; the norm check after a run warns instead of returning such states
    (check_norm_drift: drift > 4ε + 1e-9), and stays silent on a correct run."""
    import warnings

    from curvedspin.quantum.packet_evolution import check_norm_drift

    b = grid_bundle(sphere(1.0), 16)
    H, M = assemble(b, 1)
    psi = gaussian_packet(b, sphere(1.0), 1, (1.2, 0.5), 0.3, 4.0, 0.4)
    times = np.linspace(0.0, 0.05, 11)
    good = Chebyshev(H, M, tol=1e-10)
    m = np.real(M.diagonal())
    for lam, warns in ((good.lam_max, False), (0.6 * good.lam_max, True)):
        ch = Chebyshev(H, M, tol=1e-10, lam_max=lam)
        norms: list[float] = []
        ch.run(psi, times, lambda t, s, norms=norms: norms.append(float(np.sum(m * np.abs(s)
                                                                                ** 2))))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_norm_drift(norms, ch.error_bound, "chebyshev")
        assert bool(caught) == warns, (lam, norms[-1])

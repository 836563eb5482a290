"""Grid and mesh on the capped cone and its flat annulus, against the exact references.

The exact azimuthal-block levels (spectral elements split at the cap's C¹ joint; checked
against Bessel roots and a shooting solve in test_axisym_boundary.py) and the annulus's Bessel
levels are the references. Both bundle methods are second order on smooth surfaces; the cap's
curvature jump at the joint (K = 1/a² → 0) costs nothing at this order, since the metric is C¹
and the eigenfunctions C², so the error must fall by 4× per halving of h. The bounds: the
measured order within 2 ± 0.3 (the pre-asymptotic spread of second-order methods at these
sizes; measured 1.90–2.00) and the finer error below 2e-3 relative (measured 1.9e-4–1.1e-3).
"""

import math

import numpy as np
import pytest

from curvedspin import cone_annulus_eigenvalues, spectrum

K = 4
ORDER, ORDER_SPREAD, FINE_ERROR = 2.0, 0.3, 2e-3
LEVELS = {"grid": (32, 64), "mesh": (24, 48)}


def _errors(params, spin, method, exact):
    out = []
    for res in LEVELS[method]:
        ev = spectrum("capped_cone", params=params, spin=spin, k=K, method=method,
                      resolution=res).eigenvalues[:K]
        out.append(float(np.max(np.abs(ev - exact) / exact)))
    return out


@pytest.mark.parametrize("method", ["grid", "mesh"])
@pytest.mark.parametrize("spin", [0, 1])
def test_whole_capped_cone_second_order(method, spin):
    exact = spectrum("capped_cone", spin=spin, k=K, method="axisym").eigenvalues[:K]
    coarse, fine = _errors(None, spin, method, exact)
    assert abs(math.log2(coarse / fine) - ORDER) < ORDER_SPREAD
    assert fine < FINE_ERROR


@pytest.mark.parametrize("method", ["grid", "mesh"])
def test_annulus_against_bessel(method):
    """The flat annulus 2 < r < 4 at δ = π/2, s = ½ (the spin structure that extends over the
    cap): the bundle methods converge to the Bessel levels."""
    alpha = math.asin(0.75)
    exact = cone_annulus_eigenvalues("1/2", K, alpha=alpha, r_inner=2.0, r_outer=4.0)
    params = {"alpha": alpha, "r_inner": 2.0, "r_outer": 4.0}
    coarse, fine = _errors(params, "1/2", method, exact)
    assert abs(math.log2(coarse / fine) - ORDER) < ORDER_SPREAD
    assert fine < FINE_ERROR

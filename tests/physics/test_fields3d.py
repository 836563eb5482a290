"""Potentials and the ξR ordering term on the 3D spaces (issue 22: "in the 3D spaces where
they apply"; a magnetic field and the da Costa term do not, and are refused).

Tolerances. The homogeneous spaces have a constant scalar curvature, so ξR is the exact shift
(ħ²/2m)ξR of every level, by every method: 1e-12 relative is rounding of the levels
(~1e-15) times the ten-odd operations of the shift, with a safety factor of ~100. The T³
potential is checked against the Mathieu characteristic value: the finite-volume grid is
O(h²), so the error at N = 24 is bounded by the Richardson estimate |E_12 − E_24|/3 (with a
safety factor 1.5: the next term is O(h⁴)), and the measured error ratio over one halving must
be 4 within ±15% (measured 4.06).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import mathieu_a

from curvedspin.classical.errors import InputError
from curvedspin.quantum.solve3d import solve_space


@pytest.mark.parametrize("space, params, R", [
    ("s3", {"radius": 2.0}, 6 / 4),
    ("s2xs1", {"radius": 1.0, "length": 2 * math.pi}, 2.0),
    ("berger", {"radius": 1.0, "eps": 0.5}, 8 - 2 * 0.5**2),
])
def test_xi_shifts_every_level_on_homogeneous_spaces(space, params, R):
    plain = solve_space(space, params=params, spin=1, k=8)
    xi = solve_space(space, params=params, spin=1, k=8, fields={"xi": 0.3})
    shift = 0.5 * 0.3 * R
    np.testing.assert_allclose(xi.eigenvalues - plain.eigenvalues, shift, rtol=1e-12)
    np.testing.assert_allclose(xi.exact, xi.eigenvalues, rtol=1e-12)
    assert xi.info["fields"]["xi"] == 0.3


def test_xi_on_the_bloch_grid_is_the_same_shift():
    plain = solve_space("s3", spin=1, k=6, method="grid", resolution=12)
    xi = solve_space("s3", spin=1, k=6, method="grid", resolution=12, fields={"xi": 0.5})
    assert xi.info["reduced_axes"] == plain.info["reduced_axes"] != []
    np.testing.assert_allclose(xi.eigenvalues - plain.eigenvalues, 0.5 * 0.5 * 6, rtol=1e-12)
    np.testing.assert_allclose(xi.exact - plain.exact, 0.5 * 0.5 * 6, rtol=1e-12)


def test_t3_cosine_potential_is_mathieu_at_order_two():
    """V = cos x on the cube T³ of side 2π, spin 0: ψ(x) solves −½ψ'' + cos x ψ = Eψ, i.e.
    Mathieu's equation in z = x/2 with a = 8E, q = 4: E₀ = a₀(4)/8."""
    exact = mathieu_a(0, 4.0) / 8
    E = {n: solve_space("t3", spin=0, k=2, method="grid", resolution=n,
                        fields={"potential": "cos(x)"}) for n in (12, 24)}
    assert E[24].info["reduced_axes"] == []        # the potential breaks the invariance
    assert E[24].exact is None
    e12, e24 = (E[n].eigenvalues[0] for n in (12, 24))
    assert abs(e24 - exact) <= 1.5 * abs(e12 - e24) / 3
    assert abs(e12 - exact) / abs(e24 - exact) == pytest.approx(4.0, rel=0.15)
    # below the potential's minimum nothing: the levels start above −1 and the solver found
    # the negative ground level (it shifts by the potential's minimum)
    assert -1 < e24 < 0


@pytest.mark.parametrize("fields, method, match", [
    ({"flux": 1}, "spectral", "magnetic"),
    ({"field": "1"}, "grid", "magnetic"),
    ({"ordering": "dacosta"}, "spectral", "da Costa"),
    ({"potential": "x"}, "spectral", "spectral basis"),
    ({"potential": "1/(x-x)"}, "grid", "division by zero"),
    ({"potential": "log(x - 3)"}, "grid", "not a finite"),
])
def test_refusals(fields, method, match):
    with pytest.raises(InputError, match=match):
        solve_space("t3", spin=0, k=2, method=method,
                    resolution=None if method == "spectral" else 6, fields=fields)


# ------------------------------------------------------------------------- evolution
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_evolve_space_with_a_potential_and_xi():
    """A constant potential V = −5 moves only the phase (centroids equal to rounding, the
    energy −5 exactly: the propagators run on H − V_min·M); cos x keeps the norm on the
    sparse path (the Bloch reduction is off); ξR on S³ shifts the energy by (ħ²/2m)ξR = 1.5
    and nothing else, spectral and Bloch alike."""
    from curvedspin.quantum.evolution3d import evolve_space_packet

    kw = dict(spin=1, at=(3.0, 3.0, 3.0), wavenumber=(2.0, 0.0, 0.0), width=0.35, t_end=0.3,
              samples=4, method="grid", resolution=8, propagator="chebyshev")
    a = evolve_space_packet("t3", **kw)
    b = evolve_space_packet("t3", **kw, fields={"potential": "-5"})
    np.testing.assert_allclose(b.data["centroid"], a.data["centroid"], atol=1e-10)
    np.testing.assert_allclose(b.data["energy"] - a.data["energy"], -5.0, atol=1e-10)
    c = evolve_space_packet("t3", **{**kw, "propagator": "cn"},
                            fields={"potential": "0.5*cos(x)"})
    np.testing.assert_allclose(c.data["norm"], 1.0, atol=1e-12)
    assert c.info["reduced_axes"] == [] and c.to_dict()["potential"] == "0.5*cos(x)"
    s3 = dict(spin=1, at=(0.7, 0.3, 0.2), wavenumber=(0, 4.0, 0), width=0.3, t_end=0.1,
              samples=3)
    for extra in ({}, {"method": "grid", "resolution": 6}):
        plain = evolve_space_packet("s3", **s3, **extra)
        xi = evolve_space_packet("s3", **s3, **extra, fields={"xi": 0.5})
        np.testing.assert_allclose(xi.data["energy"] - plain.data["energy"], 1.5, rtol=1e-12)
        np.testing.assert_allclose(xi.data["centroid"], plain.data["centroid"], atol=1e-12)
    with pytest.raises(InputError, match="Bloch"):
        evolve_space_packet("t3", **{**kw, "propagator": "bloch"},
                            fields={"potential": "cos(x)"})
    with pytest.raises(InputError, match="spectral basis"):
        evolve_space_packet("s3", **s3, fields={"potential": "x"})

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

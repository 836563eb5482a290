"""The da Costa thin-layer levels by three methods (issue 22 acceptance): axisym (spectral,
exact to ~1e-12) against grid and mesh on the torus R = 2, r = 1 and the oblate spheroid
(a, c) = (1, 0.5), spin 0, through the front door (solve_spectrum).

Bounds. Grid and mesh are O(h²), so with E_h and E_{h/2} the error of the finer run is
estimated by |E_{h/2} − E_h|/3 (Richardson); it must hold with a safety factor 1.5. The
extrapolation E_{h/2} + (E_{h/2} − E_h)/3 leaves O(h⁴), here at most 0.1 × the last
difference (measured 3e-4 … 2.3e-2 of it: a factor ≥ 4 of margin). Measured, 8 levels:
torus grid 5.3e-4 raw / 4.6e-7 extrapolated, mesh 1.3e-4 / 1.2e-6; spheroid grid
6.4e-3 / 1.0e-4, mesh (icosphere levels 4, 5) 1.6e-3 / 1.1e-4. The da Costa shift itself
(0.18 on the torus ground level, 0.26 on the spheroid's) is far above these.
"""

from __future__ import annotations

import numpy as np
import pytest

from curvedspin.quantum.solve import solve_spectrum

DACOSTA = {"ordering": "dacosta"}
LADDERS = {("torus", "grid"): (32, 64), ("torus", "mesh"): (32, 64),
           ("spheroid", "grid"): (32, 64), ("spheroid", "mesh"): (4, 5)}


@pytest.fixture(scope="module")
def axisym():
    return {surf: solve_spectrum(surf, spin=0, k=8, method="axisym", fields=DACOSTA)
            for surf in ("torus", "spheroid")}


@pytest.mark.parametrize("surface, method", list(LADDERS))
def test_dacosta_levels_agree_across_methods(axisym, surface, method):
    ref = axisym[surface].eigenvalues
    E = [solve_spectrum(surface, spin=0, k=8, method=method, resolution=r,
                        fields=DACOSTA).eigenvalues for r in LADDERS[surface, method]]
    diff = np.abs(E[1] - E[0])
    assert np.all(np.abs(E[1] - ref) <= 1.5 * diff / 3 + 1e-12)
    rich = E[1] + (E[1] - E[0]) / 3
    assert np.max(np.abs(rich - ref)) <= 0.1 * np.max(diff)
    assert axisym[surface].info["fields"]["ordering"] == "dacosta"


def test_dacosta_shifts_the_levels(axisym):
    """The thin-layer potential is attractive (−(ħ²/2m)((κ₁ − κ₂)/2)² ≤ 0): every level
    moves down, the ground levels by 0.176 (torus) and 0.264 (spheroid)."""
    for surf, drop in (("torus", 0.1756), ("spheroid", 0.2637)):
        plain = solve_spectrum(surf, spin=0, k=8, method="axisym").eigenvalues
        shift = axisym[surf].eigenvalues - plain
        assert np.all(shift <= 1e-12)
        assert -shift[0] == pytest.approx(drop, abs=5e-4)

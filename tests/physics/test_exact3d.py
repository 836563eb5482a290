"""curvedspin.quantum.exact3d: the exact 3D references against closed forms and brute force.

The levels are sums of a few exactly representable terms (l(l+1) − m² with halves, (n + δ)²
with δ ∈ {0, ½}) times 1/R², (2π/L)²: equal levels come out bit-identical, so multiplicities
are compared exactly and values to 1e-12 relative (rounding ~1e-16). The brute-force
references enumerate boxes of quantum numbers far larger than the module's bounds.
"""

from __future__ import annotations

import math
from collections import Counter
from fractions import Fraction

import numpy as np
import pytest

from curvedspin.classical.errors import InputError
from curvedspin.classical.spaces import SpaceError
from curvedspin.quantum.exact import sphere_eigenvalues
from curvedspin.quantum.exact3d import exact_energies, exact_levels, s2xs1_levels, t3_levels
from curvedspin.quantum.peter_weyl import berger_scalar_levels, s3_levels


def _multiplets(values: np.ndarray) -> list[tuple[float, int]]:
    """(level, multiplicity) in order; the last may be cut by ``count``."""
    out: list[tuple[float, int]] = []
    for v in values:
        if out and abs(v - out[-1][0]) <= 1e-12 * max(1.0, abs(v)):
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((float(v), 1))
    return out


def _brute_s2xs1(R: float, L: float, j: Fraction, delta: float, count: int,
                 top: int = 60) -> np.ndarray:
    vals = []
    for k in range(int(2 * j) + 1):
        m = j - k
        for dl in range(top):
            l = abs(m) + dl
            s2 = float(l * (l + 1) - m * m) / R**2
            for n in range(-top, top + 1):
                vals += [s2 + (2 * math.pi * (n + delta) / L) ** 2] * int(2 * l + 1)
    return np.sort(vals)[:count]


def _brute_t3(Ls, j: Fraction, shifts, count: int, top: int = 30) -> np.ndarray:
    n = np.arange(-top, top + 1)
    k = [(2 * math.pi * (n + d) / L) ** 2 for L, d in zip(Ls, shifts, strict=True)]
    vals = (k[0][:, None, None] + k[1][None, :, None] + k[2][None, None, :]).ravel()
    return np.sort(np.repeat(vals, int(2 * j) + 1))[:count]


def test_s2xs1_scalar_levels_are_sphere_multiplets():
    """j = 0 on a short circle (first z mode at (2π/L)² ≈ 158): l(l+1), (2l+1)-fold."""
    lam = s2xs1_levels(1.0, 0.5, 0, "pp", 36)
    assert _multiplets(lam) == [(l * (l + 1.0), 2 * l + 1) for l in range(6)]
    # L = 2π: λ = l(l+1) + n², (2l+1)-fold per (l, n)
    lam = s2xs1_levels(1.0, 2 * math.pi, 0, "pp", 45)
    assert _multiplets(lam)[:7] == [(0.0, 1), (1.0, 2), (2.0, 3), (3.0, 6), (4.0, 2),
                                    (6.0, 11), (7.0, 10)]


@pytest.mark.parametrize("j", ["1", "3/2"])
def test_s2xs1_weights_are_the_spin_weighted_sphere(j):
    """Below the first z mode the levels are those of spin weights m = −j … j on S²
    (quantum.exact.sphere_eigenvalues; energies there, λ = 2E)."""
    j = Fraction(j)
    count = 80
    lam = s2xs1_levels(1.0, 0.4, j, "pp", count)
    assert lam[-1] < (2 * math.pi / 0.4) ** 2
    ref = np.sort(np.concatenate([2 * sphere_eigenvalues(j - k, count)[0]
                                  for k in range(int(2 * j) + 1)]))[:count]
    assert np.allclose(lam, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("R, L, j, structure", [
    (1.0, 2 * math.pi, "0", "pp"), (1.0, 2 * math.pi, "1/2", "pa"), (1.0, 2 * math.pi, "1/2",
                                                                     "pp"),
    (3.0, 0.2, "1", "pp"), (0.2, 30.0, "1/2", "pa"), (2.0, 5.0, "3/2", "pa"),
    (1.0, 3.0, "1", "pa"),
])
def test_s2xs1_against_brute_force(R, L, j, structure):
    j = Fraction(j)
    delta = 0.5 if j.denominator == 2 and structure[1] == "a" else 0.0
    lam = s2xs1_levels(R, L, j, structure, 150)
    assert len(lam) == 150
    assert np.allclose(lam, _brute_s2xs1(R, L, j, delta, 150), rtol=1e-12, atol=1e-14)


def test_s2xs1_half_integer_antiperiodic_ground_state():
    """j = ½, 'pa', R = 1, L = 2π: (¾ − ¼) + ¼ = ¾, 2 weights × 2 (l = ½) × 2 (n = 0, −1)."""
    assert _multiplets(s2xs1_levels(1.0, 2 * math.pi, "1/2", "pa", 8)) == [(0.75, 8)]
    assert _multiplets(s2xs1_levels(1.0, 2 * math.pi, "1/2", "pp", 4)) == [(0.5, 4)]


def test_t3_multiplicities():
    # j = 0, L = 2π: n1² + n2² + n3², counted by r₃(n) = 1, 6, 12, 8, 6, 24
    lam = t3_levels((2 * math.pi,) * 3, 0, "ppp", 57)
    assert _multiplets(lam) == [(0.0, 1), (1.0, 6), (2.0, 12), (3.0, 8), (4.0, 6),
                                (5.0, 24)]
    # j = ½, 'aaa': 3 (π/L)² per axis … the eight (±½)³ waves × 2 components
    L = 1.5
    lam = t3_levels((L,) * 3, "1/2", "aaa", 17)
    assert _multiplets(lam)[0] == (pytest.approx(3 * (math.pi / L) ** 2, rel=1e-14), 16)
    assert lam[16] == pytest.approx((math.pi / L) ** 2 * (1 + 1 + 9), rel=1e-14)
    # integer j: the spin structure changes nothing; 2j+1 copies of the scalar levels
    assert np.array_equal(t3_levels((1, 2, 3), 1, "aaa", 30), t3_levels((1, 2, 3), 1, "ppp",
                                                                         30))
    assert np.array_equal(t3_levels((1, 2, 3), 1, "ppp", 30),
                          np.repeat(t3_levels((1, 2, 3), 0, "ppp", 10), 3))


@pytest.mark.parametrize("Ls, j, structure", [
    ((2 * math.pi,) * 3, "1/2", "apa"), ((0.5, 7.0, 40.0), "1/2", "aap"),
    ((1.0, 1.0, 1.0), "3/2", "paa"), ((3.0, 0.3, 1.0), "1", "ppp"),
])
def test_t3_against_brute_force(Ls, j, structure):
    j = Fraction(j)
    shifts = [0.5 if j.denominator == 2 and c == "a" else 0.0 for c in structure]
    lam = t3_levels(Ls, j, structure, 300)
    assert np.allclose(lam, _brute_t3(Ls, j, shifts, 300), rtol=1e-12, atol=1e-14)


def _s3_formula(j: Fraction, R: float, count: int) -> np.ndarray:
    """[2a(a+1) + 2b(b+1) − j(j+1)]/R², b ∈ a ⊗ j, (2a+1)(2b+1)-fold: a generous box."""
    vals = []
    for ta in range(40):
        a = Fraction(ta, 2)
        b = abs(a - j)
        while b <= a + j:
            vals += [float(2 * a * (a + 1) + 2 * b * (b + 1) - j * (j + 1)) / R**2] * int(
                (2 * a + 1) * (2 * b + 1))
            b += 1
    return np.sort(vals)[:count]


@pytest.mark.parametrize("j", ["0", "1/2", "1", "3/2"])
@pytest.mark.parametrize("R", [1.0, 2.0])
def test_s3_through_exact_levels(j, R):
    lam = exact_levels("s3", {"radius": R}, j, None, 80)
    assert np.allclose(lam, _s3_formula(Fraction(j), R, 80), rtol=1e-12, atol=0)
    if j == "0":    # l(l+2)/R², (l+1)²-fold
        assert _multiplets(lam)[:5] == [(l * (l + 2) / R**2, (l + 1) ** 2) for l in range(5)]


def test_berger_through_exact_levels():
    """Peter–Weyl, any j: j = 0 against the closed form, ε = 1 against round S³."""
    lam = exact_levels("berger", {"radius": 2, "eps": 0.5}, 0, "pp", 60)
    assert np.allclose(lam, berger_scalar_levels(60, radius=2.0, eps=0.5), rtol=1e-10,
                       atol=1e-12)
    for j in ("1/2", "1"):
        lam = exact_levels("berger", {"eps": 1}, j, None, 40)
        assert np.allclose(lam, s3_levels(j, 40), rtol=1e-10, atol=1e-12)
    assert len(exact_levels("berger", None, "3/2", None, 25)) == 25


def test_exact_levels_dispatch_and_energies():
    assert exact_levels("conformal", None, "1/2", "aaa", 10) is None
    assert exact_levels("metric", {"sides": "dpp"}, 0, "pa", 10) is None
    assert np.array_equal(exact_levels("s2xs1", {"radius": 2, "length": "2*pi"}, "1/2", "pa",
                                       20), s2xs1_levels(2.0, 2 * math.pi, "1/2", "pa", 20))
    assert np.array_equal(exact_levels("t3", {"Lx": 1, "Ly": 2}, "1/2", "apa", 20),
                          t3_levels((1.0, 2.0, 2 * math.pi), "1/2", "apa", 20))
    lam = exact_levels("t3", None, "1/2", "aaa", 20)
    assert np.array_equal(exact_energies("t3", None, "1/2", "aaa", 20), lam / 2)
    assert np.allclose(exact_energies("s3", None, 1, None, 20, hbar=2.0, mass=3.0),
                       4 * exact_levels("s3", None, 1, None, 20) / 6)
    assert exact_energies("metric", None, 0) is None


@pytest.mark.parametrize("call, error, message", [
    (lambda: exact_levels("s3", None, 0, "pa"), SpaceError, "spin_structure 'pa'"),
    (lambda: exact_levels("s2xs1", None, "1/2", "ap"), SpaceError, "contractible"),
    (lambda: exact_levels("t3", None, 0, "pp"), SpaceError, "not allowed on t3"),
    (lambda: exact_levels("lens", None, 0), SpaceError, "unknown space 'lens'"),
    (lambda: exact_levels("s3", {"radius": "-1"}, 0), InputError, "radius must be a positive"),
    (lambda: exact_levels("berger", {"eps": "0"}, 0), InputError, "eps must be a positive"),
    (lambda: exact_levels("s3", None, "-1"), InputError, "j must be ≥ 0"),
    (lambda: exact_levels("s3", None, "1/3"), InputError, "half-integer"),
    (lambda: exact_levels("t3", None, 0, None, 0), InputError, "count must be a positive"),
    (lambda: s2xs1_levels(0.0, 1.0, 0), InputError, "radius must be a positive"),
    (lambda: t3_levels((1.0, 2.0), 0), InputError, "three lengths"),
    (lambda: t3_levels((1.0, 2.0, -3.0), 0), InputError, "Lz must be a positive"),
])
def test_bad_input_is_refused(call, error, message):
    with pytest.raises(error) as info:
        call()
    assert "\n" not in str(info.value)
    if message:
        assert message in str(info.value)


def test_every_count_is_exact_length_and_sorted():
    for count in (1, 2, 7, 500):
        for lam in (s2xs1_levels(1.0, 1.0, "1/2", "pa", count),
                    t3_levels((1.0, 1.0, 1.0), "1/2", "aaa", count)):
            assert len(lam) == count and np.all(np.diff(lam) >= 0)
    assert Counter(s2xs1_levels(1.0, 0.1, 0, "pp", 1).tolist()) == {0.0: 1}

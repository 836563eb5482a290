"""The formula parser's bounds (issue 23): size, depth and magnitude, evaluated by the
project's own float evaluator, so that no string reaches unbounded sympy work.

Hypothesis fuzzes the parser with random strings of the formula alphabet and with random
syntax trees (numbers, the variable, constants, + - * / **, unary signs, the functions),
bounded to about 20 s together; ``CURVEDSPIN_FUZZ_EXAMPLES=N`` runs N examples per test.
"""

from __future__ import annotations

import math
import os
import re
import time

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from curvedspin.classical.formula import (
    FUNCTIONS,
    MAX_DEPTH,
    FormulaError,
    evaluate,
    parse_formula,
    parse_number,
)

EXAMPLES = int(os.environ.get("CURVEDSPIN_FUZZ_EXAMPLES", "1500"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                derandomize="CURVEDSPIN_FUZZ_EXAMPLES" not in os.environ)
T = sp.Symbol("t", real=True)
ALPHABET = "t0123456789.e+-*/() ,sincoqrtaxplgbhm_"


def _quick(function, *args):
    """``function(*args)``: a result or FormulaError, and under 2 s."""
    start = time.perf_counter()
    try:
        result = function(*args)
    except FormulaError as exc:
        assert str(exc) and "\n" not in str(exc)
        result = None
    assert time.perf_counter() - start < 2
    return result


@pytest.mark.parametrize("text", [
    "0.0/0.0", "1/0.0", "sqrt(-1)", "log(0)", "acos(2)", "(-8)**(1/3)", "0**-1",
    "9**9**9", "2**64**64", "(2**60)**60", "((2**64)**64)**64", "exp(exp(exp(10)))",
    "exp(1000)", "1e400", "1" + "0" * 400, "-" * 999 + "1", "(" * 250 + "1" + ")" * 250,
    "+".join(["1"] * 300), "x" * 1001, "\x00", "1\udcff", "nan", "inf",
])
def test_numbers_out_of_bounds_are_refused_quickly(text):
    start = time.perf_counter()
    with pytest.raises(FormulaError):
        parse_number(text)
    with pytest.raises(FormulaError):
        parse_formula(text, ["t"])
    assert time.perf_counter() - start < 0.5


@pytest.mark.parametrize("text", [
    "t**64**64", "(t**64)**65", "t**(2**60)", "exp(exp(exp(10)))*t", "t/0.0", "t/(t-t)",
    "sqrt(-1)*t", "t + 0.0/0.0", "-" * 200 + "t", "\udcff + t",
])
def test_formulas_out_of_bounds_are_refused(text):
    with pytest.raises(FormulaError):
        parse_formula(text, ["t"])


def test_the_bounds_leave_ordinary_formulas_alone():
    assert parse_number("-" * (MAX_DEPTH - 2) + "2") == 2
    assert parse_number("2**64") == 2.0**64
    assert parse_number("max(1, 2, sqrt(9))") == 3
    assert parse_number("exp(690)") == pytest.approx(math.exp(690))
    assert parse_formula("(t**2)**32", ["t"]) == T**64
    assert parse_formula("1 + cos(t)/2 + pi", ["t"]) == 1 + sp.cos(T) / 2 + sp.pi


def test_parse_number_never_uses_sympy(monkeypatch):
    """Numbers go through the float evaluator only: no sympy assumption system."""
    import curvedspin.classical.formula as formula

    monkeypatch.setattr(formula, "sp", None)
    assert parse_number("2*pi + sqrt(2)/3") == pytest.approx(2 * math.pi + math.sqrt(2) / 3)


@FUZZ
@given(st.text(alphabet=ALPHABET, max_size=60))
def test_random_strings(text):
    value = _quick(parse_number, text)
    assert value is None or math.isfinite(value)
    expr = _quick(parse_formula, text, ["t"])
    assert expr is None or expr.free_symbols <= {T}


def _trees():
    leaves = st.one_of(st.integers(-10**6, 10**6).map(str),
                       st.floats(-1e6, 1e6, allow_nan=False).map(repr),
                       st.sampled_from(["t", "pi", "e", "0", "0.0", "1e308", "64"]))

    def grow(children):
        return st.one_of(
            st.tuples(children, st.sampled_from("+-*/"), children).map(
                lambda x: f"({x[0]} {x[1]} {x[2]})"),
            st.tuples(children, children).map(lambda x: f"({x[0]})**({x[1]})"),
            st.tuples(st.sampled_from("+-"), children).map(lambda x: f"{x[0]}{x[1]}"),
            st.tuples(st.sampled_from(sorted(FUNCTIONS)), children).map(
                lambda x: f"{x[0]}({x[1]})"),
            st.tuples(st.sampled_from(["max", "min"]), children, children).map(
                lambda x: f"{x[0]}({x[1]}, {x[2]})"),
        )

    return st.recursive(leaves, grow, max_leaves=12)


@FUZZ
@given(_trees())
def test_random_syntax_trees(text):
    """A tree gives a formula or one FormulaError line, quickly; without the variable, the
    float evaluator and sympy's expression (evaluated in floats) agree where both give a
    finite real number."""
    expr = _quick(parse_formula, text, ["t"])
    if "t" in text.replace("sqrt", "").replace("atan", "").replace("tan", ""):
        return
    if ("max" in text or "min" in text or re.search(r"(?<!a)(sin|cos|tan)\(", text)
            or re.search(r"e-\d{3}", text)):
        # sympy's max/min are (a + b ± |a − b|)/2: rounding the float max does not make;
        # a periodic function of a large argument magnifies its last digit; and floats
        # underflow where sympy's numbers do not
        return
    value = _quick(parse_number, text)
    if expr is None or value is None:
        return
    assert math.isfinite(value)
    try:   # sympy's expression evaluated in floats too (the same conditioning)
        reference = complex(sp.lambdify([], expr, "math")())
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return
    if reference.imag == 0 and math.isfinite(reference.real):
        assert value == pytest.approx(reference.real, rel=1e-9, abs=1e-9)


def test_evaluate_refuses_names_outside_the_language():
    with pytest.raises(FormulaError, match="unknown name 't'"):
        evaluate("t + 1")
    with pytest.raises(FormulaError, match="not allowed"):
        evaluate("__import__('os')")

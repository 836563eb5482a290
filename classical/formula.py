"""A restricted parser for user formulas: nothing from the input is ever evaluated as Python.

The text is parsed by :mod:`ast` into a syntax tree, and only these nodes are translated,
one by one, into sympy objects: numbers, the caller's variables, the whitelisted constants and
functions below, ``+ - * / **``, unary ``+``/``-`` and parentheses. ``min`` and ``max`` take two
or more arguments and are written with abs (max(a, b) = (a + b + |a − b|)/2), so every
piecewise formula reaches the geometry with one kind of kink, whose derivative sympy gives as
sign() and numpy evaluates. Everything else — names
not on the list, attribute access, subscripts, strings, lambdas, calls of anything but a
whitelisted function, keyword arguments, comparisons, … — raises :class:`FormulaError` with one
line saying what was refused. ``sympify`` is never called on the text.

Bounds, so that no string reaches unbounded work: at most 1000 characters, a syntax tree at
most 200 levels deep (thousands of unary minus signs) and of at most 600 nodes; every
subexpression without variables is first evaluated by :func:`evaluate`, the module's own
float evaluator (math functions only, no sympy), and refused unless its value is a finite
real number below 1e300 in size — an exponent tower that passes the per-exponent check,
``exp(exp(exp(10)))``, ``0.0/0.0``, ``sqrt(-1)``, ``1/0.0``; exponents are at most 64, and
nested powers of a variable at most 4096 in all. :func:`parse_number` uses only the float
evaluator: no sympy (and so no sympy assumption recursion) is reachable from a number.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Iterable

import sympy as sp

from .formula_syntax import (
    BINARY_OPERATORS,
    MAX_DEPTH,
    MAX_LENGTH,
    MAX_MAGNITUDE,
    MAX_NODES,
    MAX_POWER,
    MAX_TOTAL_POWER,
    FormulaError,
    check_call,
    describe,
    evaluate,
    parse_number,
    refuse_name,
    syntax_tree,
)

__all__ = ["FormulaError", "parse_formula", "parse_number", "evaluate", "FUNCTIONS",
           "VARIADIC", "CONSTANTS", "MAX_LENGTH", "MAX_DEPTH", "MAX_NODES", "MAX_MAGNITUDE"]

FUNCTIONS: dict[str, sp.Function] = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan,
    "asin": sp.asin, "acos": sp.acos, "atan": sp.atan,
    "sinh": sp.sinh, "cosh": sp.cosh, "tanh": sp.tanh,
    "exp": sp.exp, "log": sp.log, "sqrt": sp.sqrt, "abs": sp.Abs,
}
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "e": sp.E}


def _max2(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """max(a, b) written with abs (sympy's Max would differentiate to Heaviside steps)."""
    return (a + b + sp.Abs(a - b)) / 2


def _min2(a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """min(a, b) written with abs."""
    return (a + b - sp.Abs(a - b)) / 2


# functions of two or more arguments, folded pairwise from the left
VARIADIC: dict[str, Callable[[sp.Expr, sp.Expr], sp.Expr]] = {"max": _max2, "min": _min2}


def parse_formula(text: str, variables: Iterable[sp.Symbol | str] = ()) -> sp.Expr:
    """Parse ``text`` into a sympy expression in ``variables`` (symbols or names).

    >>> parse_formula("2 + cos(t)", ["t"])
    cos(t) + 2
    """
    tree = syntax_tree(text)
    symbols = {}
    for v in variables:
        sym = sp.Symbol(v, real=True) if isinstance(v, str) else v
        symbols[str(sym)] = sym

    def build(node: ast.AST) -> sp.Expr:
        if isinstance(node, ast.Expression):
            return build(node.body)
        if not isinstance(node, ast.Name) and _constant(node, symbols):
            # magnitude first, in floats: refuses what sympy would overflow or expand
            evaluate(node)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise FormulaError(f"{describe(node)} are not allowed in a formula")
            if isinstance(node.value, float):
                if not math.isfinite(node.value):
                    raise FormulaError("a number in the formula is not finite")
                return sp.Float(node.value)
            return sp.Integer(node.value)
        if isinstance(node, ast.Name):
            if node.id in symbols:
                return symbols[node.id]
            if node.id in CONSTANTS and not node.id.startswith("_"):
                return CONSTANTS[node.id]
            refuse_name(node.id, symbols)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.UAdd | ast.USub):
            val = build(node.operand)
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.BinOp) and isinstance(node.op, BINARY_OPERATORS):
            left, right = build(node.left), build(node.right)
            if isinstance(node.op, ast.Add):
                return left + right
            if isinstance(node.op, ast.Sub):
                return left - right
            if isinstance(node.op, ast.Mult):
                return left * right
            if isinstance(node.op, ast.Div):
                if right == 0 or (right.is_Number and right.is_zero):
                    raise FormulaError("division by zero in the formula")
                return left / right
            # a huge integer power would make sympy expand without end
            if _constant(node.right, symbols):
                exponent = evaluate(node.right)
                if abs(exponent) > MAX_POWER:
                    raise FormulaError(f"exponent {exponent:g} too large (at most "
                                       f"{MAX_POWER})")
            out = left**right
            if (isinstance(out, sp.Pow) and out.exp.is_Number
                    and abs(float(out.exp)) > MAX_TOTAL_POWER):
                raise FormulaError(f"nested powers give exponent {out.exp} (at most "
                                   f"{MAX_TOTAL_POWER})")
            return out
        if isinstance(node, ast.BinOp):
            raise FormulaError(f"operator {type(node.op).__name__} is not allowed "
                               "(only + - * / ** and parentheses)")
        if isinstance(node, ast.Call):
            fname = check_call(node)
            if fname in VARIADIC:
                args = [build(a) for a in node.args]
                out = args[0]
                for a in args[1:]:
                    out = VARIADIC[fname](out, a)
                return out
            return FUNCTIONS[fname](build(node.args[0]))
        raise FormulaError(f"{describe(node)} are not allowed in a formula")

    return build(tree)

def _constant(node: ast.AST, symbols: dict) -> bool:
    """Whether ``node`` holds no variable (every name in it is a constant or function)."""
    return not any(isinstance(n, ast.Name) and n.id in symbols for n in ast.walk(node))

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
import warnings
from collections.abc import Callable, Iterable

import sympy as sp

from .errors import InputError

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

_FUNCTION_NAMES = sorted([*FUNCTIONS, *VARIADIC])
_BINARY = {ast.Add: sp.Add, ast.Sub: None, ast.Mult: sp.Mul, ast.Div: None, ast.Pow: sp.Pow}
MAX_LENGTH = _MAX_LENGTH = 1000
MAX_DEPTH = 200           # levels of the syntax tree (a sum of n terms nests n deep)
MAX_NODES = 600           # nodes of the syntax tree
MAX_MAGNITUDE = 1e300     # of any subexpression without variables
_MAX_POWER = 64
_MAX_TOTAL_POWER = _MAX_POWER**2

# the float twins of FUNCTIONS for evaluate (math raises ValueError outside the real domain
# and OverflowError past the float range: both are refusals)
_FLOAT_FUNCTIONS: dict[str, Callable[[float], float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan,
    "asin": math.asin, "acos": math.acos, "atan": math.atan,
    "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
    "exp": math.exp, "log": math.log, "sqrt": math.sqrt, "abs": abs,
}
_FLOAT_CONSTANTS = {"pi": math.pi, "e": math.e}


class FormulaError(InputError):
    """A formula that is not in the accepted language (one-line message)."""


def _describe(node: ast.AST) -> str:
    kinds = {
        ast.Attribute: "attribute access", ast.Subscript: "subscripts",
        ast.Lambda: "lambdas", ast.Constant: "non-numeric constants (strings, bytes, None)",
        ast.Compare: "comparisons", ast.BoolOp: "boolean operators", ast.IfExp: "if-expressions",
        ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts", ast.Set: "sets",
        ast.ListComp: "comprehensions", ast.GeneratorExp: "comprehensions",
        ast.Starred: "starred arguments", ast.NamedExpr: "assignments",
        ast.JoinedStr: "f-strings", ast.Await: "await",
    }
    for kind, text in kinds.items():
        if isinstance(node, kind):
            return text
    return type(node).__name__


def parse_formula(text: str, variables: Iterable[sp.Symbol | str] = ()) -> sp.Expr:
    """Parse ``text`` into a sympy expression in ``variables`` (symbols or names).

    >>> parse_formula("2 + cos(t)", ["t"])
    cos(t) + 2
    """
    tree = _tree(text)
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
                raise FormulaError(f"{_describe(node)} are not allowed in a formula")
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
            _refuse_name(node.id, symbols)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.UAdd | ast.USub):
            val = build(node.operand)
            return -val if isinstance(node.op, ast.USub) else val
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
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
                if abs(exponent) > _MAX_POWER:
                    raise FormulaError(f"exponent {exponent:g} too large (at most "
                                       f"{_MAX_POWER})")
            out = left**right
            if (isinstance(out, sp.Pow) and out.exp.is_Number
                    and abs(float(out.exp)) > _MAX_TOTAL_POWER):
                raise FormulaError(f"nested powers give exponent {out.exp} (at most "
                                   f"{_MAX_TOTAL_POWER})")
            return out
        if isinstance(node, ast.BinOp):
            raise FormulaError(f"operator {type(node.op).__name__} is not allowed "
                               "(only + - * / ** and parentheses)")
        if isinstance(node, ast.Call):
            fname = _check_call(node)
            if fname in VARIADIC:
                args = [build(a) for a in node.args]
                out = args[0]
                for a in args[1:]:
                    out = VARIADIC[fname](out, a)
                return out
            return FUNCTIONS[fname](build(node.args[0]))
        raise FormulaError(f"{_describe(node)} are not allowed in a formula")

    return build(tree)


def parse_number(text: str | float | int, name: str = "value") -> float:
    """Parse a numeric parameter (``"2"``, ``"2*pi"``, ``"1/3"``) into a finite float, by
    :func:`evaluate` (no sympy)."""
    if isinstance(text, bool):
        raise FormulaError(f"{name} must be a number")
    if isinstance(text, int | float):
        try:
            value = float(text)
        except OverflowError:
            raise FormulaError(f"{name}={text!r} is not finite") from None
    else:
        try:  # plain numbers skip the parser
            value = float(text)
        except (ValueError, TypeError):
            value = None
        if value is not None and math.isfinite(value):
            return value
        try:
            value = evaluate(_tree(text))
        except FormulaError as exc:
            raise FormulaError(f"{name}={_shown(text)}: {exc}") from None
    if not math.isfinite(value):
        raise FormulaError(f"{name}={_shown(text)} is not finite")
    return value


def _refuse_name(name: str, symbols: dict) -> None:
    """Raise the FormulaError of a name that is not a variable or constant here."""
    if name.startswith("_"):
        raise FormulaError(f"name {name!r} is not allowed (no underscore names)")
    if name in FUNCTIONS or name in VARIADIC:
        raise FormulaError(f"function {name!r} must be called, e.g. {name}(x)")
    allowed = sorted(symbols) + sorted(CONSTANTS)
    raise FormulaError(f"unknown name {name!r} (allowed: {', '.join(allowed)} and "
                       f"the functions {', '.join(_FUNCTION_NAMES)})")


def _check_call(node: ast.Call) -> str:
    """The name of a call's function, once the call is checked to be in the language."""
    if not isinstance(node.func, ast.Name):
        raise FormulaError(f"only the functions {', '.join(_FUNCTION_NAMES)} may be called")
    fname = node.func.id
    if fname in VARIADIC:
        if node.keywords or len(node.args) < 2:
            raise FormulaError(f"{fname}() takes two or more positional arguments")
        return fname
    if fname not in FUNCTIONS:
        raise FormulaError(f"function {fname!r} is not allowed (allowed: "
                           f"{', '.join(_FUNCTION_NAMES)})")
    if node.keywords or len(node.args) != 1:
        raise FormulaError(f"{fname}() takes exactly one positional argument")
    return fname


def _shown(text: object) -> str:
    """``text`` for a message: its repr, cut to 60 characters."""
    shown = repr(text)
    return shown if len(shown) <= 60 else shown[:57] + "..."


def _tree(text: object) -> ast.Expression:
    """The syntax tree of ``text``, refused (FormulaError) if it is not a string, too long,
    not an expression, or too deep or large (checked without recursion)."""
    if not isinstance(text, str):
        raise FormulaError("a formula must be a string")
    if len(text) > _MAX_LENGTH:
        raise FormulaError(f"formula longer than {_MAX_LENGTH} characters")
    if "\x00" in text:
        raise FormulaError("a formula cannot contain a NUL character")
    try:
        text.encode("utf-8")
    except UnicodeError:   # argv bytes that are not UTF-8 arrive as lone surrogates
        raise FormulaError(f"formula {_shown(text)} is not valid UTF-8 text") from None
    try:
        # Python's tokenizer warns (on stderr) about input such as "1if": the user gets one
        # error line from us instead
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise FormulaError(f"not a formula: {_shown(text)} ({exc.msg})") from None
    except (RecursionError, MemoryError, ValueError):
        raise FormulaError(f"formula nested too deeply (at most {MAX_DEPTH} levels)") from None
    stack, nodes = [(tree, 0)], 0
    while stack:
        node, depth = stack.pop()
        nodes += 1
        if depth > MAX_DEPTH:
            raise FormulaError(f"formula nested too deeply (at most {MAX_DEPTH} levels)")
        if nodes > MAX_NODES:
            raise FormulaError(f"formula too large (at most {MAX_NODES} terms)")
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return tree


def _constant(node: ast.AST, symbols: dict) -> bool:
    """Whether ``node`` holds no variable (every name in it is a constant or function)."""
    return not any(isinstance(n, ast.Name) and n.id in symbols for n in ast.walk(node))


def evaluate(node: ast.AST | str) -> float:
    """The value of a formula without variables (a string, or a tree from the parser), in
    floats by the :mod:`math` functions: the project's own evaluator, nothing from the input
    run as Python. Refuses (FormulaError) whatever is not a finite real number of size at
    most 1e300 at any step: overflow, 0/0, division by zero, sqrt(-1), log(0), unknown
    names, any construct outside the language."""
    if isinstance(node, str):
        node = _tree(node)
    try:
        value = _evaluate(node)
    except OverflowError:
        raise FormulaError("a number in the formula is too large") from None
    except ZeroDivisionError:
        raise FormulaError("division by zero in the formula") from None
    except (ValueError, TypeError) as exc:   # math domain errors, complex results
        if isinstance(exc, FormulaError):
            raise
        raise FormulaError("the formula is not a real number (e.g. sqrt or log of a "
                           "negative number)") from None
    return value


def _evaluate(node: ast.AST) -> float:
    if isinstance(node, ast.Expression):
        return _evaluate(node.body)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise FormulaError(f"{_describe(node)} are not allowed in a formula")
        value = float(node.value)
    elif isinstance(node, ast.Name):
        if node.id not in _FLOAT_CONSTANTS:
            _refuse_name(node.id, {})
        value = _FLOAT_CONSTANTS[node.id]
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.UAdd | ast.USub):
        value = _evaluate(node.operand)
        value = -value if isinstance(node.op, ast.USub) else value
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        a, b = _evaluate(node.left), _evaluate(node.right)
        if isinstance(node.op, ast.Add):
            value = a + b
        elif isinstance(node.op, ast.Sub):
            value = a - b
        elif isinstance(node.op, ast.Mult):
            value = a * b
        elif isinstance(node.op, ast.Div):
            value = a / b
        else:
            if abs(b) > _MAX_POWER:
                raise FormulaError(f"exponent {b:g} too large (at most {_MAX_POWER})")
            value = math.pow(a, b)
    elif isinstance(node, ast.Call):
        name = _check_call(node)
        args = [_evaluate(a) for a in node.args]
        value = ((max if name == "max" else min)(args) if name in VARIADIC
                 else _FLOAT_FUNCTIONS[name](args[0]))
    else:
        raise FormulaError(f"{_describe(node)} are not allowed in a formula")
    if not (math.isfinite(value) and abs(value) <= MAX_MAGNITUDE):
        raise FormulaError("a value in the formula is not finite or larger than 1e300 "
                           "(0/0, an overflowing power or exponential)")
    return value

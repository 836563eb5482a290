"""The sympy-free half of the formula language: syntax checks, bounds and the float evaluator.

:func:`parse_number` and :func:`evaluate` read numbers and formulas without variables by the
module's own evaluator (the :mod:`math` functions on an :mod:`ast` tree, nothing run as
Python); :mod:`.formula` builds the sympy expressions of formulas with variables on the same
checks. Kept apart so that a command line reading ``--width 0.3`` or ``--t-end 2*pi`` does not
import sympy (half a second per process); the language itself is described in
:mod:`.formula`.
"""

from __future__ import annotations

import ast
import math
import warnings
from collections.abc import Callable

from .errors import InputError

__all__ = ["FormulaError", "parse_number", "evaluate", "FUNCTION_NAMES", "VARIADIC_NAMES",
           "CONSTANT_NAMES", "MAX_LENGTH", "MAX_DEPTH", "MAX_NODES", "MAX_MAGNITUDE",
           "MAX_POWER", "MAX_TOTAL_POWER", "BINARY_OPERATORS", "describe", "syntax_tree",
           "check_call", "refuse_name", "shown"]

# the language's names: :mod:`.formula` maps them to sympy, _FLOAT_FUNCTIONS to math
FUNCTION_NAMES = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh",
                  "exp", "log", "sqrt", "abs")
VARIADIC_NAMES = ("max", "min")       # two or more arguments, folded pairwise from the left
CONSTANT_NAMES = ("pi", "e")
BINARY_OPERATORS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)
_FUNCTION_NAMES = sorted([*FUNCTION_NAMES, *VARIADIC_NAMES])
MAX_LENGTH = 1000
MAX_DEPTH = 200           # levels of the syntax tree (a sum of n terms nests n deep)
MAX_NODES = 600           # nodes of the syntax tree
MAX_MAGNITUDE = 1e300     # of any subexpression without variables
MAX_POWER = 64
MAX_TOTAL_POWER = MAX_POWER**2

# the float twins of the functions (math raises ValueError outside the real domain and
# OverflowError past the float range: both are refusals)
_FLOAT_FUNCTIONS: dict[str, Callable[[float], float]] = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan,
    "asin": math.asin, "acos": math.acos, "atan": math.atan,
    "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh,
    "exp": math.exp, "log": math.log, "sqrt": math.sqrt, "abs": abs,
}
_FLOAT_CONSTANTS = {"pi": math.pi, "e": math.e}


class FormulaError(InputError):
    """A formula that is not in the accepted language (one-line message)."""


def describe(node: ast.AST) -> str:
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
            value = evaluate(syntax_tree(text))
        except FormulaError as exc:
            raise FormulaError(f"{name}={shown(text)}: {exc}") from None
    if not math.isfinite(value):
        raise FormulaError(f"{name}={shown(text)} is not finite")
    return value


def refuse_name(name: str, symbols: dict) -> None:
    """Raise the FormulaError of a name that is not a variable or constant here."""
    if name.startswith("_"):
        raise FormulaError(f"name {name!r} is not allowed (no underscore names)")
    if name in FUNCTION_NAMES or name in VARIADIC_NAMES:
        raise FormulaError(f"function {name!r} must be called, e.g. {name}(x)")
    allowed = sorted(symbols) + sorted(CONSTANT_NAMES)
    raise FormulaError(f"unknown name {name!r} (allowed: {', '.join(allowed)} and "
                       f"the functions {', '.join(_FUNCTION_NAMES)})")


def check_call(node: ast.Call) -> str:
    """The name of a call's function, once the call is checked to be in the language."""
    if not isinstance(node.func, ast.Name):
        raise FormulaError(f"only the functions {', '.join(_FUNCTION_NAMES)} may be called")
    fname = node.func.id
    if fname in VARIADIC_NAMES:
        if node.keywords or len(node.args) < 2:
            raise FormulaError(f"{fname}() takes two or more positional arguments")
        return fname
    if fname not in FUNCTION_NAMES:
        raise FormulaError(f"function {fname!r} is not allowed (allowed: "
                           f"{', '.join(_FUNCTION_NAMES)})")
    if node.keywords or len(node.args) != 1:
        raise FormulaError(f"{fname}() takes exactly one positional argument")
    return fname


def shown(text: object) -> str:
    """``text`` for a message: its repr, cut to 60 characters."""
    shown = repr(text)
    return shown if len(shown) <= 60 else shown[:57] + "..."


def syntax_tree(text: object) -> ast.Expression:
    """The syntax tree of ``text``, refused (FormulaError) if it is not a string, too long,
    not an expression, or too deep or large (checked without recursion)."""
    if not isinstance(text, str):
        raise FormulaError("a formula must be a string")
    if len(text) > MAX_LENGTH:
        raise FormulaError(f"formula longer than {MAX_LENGTH} characters")
    if "\x00" in text:
        raise FormulaError("a formula cannot contain a NUL character")
    try:
        text.encode("utf-8")
    except UnicodeError:   # argv bytes that are not UTF-8 arrive as lone surrogates
        raise FormulaError(f"formula {shown(text)} is not valid UTF-8 text") from None
    try:
        # Python's tokenizer warns (on stderr) about input such as "1if": the user gets one
        # error line from us instead
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise FormulaError(f"not a formula: {shown(text)} ({exc.msg})") from None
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


def evaluate(node: ast.AST | str) -> float:
    """The value of a formula without variables (a string, or a tree from the parser), in
    floats by the :mod:`math` functions: the project's own evaluator, nothing from the input
    run as Python. Refuses (FormulaError) whatever is not a finite real number of size at
    most 1e300 at any step: overflow, 0/0, division by zero, sqrt(-1), log(0), unknown
    names, any construct outside the language."""
    if isinstance(node, str):
        node = syntax_tree(node)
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
            raise FormulaError(f"{describe(node)} are not allowed in a formula")
        value = float(node.value)
    elif isinstance(node, ast.Name):
        if node.id not in _FLOAT_CONSTANTS:
            refuse_name(node.id, {})
        value = _FLOAT_CONSTANTS[node.id]
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.UAdd | ast.USub):
        value = _evaluate(node.operand)
        value = -value if isinstance(node.op, ast.USub) else value
    elif isinstance(node, ast.BinOp) and isinstance(node.op, BINARY_OPERATORS):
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
            if abs(b) > MAX_POWER:
                raise FormulaError(f"exponent {b:g} too large (at most {MAX_POWER})")
            value = math.pow(a, b)
    elif isinstance(node, ast.Call):
        name = check_call(node)
        args = [_evaluate(a) for a in node.args]
        value = ((max if name == "max" else min)(args) if name in VARIADIC_NAMES
                 else _FLOAT_FUNCTIONS[name](args[0]))
    else:
        raise FormulaError(f"{describe(node)} are not allowed in a formula")
    if not (math.isfinite(value) and abs(value) <= MAX_MAGNITUDE):
        raise FormulaError("a value in the formula is not finite or larger than 1e300 "
                           "(0/0, an overflowing power or exponential)")
    return value

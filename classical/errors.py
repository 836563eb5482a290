"""The errors curvedspin raises: one root, and a subclass for each kind a caller may catch.

* :class:`CurvedspinError` — the root: ``except curvedspin.CurvedspinError`` catches them all;
* :class:`InputError` — bad input (a spin, a surface, a formula, a mesh, a resolution …),
  also a ValueError;
* :class:`ConvergenceError` — an iterative solver that did not converge, also a RuntimeError;
* :class:`MemoryLimitError` — a problem that would not fit in the memory available, also a
  MemoryError (raised *before* the allocation, with the estimate in the message).

Messages are one line and name the Python parameter (``resolution``, ``k``); the command line
prints them with its own flag names and exits with status 2. Any other exception is a bug
and keeps its traceback.
"""

from __future__ import annotations

__all__ = ["CurvedspinError", "InputError", "ConvergenceError", "MemoryLimitError",
           "finite_number"]


class CurvedspinError(Exception):
    """The root of every error curvedspin reports: a one-line message.

    ``params`` names the Python parameters the message mentions (by those names, e.g.
    "lower resolution or k"): the command line rewrites them as its flags (``--resolution``,
    ``--k``), so neither kind of caller reads the other's vocabulary.
    """

    def __init__(self, *args: object, params: tuple[str, ...] = ()) -> None:
        super().__init__(*args)
        self.params = tuple(params)

    def message_for_flags(self) -> str:
        """The message with each parameter in ``params`` written as its command-line flag
        (``spin_structure`` → ``--spin-structure``)."""
        import re

        text = str(self)
        for name in self.params:
            flag = "--" + name.replace("_", "-")
            text = re.sub(rf"(?<![\w-]){re.escape(name)}(?![\w-])", flag, text)
        return text


class InputError(CurvedspinError, ValueError):
    """Bad input: a spin, a surface or parameter, a formula, a mesh file, a resolution …"""


class ConvergenceError(CurvedspinError, RuntimeError):
    """An iterative method stopped before reaching its tolerance."""


class MemoryLimitError(CurvedspinError, MemoryError):
    """The problem would not fit in the memory available (estimated before allocating)."""


def finite_number(name: str, value: object, error: type[InputError] = InputError
                  ) -> float | None:
    """``value`` as a finite float (None stays None), else ``error`` naming ``name``: the
    one check of the numbers of the field settings, classical and quantum alike (here, so
    that neither side imports the other's sympy-using modules for it)."""
    import math

    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be a number, got {value!r}", params=(name,)) from None
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {value!r}", params=(name,))
    return v

"""The catalogue's parameter errors and checks, shared by :mod:`.surfaces` and the surfaces
that live in modules of their own (:mod:`.capped_cone`)."""

from __future__ import annotations

import math

from .errors import InputError

__all__ = ["SurfaceError", "positive"]


class SurfaceError(InputError):
    """An unknown surface or an invalid parameter (one-line message)."""


def positive(name: str, value: float) -> None:
    """Refuse a parameter that is not a positive finite number.

    Parameters
    ----------
    name
        The parameter's name, for the message.
    value
        Its value.

    Raises
    ------
    SurfaceError
        If ``value`` is not finite and > 0.
    """
    if not (math.isfinite(value) and value > 0):
        raise SurfaceError(f"{name} must be a positive number, got {value}")

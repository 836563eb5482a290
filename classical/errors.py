"""The one base class of every input error curvedspin reports to users."""

from __future__ import annotations

__all__ = ["CurvedspinError"]


class CurvedspinError(ValueError):
    """Bad input (a spin, a surface, a formula, a mesh, a resolution …): one-line message.

    The command line prints the message and exits with status 2; any other exception is a
    bug and keeps its traceback.
    """

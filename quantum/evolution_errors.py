"""The error of the time-stepping input, shared by the propagator modules."""

from curvedspin.classical.errors import InputError

__all__ = ["EvolutionError"]


class EvolutionError(InputError):
    """Bad time-stepping input (one-line message)."""

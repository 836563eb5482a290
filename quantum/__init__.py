"""Quantum mechanics of a spinning particle on a curved surface.

Ĥ = (ħ²/2m) D*D with D = d − isω, discretised as a discrete spin bundle (``bundle``) by
coordinate grids or triangle meshes (``discretisations``), solved by ``spectrum``.
"""

from .bundle import DiscreteBundle, assemble
from .solve import SpectrumResult, solve_spectrum
from .spin import parse_spin

__all__ = ["DiscreteBundle", "assemble", "SpectrumResult", "solve_spectrum", "parse_spin"]

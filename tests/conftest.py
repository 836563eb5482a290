"""Shared fixtures. Tests run headless (Agg) and never touch the network."""

import os

import matplotlib
import pytest

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def unit_sphere():
    from classical.surfaces import sphere

    return sphere(1.0)

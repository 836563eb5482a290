"""`curvedspin spaces`: the catalogue of 3D spaces and surfaces, from the installed command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from curvedspin.classical.spaces import SPACES
from curvedspin.classical.surfaces import SURFACES


def _command() -> list[str]:
    exe = Path(sys.executable).with_name("curvedspin")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "curvedspin.cli"]


def _run(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*_command(), *argv], capture_output=True, text=True, timeout=120,
                          cwd=cwd)


def test_spaces_lists_every_space_and_surface(tmp_path):
    proc = _run("spaces", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == ""
    out = proc.stdout
    for name, spec in SPACES.items():
        assert f"{name}  (dimension 3)\n    coordinates ({', '.join(spec.coords)});" in out
        assert f"    {spec.summary}\n" in out
    for name, spec in SURFACES.items():
        assert f"{name}  (dimension 2)\n    coordinates ({', '.join(spec.coords)});" in out
    assert "parameters: radius=1, eps=0.5\n" in out
    assert "spin structures: pp, pa\n" in out                     # s2xs1: phi is contractible
    assert "phi='0.2*cos(x)*cos(y)*cos(z)'" in out and "sides='ppp'" in out
    assert list(tmp_path.iterdir()) == []                        # nothing written


def test_surfaces_still_lists_the_surfaces(tmp_path):
    proc = _run("surfaces", cwd=tmp_path)
    assert proc.returncode == 0
    assert all(name in proc.stdout for name in SURFACES) and "berger" not in proc.stdout


def test_spaces_help_and_bad_arguments(tmp_path):
    proc = _run("spaces", "--help", cwd=tmp_path)
    assert proc.returncode == 0 and "spaces" in proc.stdout
    proc = _run("spaces", "--radius", "2", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1

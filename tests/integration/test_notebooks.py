"""The example notebooks (examples/NN_*.ipynb).

* stored without outputs, and exactly as ``examples/build_notebooks.py`` writes them;
* each one runs headless through nbclient in its small-resolution mode (CURVEDSPIN_FAST=1),
  its own assertions on the physics included (a notebook whose numbers drift from the exact
  values fails here), and writes its figures as non-empty PNG files.

The kernels run with one BLAS thread: on a loaded 2-core machine a threaded OpenBLAS spins
against the other processes and the dense eigen-solves of notebook 01 ran 10-50 times slower.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"

# the figures each notebook must write (a contract with examples/README.md)
FIGURES = {
    "01_sphere_spectrum": ["01_levels.png", "01_convergence.png", "01_axisym_precision.png"],
    "02_spheroids_and_torus": ["02_spectra_vs_s.png", "02_ground_level_large_s.png",
                               "02_eigenmodes.png"],
    "03_classical_orbits": ["03_sphere_orbits.png", "03_torus_drift.png"],
    "04_packet_on_the_sphere": ["04_packet_on_circle.png", "04_revival.png"],
    "05_torus_drift": ["05_torus_drift.png", "05_torus_packet.png"],
    "06_semiclassical_limit": ["06_distance_vs_hbar.png", "06_ebk_sphere.png",
                               "06_bohr_sommerfeld_spheroid.png"],
    "07_three_sphere": ["07_s3_levels.png", "07_berger_levels.png", "07_grid_convergence.png"],
    "08_spinning_top_on_S3": ["08_classical_orbits.png", "08_quantum_vs_classical.png"],
    "09_fields_and_orderings": ["09_haldane_levels.png", "09_dacosta.png", "09_cyclotron.png"],
    "10_curvature_aharonov_bohm": ["10_levels_vs_flux.png", "10_fringes.png",
                                   "10_fringe_shift.png", "10_classical_paths.png"],
}
# the wave-packet notebooks: 20-45 s each in fast mode on the loaded 2-core machine (the
# azimuthal eigenbasis of a k = 20-80 packet, hundreds of blocks); 10 takes about 75 s of CPU
# (eight exact two-packet runs at k = 15); CI runs them all the same
SLOW = {"04_packet_on_the_sphere", "05_torus_drift", "06_semiclassical_limit",
        "08_spinning_top_on_S3", "10_curvature_aharonov_bohm"}

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _builder():
    spec = importlib.util.spec_from_file_location("build_notebooks",
                                                  EXAMPLES / "build_notebooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_notebook_is_listed():
    assert sorted(p.stem for p in EXAMPLES.glob("*.ipynb")) == sorted(FIGURES)
    assert sorted(_builder().NOTEBOOKS) == sorted(FIGURES)


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_notebook_is_stored_without_outputs(name):
    nb = nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "a notebook without code"
    for cell in code:
        assert cell.outputs == [], f"{name}: a code cell has stored outputs"
        assert cell.execution_count is None, f"{name}: a code cell has an execution count"
    md = [c for c in nb.cells if c.cell_type == "markdown"]
    assert len(md) >= 3 and "$" in md[0].source, f"{name}: explain it in prose, with equations"


def _cells(nb) -> list[tuple[str, str]]:
    return [(c.cell_type, c.source) for c in nb.cells]


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_notebook_matches_its_builder(name):
    # compared cell by cell (not as text), so that another nbformat version's JSON layout
    # does not matter
    stored = nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)
    built = nbformat.reads(_builder().render(name), as_version=4)
    assert _cells(stored) == _cells(built), (
        f"examples/{name}.ipynb differs from examples/build_notebooks.py: edit the builder "
        "and run `python examples/build_notebooks.py`")
    assert stored.metadata == built.metadata


def _run(name: str, figures: Path, monkeypatch) -> float:
    monkeypatch.setenv("CURVEDSPIN_FAST", "1")
    monkeypatch.setenv("CURVEDSPIN_FIGURES", str(figures))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.setenv(var, "1")
    nb = nbformat.read(EXAMPLES / f"{name}.ipynb", as_version=4)
    client = NotebookClient(nb, timeout=900, kernel_name="python3",
                            resources={"metadata": {"path": str(EXAMPLES)}})
    t0 = time.perf_counter()
    client.execute()          # raises CellExecutionError (with the traceback) on any error
    return time.perf_counter() - t0


def _params():
    return [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(FIGURES)]


@pytest.mark.parametrize("name", _params())
def test_notebook_runs_and_writes_its_figures(name, tmp_path, monkeypatch):
    _run(name, tmp_path, monkeypatch)
    written = sorted(p.name for p in tmp_path.iterdir())
    for fig in FIGURES[name]:
        path = tmp_path / fig
        assert path.is_file(), f"{name} did not write {fig} (wrote {written})"
        data = path.read_bytes()
        assert data[:8] == PNG_SIGNATURE, f"{fig} is not a PNG file"
        # a real figure: a few kB at least, and an image of sensible size
        assert len(data) > 2000, f"{fig} is nearly empty ({len(data)} bytes)"
        import matplotlib.image

        img = matplotlib.image.imread(path)
        assert img.shape[0] > 200 and img.shape[1] > 200
        assert img[..., :3].std() > 0.01, f"{fig} is blank"

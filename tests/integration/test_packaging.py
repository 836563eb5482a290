"""The package as it is distributed: licence and metadata."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_licence_file_and_declaration():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License")
    assert "Redistribution and use in source and binary forms" in text
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["license"] == "BSD-3-Clause"
    assert "LICENSE" in project["license-files"]


def test_installed_metadata_names_the_licence():
    meta = metadata.metadata("curvedspin")
    assert meta["License-Expression"] == "BSD-3-Clause"
    files = metadata.files("curvedspin") or []
    assert any(Path(str(f)).name == "LICENSE" for f in files)


# ------------------------------------------------------------------ one import root
# the package's folders in the repository and the modules they install as
PACKAGE_DIRS = {"curvedspin": ROOT / "curvedspin", "curvedspin.quantum": ROOT / "quantum",
                "curvedspin.classical": ROOT / "classical"}


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg, folder in PACKAGE_DIRS.items():
        for f in folder.rglob("*.py"):
            parts = list(f.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([pkg, *parts])] = f
    return mods


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules ``name`` imports anywhere in its body (also inside functions),
    except under ``if TYPE_CHECKING:``."""
    found: set[str] = set()
    is_pkg = path.name == "__init__.py"

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            test = node.test
            if getattr(test, "id", None) == "TYPE_CHECKING" or \
                    getattr(test, "attr", None) == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            found.update(a.name for a in node.names)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)

    Visitor().visit(ast.parse(path.read_text(encoding="utf-8")))
    out = set()
    for mod in found:
        while mod and mod not in known:
            mod = mod.rpartition(".")[0]
        if mod and mod != name:
            out.add(mod)
    return out


def test_no_import_cycle():
    mods = _modules()
    graph = {n: _imports(n, f, set(mods)) for n, f in mods.items()}
    # depth-first search for a back edge, reporting the cycle it closes
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(v: str) -> None:
        state[v] = 1
        path.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                cycle = path[path.index(w):] + [w]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if w not in state:
                visit(w)
        path.pop()
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            visit(v)


def test_importing_the_package_has_no_side_effects():
    code = ("import os, sys; before = dict(os.environ); import curvedspin, curvedspin.cli; "
            "assert dict(os.environ) == before, 'os.environ changed'; "
            "heavy = [m for m in ('sympy', 'matplotlib', 'scipy') if m in sys.modules]; "
            "assert not heavy, heavy; print(curvedspin.__version__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT / "tests")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == metadata.version("curvedspin")


def test_evolving_a_mesh_file_imports_no_sympy(tmp_path):
    """The mesh-file path of ``evolve`` (the speed benchmark's) needs no symbolic geometry:
    sympy costs half a second of every such process (issue 24)."""
    from curvedspin.quantum.discretisations.mesh import icosphere

    mesh = icosphere(2)
    obj = tmp_path / "ico.obj"
    obj.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in mesh.vertices)
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))
    code = ("import sys; from curvedspin.cli import main; "
            f"rc = main(['evolve', '--mesh', {str(obj)!r}, '--spin', '1', '--at', '1', '0', "
            "'0', '--wavenumber', '3', '--width', '0.6', '--t-end', '0.01', '--samples', '3', "
            f"'--save-states', '--out', {str(tmp_path / 'x.npz')!r}, '--quiet']); "
            "print(rc, 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT / "tests")
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[-2:] == ["0", "False"], out.stdout + out.stderr


def test_version_flag():
    out = subprocess.run([sys.executable, "-m", "curvedspin", "--version"],
                         capture_output=True, text=True, cwd=ROOT / "tests")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"curvedspin {metadata.version('curvedspin')}"


def test_the_documented_example():
    code = ("import curvedspin as cs; r = cs.spectrum('sphere', spin=1, k=20); "
            "print(r.energies[:3], r.to_dict()['multiplets'][0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT / "tests")
    assert out.returncode == 0, out.stderr
    assert "'multiplicity': 3" in out.stdout


def test_every_public_name_resolves():
    import curvedspin

    for name in curvedspin.__all__:
        assert getattr(curvedspin, name) is not None, name
    assert (Path(curvedspin.__file__).parent / "py.typed").is_file()
    assert (ROOT / "CITATION.cff").is_file()


def test_error_hierarchy_and_flag_names():
    import curvedspin as cs

    assert issubclass(cs.InputError, cs.CurvedspinError) and issubclass(cs.InputError,
                                                                        ValueError)
    assert issubclass(cs.ConvergenceError, RuntimeError)
    assert issubclass(cs.MemoryLimitError, MemoryError)
    with pytest.raises(cs.InputError) as info:
        cs.spectrum("sphere", spin="0.3")
    assert "\n" not in str(info.value)
    err = cs.InputError("lower resolution or k (spin_structure pp)",
                        params=("resolution", "k", "spin_structure"))
    assert err.message_for_flags() == "lower --resolution or --k (--spin-structure pp)"
    assert str(err) == "lower resolution or k (spin_structure pp)"


@pytest.mark.slow
def test_the_wheel_holds_one_top_level_package_and_survives_a_namesake(tmp_path):
    """pip install puts only curvedspin (with its compiled kernel) at the top of
    site-packages; a project that ships its own top-level `classical` (the package index
    has one) installed beside it changes nothing for curvedspin."""
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                            str(wheels), str(ROOT)], capture_output=True, text=True)
    if build.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {build.stderr.strip()[-300:]}")
    (wheel,) = wheels.glob("curvedspin-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"curvedspin", wheel.name.split("-")[0] + "-" + wheel.name.split("-")[1]
                    + ".dist-info"}, tops
    assert any(n.startswith("curvedspin/quantum/_trisolve") for n in names) or \
        not _compiler_available()
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    # the namesake, installed after curvedspin into the same site-packages
    (site / "classical").mkdir()
    (site / "classical" / "__init__.py").write_text("NAMESAKE = True\n")
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import classical, curvedspin as cs; assert classical.NAMESAKE; "
            f"assert cs.__file__.startswith({str(site)!r}); "
            "r = cs.spectrum('sphere', spin=1, k=3); print(r.multiplets[0].multiplicity)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "3"
    cli = subprocess.run([sys.executable, "-m", "curvedspin", "--k", "3", "--quiet"],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    assert cli.returncode == 0, cli.stderr
    assert "sphere" in cli.stdout


def _compiler_available() -> bool:
    import shutil
    import sysconfig

    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(cc) is not None


def test_no_module_over_500_lines_without_a_stated_reason():
    """A module longer than 500 lines says in its docstring why it is one module (the
    phrase "500 lines" with the reason), else it is to be split by job."""
    long = []
    for name, path in _modules().items():
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > 500:
            doc = ast.get_docstring(ast.parse(text)) or ""
            if "500 lines" not in doc:
                long.append(f"{name} ({text.count(chr(10))} lines)")
    assert not long, "split by job, or state the reason: " + ", ".join(long)

# SPDX-License-Identifier: BSD-3-Clause
"""The package surface: version in one place, stubs that match the extension."""
import ast
import re
import shutil
import subprocess
import sys
from pathlib import Path

import mobarm
from mobarm import _core

ROOT = Path(__file__).resolve().parents[2]


def test_version_comes_from_cmakelists():
    cmake = (ROOT / "CMakeLists.txt").read_text()
    assert re.search(r"project\(mobarm\s+VERSION\s+([0-9.]+)", cmake).group(1) == mobarm.__version__


def test_stub_declares_exactly_the_extension():
    stub = ast.parse((Path(_core.__file__).parent / "_core.pyi").read_text())
    declared = set()
    methods = {}
    for node in stub.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        if isinstance(node, ast.ClassDef):
            methods[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} | {
                n.target.id for n in node.body if isinstance(n, ast.AnnAssign)}
        if isinstance(node, ast.AnnAssign):
            declared.add(node.target.id)
    public = {n for n in dir(_core) if not n.startswith("_")} | {"__version__"}
    assert public - declared == set(), "missing from the stub"
    private = {d for d in declared if d.startswith("_") and d != "__version__"}  # typing helpers
    assert {d for d in declared - private if d not in ("Matrix", "ArrayLike")} - public == set(), "stub declares extras"
    for cls, names in methods.items():
        if cls in private:
            continue
        obj = getattr(_core, cls)
        for name in names - {"__init__"}:
            assert hasattr(obj, name), f"{cls}.{name}"


def test_all_is_importable():
    for name in mobarm.__all__:
        assert hasattr(mobarm, name), name


def test_stub_signals_are_generated_from_the_cpp_list():
    from mobarm import _stubgen

    stub = ROOT / "python" / "mobarm" / "_core.pyi"
    assert _stubgen.main(["--check", "--stub", str(stub)]) == 0, "run: python -m mobarm._stubgen"


def test_every_source_file_carries_the_licence_identifier():
    import subprocess

    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    sources = [f for f in files if not f.startswith("tests/fuzz/corpus/")  # fuzzer inputs are data
               and f.endswith((".cpp", ".hpp", ".py", ".pyi", ".cmake", ".in", ".toml", ".html", ".dox"))
               or Path(f).name in ("CMakeLists.txt", "Makefile", "Doxyfile")]
    assert len(sources) > 100
    missing = [f for f in sources if "SPDX-License-Identifier: BSD-3-Clause" not in (ROOT / f).read_text()[:300]]
    assert missing == [], missing
    assert "BSD 3-Clause License" in (ROOT / "LICENSE").read_text()
    from importlib.metadata import metadata

    assert metadata("mobarm")["License"] == "BSD-3-Clause"


def test_python_sources_pass_the_lint_of_pyproject():
    """pyproject.toml's [tool.ruff] over the package, the tests, the examples, the benchmarks and
    the docs' configuration: no undefined or unused name, no syntax error."""
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists():
        import pytest

        pytest.fail("ruff is missing: make test installs it into .venv")
    done = subprocess.run([ruff, "check", "--no-cache", "python", "tests/python", "examples", "bench", "docs/conf.py"],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr

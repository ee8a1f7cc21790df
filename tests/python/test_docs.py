# SPDX-License-Identifier: BSD-3-Clause
"""The documentation site: every public C++ symbol (Doxygen's XML of include/mobarm) and every name
in mobarm.__all__ appears in the built site's inventory; an undocumented public C++ function or
Python function fails the docs build (Doxygen and Sphinx both run with warnings as errors)."""
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import mobarm

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "build" / "docs" / "html"
XML = ROOT / "build" / "docs" / "doxygen" / "xml"
sphinx = pytest.importorskip("sphinx")


def _inventory() -> dict[str, set[str]]:
    from sphinx.util.inventory import InventoryFile

    path = SITE / "objects.inv"
    if not path.exists():
        pytest.fail("build/docs/html/objects.inv missing: make test builds the site (make docs) first")
    with path.open("rb") as f:
        inventory = InventoryFile.load(f, "", lambda base, uri: uri)
    names: dict[str, set[str]] = {}
    for kind, entries in (inventory.data if hasattr(inventory, "data") else inventory).items():
        names.setdefault(kind.split(":")[0], set()).update(entries)
    return names


def test_every_public_python_name_is_in_the_site():
    py = _inventory()["py"]
    for name in mobarm.__all__:
        if not name.startswith("__"):
            assert f"mobarm.{name}" in py, name
    from mobarm import analysis, bags, gym, replay, ros, sweeps, sysid, tune, urdf, view

    for module in (analysis, bags, gym, replay, ros, sweeps, sysid, tune, urdf, view):
        for name in module.__all__:
            assert f"{module.__name__}.{name}" in py, f"{module.__name__}.{name}"


def _public_cpp_symbols() -> set[str]:
    """Classes, structs and namespace-level functions, variables, types and enums of the public
    namespaces, as Doxygen lists them."""
    index = ET.parse(XML / "index.xml").getroot()
    out = set()
    for compound in index.findall("compound"):
        kind, name = compound.get("kind"), compound.findtext("name")
        if "detail" in name.split("::"):
            continue
        if kind in ("class", "struct"):
            definition = ET.parse(XML / f"{compound.get('refid')}.xml").getroot().find("compounddef")
            if definition.get("prot", "public") == "public":  # a private nested type is not API
                out.add(name.split("<")[0])
        if kind == "namespace" and name.startswith("mobarm"):
            for member in compound.findall("member"):
                if member.get("kind") in ("function", "variable", "typedef", "enum"):
                    out.add(f"{name}::{member.findtext('name')}")
    return out


def test_every_public_cpp_symbol_is_in_the_site():
    cpp = {name.split("<")[0].split("(")[0] for name in _inventory()["cpp"]}
    symbols = _public_cpp_symbols()
    assert len(symbols) > 150
    missing = sorted(s for s in symbols if s not in cpp)
    assert missing == [], missing[:20]
    for name in ("mobarm::robot::MobileManipulator", "mobarm::lti::c2d", "mobarm::robot::kScenarioFields"):
        assert name in cpp


@pytest.mark.skipif(shutil.which("doxygen") is None, reason="doxygen is installed by make test")
def test_an_undocumented_cpp_function_fails_doxygen(tmp_path):
    def run(header: str) -> subprocess.CompletedProcess:
        (tmp_path / "include" / "mobarm" / "extra").mkdir(parents=True, exist_ok=True)
        (tmp_path / "include" / "mobarm" / "extra" / "extra.hpp").write_text(header)
        (tmp_path / "docs" / "reference").mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / "docs" / "reference" / "namespaces.dox", tmp_path / "docs" / "reference")
        (tmp_path / "build" / "docs" / "doxygen").mkdir(parents=True, exist_ok=True)
        return subprocess.run(["doxygen", str(ROOT / "docs" / "Doxyfile")], cwd=tmp_path, capture_output=True,
                              text=True, timeout=120)

    documented = run("namespace mobarm {\n/// Twice `x`.\ninline double twice(double x) { return 2 * x; }\n}\n")
    assert documented.returncode == 0, documented.stderr
    undocumented = run("namespace mobarm {\ninline double twice(double x) { return 2 * x; }\n}\n")
    assert undocumented.returncode != 0
    assert "twice" in undocumented.stderr and "is not documented" in undocumented.stderr


def test_an_undocumented_python_function_fails_sphinx(tmp_path):
    """The site's own conf.py hook, on a module with one documented and one undocumented function."""
    (tmp_path / "extra_module.py").write_text('def documented():\n    """Does a thing."""\n\n\ndef bare():\n    pass\n')
    src = tmp_path / "site"
    src.mkdir()
    (src / "conf.py").write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        f"sys.path.insert(0, {str(ROOT / 'docs')!r})\n"
        "import conf as mobarm_conf\n"
        "extensions = ['sphinx.ext.autodoc']\n"
        "autodoc_default_options = mobarm_conf.autodoc_default_options\n"
        "def setup(app):\n"
        "    app.connect('autodoc-process-docstring', mobarm_conf._undocumented)\n")
    (src / "index.rst").write_text("Extra\n=====\n\n.. automodule:: extra_module\n")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "-q", "-b", "html", str(src),
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert "undocumented public function: extra_module.bare" in done.stderr
    assert "extra_module.documented" not in done.stderr

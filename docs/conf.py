# SPDX-License-Identifier: BSD-3-Clause
"""The documentation site: the Markdown pages (MyST), the C++ reference from Doxygen's XML
(breathe) and the Python reference from the installed package (autodoc).  `make docs` builds it
with warnings as errors; so does `make test`.  A public Python name without a docstring is a
warning here (see `_undocumented` below), as an undocumented C++ symbol is in Doxygen."""
import re
from pathlib import Path

from sphinx.util import logging

import mobarm

ROOT = Path(__file__).resolve().parents[1]
project = "mobarm"
author = "the mobarm developers"
copyright = "the mobarm developers (BSD-3-Clause)"
version = release = mobarm.__version__

extensions = ["myst_parser", "breathe", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "Doxyfile", "reference/namespaces.dox"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
suppress_warnings = []
nitpicky = False

breathe_projects = {"mobarm": str(ROOT / "build" / "docs" / "doxygen" / "xml")}
breathe_default_project = "mobarm"
breathe_default_members = ("members",)
cpp_index_common_prefix = ["mobarm::"]

autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_docstring_signature = True
autodoc_typehints = "signature"

html_theme = "alabaster"
html_title = f"mobarm {release}"
html_static_path = []

_logger = logging.getLogger("mobarm.docs")
# What pybind11 itself puts on every enum: not ours to document.
_PYBIND_ENUM_MEMBERS = {"name", "value"}


def _skip(app, what, name, obj, skip, options):
    pybind_enum_property = isinstance(obj, property) and (not obj.__doc__ or obj.__doc__.startswith(f"{name}(self"))
    if name in _PYBIND_ENUM_MEMBERS and pybind_enum_property:
        return True
    return None


def _undocumented(app, what, name, obj, options, lines):
    """Fail the build (warnings are errors) on a public object without a docstring."""
    if name.rsplit(".", 1)[-1].startswith("_") or what in ("attribute", "data"):
        return
    text = "\n".join(lines).strip()
    # pybind11 docstrings begin with the signature; autodoc has taken it off by now.
    if not text or re.fullmatch(r"\w+\(.*\)( -> .*)?", text):
        _logger.warning(f"undocumented public {what}: {name}", type="mobarm", subtype="undocumented")


def _schema_tables() -> dict[str, str]:
    """The tables the pages mark with <!-- mobarm:NAME -->, from the records' own schemas."""
    import mobarm

    def cell(text: str) -> str:
        return text.replace("|", "\\|") or "—"

    signals = ["| signal | unit | columns | meaning |", "|---|---|---|---|"]
    for name, unit, description, labels in mobarm.signal_fields():
        signals.append(f"| `{name}` | {cell(unit)} | {', '.join(f'`{c}`' for c in labels)} | {cell(description)} |")
    summary = ["| figure | unit | entries | meaning |", "|---|---|---|---|"]
    for name, unit, description, entries, _ in mobarm.summary_fields():
        count = f"one per element of `{entries}`" if isinstance(entries, str) else (str(entries) if entries else "1")
        summary.append(f"| `{name}` | {cell(unit)} | {count} | {cell(description)} |")
    plant = ["| record | field | unit | components | meaning |", "|---|---|---|---|---|"]
    for record, fields in (("inputs", mobarm.plant_input_fields()), ("outputs", mobarm.plant_output_fields())):
        for name, signal, unit, description, labels in fields:
            plant.append(f"| {record} | `{name}` (signal `{signal}`) | {cell(unit)} | {', '.join(labels)} | "
                         f"{cell(description)} |")
    return {"signal_fields": "\n".join(signals), "summary_fields": "\n".join(summary), "plant_fields": "\n".join(plant)}


def _fill_tables(app, docname, source):
    if "<!-- mobarm:" not in source[0]:
        return
    for name, table in _schema_tables().items():
        source[0] = source[0].replace(f"<!-- mobarm:{name} -->", table)


def setup(app):
    app.connect("source-read", _fill_tables)
    app.connect("autodoc-skip-member", _skip)
    app.connect("autodoc-process-docstring", _undocumented)

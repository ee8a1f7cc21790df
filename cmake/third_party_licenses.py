# SPDX-License-Identifier: BSD-3-Clause
"""Writes the licence texts of the third-party code compiled into the Python package's binaries
(THIRD_PARTY_LICENSES.txt, installed as mobarm/THIRD_PARTY_LICENSES.txt): Eigen and pybind11 in
mobarm._core; toml++ and the FMI headers in mobarm_fmu.so.  Run by bindings/CMakeLists.txt at
configure time; a text it cannot find fails the configuration, so no wheel ships without it.

    python third_party_licenses.py OUT FMI_INCLUDE_DIR"""
from __future__ import annotations

import importlib.metadata
import re
import sys
from pathlib import Path


def debian_copyright(package: str) -> str:
    path = Path("/usr/share/doc") / package / "copyright"
    if not path.is_file():
        raise SystemExit(f"third-party licences: {path} not found (install the Debian package {package})")
    return path.read_text(encoding="utf-8")


def pybind11_license() -> str:
    for f in importlib.metadata.distribution("pybind11").files or []:
        if f.name == "LICENSE":
            return Path(f.locate()).read_text(encoding="utf-8")
    raise SystemExit("third-party licences: pybind11's LICENSE not found in its installed distribution")


def fmi_license(include_dir: str) -> str:
    header = Path(include_dir) / "fmi3Functions.h"
    match = re.search(r"/\*(.*?Copyright.*?)\*/", header.read_text(encoding="utf-8"), re.S)
    if not match:
        raise SystemExit(f"third-party licences: no licence comment in {header}")
    return match.group(1).strip("\n")


def main(out: str, fmi_include_dir: str) -> None:
    parts = [("Eigen 3.4 (MPL-2.0), compiled into mobarm/_core and mobarm/mobarm_fmu.so", debian_copyright("libeigen3-dev")),
             ("pybind11 (BSD-3-Clause), compiled into mobarm/_core", pybind11_license())]
    if fmi_include_dir:
        parts += [("toml++ 3.3 (MIT), compiled into mobarm/mobarm_fmu.so", debian_copyright("libtomlplusplus-dev")),
                  ("FMI 2.0 and 3.0 headers (BSD-2-Clause), compiled into mobarm/mobarm_fmu.so", fmi_license(fmi_include_dir)),
                  ("The GCC runtime (libstdc++, libgcc), linked statically into mobarm/mobarm_fmu.so",
                   "GPL-3.0-or-later WITH GCC-exception-3.1: the GCC Runtime Library Exception permits distributing the\n"
                   "linked code under the terms of mobarm's licence.")]
    text = "Third-party code in this package's binaries, and its licence texts.\n"
    for title, body in parts:
        text += f"\n{'=' * 78}\n{title}\n{'=' * 78}\n\n{body.rstrip()}\n"
    Path(out).write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "")

# SPDX-License-Identifier: BSD-3-Clause
"""The co-simulation FMUs (FMI 2.0 and 3.0, the plant alone and the closed loop), packed from the
library the package carries: the same files the CMake target ``mobarm_fmus`` writes."""
from __future__ import annotations

import ctypes
import platform
import zipfile
from pathlib import Path

from ._files import atomic_path, output_folder

__all__ = [
    "library", "model_description", "write_fmus"
]

MODELS = ("plant", "closed_loop")
VERSIONS = (2, 3)
# The binaries folder FMI names for this platform (the library is built for the machine it runs on).
_PLATFORM = {2: "linux64", 3: "x86_64-linux"}


def library() -> Path:
    """The FMU shared library installed with the package."""
    path = Path(__file__).with_name("mobarm_fmu.so")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: this mobarm was built without its FMUs (FMPy's FMI headers were missing "
                                f"at build time: pip install fmpy, then reinstall mobarm)")
    return path


def model_description(model: str, version: int) -> str:
    """modelDescription.xml of `model` for FMI `version`, from the library itself."""
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: expected one of {', '.join(MODELS)}")
    if isinstance(version, bool) or version not in VERSIONS:
        raise ValueError(f"version = {version!r}: expected 2 or 3")
    lib = ctypes.CDLL(str(library()))
    describe = lib.mobarm_fmu_model_description
    describe.restype = ctypes.c_char_p
    describe.argtypes = (ctypes.c_int, ctypes.c_int)
    text = describe(MODELS.index(model), version)
    if text is None:
        raise RuntimeError(f"the FMU library gave no model description for {model}, FMI {version}")
    return text.decode()


def write_fmus(out: str | Path, models: tuple[str, ...] = MODELS, versions: tuple[int, ...] = VERSIONS) -> list[Path]:
    """Writes mobarm_<model>-fmi<version>.fmu into `out` for each pair; each file whole or not at all."""
    if platform.system() != "Linux" or platform.machine() != "x86_64":
        raise RuntimeError(f"the FMU library is built for x86_64 Linux, this is {platform.system()} {platform.machine()}")
    out = output_folder("out", out)
    out.mkdir(parents=True, exist_ok=True)
    binary = library().read_bytes()
    written = []
    for model in models:
        for version in versions:
            xml = model_description(model, version)
            identifier = f"mobarm_{model}"
            path = out / f"{identifier}-fmi{version}.fmu"
            with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("modelDescription.xml", xml)
                info = zipfile.ZipInfo(f"binaries/{_PLATFORM[version]}/{identifier}.so")
                info.external_attr = 0o755 << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(info, binary)
            written.append(path)
    return written

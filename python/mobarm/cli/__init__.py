# SPDX-License-Identifier: BSD-3-Clause
"""python -m mobarm / mobarm: run, verify, params, sweep, identify, replay, analyse, tune, log, fmu, bench.

The package's parts: common (what the commands share), run (run, params, verify), study (identify,
analyse, tune, log, sweep), export (replay, urdf, fmu, bench) and parser (the parser and main).
"""
from __future__ import annotations

from .parser import build_parser, main

__all__ = ["build_parser", "main"]

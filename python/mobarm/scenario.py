# SPDX-License-Identifier: BSD-3-Clause
"""Scenarios as flat dicts of dotted keys: a preset, optionally overridden by a TOML file.

The file format, the keys and their checks are the C++ core's (``mobarm/robot/scenario_schema.hpp``
and ``mobarm/host/scenario_file.hpp``): the same file gives the same scenario in C++ and Python.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from . import _core
from ._core import ScenarioError


def load_scenario(source: str | Path = "paper", *sets: str, **overrides: Any) -> dict[str, Any]:
    """The scenario `source` as a dict: a preset name ('paper', 'battery') or a TOML file.

    A TOML file may name its base preset with ``preset = "battery"`` (default ``paper``) and
    overrides any field, as dotted keys or nested tables::

        preset = "paper"
        duration_s = 130.0
        [base]
        v_max = 0.3
        [supervisor]
        robust = true

    `sets` are ``key=value`` assignments applied after the file (the demo's ``--set``). Keyword
    overrides use the dotted key with ``__`` for the dot (``base__v_max=0.3``). Unknown keys and
    bad values raise ScenarioError naming the key and the value; the robot is built once to
    validate every parameter and arm target (ParameterError / UnreachableError).
    """
    name, scenario = _core.load_scenario_file(str(source), list(sets))
    for key, value in overrides.items():
        dotted = key.replace("__", ".")
        if dotted not in scenario or dotted == "name":
            raise ScenarioError(f"unknown scenario key {dotted!r} = {value!r} (mobarm params lists the keys)")
        scenario[dotted] = value
    validated = _core.validate_scenario(scenario)
    validated["name"] = name
    return validated


__all__ = ["ScenarioError", "load_scenario"]

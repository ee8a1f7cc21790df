"""Scenarios as flat dicts of dotted keys: a preset, optionally overridden by a TOML file."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from . import _core


class ScenarioError(ValueError):
    """A scenario file or override is unreadable, names an unknown key or gives a bad value."""


_LIST_KEYS = ("waypoints", "arm_targets", "pushes")


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, dotted + "."))
        else:
            flat[dotted] = value
    return flat


def load_scenario(source: str | Path = "paper", **overrides: Any) -> dict[str, Any]:
    """The scenario `source` as a dict: a preset name ('paper', 'battery') or a TOML file.

    A TOML file may name its base preset with ``preset = "battery"`` (default ``paper``) and
    overrides any field, as dotted keys or nested tables::

        preset = "paper"
        duration_s = 130.0
        [base]
        v_max = 0.3
        [supervisor]
        robust = true

    Keyword overrides use the dotted key with ``__`` for the dot (``base__v_max=0.3``). Unknown
    keys and bad values raise ScenarioError naming the key and the value; the robot is built once
    to validate every parameter and arm target (ParameterError / UnreachableError).
    """
    if isinstance(source, Path) or str(source).endswith(".toml"):
        path = Path(source)
        try:
            table = tomllib.loads(path.read_text())
        except OSError as e:
            raise ScenarioError(f"cannot read scenario file '{path}': {e.strerror}") from None
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError(f"scenario file '{path}' is not valid TOML: {e}") from None
        preset = table.pop("preset", "paper")
        name = path.stem
    else:
        table, preset, name = {}, str(source), str(source)
    if preset not in _core.scenario_names():
        raise ScenarioError(f"preset = {preset!r}: expected one of {', '.join(_core.scenario_names())}")
    scenario = _core.scenario_dict(preset)
    known = set(scenario)
    updates = _flatten(table)
    updates.update({k.replace("__", "."): v for k, v in overrides.items()})
    for key, value in updates.items():
        if key not in known or key == "name":
            raise ScenarioError(f"unknown scenario key {key!r} = {value!r} (mobarm params {preset} lists the keys)")
        scenario[key] = value
    scenario["name"] = name
    try:
        return _core.validate_scenario(scenario)
    except (_core.ParameterError, _core.UnreachableError):
        raise
    except ValueError as e:
        raise ScenarioError(str(e)) from None

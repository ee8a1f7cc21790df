# SPDX-License-Identifier: BSD-3-Clause
"""Scenarios: a preset, optionally overridden by a TOML file, as a `Scenario` (a dict of dotted
keys with an attribute for every field).

The file format, the keys and their checks are the C++ core's (each field declared beside its struct,
composed by ``mobarm/robot/scenario_schema.hpp``, and ``mobarm/host/scenario_file.hpp``): the same file gives the same scenario in C++ and Python.
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import _core
from ._core import ScenarioError

# key -> (kind, choices), from the C++ schema: every field and list a scenario has.
_KINDS: dict[str, tuple[str, tuple[str, ...]]] = {
    key: (kind, tuple(choices)) for key, kind, choices in _core.scenario_field_kinds()}
_KEYS = ("name", *_KINDS)
# Every dotted prefix ("base", "sensors", "sensors.encoder") with its members' names.
_GROUPS: dict[str, set[str]] = {"": {"name"}}
for _key in _KINDS:
    _parts = _key.split(".")
    for _i in range(len(_parts)):
        _GROUPS.setdefault(".".join(_parts[:_i]), set()).add(_parts[_i])


def load_scenario(source: str | Path = "paper", *sets: str, **overrides: Any) -> Scenario:
    """The scenario `source`: a preset name ('paper', 'battery') or a TOML file.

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
            raise ScenarioError(f"unknown scenario key {dotted!r} = {value!r}{_nearest(dotted, _KEYS)} "
                                f"(mobarm params lists the keys)")
        scenario[dotted] = value
    validated = _core.validate_scenario(scenario)
    validated["name"] = name
    return Scenario._of(validated)


class Scenario(dict):
    """A scenario: the dict of dotted keys every function of the package takes, with an attribute
    for every field, nested as the keys are::

        s = mobarm.Scenario("paper")          # a preset or a TOML file, as load_scenario
        s.base.v_max = 0.3                    # checked on its own as it is set (ScenarioError)
        s.sensors.encoder.slots               # 20
        s["base.v_max"]                       # the same field by its key
        mobarm.run(s)                         # the robot is built, and every rule checked, once

    A misspelt attribute is an AttributeError naming the nearest field.  Setting one checks its
    type and range; the rules between fields and the arm's reach are checked when a robot is
    built from it (``validate()``, ``run``).  ``to_dict``/``from_dict`` and ``to_toml`` round-trip
    every field bit for bit.
    """

    __slots__ = ()

    def __init__(self, source: str | Path | Mapping[str, Any] = "paper", *sets: str, **overrides: Any) -> None:
        if isinstance(source, Mapping):
            if sets or overrides:
                raise ScenarioError("Scenario(mapping): give the fields in the mapping, not as sets or overrides")
            loaded: Mapping[str, Any] = Scenario.from_dict(source)
        else:
            loaded = load_scenario(source, *sets, **overrides)
        super().__init__(loaded)

    @classmethod
    def _of(cls, values: dict[str, Any]) -> Scenario:
        out = dict.__new__(cls)
        dict.update(out, values)
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Scenario:
        """The scenario of a dict of dotted keys (every key, or some over the paper preset), built
        once to check it (ScenarioError / ParameterError / UnreachableError)."""
        if not isinstance(values, Mapping):
            raise ScenarioError(f"from_dict({values!r}): expected a mapping of scenario keys")
        for key in values:
            if key not in _KEYS:
                raise ScenarioError(f"unknown scenario key {key!r}{_nearest(str(key), _KEYS)}")
        validated = _core.validate_scenario(dict(values))
        validated["name"] = str(values.get("name", "custom"))
        return cls._of(validated)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict of every field (lists copied: changing it leaves the scenario as it is)."""
        return {k: [list(r) for r in v] if isinstance(v, list) else v for k, v in self.items()}

    def to_toml(self) -> str:
        """The scenario as a file `load_scenario` and `mobarm run` read: ``preset = "paper"`` and
        every key that differs from the paper preset."""
        return scenario_toml(self)

    def validate(self) -> Scenario:
        """Builds the robot once to check every rule between fields and the arm's reach; returns
        the scenario (ParameterError / UnreachableError otherwise)."""
        _core.validate_scenario(dict(self))
        return self

    def copy(self) -> Scenario:
        """A copy (its lists too)."""
        return Scenario._of(self.to_dict())

    def __getattr__(self, name: str) -> Any:
        return _lookup(self, "", name)

    def __setattr__(self, name: str, value: Any) -> None:
        _assign(self, "", name, value)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | _GROUPS[""])

    def __repr__(self) -> str:
        return f"Scenario({dict.__repr__(self)})"


class ScenarioGroup:
    """The fields under one prefix of a Scenario (``s.base``, ``s.sensors.encoder``): attributes
    read and write the scenario's dotted keys."""

    __slots__ = ("_scenario", "_prefix")

    def __init__(self, scenario: Scenario, prefix: str) -> None:
        object.__setattr__(self, "_scenario", scenario)
        object.__setattr__(self, "_prefix", prefix)

    def __getattr__(self, name: str) -> Any:
        return _lookup(self._scenario, self._prefix, name)

    def __setattr__(self, name: str, value: Any) -> None:
        _assign(self._scenario, self._prefix, name, value)

    def __dir__(self) -> list[str]:
        return sorted(_GROUPS[self._prefix])

    def __repr__(self) -> str:
        keys = sorted(k for k in self._scenario if k.startswith(self._prefix + "."))
        return "ScenarioGroup(" + ", ".join(f"{k[len(self._prefix) + 1:]}={self._scenario[k]!r}" for k in keys) + ")"


def _nearest(name: str, choices: Any) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _lookup(scenario: Scenario, prefix: str, name: str) -> Any:
    key = f"{prefix}.{name}" if prefix else name
    if key in _GROUPS and key:
        return ScenarioGroup(scenario, key)
    if key in _KINDS or key == "name":
        return scenario[key]
    raise AttributeError(f"scenario has no field {key!r}{_nearest(name, _GROUPS[prefix])}")


def _assign(scenario: Scenario, prefix: str, name: str, value: Any) -> None:
    key = f"{prefix}.{name}" if prefix else name
    if key not in _KINDS:
        what = "a group of fields" if key in _GROUPS else "no field"
        raise AttributeError(f"scenario has {what} {key!r}{_nearest(name, _GROUPS[prefix]) if what != 'a group of fields' else ''}")
    # The field read as the loader reads it, checked on its own (the rest are as they were).
    changed = _core.normalize_scenario({**scenario, key: value})
    dict.__setitem__(scenario, key, changed[key])


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        items = list(value)
        while items and items[-1] is None:  # a trailing optional entry (a target's gripper) left out
            items.pop()
        return "[" + ", ".join(_toml_value(v) for v in items) + "]"
    raise ScenarioError(f"cannot write {value!r} to TOML")


def scenario_toml(scenario: Mapping[str, Any], header: str = "") -> str:
    """A scenario file for `scenario`: ``preset = "paper"`` and every key that differs from the
    paper preset (a key set to none there and here is left out)."""
    paper = _core.scenario_dict("paper")
    lines = [header] if header else []
    lines.append('preset = "paper"')
    for key, value in scenario.items():
        # Compared as written, so that -0.0 is not taken for the preset's 0.0.
        default = paper.get(key)
        if key == "name" or (value is None and default is None) or (
                value is not None and default is not None and _toml_value(value) == _toml_value(default)):
            continue
        if value is None:
            raise ScenarioError(f"{key} = none where the paper preset has {paper.get(key)!r}: a scenario file cannot "
                                f"reset it")
        lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


__all__ = ["Scenario", "ScenarioError", "ScenarioGroup", "load_scenario", "scenario_toml"]

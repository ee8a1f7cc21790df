# SPDX-License-Identifier: BSD-3-Clause
"""A sweep's axes: a field (or an element of a list field) and the values it takes."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._checks import real, whole
from .limits import DISTRIBUTIONS, KINDS, MAX_RUNS, SweepError, _AXIS_KEYS, _FIELD


@dataclass(frozen=True)
class Axis:
    """One swept field: `values` (the values a run gets, in order) and its dimension `dim`."""

    field: str
    key: str
    indices: tuple[int, ...]
    kind: str
    params: dict[str, Any]
    values: list[Any]
    dim: str


def _field_path(where: str, text: Any, base: dict[str, Any]) -> tuple[str, tuple[int, ...]]:
    if not isinstance(text, str):
        raise SweepError(f"{where} = {text!r}: expected a scenario key such as 'base.v_max' or 'pushes[1][0]'")
    m = _FIELD.match(text)
    if m is None:
        raise SweepError(f"{where} = {text!r}: expected a scenario key, optionally indexed ('pushes[1][0]')")
    key, indices = m.group(1), tuple(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    if key not in base or key == "name":
        raise SweepError(f"{where} = {text!r}: unknown scenario key {key!r} (mobarm params lists the keys)")
    value = base[key]
    for depth, i in enumerate(indices):
        if not isinstance(value, (list, tuple)):
            raise SweepError(f"{where} = {text!r}: {key}{''.join(f'[{j}]' for j in indices[:depth])} is not a list")
        if i >= len(value):
            raise SweepError(f"{where} = {text!r}: index {i} out of range (the base scenario's "
                             f"{key}{''.join(f'[{j}]' for j in indices[:depth])} has {len(value)} entries)")
        value = value[i]
    return key, indices


def _assigned(scenario: dict[str, Any], key: str, indices: tuple[int, ...], value: Any) -> None:
    if not indices:
        scenario[key] = value
        return

    def listed(v: Any) -> Any:
        return [listed(x) for x in v] if isinstance(v, (list, tuple)) else v

    root = listed(scenario[key])
    node = root
    for i in indices[:-1]:
        node = node[i]
    node[indices[-1]] = value
    scenario[key] = root


def _axis(i: int, spec: Any, base: dict[str, Any], samples: int | None, seed: int) -> Axis:
    where = f"sweep.axes[{i}]"
    if not isinstance(spec, dict):
        raise SweepError(f"{where} = {spec!r}: expected a table with 'field' and one of {', '.join(KINDS)}")
    unknown = sorted(set(spec) - _AXIS_KEYS)
    if unknown:
        raise SweepError(f"{where}.{unknown[0]} = {spec[unknown[0]]!r}: unknown axis key "
                         f"(expected field, zip and one of {', '.join(KINDS)})")
    if "field" not in spec:
        raise SweepError(f"{where}: no 'field' (the scenario key to sweep)")
    key, indices = _field_path(f"{where}.field", spec["field"], base)
    kinds = [k for k in KINDS if k in spec]
    if len(kinds) != 1:
        raise SweepError(f"{where} ({spec['field']}): give exactly one of {', '.join(KINDS)} (got "
                         f"{', '.join(kinds) or 'none'})")
    kind = kinds[0]
    raw = spec[kind]
    name = f"{where}.{kind}"
    zip_name = spec.get("zip")
    if zip_name is not None:
        if not isinstance(zip_name, str) or not zip_name.isidentifier():
            raise SweepError(f"{where}.zip = {zip_name!r}: expected a name (letters, digits, _)")
        if zip_name in ("run", "time", "sample") or zip_name in base:
            raise SweepError(f"{where}.zip = {zip_name!r}: taken (by the store's dimensions or a scenario key)")
        if kind in DISTRIBUTIONS:
            raise SweepError(f"{where}.zip = {zip_name!r}: random axes already advance together (the samples)")
    params: dict[str, Any] = {}
    if kind == "values":
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SweepError(f"{name} = {raw!r}: expected a non-empty list of values")
        if len(raw) > MAX_RUNS:
            raise SweepError(f"{name}: {len(raw)} values, at most {MAX_RUNS}")
        values = [v.item() if isinstance(v, np.generic) else v for v in raw]
    elif kind == "grid":
        if not isinstance(raw, dict):
            raise SweepError(f"{name} = {raw!r}: expected {{start = ..., stop = ..., num = ...}}")
        extra = sorted(set(raw) - {"start", "stop", "num", "scale"})
        if extra:
            raise SweepError(f"{name}.{extra[0]} = {raw[extra[0]]!r}: unknown (expected start, stop, num, scale)")
        for k in ("start", "stop", "num"):
            if k not in raw:
                raise SweepError(f"{name}: no {k!r}")
        start, stop = real(f"{name}.start", raw["start"], error=SweepError), real(f"{name}.stop", raw["stop"],
                                                                                    error=SweepError)
        num = whole(f"{name}.num", raw["num"], 1, MAX_RUNS, error=SweepError)
        scale = raw.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise SweepError(f"{name}.scale = {scale!r}: expected 'linear' or 'log'")
        if scale == "log" and not (start > 0 and stop > 0):
            raise SweepError(f"{name}: a log grid needs start > 0 and stop > 0 (got {start!r}, {stop!r})")
        with np.errstate(over="ignore", invalid="ignore"):
            grid = np.geomspace(start, stop, num) if scale == "log" else np.linspace(start, stop, num)
        if not np.all(np.isfinite(grid)):
            raise SweepError(f"{name}: the grid from {start!r} to {stop!r} overflows a double")
        values = grid.tolist()
        params = {"start": start, "stop": stop, "num": num, "scale": scale}
    else:
        if not isinstance(raw, dict):
            raise SweepError(f"{name} = {raw!r}: expected {{{' = ..., '.join(DISTRIBUTIONS[kind])} = ...}}")
        names = DISTRIBUTIONS[kind]
        extra = sorted(set(raw) - set(names))
        if extra:
            raise SweepError(f"{name}.{extra[0]} = {raw[extra[0]]!r}: unknown (expected {', '.join(names)})")
        for k in names:
            if k not in raw:
                raise SweepError(f"{name}: no {k!r}")
        a = real(f"{name}.{names[0]}", raw[names[0]], error=SweepError)
        b = real(f"{name}.{names[1]}", raw[names[1]], error=SweepError,
                 positive=kind != "uniform", allow_zero=True)
        if kind == "uniform" and not a <= b:
            raise SweepError(f"{name}: low = {a!r} > high = {b!r}")
        if samples is None:
            raise SweepError(f"{where} ({spec['field']}): a random axis needs sweep.samples (how many draws)")
        rng = np.random.default_rng([seed, i])
        with np.errstate(over="ignore", invalid="ignore"):
            if kind == "uniform":
                drawn = rng.uniform(a, b, samples)
            elif kind == "normal":
                drawn = rng.normal(a, b, samples)
            else:
                drawn = rng.lognormal(a, b, samples)
        if not np.all(np.isfinite(drawn)):
            raise SweepError(f"{name}: the draws overflow a double ({names[0]} = {a!r}, {names[1]} = {b!r})")
        values = drawn.tolist()
        params = {names[0]: a, names[1]: b}
    dim = "sample" if kind in DISTRIBUTIONS else (zip_name or spec["field"])
    return Axis(spec["field"], key, indices, kind, params, values, dim)

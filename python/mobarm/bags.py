# SPDX-License-Identifier: BSD-3-Clause
"""Real robots' logs as inputs: signals read from a ROS 2 bag (an MCAP file, or a rosbag2 folder
with MCAP or SQLite3 storage; ROS 1 bags too), by topic and field name, with their units.

A signal is named ``TOPIC[:FIELD][@UNIT]``:

=========================================  =====================================================
``/joint_states:position[wheel_right]``    a JointState array entry, by joint name (or index)
``/joint_states:velocity[wheel_right]``    ... its speed (JointState's units: rad, rad/s)
``/wheel_right/voltage@V``                 a std_msgs scalar's ``data`` (untyped: say the unit)
``/arm/commands:data[2]@rad``              an array entry by index
``/odom:twist.twist.linear.x``             a nested field
=========================================  =====================================================

A field's unit comes from its message's convention (REP 103: JointState positions in rad or m,
velocities in rad/s or m/s, Odometry and Twist in m, m/s, rad/s) or, for an untyped number, from
``@UNIT``: V, mV (voltage); pwm (-255..255); command (a servo's own command unit); rad, deg,
counts (encoder edges, whole numbers) for angles; rad/s, deg/s, rpm for speeds.  A unit that does
not fit the field's convention, or values no robot of this kind reaches in the stated unit (a
servo angle beyond one turn in rad, a wheel speed beyond 2,000 rad/s, a voltage beyond 100 V),
is refused, naming the topic: that is how degrees logged as radians, rpm as rad/s or millivolts
as volts show up.

Each message is stamped with its header's stamp where its type has a header (``time="log"``
takes the bag's receive time instead, for drivers that leave stamps at zero), and every problem is
a :class:`BagError` naming the file, the topic and the message: no such topic (listing those there
are), a field the type does not have (listing the ones it has), stamps that do not increase, gaps
and irregular intervals, too few messages, an empty, damaged or truncated file.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .sysid import LogError

__all__ = ["BagError", "Signal", "parse_signal", "read_signals", "check_rate", "topics", "is_bag", "joint_names"]


class BagError(LogError):
    """A bag that cannot be used as asked: the message names the file, the topic and the problem."""


#: Unit -> (quantity, factor to SI).  An angle in counts stays in counts (sysid converts edges).
UNITS: dict[str, tuple[str, float]] = {
    "V": ("voltage", 1.0), "mV": ("voltage", 1e-3), "pwm": ("pwm", 1.0), "command": ("command", 1.0),
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180), "counts": ("counts", 1.0),
    "rad/s": ("speed", 1.0), "deg/s": ("speed", math.pi / 180), "rpm": ("speed", 2 * math.pi / 60),
    "m": ("length", 1.0), "m/s": ("linear speed", 1.0), "1": ("ratio", 1.0),
}
# Fields whose unit the message definition fixes (REP 103), by (type, field path without indices).
_CONVENTION: dict[tuple[str, str], str] = {
    ("sensor_msgs/msg/JointState", "position"): "rad",
    ("sensor_msgs/msg/JointState", "velocity"): "rad/s",
    ("sensor_msgs/msg/JointState", "effort"): "N m",
}
# geometry_msgs' parts, wherever they sit in a message (Twist, Pose, Odometry, ...).
_GEOMETRY = ((re.compile(r"(^|\.)linear\.[xyz]$"), "m/s"), (re.compile(r"(^|\.)angular\.[xyz]$"), "rad/s"),
             (re.compile(r"(^|\.)position\.[xyz]$"), "m"), (re.compile(r"(^|\.)orientation\.[xyzw]$"), "1"))
# Beyond these in SI, the stated unit is wrong (degrees as rad, rpm as rad/s, mV as V).
PLAUSIBLE = {"voltage": 100.0, "speed": 2000.0, "linear speed": 50.0}
#: Smallest number of messages a signal must have.
MIN_MESSAGES = 20
# An interval this many times the median is a gap (a message or more lost).
GAP_FACTOR = 2.5
# More than this share of intervals off the median by more than a quarter: the rate is not steady.
IRREGULAR_SHARE = 0.05


@dataclass(frozen=True)
class Signal:
    """One signal of a bag: what was asked for and what came out, in SI units (counts as counts)."""

    spec: str
    topic: str
    msgtype: str
    field: str
    unit: str
    quantity: str
    time_s: np.ndarray      # the messages' stamps [s], increasing
    value: np.ndarray       # the field's value in SI
    raw: np.ndarray         # the field's value as logged
    convention: str | None  # the unit the message's definition gives the field (None: untyped)

    @property
    def period_s(self) -> float:
        """The median interval between messages [s]."""
        return float(np.median(np.diff(self.time_s)))

    def where(self, k: int) -> str:
        """Message k of this signal, for an error."""
        return f"topic {self.topic} message {k} (t = {self.time_s[k]:.9g} s)"


_SPEC = re.compile(r"^(?P<topic>/[^:@\s]*)(?::(?P<field>[^@\s]+))?(?:@(?P<unit>\S+))?$")
_PART = re.compile(r"^(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<index>[^\]]+)\])?$")


def parse_signal(spec: Any, what: str = "signal") -> tuple[str, list[tuple[str, str | None]], str | None]:
    """``TOPIC[:FIELD][@UNIT]`` -> (topic, [(field, index or None), ...], unit or None)."""
    if not isinstance(spec, str):
        raise BagError(f"{what} = {spec!r}: expected a string TOPIC[:FIELD][@UNIT], e.g. "
                       f"/joint_states:position[wheel_right]")
    m = _SPEC.match(spec.strip())
    if not m or m["topic"] in ("", "/"):
        raise BagError(f"{what} = {spec!r}: expected TOPIC[:FIELD][@UNIT] with a topic starting with '/', e.g. "
                       f"/joint_states:position[wheel_right] or /wheel_right/voltage@V")
    unit = m["unit"]
    if unit is not None and unit not in UNITS:
        raise BagError(f"{what} = {spec!r}: unknown unit {unit!r} (known: {', '.join(UNITS)})")
    parts: list[tuple[str, str | None]] = []
    for piece in (m["field"] or "").split(".") if m["field"] else []:
        p = _PART.match(piece)
        if not p:
            raise BagError(f"{what} = {spec!r}: field {m['field']!r}: {piece!r} is not NAME or NAME[INDEX]")
        parts.append((p["name"], p["index"]))
    return m["topic"], parts, unit


#: File suffixes read as bags (a folder is a rosbag2 folder).
BAG_SUFFIXES = (".mcap", ".db3", ".bag")


def is_bag(path: str | Path) -> bool:
    """Whether `path` names a bag rather than a CSV log: an MCAP, SQLite3 or ROS 1 file, or a folder."""
    path = Path(path)
    return path.suffix in BAG_SUFFIXES or path.is_dir()


def _open(path: Path):
    """The rosbags reader of `path`, its errors as BagErrors naming the file."""
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as e:
        raise ImportError(f"reading bags needs the rosbags package (pip install rosbags): {e}") from None
    if not path.exists():
        raise BagError(f"bag {str(path)!r}: no such file or folder")
    if path.is_file() and path.stat().st_size == 0:
        raise BagError(f"bag {str(path)!r}: the file is empty")
    reader = AnyReader([path])
    try:
        reader.open()
    except Exception as e:  # rosbags' own error types differ per storage; each names the problem
        text = str(e)
        hint = (" (truncated: a recording that did not finish, or a partial copy)" if "end magic" in text or
                "truncat" in text.lower() else "")
        raise BagError(f"bag {str(path)!r}: not a readable ROS bag: {text}{hint}") from None
    return reader


def topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """The bag's topics: name -> (message type, message count)."""
    reader = _open(Path(path))
    try:
        out: dict[str, tuple[str, int]] = {}
        for c in reader.connections:
            kind, count = out.get(c.topic, (c.msgtype, 0))
            out[c.topic] = (kind, count + c.msgcount)
        return out
    finally:
        reader.close()


def joint_names(path: str | Path, topic: str) -> list[str]:
    """The `name` list of the first message on `topic` (a JointState's joints)."""
    reader = _open(Path(path))
    try:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, _, raw in reader.messages(connections=connections):
            try:
                return list(getattr(reader.deserialize(raw, connection.msgtype), "name", []) or [])
            except Exception as e:
                raise BagError(f"bag {str(path)!r}: topic {topic} message 0: cannot be decoded as "
                               f"{connection.msgtype} ({e})") from None
        return []
    finally:
        reader.close()


def _checked(message: Any, parts: list[tuple[str, str | None]], msgtype: str, topic: str, where: str) -> float:
    """_resolve, with the default field `data` for a field left out."""
    if not parts:
        if not hasattr(message, "data"):
            fields = _fields(message)
            raise BagError(f"{where}: {msgtype} has no 'data' field: name the field, e.g. "
                           f"{topic}:{fields[0] if fields else 'x'} (fields: {', '.join(fields)})")
        parts = [("data", None)]
    return _resolve(message, parts, where, msgtype)


def _fields(message: Any) -> list[str]:
    return [f for f in getattr(message, "__dataclass_fields__", {}) if not f.startswith("__")]


def _resolve(message: Any, parts: list[tuple[str, str | None]], where: str, msgtype: str) -> float:
    """The number at `parts` in `message`; an index is a position or a name in the sibling `name` list."""
    value, parent, path = message, message, []
    for name, index in parts:
        if not hasattr(value, name) or name.startswith("__"):
            have = ", ".join(_fields(value)) or "none"
            raise BagError(f"{where}: {msgtype} has no field {'.'.join(path + [name])!r} (fields: {have})")
        parent, value = value, getattr(value, name)
        path.append(name)
        if index is not None:
            n = len(value) if hasattr(value, "__len__") and not isinstance(value, (str, bytes)) else None
            if n is None:
                raise BagError(f"{where}: {'.'.join(path)} of {msgtype} is not an array (cannot take [{index}])")
            if re.fullmatch(r"-?\d+", index):
                i = int(index)
                if not 0 <= i < n:
                    raise BagError(f"{where}: index {i} of {'.'.join(path)} is out of range (the array has {n} entries)")
            else:
                names = list(getattr(parent, "name", None) or [])
                if index not in names:
                    raise BagError(f"{where}: no {index!r} in {msgtype}'s name list "
                                   f"({', '.join(map(repr, names)) or 'empty'})")
                i = names.index(index)
                if i >= n:
                    raise BagError(f"{where}: {'.'.join(path)} has {n} entries, fewer than the names: no value for "
                                   f"{index!r}")
            value = value[i]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        kind = type(value).__name__
        have = ", ".join(_fields(value))
        raise BagError(f"{where}: {msgtype} field {'.'.join(path) or '(the message)'!r} is a {kind}, not a number"
                       + (f" (its fields: {have})" if have else ""))
    return float(value)


def _convention(msgtype: str, field: str) -> str | None:
    """The unit the message's definition gives `field`, if any (REP 103)."""
    plain = re.sub(r"\[[^\]]*\]", "", field)
    fixed = _CONVENTION.get((msgtype, plain))
    if fixed is None:
        for pattern, unit in _GEOMETRY:
            if pattern.search(plain):
                return unit
    return fixed


def _accessor(parts: list[tuple[str, str | None]]):
    """A fast reader of the number at `parts` for the messages after the first (which _resolve
    checks and whose errors it names): None where it cannot follow, so that _resolve names why."""
    steps = [(name, None if index is None else int(index) if re.fullmatch(r"\d+", index) else index)
             for name, index in parts]

    def get(message: Any) -> float | None:
        try:
            value = parent = message
            for name, index in steps:
                parent, value = value, getattr(value, name)
                if index is not None:
                    value = value[index if isinstance(index, int) else parent.name.index(index)]
            return float(value)
        except (AttributeError, IndexError, ValueError, TypeError):
            return None

    return get


def _unit_of(msgtype: str, field: str, unit: str | None, spec: str, what: str) -> str:
    """The field's unit: the message's convention, or the stated one where the message has none."""
    plain = re.sub(r"\[[^\]]*\]", "", field)
    fixed = _convention(msgtype, field)
    if fixed is not None:
        if fixed not in UNITS:
            raise BagError(f"{what} = {spec!r}: {msgtype}.{plain} is in {fixed}, which no model here takes")
        if unit is not None and unit != fixed and not (unit == "counts" and fixed == "rad"):
            raise BagError(f"{what} = {spec!r}: {msgtype}.{plain} is in {fixed} by its convention (REP 103), "
                           f"not {unit}: convert the bag, or log the value on a topic of its own")
        return unit or fixed
    if unit is None:
        raise BagError(f"{what} = {spec!r}: {msgtype}.{plain or 'data'} carries no unit: state it, e.g. "
                       f"{spec}@V, @rad or @rad/s")
    return unit


def read_signals(path: str | Path, specs: dict[str, str], *, time: str = "header",
                 min_messages: int | dict[str, int] = MIN_MESSAGES, allow_nan: bool = False) -> dict[str, Signal]:
    """Reads the signals `specs` (role -> ``TOPIC[:FIELD][@UNIT]``; the role names the signal in
    errors) from the bag at `path` in one pass.  Stamps are checked to increase, values to be
    finite and plausible in their unit (see the module's header); `min_messages`, for every role
    or by role, is how few messages a signal may have; `allow_nan` lets NaN through (a value the
    robot did not measure; infinities are refused all the same)."""
    if time not in ("header", "log"):
        raise BagError(f"time = {time!r}: expected 'header' (the messages' stamps) or 'log' (when the bag got them)")
    path = Path(path)
    parsed = {role: parse_signal(spec, role) for role, spec in specs.items()}
    reader = _open(path)
    try:
        present = {}
        for c in reader.connections:
            present.setdefault(c.topic, []).append(c)
        for role, (topic, _, _) in parsed.items():
            if topic not in present:
                listing = ", ".join(f"{t} ({cs[0].msgtype})" for t, cs in sorted(present.items())) or "none"
                raise BagError(f"bag {str(path)!r}: no topic {topic} for {role} (topics: {listing})")
        wanted = [c for topic in dict.fromkeys(topic for topic, _, _ in parsed.values()) for c in present[topic]]
        samples: dict[str, list[tuple[float, float, float]]] = {role: [] for role in parsed}
        by_topic: dict[str, list[str]] = {}
        for role, (topic, _, _) in parsed.items():
            by_topic.setdefault(topic, []).append(role)
        counts = dict.fromkeys(by_topic, 0)
        fast = {role: _accessor(parts or [("data", None)]) for role, (_, parts, _) in parsed.items()}
        try:
            stream: Iterable = reader.messages(connections=wanted)
            for connection, log_ns, raw in stream:
                topic = connection.topic
                k = counts[topic]
                counts[topic] += 1
                try:
                    message = reader.deserialize(raw, connection.msgtype)
                except Exception as e:
                    raise BagError(f"bag {str(path)!r}: topic {topic} message {k}: cannot be decoded as "
                                   f"{connection.msgtype} ({e}): a wrong schema or a damaged message") from None
                stamp = log_ns * 1e-9
                if time == "header":
                    h = getattr(message, "header", None)
                    if h is not None:
                        stamp = h.stamp.sec + h.stamp.nanosec * 1e-9
                for role in by_topic[topic]:
                    value = fast[role](message) if k else None
                    if value is None:  # the first message, or one the fast path cannot follow: checked
                        value = _checked(message, parsed[role][1], connection.msgtype, topic,
                                         f"bag {str(path)!r}: topic {topic} message {k}")
                    samples[role].append((stamp, value))
        except BagError:
            raise
        except Exception as e:  # a chunk that ends early, a CRC that does not match
            raise BagError(f"bag {str(path)!r}: reading the messages failed: {e} (a damaged or truncated file)") from None
    finally:
        reader.close()
    out = {}
    for role, (topic, parts, unit) in parsed.items():
        msgtype = present[topic][0].msgtype
        field = ".".join(n + (f"[{i}]" if i is not None else "") for n, i in parts) or "data"
        spec = specs[role]
        rows = samples[role]
        if not rows:
            raise BagError(f"bag {str(path)!r}: topic {topic} ({role}) has no messages")
        unit = _unit_of(msgtype, field, unit, spec, role)
        quantity, factor = UNITS[unit]
        data = np.array(rows)
        t, raw = data[:, 0], data[:, 1]
        least = min_messages.get(role, MIN_MESSAGES) if isinstance(min_messages, dict) else min_messages
        if len(t) < least:
            raise BagError(f"bag {str(path)!r}: topic {topic} ({role}) has {len(t)} messages; at least "
                           f"{least} are needed")
        bad = np.flatnonzero(np.isinf(raw) if allow_nan else ~np.isfinite(raw))
        if bad.size:
            k = int(bad[0])
            raise BagError(f"bag {str(path)!r}: topic {topic} message {k} (t = {t[k]:.9g} s): {field} = {raw[k]} "
                           f"is not finite")
        steps = np.diff(t)
        back = np.flatnonzero(~(steps > 0))
        if back.size:
            k = int(back[0]) + 1
            how = "repeats" if steps[k - 1] == 0 else "goes back from"
            raise BagError(f"bag {str(path)!r}: topic {topic} message {k}: the stamp {t[k]:.9f} s {how} "
                           f"{t[k - 1]:.9f} s (stamps must increase; time='log' takes the bag's receive times)")
        value = raw * factor
        limit = PLAUSIBLE.get(quantity)
        worst = float(np.nanmax(np.abs(value))) if np.any(~np.isnan(value)) else 0.0
        if limit is not None and worst > limit:
            raise BagError(f"bag {str(path)!r}: topic {topic} ({role}): {field} reaches {worst:g} {_si(quantity)}, "
                           f"beyond the {limit:g} {_si(quantity)} a robot like this reaches: is the unit {unit} "
                           f"right?")
        out[role] = Signal(spec, topic, msgtype, field, unit, quantity, t, value, raw, _convention(msgtype, field))
    return out


def _si(quantity: str) -> str:
    return {"voltage": "V", "speed": "rad/s", "linear speed": "m/s", "angle": "rad", "length": "m"}.get(quantity, "")


def check_rate(signal: Signal, path: str | Path) -> None:
    """Refuses a signal whose messages have gaps or whose rate is not steady, naming where."""
    d = np.diff(signal.time_s)
    median = float(np.median(d))
    gaps = np.flatnonzero(d > GAP_FACTOR * median)
    if gaps.size:
        k = int(gaps[0])
        raise BagError(f"bag {str(path)!r}: topic {signal.topic}: a gap of {d[k]:.6g} s after message {k} "
                       f"(t = {signal.time_s[k]:.9g} s), {d[k] / median:.3g} times its median interval "
                       f"{median:.6g} s ({gaps.size} gap{'s' if gaps.size > 1 else ''} in all)")
    off = np.abs(d - median) > 0.25 * median
    if off.mean() > IRREGULAR_SHARE:
        raise BagError(f"bag {str(path)!r}: topic {signal.topic}: unequal intervals: {100 * off.mean():.3g} % of "
                       f"them differ from the median {median:.6g} s by more than a quarter (from {d.min():.6g} s "
                       f"to {d.max():.6g} s): the fit needs a steady rate")

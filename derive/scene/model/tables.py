"""The TOML table reader of the scene files: where a value sits (:class:`Where`, its dotted key
path in every message), a table that refuses unknown keys with a spelling suggestion
(:class:`Table`), and readers of strict scalars, ranges, choices and vectors.  Every problem
raises :class:`SceneError`, ``"<source>: <key path>: <what is wrong>"``.

The scene model (:mod:`.schema`), the materials (:mod:`.materials`) and each receiver
(:mod:`.receivers`, which reads its own table) read through it.
"""
from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from typing import Any, Final

Vec3 = tuple[float, float, float]
Int3 = tuple[int, int, int]


class SceneError(ValueError):
    """An invalid scene: ``"<source>: <key path>: <what is wrong>"``."""


# --------------------------------------------------------------------------
# Locations, messages and the table reader

REQUIRED: Final = object()  # sentinel default: the key must be present


def show(value: Any) -> str:
    """A value as it would be written in TOML, for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        return text if len(text) <= 80 else text[:77] + '..."'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{dotted_key(k)} = {show(v)}" for k, v in value.items()) + "}"
    return str(value)


def dotted_key(key: str) -> str:
    """A key for a dotted path: bare when TOML allows it, quoted otherwise."""
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else json.dumps(key, ensure_ascii=False)


def bound(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(x)


@dataclass(frozen=True)
class Where:
    """Where a value sits: the source name and its dotted key path."""
    source: str
    path: str = ""

    def key(self, key: str) -> Where:
        return Where(self.source, f"{self.path}.{dotted_key(key)}" if self.path else dotted_key(key))

    def item(self, index: int) -> Where:
        return Where(self.source, f"{self.path}[{index}]")

    def error(self, message: str) -> SceneError:
        return SceneError(f"{self.source}: {self.path}: {message}" if self.path
                          else f"{self.source}: {message}")


class Table:
    """A TOML table being read; rejects keys outside ``allowed`` at once so
    that a misspelt key is reported as such, not as a missing one."""

    def __init__(self, data: dict[str, Any], where: Where, allowed: tuple[str, ...],
                 unknown_hint: dict[str, str] | None = None) -> None:
        self.data = data
        self.where = where
        for key in data:
            if key not in allowed:
                hint = (unknown_hint or {}).get(key) or suggestion(key, allowed)
                raise where.key(key).error(f"unknown key ({hint})")

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def at(self, key: str) -> Where:
        return self.where.key(key)

    def default(self, key: str, default: Any, expected: str) -> Any:
        if default is REQUIRED:
            raise self.at(key).error(f"required key missing (expected {expected})")
        return default


def suggestion(key: str, allowed: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f"did you mean {close[0]!r}?"
    return "expected one of: " + ", ".join(allowed)


def read_table(value: Any, where: Where, allowed: tuple[str, ...],
           unknown_hint: dict[str, str] | None = None) -> Table:
    if not isinstance(value, dict):
        raise where.error(f"must be a table, got {show(value)}")
    return Table(value, where, allowed, unknown_hint)


def subtable(parent: Table, key: str, allowed: tuple[str, ...], required: bool) -> Table:
    if key not in parent:
        if required:
            raise parent.at(key).error("required table missing")
        return Table({}, parent.at(key), allowed)
    return read_table(parent.data[key], parent.at(key), allowed)


def table_array(parent: Table, key: str) -> list[tuple[Any, Where]]:
    """The entries of an array of tables (``[[key]]``), each with its path;
    the entries are checked to be tables by whoever reads them."""
    if key not in parent:
        return []
    value, where = parent.data[key], parent.at(key)
    if not isinstance(value, list):
        raise where.error(f"must be an array of tables ([[{where.path}]]), got {show(value)}")
    return [(entry, where.item(i)) for i, entry in enumerate(value)]


# --------------------------------------------------------------------------
# Scalars

def is_number(value: Any) -> bool:
    # bool is a subclass of int: true/false must never pass as 1/0.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class Range:
    """An interval of admissible numbers (always finite)."""
    lo: float | None = None
    hi: float | None = None
    lo_closed: bool = False
    hi_closed: bool = False
    unit: str = ""

    def __contains__(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and not (x >= self.lo if self.lo_closed else x > self.lo):
            return False
        return self.hi is None or (x <= self.hi if self.hi_closed else x < self.hi)

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.hi is None:
            assert self.lo is not None
            return f"{'>=' if self.lo_closed else '>'} {bound(self.lo)}{unit}"
        if self.lo is None:
            return f"{'<=' if self.hi_closed else '<'} {bound(self.hi)}{unit}"
        return (f"in {'[' if self.lo_closed else '('}{bound(self.lo)}, "
                f"{bound(self.hi)}{']' if self.hi_closed else ')'}{unit}")


POSITIVE: Final = Range(lo=0.0)
NON_NEGATIVE: Final = Range(lo=0.0, lo_closed=True)


def as_number(value: Any, where: Where, allowed: Range) -> float:
    if not is_number(value):
        raise where.error(f"must be a number {allowed}, got {show(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise where.error(f"must be a finite number {allowed}, got {show(value)}")
    if x not in allowed:
        raise where.error(f"must be {allowed}, got {show(value)}")
    return x


def number(table: Table, key: str, allowed: Range, default: Any = REQUIRED) -> float:
    if key not in table:
        return table.default(key, default, f"a number {allowed}")
    return as_number(table.data[key], table.at(key), allowed)


def int_range(lo: int, hi: int | None) -> str:
    return f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"


def integer(table: Table, key: str, lo: int, hi: int | None = None,
             default: Any = REQUIRED) -> int:
    expected = int_range(lo, hi)
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if not is_int(value) or value < lo or (hi is not None and value > hi):
        raise table.at(key).error(f"must be {expected}, got {show(value)}")
    return int(value)


def boolean(table: Table, key: str, default: bool) -> bool:
    if key not in table:
        return default
    value = table.data[key]
    if not isinstance(value, bool):
        raise table.at(key).error(f"must be true or false, got {show(value)}")
    return value


def string(table: Table, key: str, default: Any = REQUIRED, *,
            non_empty: bool = False) -> str:
    expected = "a non-empty string" if non_empty else "a string"
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if not isinstance(value, str) or (non_empty and not value):
        raise table.at(key).error(f"must be {expected}, got {show(value)}")
    return value


def choice(table: Table, key: str, choices: tuple[str, ...], default: Any = REQUIRED) -> str:
    expected = " or ".join(json.dumps(c) for c in choices)
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if value not in choices or not isinstance(value, str):
        raise table.at(key).error(f"must be {expected}, got {show(value)}")
    return value


# --------------------------------------------------------------------------
# Vectors

VEC3_EXPECTED: Final = "a list of 3 finite numbers"


def as_vec3(value: Any, where: Where) -> Vec3:
    if (not isinstance(value, list) or len(value) != 3
            or not all(is_number(v) and math.isfinite(v) for v in value)):
        raise where.error(f"must be {VEC3_EXPECTED}, got {show(value)}")
    return (float(value[0]), float(value[1]), float(value[2]))


def vec3(table: Table, key: str, default: Any = REQUIRED) -> Vec3:
    if key not in table:
        return table.default(key, default, VEC3_EXPECTED)
    return as_vec3(table.data[key], table.at(key))


def int3(table: Table, key: str, lo: int, default: Any = REQUIRED) -> Int3:
    expected = f"a list of 3 integers >= {lo}"
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if (not isinstance(value, list) or len(value) != 3
            or not all(is_int(v) and v >= lo for v in value)):
        raise table.at(key).error(f"must be {expected}, got {show(value)}")
    return (int(value[0]), int(value[1]), int(value[2]))


def norm(v: Vec3) -> float:
    return math.hypot(*v)


def unit(v: Vec3, where: Where) -> Vec3:
    """v / |v|; scaled by its largest component first so that neither huge
    nor subnormal components overflow or underflow the norm."""
    scale = max(abs(c) for c in v)
    if scale == 0:
        raise where.error(f"must be non-zero, got {show(list(v))}")
    scaled = (v[0] / scale, v[1] / scale, v[2] / scale)
    n = norm(scaled)
    return (scaled[0] / n, scaled[1] / n, scaled[2] / n)


def sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def check_components(v: Vec3, where: Where, allowed: Range) -> None:
    if not all(c in allowed for c in v):
        raise where.error(f"must have every component {allowed}, got {show(list(v))}")


def as_radiance(value: Any, where: Where) -> Vec3:
    radiance = as_vec3(value, where)
    check_components(radiance, where, NON_NEGATIVE)
    if not any(c > 0 for c in radiance):
        raise where.error(f"must have at least one component > 0 (a light that emits), "
                          f"got {show(list(radiance))}")
    return radiance


def radiance(table: Table, key: str) -> Vec3:
    if key not in table:
        return table.default(key, REQUIRED, f"{VEC3_EXPECTED} >= 0, not all 0")
    return as_radiance(table.data[key], table.at(key))

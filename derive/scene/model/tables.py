"""The typed table reader of the scene files, on msgspec: the field types a table is declared
with (finite numbers in ranges, integers, strings, vectors), :func:`read`, which converts a TOML
table into a declared :class:`msgspec.Struct`, and the messages of what is wrong, each naming the
dotted key path (:class:`Where`).  Every problem raises :class:`SceneError`,
``"<source>: <key path>: <what is wrong>"``.

Why msgspec (not pydantic or cattrs): a ``Struct`` with ``forbid_unknown_fields`` refuses
unknown keys, ``strict`` conversion never takes a boolean for a number nor a string for either,
``Meta`` carries ranges and the reference's docs, ``Literal`` the choices, a ``tag_field`` the
receiver types, and every error comes with its path (``$.grid.metric``).  It is one small C
extension without dependencies; a scene is refused at its first error, so pydantic's all errors
at once would buy little, and cattrs has no ranges without validators written by hand.  What
msgspec says is translated here into the wording of the scene reference (``scenes/schema.md``),
from the declared type and the value written; msgspec gives its errors as text only, so the
path is read from its ``... - at `$.path``` suffix (the bad-scene tests hold that format).
The scene that comes out is frozen dataclasses (:mod:`.schema`), built from the tables by the
rules of :mod:`.rules`.

The scene model (:mod:`.schema`), the materials (:mod:`.materials`) and each receiver
(:mod:`.receivers`, which declares and reads its own table) read through it.
"""
from __future__ import annotations

import difflib
import json
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from typing import Annotated, Any, Final, Literal

import msgspec
from msgspec import Meta
from msgspec import inspect as types

Vec3 = tuple[float, float, float]
Int3 = tuple[int, int, int]


class SceneError(ValueError):
    """An invalid scene: ``"<source>: <key path>: <what is wrong>"``."""


# --------------------------------------------------------------------------
# Locations and how values are shown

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


def suggestion(key: str, allowed: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f"did you mean {close[0]!r}?"
    return "expected one of: " + ", ".join(allowed)


def alternatives(choices, code: bool = False) -> str:
    """``"a", "b" or "c"`` (each in backticks with ``code``, for Markdown)."""
    quoted = [f"`{json.dumps(c)}`" if code else json.dumps(c) for c in choices]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1] if len(quoted) > 1 else quoted[0]


# --------------------------------------------------------------------------
# The field types

# the largest float: an open end of a number's range, so that inf and nan (which fails every
# comparison) are refused everywhere
LARGEST: Final = sys.float_info.max


def number(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
           le: float | None = None, unit: str = "") -> Any:
    """A finite number (a TOML integer or float, stored as float) in the given range."""
    if gt is None and ge is None:
        ge = -LARGEST
    if lt is None and le is None:
        le = LARGEST
    return Annotated[float, Meta(gt=gt, ge=ge, lt=lt, le=le, extra={"unit": unit} if unit else None)]


def integer(lo: int, hi: int | None = None) -> Any:
    """A TOML integer (never a float, never a boolean) in lo..hi."""
    return Annotated[int, Meta(ge=lo, le=hi)]


def vector(component: Any = None) -> Any:
    """A vec3: a list of exactly 3 finite numbers (each ``component``), stored as a tuple of floats."""
    c = number() if component is None else component
    return Annotated[tuple[c, c, c], Meta(extra={"doc_type": "vec3"})]


def integers3(lo: int) -> Any:
    """A list of 3 integers >= lo, stored as a tuple."""
    c = integer(lo)
    return Annotated[tuple[c, c, c], Meta(extra={"doc_type": "3 integers"})]


def choice(values: tuple[str, ...]) -> Any:
    """One of ``values``, which messages and the reference list in this order (msgspec sorts them)."""
    return Annotated[Literal[values], Meta(extra={"choices": values})]


FINITE: Final = number()
POSITIVE: Final = number(gt=0.0)
NON_NEGATIVE: Final = number(ge=0.0)
VEC3: Final = vector()
NON_EMPTY_STRING: Final = Annotated[str, Meta(min_length=1)]


class Section(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """A table of the scene file: unknown keys refused, frozen.  (A table that declares a required key
    after one with a default says ``kw_only=True``: msgspec applies it class by class.)"""


# --------------------------------------------------------------------------
# Reading a table, and what is wrong with it

def read(value: Any, model: Any, where: Where) -> Any:
    """``value`` (parsed TOML) converted into ``model`` (a :class:`Section`, or any type built of
    the field types), strictly; a problem raises :class:`SceneError` at its key path."""
    try:
        return msgspec.convert(value, model, strict=True)
    except msgspec.ValidationError as exc:
        raise _translate(str(exc), value, model, where) from None


def missing(model: Any, key: str, where: Where) -> SceneError:
    """The error of a key of ``model`` that a rule requires and the table lacks (``where``: the table)."""
    field = _fields(_info(model))[key]
    return where.key(key).error(f"required key missing (expected {_expected(field.type, where.key(key))})")


_AT: Final = re.compile(r"^(?P<problem>.*?)(?: - at `\$(?P<path>[^`]*)`)?$", re.S)
_STEP: Final = re.compile(r"\.([A-Za-z_][A-Za-z_0-9]*)|\[(\d+)\]")
_UNKNOWN: Final = re.compile(r"^Object contains unknown field `(?P<key>.*)`$", re.S)
_MISSING: Final = re.compile(r"^Object missing required field `(?P<key>.*)`$", re.S)
_ABSENT: Final = object()  # a key the table does not have


@lru_cache(maxsize=None)
def _info(model: Any) -> types.Type:
    return types.type_info(model)


def unwrap(t: types.Type) -> tuple[types.Type, dict]:
    """The type under its metadata, and the metadata: its ``extra`` (the unit, the texts of
    messages and of the reference) and its ``description``."""
    extra: dict = {}
    while isinstance(t, types.Metadata):
        extra = {**(t.extra_json_schema or {}), **(t.extra or {}), **extra}
        t = t.type
    return t, extra


def _fields(struct: types.StructType) -> dict[str, types.Field]:
    return {f.name: f for f in struct.fields}


def is_tagged_union(t: types.Type) -> bool:
    """A tagged union of tables (the receivers by ``type``)."""
    plain = unwrap(t)[0]
    return isinstance(plain, types.UnionType) and all(isinstance(m, types.StructType) for m in plain.types)


def _member(union: types.UnionType, value: Any) -> types.StructType | None:
    """The table type ``value`` names by its tag, if it names one."""
    if not isinstance(value, dict):
        return None
    for m in union.types:
        if value.get(m.tag_field, _ABSENT) == m.tag:
            return m
    return None


def _translate(message: str, value: Any, model: Any, where: Where) -> SceneError:
    """msgspec's message as the reference words it: walk the declared type along the error's path
    down to the field that holds it (a vector is one field: an error in its components is the
    vector's), then say what that field expects and what was written."""
    at = _AT.match(message)
    assert at is not None
    problem, path = at["problem"], at["path"] or ""
    t, parent = _info(model), None
    for name, index in _STEP.findall(path):
        plain = unwrap(t)[0]
        if is_tagged_union(t):
            member = _member(plain, value)
            if member is None or name == member.tag_field:
                break                                    # the tag itself is wrong
            plain = member
        if isinstance(plain, types.StructType) and name:
            t = _fields(plain)[name].type
            value = value.get(name, _ABSENT) if isinstance(value, dict) else _ABSENT
            where = where.key(name)
        elif isinstance(plain, (types.VarTupleType, types.ListType)) and index:
            t = plain.item_type
            value = value[int(index)] if isinstance(value, list) and int(index) < len(value) else _ABSENT
            where = where.item(int(index))
        else:
            break                                        # inside a vector: the vector is the field
    plain, extra = unwrap(t)
    if is_tagged_union(t):
        plain_union = plain
        member = _member(plain_union, value)
        tag_field = plain_union.types[0].tag_field
        if member is None:
            tags = alternatives(m.tag for m in plain_union.types)
            if not isinstance(value, dict):
                return where.error(f"must be a table, got {show(value)}")
            if tag_field not in value:
                return where.key(tag_field).error(f"required key missing (expected {tags})")
            return where.key(tag_field).error(f"must be {tags}, got {show(value[tag_field])}")
        parent, plain = t, member
    unknown, absent = _UNKNOWN.match(problem), _MISSING.match(problem)
    if unknown and isinstance(plain, types.StructType):
        key = unknown["key"]
        return where.key(key).error(f"unknown key ({_unknown_hint(plain, parent, key)})")
    if absent and isinstance(plain, types.StructType):
        field = _fields(plain)[absent["key"]]
        inner = where.key(field.name)
        if isinstance(unwrap(field.type)[0], types.StructType):
            return inner.error("required table missing")
        return inner.error(f"required key missing (expected {_expected(field.type, inner)})")
    return where.error(_wrong(t, value, where))


def _unknown_hint(struct: types.StructType, union: types.Type | None, key: str) -> str:
    """Which receiver types a key belongs to (when it belongs to another member of the union the
    table is in), else the closest key."""
    own = ((struct.tag_field,) if struct.tag_field else ()) + tuple(_fields(struct))
    if union is not None:
        members = unwrap(union)[0].types
        owners = [m.tag for m in members if m is not struct and key in _fields(m)]
        noun = unwrap(union)[1].get("noun", "table")
        if owners:
            return (f"not a key of a {struct.tag} {noun}; it belongs to "
                    f"{' and '.join(owners)} {noun}s")
    return suggestion(key, own)


def _range(t: types.FloatType | types.IntType, extra: dict) -> str:
    """``> 0``, ``>= 1``, ``in (0, 180) degrees``, ``in [0, 1]``: a float's open ends at the
    largest float are no bound."""
    lo = None if t.ge == -LARGEST else t.ge if t.ge is not None else t.gt
    hi = None if t.le == LARGEST else t.le if t.le is not None else t.lt
    unit = f" {extra['unit']}" if extra.get("unit") else ""
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f"{'>=' if t.ge is not None else '>'} {bound(lo)}{unit}"
    if lo is None:
        return f"{'<=' if t.le is not None else '<'} {bound(hi)}{unit}"
    return (f"in {'[' if t.ge is not None else '('}{bound(lo)}, {bound(hi)}"
            f"{']' if t.le is not None else ')'}{unit}")


def _int_range(t: types.IntType) -> str:
    lo = t.ge if t.ge is not None else t.gt + 1 if t.gt is not None else None
    hi = t.le if t.le is not None else t.lt - 1 if t.lt is not None else None
    if lo is None:
        return "" if hi is None else f"<= {hi}"
    return f">= {lo}" if hi is None else f"in {lo}..{hi}"


def _expected(t: types.Type, where: Where) -> str:
    """What a field of type ``t`` must be, as the messages say it: ``a number > 0``."""
    plain, extra = unwrap(t)
    if "expected" in extra:
        return extra["expected"]
    if isinstance(plain, types.FloatType):
        return f"a number {_range(plain, extra)}".rstrip()
    if isinstance(plain, types.IntType):
        return f"an integer {_int_range(plain)}".rstrip()
    if isinstance(plain, types.StrType):
        return "a non-empty string" if plain.min_length else "a string"
    if isinstance(plain, types.BoolType):
        return "true or false"
    if isinstance(plain, types.LiteralType):
        return " or ".join(json.dumps(v) for v in extra.get("choices", plain.values))
    if is_tagged_union(t):
        return alternatives(m.tag for m in plain.types)
    if isinstance(plain, types.UnionType):
        return " or ".join(_expected(m, where) for m in plain.types)
    if isinstance(plain, types.TupleType):
        items = [unwrap(i)[0] for i in plain.item_types]
        if all(isinstance(i, types.IntType) for i in items):
            return f"a list of {len(items)} integers {_int_range(items[0])}".rstrip()
        return f"a list of {len(items)} finite numbers"
    if isinstance(plain, types.StructType):
        return "a table"
    if isinstance(plain, (types.VarTupleType, types.ListType)) and (
            isinstance(unwrap(plain.item_type)[0], types.StructType) or is_tagged_union(plain.item_type)):
        return f"an array of tables ([[{where.path}]])"
    return str(plain)


def _is_number(value: Any) -> bool:
    # bool is a subclass of int: true/false must never pass as 1/0.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    return _is_number(value) and -LARGEST <= value <= LARGEST


def _wrong(t: types.Type, value: Any, where: Where) -> str:
    """``must be <what t expects>, got <value>``, with the cause the value shows: a number out of
    range is told its range, a vector of numbers out of range its components'."""
    plain, extra = unwrap(t)
    got = f"got {show(value)}"
    if "expected" not in extra and isinstance(plain, types.FloatType):
        if _finite(value):
            return f"must be {_range(plain, extra)}, {got}"
        if _is_number(value):
            return f"must be a finite {_expected(t, where)[2:]}, {got}"
    if "expected" not in extra and isinstance(plain, types.TupleType):
        component, component_extra = unwrap(plain.item_types[0])
        if (isinstance(component, types.FloatType) and isinstance(value, list)
                and len(value) == len(plain.item_types) and all(_finite(v) for v in value)):
            return (f"must have every component {_range(component, component_extra)}, "
                    f"got {show([float(v) for v in value])}")
    return f"must be {_expected(t, where)}, {got}"


# --------------------------------------------------------------------------
# What the reference tables say about a field

def describe(t: Any) -> tuple[str, str]:
    """(type, constraint) of a field type as the reference's tables give them: ``("number",
    "in (0, 180) degrees")``, ``("vec3", "every component >= 0")``."""
    plain, extra = unwrap(t if isinstance(t, types.Type) else types.type_info(t))
    kind = extra.get("doc_type")
    unit = f" {extra['unit']}" if extra.get("unit") else ""
    if isinstance(plain, types.FloatType):
        return kind or "number", _range(plain, extra)
    if isinstance(plain, types.IntType):
        rule = _int_range(plain).replace("in ", "")
        return kind or "integer", rule + unit if rule else ""
    if isinstance(plain, types.StrType):
        return kind or "string", "non-empty" if plain.min_length else ""
    if isinstance(plain, types.BoolType):
        return kind or "boolean", ""
    if isinstance(plain, types.LiteralType):
        return kind or "string", alternatives(extra.get("choices", plain.values), code=True)
    if isinstance(plain, types.TupleType):
        component, component_extra = unwrap(plain.item_types[0])
        if isinstance(component, types.IntType):
            rule = _int_range(component)
            return kind or f"{len(plain.item_types)} integers", f"each {rule}" if rule else ""
        rule = _range(component, component_extra)
        return kind or f"list of {len(plain.item_types)} numbers", f"every component {rule}" if rule else ""
    if isinstance(plain, types.UnionType) and not is_tagged_union(plain):
        # a choice of words or a value (sh.bands: "auto" or an integer): the words are the type
        words = [v for m in plain.types if isinstance(unwrap(m)[0], types.LiteralType) for v in unwrap(m)[0].values]
        values = [describe(m) for m in plain.types if not isinstance(unwrap(m)[0], types.LiteralType)]
        return (kind or " or ".join([f"`{json.dumps(w)}`" for w in words] + [v[0] for v in values]),
                "; ".join(v[1] for v in values if v[1]))
    if isinstance(plain, types.StructType):
        return kind or "table", ""
    if isinstance(plain, (types.VarTupleType, types.ListType)):
        return kind or "array of tables", ""
    return kind or str(plain), ""

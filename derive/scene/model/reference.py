"""The tables of the scene reference, ``scenes/schema.md``, rendered from the scene file's
tables (:mod:`.schema`, :mod:`.receivers`, :mod:`.materials`): each key's type, default and
constraint come from its declared type (ranges, choices, ``Meta`` docs), so the reference cannot
drift from what is checked.

A generated table sits between ``<!-- generated: <section> -->`` and ``<!-- end generated -->``;
the prose around it is written by hand.  ``shh scene-reference`` rewrites the file (``--check``
only says whether it is current); tests/test_scene_reference.py fails when it is not.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any, Final

import msgspec
from msgspec import inspect as types

from . import tables
from .materials import MaterialTable
from .receivers import RECEIVER_TYPES, ReceiverTable
from .schema import (SCENES_DIR, CameraTable, GridTable, IrradianceTable, LightArrayTable, LightScatterTable,
                     LightTable, OutputsTable, SceneTable, SHTable)

REFERENCE: Final = SCENES_DIR / "schema.md"

# section name -> (its table, the path its keys sit under)
SECTIONS: Final[dict[str, tuple[Any, str]]] = {
    "top": (SceneTable, ""),
    "camera": (CameraTable, "camera"),
    "sh": (SHTable, "sh"),
    "grid": (GridTable, "grid"),
    "outputs": (OutputsTable, "outputs"),
    "outputs.irradiance": (IrradianceTable, "outputs.irradiance"),
    "lights": (LightTable, "lights"),
    "light_arrays": (LightArrayTable, "light_arrays"),
    "light_scatter": (LightScatterTable, "light_scatter"),
    "receivers": (ReceiverTable, "receivers"),
    **{kind: (cls.Table, "receivers") for kind, cls in RECEIVER_TYPES.items()},
    "material": (MaterialTable, "receivers.material"),
}

_BLOCK: Final = re.compile(r"(<!-- generated: (?P<section>\S+) -->\n)(?P<table>.*?)(<!-- end generated -->)", re.S)


def _key(field: types.Field, path: str) -> str:
    """``name``, ``[camera]`` for a table, ``[[outputs.irradiance]]`` for an array of tables."""
    plain = tables.unwrap(field.type)[0]
    dotted = f"{path}.{field.name}" if path else field.name
    if isinstance(plain, types.StructType):
        return f"`[{dotted}]`"
    if isinstance(plain, types.VarTupleType) and (isinstance(tables.unwrap(plain.item_type)[0], types.StructType)
                                                  or tables.is_tagged_union(plain.item_type)):
        return f"`[[{dotted}]]`"
    return f"`{field.name}`"


def _default(field: types.Field) -> str:
    if field.required:
        return "required"
    extra = tables.unwrap(field.type)[1]
    if "default" in extra:
        return extra["default"]
    if field.default is msgspec.NODEFAULT:            # made by a factory: a table of defaults
        return "all defaults"
    if field.default == ():
        return "none"
    return f"`{tables.show(field.default)}`"


def _constraint(field: types.Field) -> str:
    description = tables.unwrap(field.type)[1].get("description", "")
    return "; ".join(part for part in (tables.describe(field.type)[1], description) if part)


def _own_fields(model: Any) -> list[types.Field]:
    """The fields of ``model``; a receiver type's own (the common keys have their own section)."""
    fields = list(types.type_info(model).fields)
    if model is not ReceiverTable and issubclass(model, ReceiverTable):
        common = {f.name for f in types.type_info(ReceiverTable).fields}
        fields = [f for f in fields if f.name not in common]
    return fields


def table(section: str) -> str:
    """The Markdown table of one section: key, type, default, constraint."""
    model, path = SECTIONS[section]
    rows = []
    if model is ReceiverTable:
        rows.append(("`type`", "string", "required", tables.alternatives(RECEIVER_TYPES, code=True)))
    for field in _own_fields(model):
        rows.append((_key(field, path), tables.describe(field.type)[0], _default(field), _constraint(field)))
    header = ("key", "type", "default", "constraint")
    # the first columns aligned; the last, often long, not padded
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(3)]

    def line(row: tuple[str, ...]) -> str:
        return "| " + " | ".join(cell.ljust(w) for cell, w in zip(row, widths)) + (f" | {row[3]} |" if row[3] else " | |")

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|" + "-" * (len(header[3]) + 2) + "|"
    return "\n".join([line(header), rule, *map(line, rows)]) + "\n"


def render(text: str) -> str:
    """``text`` with every generated table rendered afresh."""
    def fresh(block: re.Match) -> str:
        return block[1] + table(block["section"]) + block[4]
    return _BLOCK.sub(fresh, text)


def sections_in(text: str) -> list[str]:
    return [block["section"] for block in _BLOCK.finditer(text)]


def update(path: str | os.PathLike[str] = REFERENCE, check: bool = False) -> bool:
    """Whether ``path`` was current; unless ``check``, it is made current."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    fresh = render(text)
    if fresh != text and not check:
        path.write_text(fresh, encoding="utf-8", newline="\n")
    return fresh == text

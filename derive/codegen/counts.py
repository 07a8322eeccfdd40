"""Operation counts of the C++ that ``shh generate`` wrote, per SH method (route 2 of
:mod:`derive.opcount`, which knows no method: the registry is here, above it)."""
from __future__ import annotations

from pathlib import Path

from ..opcount import OpCount, count_cpp, kernel_counts
from .methods import METHODS


def emitted_counts(cpp_folder) -> dict[tuple[str, int, str, str], OpCount]:
    """{(method, L, level, scalar): counts} of every kernel emitted as C++ under ``cpp_folder``
    (generated/cpp, or the headers an installed wheel carries), by route 2."""
    out = {}
    for method in METHODS.values():
        blocks = {}
        for path in sorted((Path(cpp_folder) / method.subfolder).glob("shh_l[0-9][0-9].hpp")):
            blocks.update(count_cpp(path.read_text()))
        for (level, bands, scalar), counts in kernel_counts(blocks).items():
            out[(method.name, bands, level, scalar)] = counts
    return out

"""The file rules of ``shh generate``: each product (the SH kernels, the lighting program, the grid
builder, the lookups) declares the files it renders as :class:`FileRule` objects, and
``derive.codegen.emit`` composes them."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


def always(options, method) -> bool:
    return True


def no_context(options) -> dict:
    return {}


@dataclass(frozen=True)
class FileRule:
    """One file a product renders.  ``path`` is formatted with ``sub`` (the method's folder with
    a slash, or ""), ``tag`` (band tag, lNN), ``suffix`` (the precision's file suffix) and
    ``method`` (the Method; None for the files shared by every method).  ``context`` adds to
    what a shared file's template is rendered with."""
    path: str
    template: str
    when: Callable = always    # (GenerateOptions, Method or None) -> bool
    context: Callable = no_context  # (GenerateOptions) -> dict
    copy: bool = False         # a plain source file (no Jinja), copied as it is
    precisions: tuple = ("float", "double")   # band files: the precisions it is rendered for

    def target(self, method=None, tag: str = "", suffix: str = "") -> str:
        sub = method.subfolder + "/" if method is not None and method.subfolder else ""
        return self.path.format(sub=sub, tag=tag, suffix=suffix, method=method)

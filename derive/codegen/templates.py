"""Where the Jinja templates live and how they are rendered: the one place every product of
``shh generate`` (the SH kernels, the lighting program, the grid builder, the lookups) and the
test harnesses take them from."""
from __future__ import annotations

import importlib.resources
from pathlib import Path

import jinja2


def templates_folder() -> Path:
    """The Jinja templates: the top-level templates/ folder, installed as the package derive.templates."""
    return Path(str(importlib.resources.files("derive.templates")))


def read_template(path: str) -> str:
    """The text of one file under templates/ (a plain source file copied or pasted as it is)."""
    return (templates_folder() / path).read_text(encoding="utf-8")


def environment() -> jinja2.Environment:
    """The Jinja environment of every template: strict (an undefined name is an error), no
    autoescaping (the output is code), blocks trimmed so templates can be indented."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_folder())),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        autoescape=False)

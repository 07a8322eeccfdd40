"""Render kernel specs through each backend's printer and templates; write files.

The same ``GenerateOptions`` always give the same bytes: no timestamps, paths or
host names; every collection is iterated in a fixed order; specs are
deterministic (see ``spec``).  ``render_all`` returns {relative path: text}
so tests can compare a fresh generation with the committed ``generated/``.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from .backends import BACKENDS, Backend
from .spec import LEVELS, KernelOptions, KernelSpec, build

TEMPLATES = Path(__file__).resolve().parents[2] / "templates"
ALL_BANDS = tuple(range(1, 17))


@dataclass(frozen=True)
class GenerateOptions:
    bands: tuple = ALL_BANDS
    levels: tuple = LEVELS
    backends: tuple = tuple(BACKENDS)
    precisions: tuple = ("float", "double")
    condon_shortley: bool = True

    def command(self) -> str:
        """The command line that regenerates exactly these files (without --out)."""
        parts = ["shh generate", f"--bands {format_bands(self.bands)}", f"--levels {','.join(self.levels)}",
                 f"--backends {','.join(self.backends)}", f"--precision {','.join(self.precisions)}"]
        if not self.condon_shortley:
            parts.append("--no-condon-shortley")
        return " ".join(parts)

    @property
    def convention(self) -> str:
        return ("Condon-Shortley phase included (Y_1^1 = -0.4886 x)" if self.condon_shortley
                else "no Condon-Shortley phase (Y_1^1 = +0.4886 x, as sphericart)")


def format_bands(bands) -> str:
    """(1, 2, 3, 4, 8) -> '1-4,8'."""
    runs, bands = [], sorted(bands)
    for b in bands:
        if runs and b == runs[-1][1] + 1:
            runs[-1][1] = b
        else:
            runs.append([b, b])
    return ",".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


@dataclass
class Line:
    target: str
    code: str
    section: str
    comment: str = ""
    stores: list = field(default_factory=list)


@dataclass
class PrintedKernel:
    name: str
    level: str
    bands: int
    size: int
    precision: str
    scalar: str
    lines: list


def print_kernel(spec: KernelSpec, backend: Backend, precision: str) -> PrintedKernel:
    printer = backend.printer(precision, spec.constants)
    stores: dict = {}
    for st in spec.stores:
        stores.setdefault(st.local, []).append(backend.store(st.array, st.index))
    lines = []
    for step in spec.steps:
        comment = ""
        name = step.target.name
        if name.startswith("Y_"):
            i = int(name[2:])
            l = int(i**0.5)
            comment = f"Y_{l}^{i - l * (l + 1)}"
        lines.append(Line(name, printer.doprint(step.expr), step.section, comment, stores.get(step.target, [])))
    return PrintedKernel(spec.name, spec.options.level, spec.options.bands, spec.size, precision,
                         backend.scalar[precision], lines)


def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        autoescape=False)


def _kernels(options: GenerateOptions, backend: Backend, bands: int, progress) -> list[PrintedKernel]:
    # A backend with one body for every dtype (NumPy) ignores --precision.
    wanted = ([p for p in options.precisions if p in backend.precisions] if len(backend.precisions) > 1
              else list(backend.precisions))
    out = []
    for level in options.levels:
        spec = build(KernelOptions(bands, level, options.condon_shortley))
        out += [print_kernel(spec, backend, p) for p in wanted]
        progress()
    return out


def render_all(options: GenerateOptions, progress=None) -> dict[str, str]:
    """Every file of the generation as {path relative to the output folder: text}."""
    env = environment()
    files: dict[str, str] = {}
    steps = len(options.backends) * len(options.bands) * len(options.levels)
    done = [0]

    def tick():
        done[0] += 1
        if progress:
            progress(done[0], steps)

    common = dict(command=options.command(), convention=options.convention, options=options)
    for name in options.backends:
        backend = BACKENDS[name]
        per_band = []
        for bands in options.bands:
            kernels = _kernels(options, backend, bands, tick)
            per_band.append((bands, kernels))
            for path, template, kw in _files_for_band(backend, bands, kernels):
                files[path] = env.get_template(template).render(bands=bands, kernels=kw, **common)
        for path, template in _index_files(backend, options):
            files[path] = env.get_template(template).render(per_band=per_band, **common)
    return dict(sorted(files.items()))


def _files_for_band(backend: Backend, bands: int, kernels: list[PrintedKernel]):
    if backend.name == "cpp":
        yield f"cpp/shh_l{bands:02d}.hpp", "cpp/kernels.hpp.jinja", kernels
    elif backend.name == "glsl":
        for precision, suffix in (("float", ""), ("double", "_double")):
            chosen = [k for k in kernels if k.precision == precision]
            if chosen:
                yield f"glsl/shh_l{bands:02d}{suffix}.glsl", "glsl/kernels.glsl.jinja", chosen
    else:
        yield f"python/shh_kernels/l{bands:02d}.py", "python/kernels.py.jinja", kernels


def _index_files(backend: Backend, options: GenerateOptions):
    if backend.name == "cpp":
        yield "cpp/shh.hpp", "cpp/shh.hpp.jinja"
        if "hessian" in options.levels and "float" in options.precisions:
            yield "cpp/shh_glm.hpp", "cpp/glm.hpp.jinja"
    elif backend.name == "python":
        yield "python/shh_kernels/__init__.py", "python/__init__.py.jinja"


def write_all(files: dict[str, str], out: str) -> list[str]:
    """Write the files under ``out``; returns the paths written."""
    written = []
    for rel, text in files.items():
        path = Path(out) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        written.append(str(path))
    return written


def progress_bar(done: int, total: int) -> None:
    if not sys.stderr.isatty():
        return
    width = 30
    filled = width * done // max(total, 1)
    sys.stderr.write(f"\rgenerating [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()

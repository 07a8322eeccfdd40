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
import sympy as sp

from ..opcount import count_spec
from .backends import BACKENDS, Backend
from .spec import LEVELS, KernelOptions, KernelSpec, build

TEMPLATES = Path(__file__).resolve().parents[2] / "templates"
ALL_BANDS = tuple(range(1, 17))
# The comparison paths (SCD, closed form) are emitted for C++ and Python only; the closed form
# only up to L = 8, since SymPy's CSE of the expanded closed forms takes minutes beyond that.
COMPARISON_BACKENDS = ("cpp", "python")
CLOSED_FORM_MAX_BANDS = 8
NAMESPACE = {"ssh": "shh", "scd": "shh::scd", "closed_form": "shh::closed_form"}


@dataclass(frozen=True)
class GenerateOptions:
    bands: tuple = ALL_BANDS
    levels: tuple = LEVELS
    backends: tuple = tuple(BACKENDS)
    precisions: tuple = ("float", "double")
    condon_shortley: bool = True
    methods: tuple = ("ssh",)

    def bands_for(self, method: str, backend: str) -> tuple:
        """The band counts emitted for ``method`` on ``backend`` (see COMPARISON_BACKENDS)."""
        if method == "ssh":
            return self.bands
        if backend not in COMPARISON_BACKENDS:
            return ()
        limit = CLOSED_FORM_MAX_BANDS if method == "closed_form" else 16
        return tuple(b for b in self.bands if b <= limit)

    def command(self) -> str:
        """The command line that regenerates exactly these files (without --out)."""
        parts = ["shh generate", f"--bands {format_bands(self.bands)}", f"--levels {','.join(self.levels)}",
                 f"--backends {','.join(self.backends)}", f"--precision {','.join(self.precisions)}"]
        if not self.condon_shortley:
            parts.append("--no-condon-shortley")
        if self.methods != ("ssh",):
            parts.append(f"--methods {','.join(self.methods)}")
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


@dataclass(frozen=True)
class Output:
    """One result handed to the kernel's sink: kind "y" (value i), "g" (gradient i, component a)
    or "h" (Hessian i, entry (a, b) with a <= b; the sink fills the symmetric entry)."""
    kind: str
    i: int
    a: int = 0
    b: int = 0


def _output(store) -> Output | None:
    if store.array == "ylm":
        return Output("y", store.index)
    if store.array == "grad":
        return Output("g", *divmod(store.index, 3))
    i, ab = divmod(store.index, 9)
    a, b = divmod(ab, 3)
    return Output("h", i, a, b) if a <= b else None


@dataclass
class Line:
    target: str
    code: str
    section: str
    comment: str = ""
    stores: list = field(default_factory=list)   # the Outputs this line's local is
    dead: list = field(default_factory=list)     # locals read for the last time here (NumPy frees them)
    constant: bool = False                       # no dependence on x, y, z (C++ keeps it a scalar)


@dataclass
class PrintedKernel:
    name: str
    level: str
    bands: int
    size: int
    precision: str
    scalar: str
    lines: list
    method: str = "ssh"
    uses_sqrt: bool = False
    operations: str = ""       # derive.opcount's count of this kernel, for its comment


def print_kernel(spec: KernelSpec, backend: Backend, precision: str) -> PrintedKernel:
    printer = backend.printer(precision, spec.constants)
    stores: dict = {}
    for st in spec.stores:
        out = _output(st)
        if out is not None:
            stores.setdefault(st.local, []).append(out)
    last_use = {}
    for n, step in enumerate(spec.steps):
        last_use[step.target.name] = n
        for sym in step.expr.free_symbols:
            last_use[sym.name] = n
    locals_ = {step.target.name for step in spec.steps}
    dead_at: dict = {}
    for name, n in last_use.items():
        if name in locals_:
            dead_at.setdefault(n, []).append(name)
    constant_locals = set()
    for step in spec.steps:
        if all(sym in spec.constants or sym in constant_locals for sym in step.expr.free_symbols):
            constant_locals.add(step.target)
    lines = []
    for n, step in enumerate(spec.steps):
        comment = ""
        name = step.target.name
        if name.startswith("Y_"):
            i = int(name[2:])
            l = int(i**0.5)
            comment = f"Y_{l}^{i - l * (l + 1)}"
        lines.append(Line(name, printer.doprint(step.expr), step.section, comment, stores.get(step.target, []),
                          sorted(dead_at.get(n, [])), step.target in constant_locals))
    uses_sqrt = any(p.exp == sp.S.Half for step in spec.steps for p in step.expr.atoms(sp.Pow))
    return PrintedKernel(spec.name, spec.options.level, spec.options.bands, spec.size, precision,
                         backend.scalar[precision], lines, spec.options.method, uses_sqrt,
                         count_spec(spec).comment())


def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        autoescape=False)


def _kernels(options: GenerateOptions, backend: Backend, bands: int, method="ssh") -> list[PrintedKernel]:
    # A backend with one body for every dtype (NumPy) ignores --precision.
    wanted = ([p for p in options.precisions if p in backend.precisions] if len(backend.precisions) > 1
              else list(backend.precisions))
    out = []
    for level in options.levels:
        spec = build(KernelOptions(bands, level, options.condon_shortley, method))
        out += [print_kernel(spec, backend, p) for p in wanted]
    return out


def _render_band(options: GenerateOptions, method: str, bands: int):
    """All files of one (method, L) for every backend: one job, so its specs are built once."""
    env = environment()
    where = dict(method=method, namespace=NAMESPACE[method], command=options.command(),
                 convention=options.convention, options=options)
    files, kernels_by_backend = {}, {}
    for name in options.backends:
        if bands not in options.bands_for(method, name):
            continue
        backend = BACKENDS[name]
        kernels = _kernels(options, backend, bands, method)
        # the index templates need only each kernel's name and level
        kernels_by_backend[name] = [PrintedKernel(k.name, k.level, k.bands, k.size, k.precision, k.scalar, [],
                                                  k.method) for k in kernels]
        for path, template, kw in _files_for_band(backend, bands, kernels, method):
            files[path] = env.get_template(template).render(bands=bands, kernels=kw, **where)
    return files, kernels_by_backend


def render_all(options: GenerateOptions, progress=None, workers: int | None = None) -> dict[str, str]:
    """Every file of the generation as {path relative to the output folder: text}.

    Jobs (method, L) run in parallel processes; the result is assembled by path, so it does
    not depend on which job finishes first."""
    jobs = sorted({(method, b) for method in options.methods for name in options.backends
                   for b in options.bands_for(method, name)}, key=lambda j: (-j[1], j[0]))
    workers = workers or min(len(jobs), os.cpu_count() or 1) or 1
    results = {}
    if workers > 1:
        import concurrent.futures
        import multiprocessing
        ctx = multiprocessing.get_context("spawn")  # no inherited state: same bytes as a serial run
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            futures = {pool.submit(_render_band, options, *job): job for job in jobs}
            for n, future in enumerate(concurrent.futures.as_completed(futures)):
                results[futures[future]] = future.result()
                if progress:
                    progress(n + 1, len(jobs))
    else:
        for n, job in enumerate(jobs):
            results[job] = _render_band(options, *job)
            if progress:
                progress(n + 1, len(jobs))
    env = environment()
    files: dict[str, str] = {}
    for (method, b), (band_files, _) in results.items():
        files.update(band_files)
    for method in options.methods:
        for name in options.backends:
            band_list = options.bands_for(method, name)
            if not band_list:
                continue
            per_band = [(b, results[(method, b)][1][name]) for b in band_list]
            where = dict(method=method, namespace=NAMESPACE[method], command=options.command(),
                         convention=options.convention, options=options)
            for path, template in _index_files(BACKENDS[name], options, method):
                files[path] = env.get_template(template).render(per_band=per_band, **where)
    return dict(sorted(files.items()))


def _subdir(method: str) -> str:
    return "" if method == "ssh" else method + "/"


def _files_for_band(backend: Backend, bands: int, kernels: list[PrintedKernel], method: str):
    sub = _subdir(method)
    if backend.name == "cpp":
        yield f"cpp/{sub}shh_l{bands:02d}.hpp", "cpp/kernels.hpp.jinja", kernels
    elif backend.name == "glsl":
        for precision, suffix in (("float", ""), ("double", "_double")):
            chosen = [k for k in kernels if k.precision == precision]
            if chosen:
                yield f"glsl/shh_l{bands:02d}{suffix}.glsl", "glsl/kernels.glsl.jinja", chosen
    else:
        yield f"python/shh_kernels/{sub}l{bands:02d}.py", "python/kernels.py.jinja", kernels


def _index_files(backend: Backend, options: GenerateOptions, method: str):
    if backend.name == "cpp":
        yield ("cpp/shh.hpp" if method == "ssh" else f"cpp/shh_{method}.hpp"), "cpp/shh.hpp.jinja"
        if method == "ssh" and "hessian" in options.levels and "float" in options.precisions:
            yield "cpp/shh_glm.hpp", "cpp/glm.hpp.jinja"
    elif backend.name == "python":
        yield f"python/shh_kernels/{_subdir(method)}__init__.py", "python/__init__.py.jinja"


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

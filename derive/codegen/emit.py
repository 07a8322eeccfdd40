"""Render kernel specs through each backend's printer and templates; write the tree atomically.

The composition root of ``shh generate``: the programs (:data:`PROGRAMS`: the SH methods and the
lighting program) and every product's file rules (:func:`shared_rules`: the SH kernels' runtime
and binding, the grid builder, the lookups) meet here, and nothing below imports this module.

Pipeline: ``methods.build_program`` (one method and level: SymPy, cut into degree blocks) ->
``print_block`` (one block for one backend and precision: lines of text) -> templates.
Composing backends (C++) render one file per degree; flat backends render one function per
band count, the blocks of degrees 0 .. L-1 one after the other (``flatten``).  The jobs
(method, level) run in parallel processes; every result is assembled by key, so the bytes do
not depend on which job finishes first.

The same ``GenerateOptions`` always give the same bytes: no timestamps, paths or host names;
every collection is iterated in a fixed order; blocks are deterministic (``ir``).
``render_all`` returns {relative path: text} so tests can compare a fresh generation with the
committed ``generated/``; ``write_all`` replaces the output folder as a whole (see there).
"""
from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from ..conventions import Level, band_tag
from ..opcount import OpCount, count_spec
from ..progress import bar
from . import grid, lookup, sh_kernels
from .backends import BACKENDS, Backend
from .files import FileRule
from .ir import Block, Output, coefficient_of
from .lighting import LIGHTING
from .methods import METHODS, Method, build_program
from .options import GenerateOptions
from .templates import copied, environment

MANIFEST = "MANIFEST"
"""The file that marks a folder as written by ``shh generate``: every file with its SHA-256."""


PROGRAMS: dict[str, Method] = {**METHODS, LIGHTING.name: LIGHTING}
"""Every program ``shh generate`` prints: the SH methods and the lighting program."""


def programs(options: GenerateOptions) -> tuple[str, ...]:
    """The programs emitted: the methods, and the lighting program wherever SSH is (it runs
    SSH's degree steps)."""
    return options.methods + ((LIGHTING.name,) if "ssh" in options.methods else ())


def shared_rules(backend: str) -> tuple[FileRule, ...]:
    """The files rendered once per generation for ``backend``: every product's."""
    return tuple(rule for product in (sh_kernels.SHARED_FILES, lookup.FILES, grid.FILES)
                 for rule in product.get(backend, ()))


def method_rules(method: Method, backend: Backend) -> tuple[tuple[FileRule, ...], tuple[FileRule, ...]]:
    """(the band file rules, the method file rules) of ``method`` on ``backend``: its own, or the SH
    kernels' (the backend's band file, with the SH kernels' files beside it)."""
    if backend.name in method.files:
        return method.files[backend.name]
    return (backend.band_files + sh_kernels.BAND_FILES.get(backend.name, ()),
            sh_kernels.METHOD_FILES.get(backend.name, ()))


# --- printing ---------------------------------------------------------------------

@dataclass
class Line:
    target: str
    code: str
    section: str                                  # "state", "shared" or "output"
    member: bool = False                          # a member of the kernel's state (read by later degrees)
    comment: str = ""
    stores: list = field(default_factory=list)    # the Outputs this line's local is
    reads: tuple = ()                             # names of the locals and state it reads
    constant: bool = False                        # no dependence on x, y, z (C++ keeps it a scalar)
    dead: list = field(default_factory=list)      # locals read for the last time here (NumPy frees them)


@dataclass
class PrintedBlock:
    """One degree's program printed for one backend and precision."""
    method: str
    degree: int
    level: Level
    precision: str
    types: dict
    lines: list
    operations: OpCount
    uses_sqrt: bool
    state: tuple           # names of the state members this degree defines (read by later degrees)

    @property
    def name(self) -> str:
        return PROGRAMS[self.method].kernel(self.level)

    @property
    def scalar(self) -> str:
        return self.types["scalar"]


@dataclass
class PrintedKernel:
    """A kernel of L bands as one function (flat backends), or its summary (composing ones)."""
    name: str
    level: Level
    bands: int
    size: int
    precision: str
    types: dict
    lines: list
    method: str
    uses_sqrt: bool
    operations: str        # derive.opcount's count, for its comment

    @property
    def scalar(self) -> str:
        return self.types["scalar"]


def print_block(block: Block, backend: Backend, precision: str) -> PrintedBlock:
    members = set(block.state_defined)
    inputs = set(PROGRAMS[block.options.method].inputs)   # C++: in the state's base, like earlier degrees' terms
    printer = backend.printer(precision, block.constants, members | set(block.state_read) | inputs)
    stores: dict = {}
    for st in block.stores:
        out = Output.of(st)
        if out is not None:
            stores.setdefault(st.local, []).append(out)
    constant = set()
    lines = []
    for step in block.steps:
        free = step.expr.free_symbols
        if all(s in block.constants or s in constant for s in free):
            if step.target in members:
                raise ValueError(f"{step.target} is a constant read by later degrees: the state holds vectors only")
            constant.add(step.target)
        reads = tuple(sorted(s.name for s in free if s not in block.constants and s not in inputs))
        lines.append(Line(printer.doprint(step.target), printer.doprint(step.expr), step.section,
                          step.target in members, coefficient_of(step.target), stores.get(step.target, []), reads,
                          step.target in constant))
    uses_sqrt = any(p.exp == sp.S.Half for step in block.steps for p in step.expr.atoms(sp.Pow))
    o = block.options
    return PrintedBlock(o.method, o.degree, o.level, precision, backend.types[precision], lines,
                        count_spec(block), uses_sqrt, tuple(s.name for s in block.state_defined))


def total_operations(blocks) -> OpCount:
    total = OpCount()
    for b in blocks:
        total += b.operations
    return total


def flatten(blocks: list[PrintedBlock]) -> PrintedKernel:
    """The blocks of degrees 0 .. L-1 as one function body; ``dead`` marks each local's last use."""
    lines = [Line(**dict(vars(line), dead=[])) for b in blocks for line in b.lines]  # copies: dead differs per L
    last_use: dict = {}
    for n, line in enumerate(lines):
        last_use[line.target] = n
        for name in line.reads:
            last_use[name] = n
    defined = {line.target for line in lines}
    for name, n in sorted(last_use.items()):
        if name in defined:
            lines[n].dead.append(name)
    first = blocks[0]
    bands = len(blocks)
    return PrintedKernel(first.name, first.level, bands, bands * bands, first.precision, first.types, lines,
                         first.method, any(b.uses_sqrt for b in blocks), total_operations(blocks).comment())


def _print_program(options: GenerateOptions, method: str, level: Level) -> dict:
    """One job: the blocks of one method and level, printed for every backend and precision that
    needs them.  Returns {(backend, degree, precision): PrintedBlock}."""
    out = {}
    program = PROGRAMS[method]
    for block in build_program(program, level, options.condon_shortley, options.horizon(program)):
        for name in options.backends:
            bands = options.bands_for(program, name)
            if not bands or block.options.degree >= max(bands):
                continue
            backend = BACKENDS[name]
            for precision in backend.precisions_for(options.precisions):
                out[(name, block.options.degree, precision)] = print_block(block, backend, precision)
    return out


# --- rendering ----------------------------------------------------------------------

def _printed_blocks(options: GenerateOptions, progress: bool, workers: int | None) -> dict:
    """{(method, level): {(backend, degree, precision): PrintedBlock}} for every block needed."""
    # Hessian programs first: they take the longest, and the slowest job should not start last
    jobs = sorted(((m, level) for m in programs(options) if options.horizon(PROGRAMS[m]) for level in options.levels),
                  key=lambda j: (-j[1].order, j[0]))
    workers = workers or min(len(jobs), os.cpu_count() or 1) or 1
    results = {}
    with bar(len(jobs), "shh generate", unit="program", enabled=None if progress else False) as meter:
        if workers > 1:
            import concurrent.futures
            import multiprocessing
            ctx = multiprocessing.get_context("spawn")  # no inherited state: same bytes as a serial run
            with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx) as pool:
                futures = {pool.submit(_print_program, options, *job): job for job in jobs}
                for future in concurrent.futures.as_completed(futures):
                    results[futures[future]] = future.result()
                    meter.update(1)
        else:
            for job in jobs:
                results[job] = _print_program(options, *job)
                meter.update(1)
    return results


def render_all(options: GenerateOptions, progress: bool = False, workers: int | None = None) -> dict[str, str]:
    """Every file of the generation as {path relative to the output folder: text}."""
    printed = _printed_blocks(options, progress, workers)
    env = environment()
    common = options.common_context()
    files: dict[str, str] = {}
    for backend in (BACKENDS[name] for name in options.backends):
        methods = [PROGRAMS[m] for m in programs(options) if options.bands_for(PROGRAMS[m], backend.name)]
        for method in methods:
            files.update(_render_method(env, common, options, printed, backend, method))
        for rule in shared_rules(backend.name) if methods else ():
            if rule.when(options, None):
                files[rule.target()] = _render(env, rule, backend=backend, methods=methods, **common,
                                               **rule.context(options))
    files[MANIFEST] = manifest(files, options)
    return dict(sorted(files.items()))


def _render_method(env, common: dict, options: GenerateOptions, printed: dict, backend: Backend, method) -> dict:
    """The band files and method files of one method on one backend."""
    files = {}
    band_list = options.bands_for(method, backend.name)
    where = dict(common, method=method, backend=backend, band_list=band_list,
                 kernel_names=[method.kernel(level) for level in options.levels])
    precisions = backend.precisions_for(options.precisions)

    def block(level, degree, precision):
        return printed[(method.name, level)][(backend.name, degree, precision)]

    band_rules, method_files = method_rules(method, backend)
    per_band = []
    for bands in band_list:
        kernels = [flatten([block(level, d, p) for d in range(bands)]) for level in options.levels for p in precisions]
        per_band.append((bands, kernels))
        groups = [[k for k in kernels if k.precision == p] for p in precisions] \
            if backend.per_precision_files else [kernels]
        for group in groups:
            context = dict(where, bands=bands, kernels=group, types=group[0].types)
            if backend.composes_degrees:  # the file of degree L-1: its blocks and the state they add
                blocks = [block(level, bands - 1, p) for level in options.levels for p in precisions]
                context.update(degree=bands - 1, blocks=blocks, state=_state_members(blocks))
            for rule in band_rules:
                if rule.when(options, method) and group[0].precision in rule.precisions:
                    path = rule.target(method, band_tag(bands), group[0].types["suffix"])
                    files[path] = _render(env, rule, **context)
    for rule in method_files:
        if rule.when(options, method):
            files[rule.target(method)] = _render(env, rule, per_band=per_band, **where)
    return files


def _render(env, rule, **context) -> str:
    """A rule's file: its template rendered, or a plain source file copied (``rule.copy``), with the
    generator's banner after its first line (what the file is)."""
    if not rule.copy:
        return env.get_template(rule.template).render(**context)
    return copied(rule.template, context["backend"].comment, context["command"], context["convention"])


def _state_members(blocks) -> list[str]:
    """The state members a degree defines, over every level's block, in order of first definition."""
    seen: dict = {}
    for b in blocks:
        for name in b.state:
            seen.setdefault(name, None)
    return list(seen)


def manifest(files: dict[str, str], options: GenerateOptions) -> str:
    lines = ["# Written by shh generate (derive.codegen) -- DO NOT EDIT BY HAND.",
             f"# Regenerate with: {options.command()}",
             f"# Convention: orthonormal real SH, {options.convention}; index i = l*(l+1) + m.",
             "# Every file of this folder with its SHA-256; `shh generate --out` replaces only folders that have one.",
             ""]
    for path in sorted(files):
        lines.append(f"{hashlib.sha256(files[path].encode()).hexdigest()}  {path}")
    return "\n".join(lines) + "\n"


# --- writing ------------------------------------------------------------------------

class OutputFolderError(Exception):
    """The output folder cannot be replaced (it is a file, or not a folder shh generate wrote)."""


def write_all(files: dict[str, str], out) -> list[str]:
    """Replace the folder ``out`` by exactly ``files``, atomically; returns the paths written.

    The new tree is written into a temporary sibling folder, then swapped in with one rename
    (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere two renames, the old tree kept aside until
    the new one is in place and restored by the next run if a crash fell between them).  So an
    interrupted run leaves the old tree, a finished one exactly the new files, with nothing
    stale from earlier options.  Runs into the same ``out`` hold a lock on a sibling file and
    take turns.  A non-empty ``out`` without a MANIFEST is refused: it is not ours to replace."""
    out = Path(out).absolute()
    parent = out.parent
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"--out {str(out)!r} exists and is not a directory")
    with _locked(parent / f".{out.name}.lock"):
        _recover(out)
        if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
            raise OutputFolderError(f"--out {str(out)!r} is not empty and has no {MANIFEST}: it was not written by "
                                    "shh generate, so it is not replaced (choose an empty or new folder)")
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=parent))
        try:
            written = []
            for rel, text in files.items():
                path = staging / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                with open(path, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(text)
                written.append(str(out / rel))
            _swap_in(staging, out)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return written


@contextlib.contextmanager
def _locked(path: Path):
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _aside(out: Path) -> Path:
    return out.parent / f".{out.name}.old"


def _recover(out: Path) -> None:
    """Undo a swap that a crash cut between its two renames; drop leftovers of killed runs."""
    aside = _aside(out)
    if aside.exists():
        if not out.exists():
            os.rename(aside, out)
        else:
            shutil.rmtree(aside)
    for stale in out.parent.glob(f".{out.name}.new-*"):
        shutil.rmtree(stale, ignore_errors=True)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _swap_in(staging: Path, out: Path) -> None:
    """Put ``staging`` at ``out``; the old tree ends up at ``staging`` (removed by the caller)."""
    if not out.exists():
        os.rename(staging, out)
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.renameat2(_AT_FDCWD, os.fsencode(staging), _AT_FDCWD, os.fsencode(out), _RENAME_EXCHANGE) == 0:
            return
    except (AttributeError, OSError):
        pass
    aside = _aside(out)
    os.rename(out, aside)
    os.rename(staging, out)
    os.rename(aside, staging)

# shh_kernels._native_build: the shared libraries that hold the compiled kernels, and each one's flags (one source: setup.py and shh_kernels.native both read this file).
"""Which shared libraries hold the compiled kernels, and how each is compiled.

A plain source file with no imports beyond the standard library: ``shh generate`` copies it into
the runtime as ``shh_kernels/_native_build.py``, and ``setup.py`` loads it by path (its build
environment has neither NumPy nor the generator).  Both build the same libraries with the same
flags: ``pip install`` (or ``pip wheel``) compiles every library of every band count present in
``generated/native`` into ``shh_kernels/kernels/``, so that nothing is compiled at run time; the
runtime compiles one on first use only where a library is missing (a checkout regenerated after
its install).

Up to ``INLINED_BANDS`` one library per band count holds everything of it (every level in both
precisions, and the lighting kernels with the grid builder and lookup): ``shh_native_lNN.so``.
Beyond it, where the parts need different flags, one library per level holds both precisions,
``shh_native_lNN_level{0,1,2}.so`` (values; gradients; Hessians full and packed), and one the
lighting, ``shh_native_lNN_lighting.so``: 40 libraries for L = 1..16.  A library per level and
precision, as before, compiled the same code in 112 translation units; the 72 more parsed the
headers again (about 1.5 s each) for nothing.  Each library exports ``shh_native_kernels_lNN()``
(shh_native_abi.h) and hides every other symbol, so parts compiled with different flags never
share an out-of-line copy of a function.

Flags (``SHH_NATIVE_FLAGS``, default ``-O3 -march=native``: a build from source is for the machine
that builds it), with one exception beyond ``INLINED_BANDS`` that tames GCC's compile time, which
grows much faster than linearly with the length of the straight-line kernels: the Hessian and
lighting parts are compiled with their degree blocks outlined (``SHH_OUTLINE_FROM_LEVEL=2``,
shh_runtime.hpp).  An inlined -O3 build of the L = 16 Hessians ran over 12 minutes, the outlined
one takes about 40 s and runs as fast as -O1 inlined did in 60 s.  The L = 16 lighting library
took about 230 s inlined at -O3 and 52 s inlined at -O1; outlined at -O3 it takes 36 s and its
Hessian-level light_sum runs 9% faster than the inlined -O1 one (3.50 against 3.82 us per
(point, light) pair, measured here).
"""
from __future__ import annotations

import os
import pathlib
import shlex
from typing import NamedTuple

MAX_BANDS = 16
INLINED_BANDS = 8
FLAGS_ENV = "SHH_NATIVE_FLAGS"
DEFAULT_FLAGS = "-O3 -march=native"
OUTLINE_FLAGS = ("-DSHH_OUTLINE_FROM_LEVEL=2",)
LIGHTING = 3                        # the -DSHH_NATIVE_LEVEL of the lighting part


class Part(NamedTuple):
    """One shared library: the kernels of ``bands`` at ``level`` (0 values, 1 gradients, 2 Hessians,
    3 lighting; None: every level and the lighting), in both precisions (the lighting is double)."""
    bands: int
    level: int | None = None

    @property
    def tag(self) -> str:
        return f"l{self.bands:02d}"

    @property
    def name(self) -> str:
        if self.level is None:
            return f"shh_native_{self.tag}"
        if self.level == LIGHTING:
            return f"shh_native_{self.tag}_lighting"
        return f"shh_native_{self.tag}_level{self.level}"

    @property
    def symbol(self) -> str:
        """The exported function that returns the part's kernel table."""
        return f"shh_native_kernels_{self.tag}"

    @property
    def source(self) -> str:
        return f"kernels_{self.tag}.cpp"

    @property
    def what(self) -> str:
        """What it holds, in words (the first-use compile's message)."""
        if self.level is None:
            return "kernels"
        return ("sh", "sh_grad", "sh_hessian", "lighting")[self.level] + " kernels"


def part_for(bands: int, level: int) -> Part:
    """The library that holds ``level`` (0, 1, 2 or LIGHTING) of ``bands``."""
    return Part(bands) if bands <= INLINED_BANDS else Part(bands, level)


def parts(bands: int) -> list[Part]:
    """Every library of ``bands``, the longest compiles first (so they start first)."""
    if bands <= INLINED_BANDS:
        return [Part(bands)]
    return [Part(bands, 2), Part(bands, LIGHTING), Part(bands, 1), Part(bands, 0)]


def kernel_flags(environ=os.environ) -> list[str]:
    return shlex.split(environ.get(FLAGS_ENV) or DEFAULT_FLAGS)


def flags(part: Part, environ=os.environ) -> list[str]:
    """The optimisation flags of ``part`` (see the module docstring)."""
    outlined = part.bands > INLINED_BANDS and part.level in (2, LIGHTING)
    return kernel_flags(environ) + (list(OUTLINE_FLAGS) if outlined else [])


def command_flags(part: Part, optimisation: list[str], include_dir: str, source_dir: str) -> list[str]:
    """Every flag of the compile of ``part`` but the kind's (-shared -fPIC): the compile cache's input."""
    level = [] if part.level is None else [f"-DSHH_NATIVE_LEVEL={part.level}"]
    return ["-std=c++17", *optimisation, "-fvisibility=hidden", *level, "-I", include_dir, "-I", source_dir]


def compile_library(compile_cache, part: Part, source_dir: str = "generated/native",
                    include_dir: str = "generated/cpp", environ=os.environ):
    """The library of ``part``, compiled through ``compile_cache`` (the module
    shh_kernels._compile_cache) at the install's flags; its path in the cache.  Relative paths
    from the checkout's root keep the cache key the same for every build from that checkout."""
    flags_ = command_flags(part, flags(part, environ), include_dir, source_dir)
    return compile_cache.build([f"{source_dir}/{part.source}"], flags_, kind="shared", name=part.name)


def checkout_parts(source_dir: str = "generated/native") -> list[Part]:
    """Every library of the band counts whose sources the checkout holds, the longest compiles first."""
    bands = sorted((int(p.stem[-2:]) for p in pathlib.Path(source_dir).glob("kernels_l[0-9][0-9].cpp")), reverse=True)
    return [part for b in bands for part in parts(b)]


def main() -> int:
    """``python3 generated/python/shh_kernels/_native_build.py`` from the checkout's root: compiles
    every kernel library into the compile cache, where ``pip install`` then finds them.  The
    Makefile runs it while pip fetches and installs the dependencies."""
    import concurrent.futures
    import sys
    import time
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    import _compile_cache as compile_cache
    try:
        compile_cache.compiler()
    except compile_cache.CompileError as error:
        print(f"shh: no kernel libraries compiled ahead ({error})", file=sys.stderr)
        return 0
    todo = checkout_parts()
    jobs = int(os.environ.get("SHH_BUILD_JOBS") or 0) or os.cpu_count() or 1
    start = time.monotonic()
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        list(pool.map(lambda part: compile_library(compile_cache, part), todo))
    print(f"shh: {len(todo)} kernel libraries in {compile_cache.default_cache_dir()} "
          f"({time.monotonic() - start:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

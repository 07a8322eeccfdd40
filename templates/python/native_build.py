# shh_kernels._native_build: the shared libraries that hold the compiled kernels, and each one's flags (one source: setup.py and shh_kernels.native both read this file).
"""Which shared libraries hold the compiled kernels, and how each is compiled.

A plain source file with no imports beyond the standard library: ``shh generate`` copies it into
the runtime as ``shh_kernels/_native_build.py``, and ``setup.py`` loads it by path (its build
environment has neither NumPy nor the generator).  Both build the same libraries with the same
flags: ``pip install`` (or ``pip wheel``) compiles every library of every band count present in
``generated/native`` into ``shh_kernels/kernels/``, so that nothing is compiled at run time; the
runtime compiles one on first use only where a library is missing (a checkout regenerated after
its install).

One library per band count L and *part*: each level (values, gradients, Hessians full and packed)
in each precision, ``shh_native_lNN_level{0,1,2}_{double,float}.so``, and the lighting kernels with
the grid builder and lookup (double, every level), ``shh_native_lNN_lighting.so``.  Each exports
``shh_native_kernels_lNN()`` (shh_native_abi.h) and hides every other symbol, so parts compiled
with different flags never share an out-of-line copy of a function.

Flags (``SHH_NATIVE_FLAGS``, default ``-O3 -march=native``: a build from source is for the machine
that builds it), with two exceptions beyond ``INLINED_BANDS`` that tame GCC's compile time, which
grows much faster than linearly with the length of the straight-line kernels:

* the Hessian parts are compiled with their degree blocks outlined (``SHH_OUTLINE_FROM_LEVEL=2``,
  shh_runtime.hpp): an inlined -O3 build of the L = 16 Hessians ran over 12 minutes, the outlined
  one takes about 40 s and runs as fast as -O1 inlined did in 60 s;
* the lighting parts stay at ``-O1 -ftree-loop-vectorize`` (``SHH_NATIVE_LIGHTING_FLAGS``): at -O3
  the L = 16 library took about 230 s; loop vectorisation costs nothing there (the straight-line
  kernels have no loops) and speeds the grid builder's and lookup's loops.
"""
from __future__ import annotations

import os
import shlex
from typing import NamedTuple

MAX_BANDS = 16
INLINED_BANDS = 8
FLAGS_ENV = "SHH_NATIVE_FLAGS"
DEFAULT_FLAGS = "-O3 -march=native"
LIGHTING_FLAGS_ENV = "SHH_NATIVE_LIGHTING_FLAGS"
DEFAULT_LIGHTING_FLAGS = "-O1 -ftree-loop-vectorize -march=native"
OUTLINE_FLAGS = ("-DSHH_OUTLINE_FROM_LEVEL=2",)
LIGHTING = 3                        # the -DSHH_NATIVE_LEVEL of the lighting part
SCALARS = ("double", "float")


class Part(NamedTuple):
    """One shared library: the kernels of ``bands`` at ``level`` (0 values, 1 gradients, 2 Hessians,
    3 lighting) in ``scalar`` (double or float; the lighting part is double)."""
    bands: int
    level: int
    scalar: str = "double"

    @property
    def tag(self) -> str:
        return f"l{self.bands:02d}"

    @property
    def name(self) -> str:
        if self.level == LIGHTING:
            return f"shh_native_{self.tag}_lighting"
        return f"shh_native_{self.tag}_level{self.level}_{self.scalar}"

    @property
    def symbol(self) -> str:
        """The exported function that returns the part's kernel table."""
        return f"shh_native_kernels_{self.tag}"

    @property
    def source(self) -> str:
        return f"kernels_{self.tag}.cpp"


def parts(bands: int) -> list[Part]:
    """Every library of ``bands``, the Hessians first (the longest compiles start first)."""
    return [Part(bands, level, scalar) for level in (2, 1, 0) for scalar in SCALARS] + [Part(bands, LIGHTING)]


def kernel_flags(environ=os.environ) -> list[str]:
    return shlex.split(environ.get(FLAGS_ENV) or DEFAULT_FLAGS)


def flags(part: Part, environ=os.environ) -> list[str]:
    """The optimisation flags of ``part`` (see the module docstring)."""
    if part.bands <= INLINED_BANDS:
        return kernel_flags(environ)
    if part.level == LIGHTING:
        return shlex.split(environ.get(LIGHTING_FLAGS_ENV) or DEFAULT_LIGHTING_FLAGS)
    return kernel_flags(environ) + (list(OUTLINE_FLAGS) if part.level == 2 else [])


def command_flags(part: Part, optimisation: list[str], include_dir: str, source_dir: str) -> list[str]:
    """Every flag of the compile of ``part`` but the kind's (-shared -fPIC): the compile cache's input."""
    return ["-std=c++17", *optimisation, "-fvisibility=hidden", f"-DSHH_NATIVE_LEVEL={part.level}",
            f"-DSHH_NATIVE_SCALAR={part.scalar}", "-I", include_dir, "-I", source_dir]

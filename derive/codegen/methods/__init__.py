"""The methods a kernel can be computed by, as self-describing objects in one registry.

A :class:`Method` knows how to write the block of one degree (``degree_steps``: state steps,
output steps, stores; see ``derive.codegen.ir``), where its code goes (C++ namespace and
header, the folder or Python subpackage of its files), how many bands it supports and which
backends emit it.  The emitter, the op counter, the bench and the tests loop over ``METHODS``.
The lighting program is a Method too, defined by its product (``derive.codegen.lighting.LIGHTING``):
this registry knows only the methods that compute SH, and imports no product.

``build_program`` (cached) builds the degree blocks of one Method, level and convention from
one program; ``build_kernel`` takes a kernel's blocks from it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

from ...conventions import MAX_BANDS, Level, check_bands
from ..ir import Block, KernelOptions, KernelSpec, finish_program
from . import closed_form, scd, ssh


@dataclass(frozen=True, eq=False)  # one object per program: compared and hashed by identity
class Method:
    """A program of degree blocks.  The SH methods (``METHODS``) compute Y_l^m and its
    derivatives at a unit x, y, z; the lighting program (``LIGHTING``) computes a spherical
    light's SH coefficients and their derivatives from the direction x, y, z = w and ``inputs``."""
    name: str
    title: str                 # one line, for banners and reports
    degree_steps: Callable     # (degree, level, condon_shortley) -> (state, outputs, stores)
    cpp_namespace: str         # namespace of the C++ entry points
    cpp_header: str            # the header that includes every band of the method
    subfolder: str             # "" or the folder (C++) and subpackage (Python) of its files
    max_bands: int
    backends: tuple[str, ...]  # names in derive.codegen.backends.BACKENDS
    simd: bool                 # C++ block loops may run it on SIMD vectors (no sqrt, no division)
    kernel_prefix: str = "sh"  # its kernels are <prefix>, <prefix>_grad, <prefix>_hessian
    inputs: tuple = ()         # symbols the blocks read besides x, y, z (C++: members of the state's base)
    files: dict = field(default_factory=dict)  # backend name -> (band FileRules, method FileRules), if not the backend's

    def kernel(self, level) -> str:
        """The name of its kernel at ``level`` (sh_grad, light_hessian, ...)."""
        return self.kernel_prefix + Level.parse(level).kernel[len("sh"):]

    def bands(self, requested) -> tuple[int, ...]:
        """The requested band counts this method supports."""
        return tuple(b for b in requested if b <= self.max_bands)


SSH = Method("ssh", "the supplement's solid-harmonics recurrences (SSH)", ssh.degree_steps,
             cpp_namespace="shh", cpp_header="shh.hpp", subfolder="", max_bands=MAX_BANDS,
             backends=("cpp", "glsl", "hlsl", "python"), simd=True)
SCD = Method("scd", "spherical-coordinate derivatives (SCD, Mezieres et al.), for comparison", scd.degree_steps,
             cpp_namespace="shh::scd", cpp_header="shh_scd.hpp", subfolder="scd", max_bands=MAX_BANDS,
             backends=("cpp", "python"), simd=False)
# SymPy's CSE of the expanded closed forms takes minutes per degree beyond L = 8.
CLOSED_FORM = Method("closed_form", "SymPy's closed-form derivatives with CSE, no recurrence, for comparison",
                     closed_form.degree_steps, cpp_namespace="shh::closed_form", cpp_header="shh_closed_form.hpp",
                     subfolder="closed_form", max_bands=8, backends=("cpp", "python"), simd=False)

METHODS: dict[str, Method] = {m.name: m for m in (SSH, SCD, CLOSED_FORM)}
"""The methods that compute SH: what --methods chooses, and what the op counter and bench compare."""


def method(name: str) -> Method:
    """The SH method called ``name``; ValueError names the choices."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {name!r}") from None


@lru_cache(maxsize=None)
def build_program(m: Method, level: Level, condon_shortley: bool, horizon: int) -> tuple[Block, ...]:
    """The blocks of degrees 0 .. horizon-1 of one Method (an SH method or the lighting program),
    level and convention, cut from one program (``ir.finish_program``); cached."""
    check_bands(horizon, m.max_bands)
    level = Level.parse(level)
    degrees = [m.degree_steps(l, level, condon_shortley) for l in range(horizon)]
    return tuple(finish_program(m.name, level, condon_shortley, degrees))


def build_kernel(options: KernelOptions, horizon: int | None = None) -> KernelSpec:
    """The kernel of L bands: the first L blocks of the program of ``horizon`` degrees (default L,
    the program of exactly this kernel).  ``shh generate`` cuts every kernel of a method from the
    program of the largest L it emits, so each band file adds one degree."""
    check_bands(options.bands, method(options.method).max_bands)
    horizon = options.bands if horizon is None else horizon
    if horizon < options.bands:
        raise ValueError(f"horizon {horizon} is below the kernel's {options.bands} bands")
    blocks = build_program(method(options.method), options.level, options.condon_shortley, horizon)
    return KernelSpec(options, list(blocks[:options.bands]))

"""The backends, as self-describing objects in one registry: what differs between languages lives here.

A :class:`Backend` names its printer (``derive.codegen.printers``), its type names per
precision, and the files it renders (:class:`FileRule`): per band count, once per method, and
once per generation.  Kernels reach a backend in one of two shapes:

* ``composes_degrees`` (C++): one file per degree, each adding that degree's block to the
  lower ones; the compiler composes the kernel of L bands from the blocks 0 .. L-1;
* flat (GLSL, HLSL, NumPy): one self-contained function per band count, the blocks printed
  one after the other.

Adding a language is one ``Backend`` here, one printer and one template folder.  The
emitter, the tests and the bench loop over ``BACKENDS``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..conventions import Level
from . import lookup
from .printers import CppPrinter, GlslPrinter, HlslPrinter, NumpyPrinter


def always(options, method) -> bool:
    return True


def no_context(options) -> dict:
    return {}


@dataclass(frozen=True)
class FileRule:
    """One file a backend renders.  ``path`` is formatted with ``sub`` (the method's folder with
    a slash, or ""), ``tag`` (band tag, lNN), ``suffix`` (the precision's file suffix) and
    ``method`` (the Method; None for the files shared by every method).  ``context`` adds to
    what a shared file's template is rendered with."""
    path: str
    template: str
    when: Callable = always    # (GenerateOptions, Method or None) -> bool
    context: Callable = no_context  # (GenerateOptions) -> dict
    copy: bool = False         # a plain source file (no Jinja), copied as it is

    def target(self, method=None, tag: str = "", suffix: str = "") -> str:
        sub = method.subfolder + "/" if method is not None and method.subfolder else ""
        return self.path.format(sub=sub, tag=tag, suffix=suffix, method=method)


@dataclass(frozen=True)
class Backend:
    name: str
    title: str
    printer: type                      # printer(precision, constants, state)
    types: dict                        # precision -> type names the templates use (scalar, vec3, mat3, ...)
    band_files: tuple[FileRule, ...]   # per band count (per degree when composes_degrees)
    method_files: tuple[FileRule, ...] = ()   # once per method
    shared_files: tuple[FileRule, ...] = ()   # once per generation
    composes_degrees: bool = False
    per_precision_files: bool = False  # one band file per precision (else every precision in one file)
    precisions: tuple[str, ...] = ("float", "double")  # precisions that get their own bodies
    extension: str = ""                # of its band files, for tests that read them
    comment: str = "//"
    harness: str = ""                  # shading languages: the compute-shader template that runs one kernel

    def precisions_for(self, requested) -> tuple[str, ...]:
        """The precisions emitted: the requested ones, or the backend's single body (NumPy)."""
        if len(self.precisions) == 1:
            return self.precisions
        return tuple(p for p in self.precisions if p in requested)


def _glm_wanted(options, method) -> bool:
    return Level.HESSIAN in options.levels and "float" in options.precisions


def _grid_wanted(options, method) -> bool:
    from . import grid
    return grid.wanted(options, method)


def _grid_context(options) -> dict:
    from . import grid
    return grid.context(options)


def lighting_files() -> dict:
    """The lighting program's files per backend, (per band count, once): in C++ one file per
    degree (cpp/lighting/), its entry points and the runtime shh_lighting.hpp (shh::light_sum); in
    the shading languages and NumPy one file per band count, and the NumPy runtime."""
    return {
        "cpp": ((FileRule("cpp/{sub}shh_{tag}.hpp", "cpp/band.hpp.jinja"),),
                (FileRule("cpp/{sub}shh_entries.hpp", "cpp/light_entries.hpp.jinja"),
                 FileRule("cpp/{method.cpp_header}", "cpp/umbrella.hpp.jinja"),
                 FileRule("cpp/shh_lighting.hpp", "cpp/shh_lighting.hpp", copy=True))),
        "glsl": ((FileRule("glsl/shh_light_{tag}{suffix}.glsl", "glsl/light.glsl.jinja"),), ()),
        "hlsl": ((FileRule("hlsl/shh_light_{tag}{suffix}.hlsl", "hlsl/light.hlsl.jinja"),), ()),
        "python": ((FileRule("python/shh_kernels/{sub}{tag}.py", "python/light.py.jinja"),),
                   (FileRule("python/shh_kernels/{sub}__init__.py", "python/lighting_runtime.py", copy=True),)),
    }


CPP = Backend(
    "cpp", "C++17, header-only", CppPrinter,
    {"float": {"scalar": "float", "suffix": ""}, "double": {"scalar": "double", "suffix": ""}},
    band_files=(FileRule("cpp/{sub}shh_{tag}.hpp", "cpp/band.hpp.jinja"),),
    method_files=(FileRule("cpp/{sub}shh_entries.hpp", "cpp/entries.hpp.jinja"),
                  FileRule("cpp/{method.cpp_header}", "cpp/umbrella.hpp.jinja")),
    shared_files=(FileRule("cpp/shh_runtime.hpp", "cpp/shh_runtime.hpp.jinja"),
                  FileRule("cpp/shh_glm.hpp", "cpp/glm.hpp.jinja", when=_glm_wanted),
                  *lookup.FILES["cpp"],
                  FileRule("cpp/shh_grid.hpp", "cpp/grid.hpp.jinja", when=_grid_wanted, context=_grid_context),
                  FileRule("cpp/CMakeLists.txt", "cpp/CMakeLists.txt.jinja"),
                  FileRule("cpp/shhConfig.cmake", "cpp/shhConfig.cmake.jinja")),
    composes_degrees=True, extension=".hpp")

GLSL = Backend(
    "glsl", "GLSL 4.00+ (double: 4.00 or GL_ARB_gpu_shader_fp64)", GlslPrinter,
    {"float": {"scalar": "float", "vec3": "vec3", "mat3": "mat3", "suffix": "", "fn": ""},
     "double": {"scalar": "double", "vec3": "dvec3", "mat3": "dmat3", "suffix": "_double", "fn": "_d"}},
    band_files=(FileRule("glsl/shh_{tag}{suffix}.glsl", "glsl/kernels.glsl.jinja"),),
    shared_files=lookup.FILES["glsl"],
    per_precision_files=True, extension=".glsl", harness="glsl/harness.comp.jinja")

HLSL = Backend(
    "hlsl", "HLSL (DXC, or glslang -D to SPIR-V; double: a device with double support)", HlslPrinter,
    {"float": {"scalar": "float", "vec3": "float3", "mat3": "float3x3", "suffix": "", "fn": ""},
     "double": {"scalar": "double", "vec3": "double3", "mat3": "double3x3", "suffix": "_double", "fn": "_d"}},
    band_files=(FileRule("hlsl/shh_{tag}{suffix}.hlsl", "hlsl/kernels.hlsl.jinja"),),
    shared_files=lookup.FILES["hlsl"],
    per_precision_files=True, extension=".hlsl", harness="hlsl/harness.hlsl.jinja")



def _native_wanted(options, method) -> bool:
    """The native extension's sources: for the SSH kernels, when their C++ headers are emitted too."""
    return "cpp" in options.backends and "ssh" in options.methods and (method is None or method.name == "ssh")


def _native_context(options) -> dict:
    from ..conventions import MAX_BANDS
    built = options.bands_for("ssh", "cpp") if "ssh" in options.methods else ()
    # pip install compiles every band count generated (setup.py, shh_kernels._native_build)
    return dict(install_bands=list(built) or [1], max_bands=MAX_BANDS,
                native_built=_native_wanted(options, None))


# NumPy kernels take the dtype of their input; one body, constants at double precision. The same
# backend emits the sources of the compiled extension (native/) that runs the C++ kernels on
# NumPy arrays.
PYTHON = Backend(
    "python", "NumPy, vectorised over points", NumpyPrinter, {"double": {"scalar": "float64", "suffix": ""}},
    band_files=(FileRule("python/shh_kernels/{sub}{tag}.py", "python/kernels.py.jinja"),
                FileRule("native/kernels_{tag}.cpp", "native/kernels.cpp.jinja", when=_native_wanted)),
    method_files=(FileRule("python/shh_kernels/{sub}__init__.py", "python/__init__.py.jinja"),),
    shared_files=(FileRule("native/shh_native_abi.h", "native/abi.h.jinja", when=_native_wanted),
                  FileRule("native/shh_native.cpp", "native/module.cpp.jinja", when=_native_wanted,
                           context=_native_context),
                  FileRule("python/shh_kernels/native.py", "python/native.py.jinja", context=_native_context),
                  FileRule("python/shh_kernels/_compile_cache.py", "python/compile_cache.py", copy=True),
                  FileRule("python/shh_kernels/_native_build.py", "python/native_build.py", copy=True),
                  FileRule("python/shh_kernels/torch.py", "python/torch_ops.py", copy=True),
                  FileRule("python/shh_kernels/jax.py", "python/jax_ops.py", copy=True)),
    precisions=("double",), extension=".py", comment="#")

BACKENDS: dict[str, Backend] = {b.name: b for b in (CPP, GLSL, HLSL, PYTHON)}


def backend(name: str) -> Backend:
    """The backend called ``name``; ValueError names the choices."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}") from None

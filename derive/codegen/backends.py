"""The backends, as self-describing objects in one registry: what differs between languages lives here.

A :class:`Backend` names its printer (``derive.codegen.printers``), its type names per
precision, and the file an SH method's band count renders into (``band_files``, a
:class:`~derive.codegen.files.FileRule`).  Kernels reach a backend in one of two shapes:

* ``composes_degrees`` (C++): one file per degree, each adding that degree's block to the
  lower ones; the compiler composes the kernel of L bands from the blocks 0 .. L-1;
* flat (GLSL, HLSL, NumPy): one self-contained function per band count, the blocks printed
  one after the other.

The other files are the products' (``sh_kernels``, ``lighting``, ``grid``, ``lookup``): each
declares its own, and ``emit`` composes them.  Adding a language is one ``Backend`` here, one
printer, one template folder and the products' rules for it.  The emitter, the tests and the
bench loop over ``BACKENDS``.
"""
from __future__ import annotations

from dataclasses import dataclass

from .files import FileRule
from .printers import CppPrinter, GlslPrinter, HlslPrinter, NumpyPrinter


@dataclass(frozen=True)
class Backend:
    name: str
    title: str
    printer: type                      # printer(precision, constants, state)
    types: dict                        # precision -> type names the templates use (scalar, vec3, mat3, ...)
    band_files: tuple[FileRule, ...]   # an SH method's, per band count (per degree when composes_degrees)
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


CPP = Backend(
    "cpp", "C++17, header-only", CppPrinter,
    {"float": {"scalar": "float", "suffix": ""}, "double": {"scalar": "double", "suffix": ""}},
    band_files=(FileRule("cpp/{sub}shh_{tag}.hpp", "cpp/band.hpp.jinja"),),
    composes_degrees=True, extension=".hpp")

ES_KERNEL_FILE = "glsl/es/shh_{tag}.glsl"
"""The GLSL ES 3.00 (WebGL2) dialect's SSH value kernels of one band count: float only (ES has no
double), what the ES grid lookup (derive.codegen.lookup) shades with."""


def _es_wanted(options, method) -> bool:
    return method is not None and method.name == "ssh" and "value" in options.levels


GLSL = Backend(
    "glsl", "GLSL 4.00+ (double: 4.00 or GL_ARB_gpu_shader_fp64); GLSL ES 3.00 for WebGL2 (glsl/es)", GlslPrinter,
    {"float": {"scalar": "float", "vec3": "vec3", "mat3": "mat3", "suffix": "", "fn": ""},
     "double": {"scalar": "double", "vec3": "dvec3", "mat3": "dmat3", "suffix": "_double", "fn": "_d"}},
    band_files=(FileRule("glsl/shh_{tag}{suffix}.glsl", "glsl/kernels.glsl.jinja"),
                FileRule(ES_KERNEL_FILE, "glsl/es/kernels.glsl.jinja", when=_es_wanted, precisions=("float",))),
    per_precision_files=True, extension=".glsl", harness="glsl/harness.comp.jinja")

HLSL = Backend(
    "hlsl", "HLSL (DXC, or glslang -D to SPIR-V; double: a device with double support)", HlslPrinter,
    {"float": {"scalar": "float", "vec3": "float3", "mat3": "float3x3", "suffix": "", "fn": ""},
     "double": {"scalar": "double", "vec3": "double3", "mat3": "double3x3", "suffix": "_double", "fn": "_d"}},
    band_files=(FileRule("hlsl/shh_{tag}{suffix}.hlsl", "hlsl/kernels.hlsl.jinja"),),
    per_precision_files=True, extension=".hlsl", harness="hlsl/harness.hlsl.jinja")

# NumPy kernels take the dtype of their input; one body, constants at double precision. The same
# backend emits the sources of the compiled extension (native/, derive.codegen.sh_kernels) that
# runs the C++ kernels on NumPy arrays.
PYTHON = Backend(
    "python", "NumPy, vectorised over points", NumpyPrinter, {"double": {"scalar": "float64", "suffix": ""}},
    band_files=(FileRule("python/shh_kernels/{sub}{tag}.py", "python/kernels.py.jinja"),),
    precisions=("double",), extension=".py", comment="#")

BACKENDS: dict[str, Backend] = {b.name: b for b in (CPP, GLSL, HLSL, PYTHON)}


def backend(name: str) -> Backend:
    """The backend called ``name``; ValueError names the choices."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}") from None

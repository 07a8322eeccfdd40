"""The grid lookup (root-to-leaf traversal, interpolation, shading) emitted for C++, GLSL and HLSL.

One flat-buffer format (:mod:`derive.scene.grid.packed`) read by three lookups, each the reference
semantics of ``Grid.locate``, ``Grid.interpolate`` (:mod:`derive.scene.grid.interpolation`) and
``Shader.shade`` (:mod:`derive.scene.render.render`):

* C++: ``cpp/shh_grid_lookup.hpp`` (namespace ``shh::grid``), header-only, T = float or double,
  multi-threaded ``shade<L, T>``: plain C++ (``templates/cpp/runtime/shh_grid_lookup.hpp``) copied as
  it is, which includes what is derived here, the Hermite bases (``cpp/shh_grid_hermite.hpp``), and
  the scheme ids of the grid's policy header (``cpp/shh_grid_enums.hpp``, derive.codegen.grid);
* GLSL and HLSL: ``{glsl,hlsl}/shh_grid_lNN.*``, one file per band count, float, reading the
  flat buffers as storage buffers; one shared body (``templates/shader/_grid_lookup.jinja``),
  the languages' differences (buffer declarations, type names, literals) in their templates,
  :data:`SHADERS` and the printers;
* GLSL ES 3.00 (WebGL2): ``glsl/es/shh_grid_lNN.glsl``, the same body reading the buffers from
  textures (``templates/glsl/es/grid_lookup.glsl.jinja`` documents the layout), after the ES value
  kernels ``glsl/es/shh_lNN.glsl``.

Printed here: the scheme ids (:data:`derive.scene.grid.packed.SCHEMES`) and the header fields of the
shaders, and the cubic Hermite bases (:mod:`derive.hermite`, solved from their end conditions with SymPy) by each
backend's printer; ``derive.scene.grid.lookup.operations`` counts the lookup's operations from the
same expressions.

``FILES[backend]``: the FileRules of this product per backend, composed by ``derive.codegen.emit``.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import sympy as sp

from ..conventions import MAX_BANDS, Level, band_tag
from ..hermite import BASES, S, T, hermite_bases, printed_form  # noqa: F401  (what the lookups print)
from ..scene.grid.lookup import operations, operations_lines  # noqa: F401  (counted from the printed bases)
from ..scene.grid.packed import HEADER, SCHEMES
from .backends import ES_KERNEL_FILE, backend as backend_named
from .files import FileRule
from .methods import SSH
from .options import GenerateOptions
from .printers import CppPrinter, GlslPrinter, HlslPrinter
from .templates import copied, environment

BUFFERS = (("header", "int"), ("domain", "float"), ("nodes", "int"), ("leaf_corners", "int"), ("values", "float"),
           ("gradients", "float"), ("twists", "float"), ("materials", "float"))
"""The lookup's storage buffers (name, element type) of the flat format (derive.scene.grid.packed), at
bindings 0, 1, ... unless a shader defines SHH_GRID_BINDING_<NAME> before the lookup."""

HARNESS_BUFFERS = (("pixel_geometry", "float"), ("pixel_material", "int"), ("results", "float"))
"""The compute-shader harness's own buffers, after the lookup's (results last: the Vulkan runner's output)."""

RESULTS = 4
"""Scalars per pixel in the harness's results before the coefficients: rgb, then the leaf (as a float)."""

SHADERS = {
    "glsl": dict(extension="glsl", lookup_template="glsl/grid_lookup.glsl.jinja",
                 harness="glsl/grid_harness.comp.jinja"),
    "hlsl": dict(extension="hlsl", lookup_template="hlsl/grid_lookup.hlsl.jinja",
                 harness="hlsl/grid_harness.hlsl.jinja"),
}
"""The shading languages' lookup files: their templates (type names and printers come from
derive.codegen.backends)."""

CPP_HEADER = "cpp/shh_grid_lookup.hpp"
CPP_RUNTIME = "cpp/runtime/shh_grid_lookup.hpp"
CPP_BASES = "cpp/shh_grid_hermite.hpp"
CPP_BASES_TEMPLATE = "cpp/grid_hermite.hpp.jinja"


ES_TEMPLATE = "glsl/es/grid_lookup.glsl.jinja"
ES_TEXTURE_WIDTH = 2048
"""The GLSL ES lookup's default texture width (texels per row): WebGL2's least MAX_TEXTURE_SIZE."""


def shader_path(backend: str, bands: int) -> str:
    """The lookup file of ``bands`` bands, relative to the output folder: glsl/shh_grid_l03.glsl."""
    return f"{backend}/shh_grid_{band_tag(bands)}.{SHADERS[backend]['extension']}"


def es_path(bands: int) -> str:
    """The GLSL ES 3.00 (WebGL2) lookup of ``bands`` bands: glsl/es/shh_grid_l03.glsl."""
    return f"glsl/es/shh_grid_{band_tag(bands)}.glsl"


def es_kernel_file(bands: int) -> str:
    """The GLSL ES value kernels the ES lookup is pasted after: glsl/es/shh_l03.glsl."""
    return ES_KERNEL_FILE.format(tag=band_tag(bands))


# --- the Hermite bases, printed -----------------------------------------------------------

@lru_cache(maxsize=None)
def printed_bases(backend: str, precision: str) -> tuple[str, tuple[str, ...]]:
    """(the code of s, the code of each basis of :data:`BASES`) printed by ``backend``'s printer."""
    printer, bases = _printer(backend, precision), hermite_bases()
    return printer.doprint(1 - T), tuple(printer.doprint(printed_form(bases[name])) for name in BASES)


def _printer(backend: str, precision: str):
    return {"cpp": CppPrinter, "glsl": GlslPrinter, "hlsl": HlslPrinter}[backend](precision)


# --- the files ---------------------------------------------------------------------------

def _common(options) -> dict:
    return dict(schemes=SCHEMES, header_fields=HEADER, buffers=BUFFERS)


def _hermite_context(options) -> dict:
    bases = []
    for precision in ("float", "double"):
        s_code, codes = printed_bases("cpp", precision)
        bases.append((precision, s_code, codes))
    return dict(bases=bases)


def _kernel_file(backend: str, bands: int) -> str:
    """The float SSH kernel file of ``bands`` bands that a shader lookup is pasted after (glsl/shh_l03.glsl)."""
    b = backend_named(backend)
    return b.band_files[0].target(SSH, band_tag(bands), b.types["float"]["suffix"])


def _shader_context(backend: str, bands: int, es: bool = False):
    def context(options) -> dict:
        printer = _printer(backend, "float")
        s_code, codes = printed_bases(backend, "float")
        return dict(_common(options), bands=bands, size=bands * bands, s_code=s_code, bases=codes,
                    num=lambda v: printer.literal(sp.sympify(v)), types=backend_named(backend).types["float"],
                    kernel_file=es_kernel_file(bands) if es else _kernel_file(backend, bands),
                    operations=operations_lines(bands), texture_width=ES_TEXTURE_WIDTH)
    return context


# The lookups shade with the SSH value kernel of their band count (shh::sh, shh_sh_L): emitted
# where it is.
def _cpp_wanted(options, method) -> bool:
    return "ssh" in options.methods and Level.VALUE in options.levels and bool(options.bands_for("ssh", "cpp"))


def _shader_wanted(backend: str, bands: int):
    def wanted(options, method) -> bool:
        return ("ssh" in options.methods and Level.VALUE in options.levels and "float" in options.precisions
                and bands in options.bands_for("ssh", backend))
    return wanted


def _rules() -> dict:
    # the runtime header includes shh.hpp by that name: the SSH umbrella (SSH.cpp_header)
    assert SSH.cpp_header == "shh.hpp", SSH.cpp_header
    rules = {"cpp": (FileRule(CPP_BASES, CPP_BASES_TEMPLATE, when=_cpp_wanted, context=_hermite_context),
                     FileRule(CPP_HEADER, CPP_RUNTIME, when=_cpp_wanted, copy=True))}
    for backend, names in SHADERS.items():
        rules[backend] = tuple(FileRule(shader_path(backend, b), names["lookup_template"],
                                        when=_shader_wanted(backend, b), context=_shader_context(backend, b))
                               for b in range(1, MAX_BANDS + 1))
    # the GLSL ES 3.00 dialect (WebGL2): the same body, the buffers read from textures
    rules["glsl"] += tuple(FileRule(es_path(b), ES_TEMPLATE, when=_shader_wanted("glsl", b),
                                    context=_shader_context("glsl", b, es=True)) for b in range(1, MAX_BANDS + 1))
    return rules


FILES = _rules()


def _rule(backend: str, bands: int | None, path: str | None = None, es: bool = False):
    path = path or (CPP_HEADER if backend == "cpp" else es_path(bands) if es else shader_path(backend, bands))
    for rule in FILES[backend]:
        if rule.path == path:
            return rule
    raise ValueError(f"no lookup file {path!r} for backend {backend!r}")


def render(backend: str, bands: int | None = None, options=None, path: str | None = None, es: bool = False) -> str:
    """The text of one lookup file as ``shh generate`` writes it (``options``: its
    GenerateOptions, default every band; ``bands`` for the shading languages; ``path`` one of the
    C++ files, default :data:`CPP_HEADER`; ``es``: the GLSL ES dialect of ``glsl``), without writing
    anything."""
    options = options or GenerateOptions()
    rule = _rule(backend, bands, path, es)
    if not rule.when(options, None):
        raise ValueError(f"{rule.path} is not generated with {options.command()}")
    common = options.common_context()
    if rule.copy:
        return copied(rule.template, backend_named(backend).comment, common["command"], common["convention"])
    # what emit.render_all renders a shared file with (the lookups read no method list)
    return environment().get_template(rule.template).render(backend=backend_named(backend), **common,
                                                            **rule.context(options))


def cpp_files(options=None) -> dict[str, str]:
    """The C++ lookup's files as ``shh generate`` writes them: {path: text} (the lookup and its
    Hermite bases; the scheme ids and shh_threads.hpp come with the other products)."""
    return {rule.path: render("cpp", options=options, path=rule.path) for rule in FILES["cpp"]}


def compute_shader(backend: str, bands: int, generated, lookup: str | None = None, kernel: str | None = None) -> str:
    """A compute shader that shades every pixel of a buffer through the lookup of ``bands``
    bands: the SH kernel file (``kernel``, default its text in ``generated``, the folder shh
    generate wrote), the lookup (``lookup``, default :func:`render`), and the harness template.
    Bindings: :data:`BUFFERS` then :data:`HARNESS_BUFFERS`; results per pixel: rgb, the leaf (-1:
    not located), the 3 x L^2 coefficients."""
    if kernel is None:
        kernel = (Path(generated) / _kernel_file(backend, bands)).read_text()
    return environment().get_template(SHADERS[backend]["harness"]).render(
        kernel=kernel, lookup=lookup if lookup is not None else render(backend, bands), bands=bands,
        size=bands * bands, stride=RESULTS + 3 * bands * bands, types=backend_named(backend).types["float"],
        first_binding=len(BUFFERS), harness_buffers=HARNESS_BUFFERS)

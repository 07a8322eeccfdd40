"""The grid lookup (root-to-leaf traversal, interpolation, shading) emitted for C++, GLSL and HLSL.

One flat-buffer format (:mod:`derive.scene.packed`) read by three lookups, each the reference
semantics of ``Grid.locate``, ``Grid.interpolate`` (:mod:`derive.scene.interpolation`) and
``Shader.shade`` (:mod:`derive.scene.render`):

* C++: ``cpp/shh_grid_lookup.hpp`` (namespace ``shh::grid``), header-only, T = float or double,
  multi-threaded ``shade<L, T>``.  Most of it is static C++ kept as a plain header,
  ``templates/cpp/grid_lookup_body.hpp``, that the template copies after what is derived here;
* GLSL and HLSL: ``{glsl,hlsl}/shh_grid_lNN.*``, one file per band count, float, reading the
  flat buffers as storage buffers; one shared body (``templates/shader/_grid_lookup.jinja``),
  the languages' differences (buffer declarations, type names, literals) in their templates,
  :data:`SHADERS` and the printers.

Derived here and printed: the scheme ids (:data:`derive.scene.packed.SCHEMES`), the header
fields, and the cubic Hermite bases (:func:`hermite_bases`, solved from their end conditions
with SymPy and printed by each backend's printer), whose operations :func:`operations` counts
from the same expressions.

``FILES[backend]``: the FileRules of this product per backend, composed by ``derive.codegen.emit``.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import sympy as sp

from ..conventions import MAX_BANDS, Level, band_tag
from ..opcount import OpCount, count_expr
from ..scene.packed import HEADER, SCHEMES
from .backends import backend as backend_named
from .files import FileRule
from .methods import SSH
from .options import GenerateOptions
from .printers import CppPrinter, GlslPrinter, HlslPrinter
from .templates import environment, read_template

T, S = sp.symbols("t s")
"""The 1-D local coordinate t in [0, 1] and s = 1 - t (computed once, shared by the bases)."""

BUFFERS = (("header", "int"), ("domain", "float"), ("nodes", "int"), ("leaf_corners", "int"), ("values", "float"),
           ("gradients", "float"), ("twists", "float"), ("materials", "float"))
"""The lookup's storage buffers (name, element type) of the flat format (derive.scene.packed), at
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
CPP_TEMPLATE = "cpp/grid_lookup.hpp.jinja"
CPP_BODY = "cpp/grid_lookup_body.hpp"


def shader_path(backend: str, bands: int) -> str:
    """The lookup file of ``bands`` bands, relative to the output folder: glsl/shh_grid_l03.glsl."""
    return f"{backend}/shh_grid_{band_tag(bands)}.{SHADERS[backend]['extension']}"


# --- derived: the Hermite bases ---------------------------------------------------------

BASES = ("h00", "h01", "h10", "h11", "d")
"""The 1-D bases in the emitted order b[0..4]: value at 0, value at 1, slope at 0, slope at 1, and
d = h10 + h11 (the weight of a derivative that is the same at both ends, as the per-cell
estimates are)."""


@lru_cache(maxsize=None)
def hermite_bases() -> dict:
    """{name: cubic in t} of :data:`BASES`: each the cubic with one of p(0), p(1), p'(0), p'(1)
    equal to 1 and the other three 0."""
    a = sp.symbols("a0:4")
    p = sum(a[k] * T ** k for k in range(4))
    dp = sp.diff(p, T)
    ends = (p.subs(T, 0), p.subs(T, 1), dp.subs(T, 0), dp.subs(T, 1))
    out = {}
    for name, target in zip(BASES[:4], ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))):
        solution = sp.solve([e - v for e, v in zip(ends, target)], a, dict=True)[0]
        out[name] = sp.expand(p.subs(solution))
    out["d"] = sp.expand(out["h10"] + out["h11"])
    return out


def printed_form(poly: sp.Expr) -> sp.Expr:
    """``poly`` as it is printed: factored, each factor t - 1 written -s (s = 1 - t), so that a
    basis is a few products, accurate near both ends."""
    coeff, factors = sp.factor_list(poly, T)
    out = coeff
    for factor, power in factors:
        out *= (-S if sp.expand(factor - (T - 1)) == 0 else factor) ** power
    return out


@lru_cache(maxsize=None)
def printed_bases(backend: str, precision: str) -> tuple[str, tuple[str, ...]]:
    """(the code of s, the code of each basis of :data:`BASES`) printed by ``backend``'s printer."""
    printer, bases = _printer(backend, precision), hermite_bases()
    return printer.doprint(1 - T), tuple(printer.doprint(printed_form(bases[name])) for name in BASES)


def _printer(backend: str, precision: str):
    return {"cpp": CppPrinter, "glsl": GlslPrinter, "hlsl": HlslPrinter}[backend](precision)


# --- the operation count ----------------------------------------------------------------

@lru_cache(maxsize=None)
def _basis_operations():
    total = count_expr(1 - T)
    for name in BASES:
        total += count_expr(printed_form(hermite_bases()[name]))
    return OpCount(**total.as_dict())


def operations(bands: int, scheme: str, stored_twists: bool = False, sh_value=None) -> dict:
    """Floating-point operations per located, shaded pixel of the emitted lookup, by part, and
    their ``total`` (``derive.opcount.OpCount``: mul, add, div; FMAs not fused).

    Counted from the structure of the emitted code (grid_lookup_body.hpp; the shaders' body has
    the same operations), by derive.opcount's rules, for K = bands^2 coefficients:

    * ``locate``: per axis (hi - lo), / root, / 2^D, (p - lo), / h_D, then for the leaf h_k =
      base / 2^k, lo + ijk h_k, (p - cell_lo) / h_k: 4 add, 1 mul, 5 div per axis.  Integer work
      (the traversal's shifts and loads, one node per level) and comparisons are not counted;
    * ``weights``: trilinear 3 add (1 - t) and 2 mul per corner; taylor_blend also 3 add and 6
      mul for the Taylor steps t h and (t - 1) h, and 3 mul per corner; hermite the bases of each axis
      (from the printed SymPy expressions, :func:`printed_form`), 2 mul for the slope bases
      times h, and per corner 2 mul each for the value and the three gradient weights, then
      estimated twists: 4 mul 2 add per axis and corner; stored twists: 2 mul 1 div for the
      cell's f_xyz weight, 2 mul per axis for it, and 2 mul 1 add per twist weight and corner;
    * ``interpolate``: 8 corners x 3 channels x K coefficients x n data (1 trilinear, 4 with
      gradients, 7 with stored twists): n mul and n add each (the products, their sum, the
      accumulation over corners);
    * ``shade``: per coefficient 2 mul (factor times Y, diffuse and glossy) and per channel 2 mul
      2 add; then per channel 2 mul 1 add;
    * ``sh``: the two SH value kernels (normal and reflected direction), when ``sh_value`` (the
      OpCount of one, e.g. ``derive.codegen.counts.emitted_counts``) is given.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    stored = bool(stored_twists) and scheme == "hermite"
    k = bands * bands
    parts = {"locate": OpCount(mul=3, add=12, div=15)}
    if scheme == "hermite":
        w = OpCount()
        for _ in range(3):
            w += _basis_operations()
        w += OpCount(mul=6 + 8 * 8)
        w += OpCount(mul=6 + 2 + 8 * 6, add=8 * 3, div=1) if stored else OpCount(mul=8 * 12, add=8 * 6)
        data = 7 if stored else 4
    else:
        w = OpCount(mul=16, add=3)
        data = 1
        if scheme == "taylor_blend":
            w += OpCount(mul=6 + 8 * 3, add=3)
            data = 4
    parts["weights"] = w
    parts["interpolate"] = OpCount(mul=8 * 3 * k * data, add=8 * 3 * k * data)
    parts["shade"] = OpCount(mul=k * (2 + 3 * 2) + 3 * 2, add=k * 3 * 2 + 3)
    if sh_value is not None:
        parts["sh"] = OpCount(**{f: 2 * v for f, v in sh_value.as_dict().items()})
    total = OpCount()
    for part in parts.values():
        total += part
    parts["total"] = total
    return parts


def operations_lines(bands: int) -> list[str]:
    """Per scheme, the total of :func:`operations` (without the SH kernels), for a banner."""
    rows = []
    for scheme in SCHEMES:
        for stored in ((False, True) if scheme == "hermite" else (False,)):
            c = operations(bands, scheme, stored)["total"]
            name = scheme + (" (stored twists)" if stored else "")
            rows.append(f"{name}: {c.mul} mul, {c.add} add, {c.div} div")
    return rows


# --- the files ---------------------------------------------------------------------------

def _common(options) -> dict:
    return dict(schemes=SCHEMES, header_fields=HEADER, buffers=BUFFERS)


def _cpp_context(options) -> dict:
    bases = []
    for precision in ("float", "double"):
        s_code, codes = printed_bases("cpp", precision)
        bases.append((precision, s_code, codes))
    return dict(_common(options), bases=bases, sh_header=SSH.cpp_header,
                body=read_template(CPP_BODY), body_path=f"templates/{CPP_BODY}")


def _kernel_file(backend: str, bands: int) -> str:
    """The float SSH kernel file of ``bands`` bands that a shader lookup is pasted after (glsl/shh_l03.glsl)."""
    b = backend_named(backend)
    return b.band_files[0].target(SSH, band_tag(bands), b.types["float"]["suffix"])


def _shader_context(backend: str, bands: int):
    def context(options) -> dict:
        printer = _printer(backend, "float")
        s_code, codes = printed_bases(backend, "float")
        return dict(_common(options), bands=bands, size=bands * bands, s_code=s_code, bases=codes,
                    num=lambda v: printer.literal(sp.sympify(v)), types=backend_named(backend).types["float"],
                    kernel_file=_kernel_file(backend, bands), operations=operations_lines(bands))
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
    rules = {"cpp": (FileRule(CPP_HEADER, CPP_TEMPLATE, when=_cpp_wanted, context=_cpp_context),)}
    for backend, names in SHADERS.items():
        rules[backend] = tuple(FileRule(shader_path(backend, b), names["lookup_template"],
                                        when=_shader_wanted(backend, b), context=_shader_context(backend, b))
                               for b in range(1, MAX_BANDS + 1))
    return rules


FILES = _rules()


def _rule(backend: str, bands: int | None):
    path = CPP_HEADER if backend == "cpp" else shader_path(backend, bands)
    for rule in FILES[backend]:
        if rule.path == path:
            return rule
    raise ValueError(f"no lookup file {path!r} for backend {backend!r}")


def render(backend: str, bands: int | None = None, options=None) -> str:
    """The text of one lookup file as ``shh generate`` writes it (``options``: its
    GenerateOptions, default every band; ``bands`` for the shading languages), without writing
    anything."""
    options = options or GenerateOptions()
    rule = _rule(backend, bands)
    if not rule.when(options, None):
        raise ValueError(f"{rule.path} is not generated with {options.command()}")
    # what emit.render_all renders a shared file with (the lookups read no method list)
    return environment().get_template(rule.template).render(backend=backend_named(backend),
                                                            **options.common_context(), **rule.context(options))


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

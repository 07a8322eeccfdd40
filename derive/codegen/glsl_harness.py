"""A compute-shader harness around one generated GLSL kernel, for tests and GPU runs."""
from __future__ import annotations

from pathlib import Path

from ..conventions import Level, band_tag
from .backends import GLSL
from .emit import environment
from .methods import SSH

VARIANTS = ("", "_normalized", "_contract", "_contract_normalized")


def stride(level) -> int:
    """Scalars per coefficient in the results buffer: value, gradient (3), Hessian (9)."""
    return Level.parse(level).per_coefficient


def kernel_name(bands: int, level, precision: str, variant: str = "") -> str:
    return f"shh_{Level.parse(level).kernel}{variant}_{bands}{GLSL.types[precision]['fn']}"


def kernel_file(generated: Path, bands: int, precision: str) -> Path:
    rule = GLSL.band_files[0]
    return Path(generated) / rule.target(SSH, band_tag(bands), GLSL.types[precision]["suffix"])


def compute_shader(generated: Path, bands: int, level, precision: str, version: int = 450,
                   variant: str = "") -> str:
    """A compute shader running one kernel per point. Results per point: the kernel's outputs
    (stride(level) scalars per coefficient; for the contracted variants stride(level) in all,
    one channel whose coefficients come from binding 2)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    level = Level.parse(level)
    types = GLSL.types[precision]
    size = bands * bands
    per_point = stride(level) * (1 if "contract" in variant else size)
    return environment().get_template("glsl/harness.comp.jinja").render(
        source=kernel_file(generated, bands, precision).read_text(),
        fname=kernel_name(bands, level, precision, variant), level=level, scalar=types["scalar"],
        vec=types["vec3"], mat=types["mat3"], size=size, stride=per_point, version=version, variant=variant)

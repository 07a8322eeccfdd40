"""A compute-shader harness around one generated GLSL kernel, for tests and GPU runs."""
from __future__ import annotations

from pathlib import Path

from .emit import environment

STRIDE = {"value": 1, "grad": 4, "hessian": 13}  # scalars per coefficient in the results buffer


def kernel_name(bands: int, level: str, precision: str) -> str:
    base = {"value": "sh", "grad": "sh_grad", "hessian": "sh_hessian"}[level]
    return f"shh_{base}_{bands}" + ("_d" if precision == "double" else "")


def kernel_file(generated: Path, bands: int, precision: str) -> Path:
    return Path(generated) / "glsl" / f"shh_l{bands:02d}{'_double' if precision == 'double' else ''}.glsl"


def compute_shader(generated: Path, bands: int, level: str, precision: str, version: int = 450) -> str:
    double = precision == "double"
    size = bands * bands
    return environment().get_template("glsl/harness.comp.jinja").render(
        source=kernel_file(generated, bands, precision).read_text(), fname=kernel_name(bands, level, precision),
        level=level, scalar="double" if double else "float", vec="dvec3" if double else "vec3",
        mat="dmat3" if double else "mat3", size=size, stride=STRIDE[level] * size, version=version)

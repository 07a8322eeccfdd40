"""A compute-shader harness around one generated GLSL kernel, for tests and GPU runs."""
from __future__ import annotations

from pathlib import Path

from .emit import environment

STRIDE = {"value": 1, "grad": 4, "hessian": 13}  # scalars per coefficient in the results buffer


VARIANTS = ("", "_normalized", "_contract", "_contract_normalized")


def kernel_name(bands: int, level: str, precision: str, variant: str = "") -> str:
    base = {"value": "sh", "grad": "sh_grad", "hessian": "sh_hessian"}[level]
    return f"shh_{base}{variant}_{bands}" + ("_d" if precision == "double" else "")


def kernel_file(generated: Path, bands: int, precision: str) -> Path:
    return Path(generated) / "glsl" / f"shh_l{bands:02d}{'_double' if precision == 'double' else ''}.glsl"


def compute_shader(generated: Path, bands: int, level: str, precision: str, version: int = 450,
                   variant: str = "") -> str:
    """A compute shader running one kernel per point. Results per point: the kernel's outputs
    (STRIDE[level] scalars per coefficient; for the contracted variants STRIDE[level] in all,
    one channel whose coefficients come from binding 2)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    double = precision == "double"
    size = bands * bands
    per_point = STRIDE[level] * (1 if "contract" in variant else size)
    return environment().get_template("glsl/harness.comp.jinja").render(
        source=kernel_file(generated, bands, precision).read_text(),
        fname=kernel_name(bands, level, precision, variant), level=level, scalar="double" if double else "float",
        vec="dvec3" if double else "vec3", mat="dmat3" if double else "mat3", size=size, stride=per_point,
        version=version, variant=variant)

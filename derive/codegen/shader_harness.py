"""A compute-shader harness around one generated shading-language kernel, for tests and GPU runs.

For any backend with a ``harness`` template (GLSL, HLSL): a compute shader that runs one kernel
per point of a buffer and writes its outputs as scalars (``stride`` per coefficient).  The
``_packed`` variants (Hessian level only) write each Hessian as its six distinct entries,
``derive.conventions.PACKED_HESSIAN``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..conventions import ARRAY_WIDTH, PACKED_HESSIAN, Level, band_tag
from .backends import Backend, backend as backend_named
from .templates import environment
from .methods import SSH

FULL_VARIANTS = ("", "_normalized", "_contract", "_contract_normalized")
VARIANTS = FULL_VARIANTS + tuple("_packed" + v for v in FULL_VARIANTS)
"""The entry points of a kernel: shh_<kernel><variant>_<L>; the _packed ones exist for Hessians only."""


def is_packed(variant: str) -> bool:
    return variant.startswith("_packed")


def stride(level, variant: str = "") -> int:
    """Scalars per coefficient in the results buffer: value, gradient (3), Hessian (9, or 6 packed)."""
    per = Level.parse(level).per_coefficient
    return per - ARRAY_WIDTH["hess"] + len(PACKED_HESSIAN) if is_packed(variant) else per


def _backend(backend) -> Backend:
    b = backend_named(backend) if isinstance(backend, str) else backend
    if not b.harness:
        raise ValueError(f"the {b.name} backend has no compute-shader harness")
    return b


def kernel_name(backend, bands: int, level, precision: str, variant: str = "") -> str:
    return f"shh_{Level.parse(level).kernel}{variant}_{bands}{_backend(backend).types[precision]['fn']}"


def kernel_file(backend, generated: Path, bands: int, precision: str) -> Path:
    b = _backend(backend)
    return Path(generated) / b.band_files[0].target(SSH, band_tag(bands), b.types[precision]["suffix"])


def compute_shader(backend, generated: Path, bands: int, level, precision: str, variant: str = "",
                   version: int = 450) -> str:
    """A compute shader running one kernel per point. Results per point: the kernel's outputs
    (stride(level) scalars per coefficient; for the contracted variants stride(level) in all,
    one channel whose coefficients come from the binding after the points)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    b, level = _backend(backend), Level.parse(level)
    if is_packed(variant) and level != Level.HESSIAN:
        raise ValueError(f"the {variant} variant exists for the hessian level only, got {level}")
    types = b.types[precision]
    size = bands * bands
    per_point = stride(level, variant) * (1 if "contract" in variant else size)
    return environment().get_template(b.harness).render(
        source=kernel_file(b, generated, bands, precision).read_text(),
        fname=kernel_name(b, bands, level, precision, variant), level=level, scalar=types["scalar"],
        vec=types["vec3"], mat=types["mat3"], size=size, stride=per_point, version=version, variant=variant)


def unpack(results, n: int, bands: int, level, variant: str = "") -> list:
    """The results buffer of ``n`` points as [ylm, grad, hess] up to the level: shapes (n, K),
    (n, K, 3), (n, K, 3, 3) or packed (n, K, 6), K = L*L (one channel for the contracted variants)."""
    level = Level.parse(level)
    k = 1 if "contract" in variant else bands * bands
    res = np.asarray(results).reshape(n, stride(level, variant) * k)
    parts = [res[:, :k]]
    if level.includes(Level.GRAD):
        parts.append(res[:, k:4 * k].reshape(n, k, 3))
    if level.includes(Level.HESSIAN):
        parts.append(res[:, 4 * k:].reshape((n, k, len(PACKED_HESSIAN)) if is_packed(variant) else (n, k, 3, 3)))
    return parts

"""GLSL backend: every file validated by glslangValidator; kernels executed on Mesa llvmpipe (EGL).

llvmpipe JIT-compiles a shader on first dispatch; that takes about 15 s for the L = 8
Hessian and over 4 minutes for L = 16, so execution runs for L <= 8 (every level, both
precisions).  Every L to 16 is validated by glslangValidator, and the same kernel text is
checked for L <= 16 through the C++ and Python backends, which share the kernel specs."""
import re
import shutil
import subprocess

import numpy as np
import pytest

import support as S
from derive.codegen.glsl_harness import STRIDE, compute_shader, kernel_file

moderngl = pytest.importorskip("moderngl")
EXECUTED_BANDS = range(1, 9)


def test_glslang_validates_every_kernel(tmp_path):
    assert shutil.which("glslangValidator"), "glslang-tools missing: `make test` installs it"
    for bands in range(1, 17):
        for precision in ("float", "double"):
            src = compute_shader(S.GENERATED, bands, "hessian", precision)
            # each file's value and grad functions are included too; the harness calls the Hessian one
            path = tmp_path / f"l{bands}_{precision}.comp"
            path.write_text(src)
            r = subprocess.run(["glslangValidator", str(path)], capture_output=True, text=True)
            assert r.returncode == 0, r.stdout + r.stderr


def test_no_pow_and_typed_literals():
    for bands in range(1, 17):
        for precision in ("float", "double"):
            text = kernel_file(S.GENERATED, bands, precision).read_text()
            assert "pow(" not in text
            if precision == "double":
                # every literal in a double kernel carries lf (an unsuffixed one is a float)
                body = "\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//"))
                literals = re.findall(r"(?<![\w.])(\d+\.\d+(?:e[-+]?\d+)?)(lf)?", body)
                assert literals and all(suffix == "lf" for _, suffix in literals)


@pytest.fixture(scope="module")
def ctx():
    try:
        context = moderngl.create_standalone_context(backend="egl", require=450)
    except Exception as exc:  # pragma: no cover - reported, not hidden
        pytest.fail(f"no headless EGL context (Mesa llvmpipe): {exc}")
    yield context
    context.release()


def run_kernel(ctx, bands, level, precision, xyz):
    dtype = np.float64 if precision == "double" else np.float32
    program = ctx.compute_shader(compute_shader(S.GENERATED, bands, level, precision))
    pts = np.ascontiguousarray(xyz, dtype=dtype)
    n, size = len(pts), bands * bands
    inp = ctx.buffer(pts.tobytes())
    out = ctx.buffer(reserve=n * STRIDE[level] * size * pts.itemsize)
    inp.bind_to_storage_buffer(0)
    out.bind_to_storage_buffer(1)
    program["count"].value = n
    program.run(group_x=(n + 31) // 32)
    res = np.frombuffer(out.read(), dtype=dtype).reshape(n, STRIDE[level] * size)
    for obj in (inp, out, program):
        obj.release()
    parts = [res[:, :size]]
    if level != "value":
        parts.append(res[:, size:4 * size].reshape(n, size, 3))
    if level == "hessian":
        parts.append(res[:, 4 * size:].reshape(n, size, 3, 3))
    return parts


@pytest.mark.parametrize("bands", EXECUTED_BANDS)
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_executes_and_matches_reference(ctx, bands, precision):
    xyz = S.all_directions()
    if precision == "float":
        xyz = S.unit(xyz.astype(np.float32).astype(np.float64))
    ref = S.reference_for(xyz, bands)
    for level in S.LEVELS:
        got = run_kernel(ctx, bands, level, precision, xyz)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, precision, bands, what=f"GLSL {level}-level")

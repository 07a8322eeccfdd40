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
from derive.codegen.shader_harness import compute_shader, kernel_file, stride, unpack
from derive.conventions import MAX_BANDS, PACKED_HESSIAN

moderngl = pytest.importorskip("moderngl")
# Executed on llvmpipe at every L to 6 and at 8, whose function prints the blocks of degrees 0-7
# (a flat kernel is its degree blocks one after the other, the same text at every L): L = 7 added
# a minute of shader compiling for no block the L = 8 run does not execute.
EXECUTED_BANDS = (1, 2, 3, 4, 5, 6, 8)
PACKED_BANDS = range(1, 5)  # the packed entry points print the same kernel text: small L suffices


def test_glslang_validates_every_kernel(tmp_path):
    assert shutil.which("glslangValidator"), "glslang-tools missing: `make test` installs it"
    for bands in range(1, MAX_BANDS + 1):
        for precision in ("float", "double"):
            src = compute_shader("glsl", S.GENERATED, bands, "hessian", precision)
            # each file's value and grad functions are included too; the harness calls the Hessian one
            path = tmp_path / f"l{bands}_{precision}.comp"
            path.write_text(src)
            r = subprocess.run(["glslangValidator", str(path)], capture_output=True, text=True)
            assert r.returncode == 0, r.stdout + r.stderr


def test_no_pow_and_typed_literals():
    for bands in range(1, MAX_BANDS + 1):
        for precision in ("float", "double"):
            text = kernel_file("glsl", S.GENERATED, bands, precision).read_text()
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
    return run_variant(ctx, bands, level, precision, xyz, "")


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


def run_variant(ctx, bands, level, precision, xyz, variant, coeffs=None):
    """Run one kernel variant (shader_harness.VARIANTS: "", "_normalized", "_contract",
    "_contract_normalized", each also after "_packed") per point: (ylm, grad, hess) up to the
    level, for the contracted variants with one channel; packed, hess is (n, K, 6)."""
    dtype = np.float64 if precision == "double" else np.float32
    program = ctx.compute_shader(compute_shader("glsl", S.GENERATED, bands, level, precision, variant=variant))
    pts = np.ascontiguousarray(xyz, dtype=dtype)
    n, size = len(pts), bands * bands
    k = 1 if "contract" in variant else size
    buffers = [ctx.buffer(pts.tobytes()), ctx.buffer(reserve=n * stride(level, variant) * k * pts.itemsize)]
    if coeffs is not None:
        buffers.append(ctx.buffer(np.ascontiguousarray(coeffs, dtype=dtype).tobytes()))
    for binding, buf in enumerate(buffers):
        buf.bind_to_storage_buffer(binding)
    program["count"].value = n
    program.run(group_x=(n + 31) // 32)
    res = np.frombuffer(buffers[1].read(), dtype=dtype).copy()
    for obj in buffers + [program]:
        obj.release()
    return unpack(res, n, bands, level, variant)


@pytest.mark.parametrize("bands", [1, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_normalized_takes_any_length_and_poisons_bad_rows(ctx, bands, precision):
    lengths = [1e-20, 1e-3, 1.0, 7.25, 1e20] if precision == "double" else [1e-15, 1e-3, 1.0, 7.25, 1e15]
    dirs = S.all_directions()
    if precision == "float":
        dirs = S.unit(dirs.astype(np.float32).astype(np.float64))
    ref = S.reference_for(dirs, bands)
    for length in lengths:
        got = run_variant(ctx, bands, "hessian", precision, dirs * length, "_normalized")
        for k, (kind, g, r) in enumerate(zip(S.LEVELS, got, ref)):
            S.assert_close(kind, g * length ** k, r, precision, bands, what=f"GLSL normalized |v|={length}")
    bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0, 1], [np.inf, 0, 0], [0.0, 0.6, 0.8]])
    got = run_variant(ctx, bands, "hessian", precision, bad, "_normalized")
    for arr in got:
        assert np.isnan(arr[:3]).all() and np.isfinite(arr[3]).all()


@pytest.mark.parametrize("bands", [2, 5])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_contracted_equals_the_contracted_reference(ctx, bands, precision):
    xyz = S.all_directions()
    if precision == "float":
        xyz = S.unit(xyz.astype(np.float32).astype(np.float64))
    coeffs = np.random.default_rng(bands).normal(size=bands * bands)
    if precision == "float":
        coeffs = coeffs.astype(np.float32).astype(np.float64)
    want = S.contracted_reference(xyz, coeffs, bands)
    for variant, length in (("_contract", 1.0), ("_contract_normalized", 3.5)):
        for level in S.LEVELS if variant == "_contract" else ("hessian",):
            got = run_variant(ctx, bands, level, precision, xyz * length, variant, coeffs)
            S.assert_contracted(got, want, coeffs, precision, bands, length, what=f"GLSL {variant} {level}")


# --- packed Hessians: shh_sh_hessian_packed[_normalized|_contract|_contract_normalized]_<L> ---

def upper_triangle(hess):
    """Full Hessians (..., 3, 3) in the packed layout (..., 6) of derive.conventions.PACKED_HESSIAN."""
    rows, cols = zip(*PACKED_HESSIAN)
    return hess[..., rows, cols]


def assert_same_bits(full, packed, what):
    """The packed kernel does the full one's arithmetic: every output identical, NaN where it has NaN."""
    for kind, f, p in zip(S.LEVELS, full[:2] + [upper_triangle(full[2])], packed):
        np.testing.assert_array_equal(p, f, err_msg=f"{what} {kind}")


@pytest.mark.parametrize("bands", PACKED_BANDS)
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_packed_hessian_is_the_full_upper_triangle(ctx, bands, precision):
    xyz = S.all_directions()
    if precision == "float":
        xyz = S.unit(xyz.astype(np.float32).astype(np.float64))
    packed = run_variant(ctx, bands, "hessian", precision, xyz, "_packed")
    assert packed[2].shape == (len(xyz), bands * bands, 6)
    assert_same_bits(run_kernel(ctx, bands, "hessian", precision, xyz), packed, f"GLSL packed L={bands}")
    ref = S.reference_for(xyz, bands)
    for kind, g, r in zip(S.LEVELS, packed, ref[:2] + (upper_triangle(ref[2]),)):
        S.assert_close(kind, g, r, precision, bands, what="GLSL packed")


@pytest.mark.parametrize("bands", [1, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_packed_normalized_is_the_full_upper_triangle(ctx, bands, precision):
    dirs = S.all_directions()
    if precision == "float":
        dirs = S.unit(dirs.astype(np.float32).astype(np.float64))
    bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0, 1], [np.inf, 0, 0]])
    xyz = np.concatenate([dirs * 7.25, dirs * 1e-3, bad])
    packed = run_variant(ctx, bands, "hessian", precision, xyz, "_packed_normalized")
    assert_same_bits(run_variant(ctx, bands, "hessian", precision, xyz, "_normalized"), packed,
                     f"GLSL packed normalized L={bands}")
    assert all(np.isnan(arr[-3:]).all() and np.isfinite(arr[:-3]).all() for arr in packed)


@pytest.mark.parametrize("bands", [2, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_glsl_packed_contracted_is_the_full_upper_triangle(ctx, bands, precision):
    xyz = S.all_directions()
    if precision == "float":
        xyz = S.unit(xyz.astype(np.float32).astype(np.float64))
    coeffs = np.random.default_rng(bands).normal(size=bands * bands)
    if precision == "float":
        coeffs = coeffs.astype(np.float32).astype(np.float64)
    f, g, h = S.contracted_reference(xyz, coeffs, bands)
    want = (f, g, upper_triangle(h))
    for variant, length in (("_contract", 1.0), ("_contract_normalized", 3.5)):
        packed = run_variant(ctx, bands, "hessian", precision, xyz * length, "_packed" + variant, coeffs)
        assert packed[2].shape == (len(xyz), 1, 6)
        full = run_variant(ctx, bands, "hessian", precision, xyz * length, variant, coeffs)
        assert_same_bits(full, packed, f"GLSL packed{variant} L={bands}")
        S.assert_contracted(packed, want, coeffs, precision, bands, length, what=f"GLSL packed{variant}")

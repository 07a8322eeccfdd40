"""HLSL backend: every file compiled by a real HLSL compiler (glslang's HLSL front end, to SPIR-V);
kernels executed as Vulkan compute shaders on Mesa's lavapipe (tests/vulkan_support.py).

lavapipe compiles a shader at its first dispatch: about 1 s at L = 4, a minute at L = 8 (and
more than ten at L = 16), so execution runs for L <= 4 (every level, both precisions, every
entry point).  Every L to 16 is compiled to SPIR-V by glslang; the kernel text is the one the
GLSL, C++ and NumPy backends print from the same programs, checked for every L there."""
import re

import numpy as np
import pytest

import support as S
import vulkan_support as V
from derive.codegen.shader_harness import compute_shader, kernel_file, stride, unpack
from derive.conventions import MAX_BANDS, PACKED_HESSIAN

EXECUTED_BANDS = range(1, 5)
LOCAL_SIZE = 32


def spirv(bands, level, precision, variant=""):
    return V.compile_hlsl(compute_shader("hlsl", S.GENERATED, bands, level, precision, variant), "main")


@pytest.mark.parametrize("precision", ["float", "double"])
def test_glslang_compiles_every_kernel_to_spirv(precision):
    for bands in range(1, MAX_BANDS + 1):
        assert spirv(bands, "hessian", precision).stat().st_size > 0  # raises with glslang's message


def test_literals_are_typed_for_the_precision():
    for bands in range(1, MAX_BANDS + 1):
        for precision, suffix in (("float", "f"), ("double", "L")):
            text = kernel_file("hlsl", S.GENERATED, bands, precision).read_text()
            body = "\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//"))
            literals = re.findall(r"(?<![\w.])(\d+\.\d+(?:e[-+]?\d+)?)([fL]?)", body)
            assert literals and all(s == suffix for _, s in literals), (bands, precision)
            assert "pow(" not in text


def run_variant(bands, level, precision, xyz, variant="", coeffs=None):
    """(ylm, grad, hess) up to the level, for the contracted variants with one channel; for the
    _packed variants hess is (n, K, 6)."""
    dtype = np.float64 if precision == "double" else np.float32
    pts = np.ascontiguousarray(xyz, dtype=dtype)
    n, size = len(pts), bands * bands
    k = 1 if "contract" in variant else size
    inputs = [pts.ravel()] + ([np.ascontiguousarray(coeffs, dtype=dtype)] if coeffs is not None else [])
    out = V.run(spirv(bands, level, precision, variant), "main", inputs, n * stride(level, variant) * k * pts.itemsize,
                n, LOCAL_SIZE)
    return unpack(out.view(dtype).astype(np.float64), n, bands, level, variant)


def directions(precision):
    xyz = S.all_directions()
    return S.unit(xyz.astype(np.float32).astype(np.float64)) if precision == "float" else xyz


@pytest.mark.parametrize("bands", EXECUTED_BANDS)
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_executes_and_matches_reference(bands, precision):
    xyz = directions(precision)
    ref = S.reference_for(xyz, bands)
    for level in S.LEVELS:
        got = run_variant(bands, level, precision, xyz)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, precision, bands, what=f"HLSL {level}-level")


@pytest.mark.parametrize("bands", [1, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_normalized_takes_any_length_and_poisons_bad_rows(bands, precision):
    lengths = [1e-150, 1e-20, 1.0, 7.25, 1e150] if precision == "double" else [1e-15, 1e-3, 1.0, 7.25, 1e15]
    dirs = directions(precision)
    ref = S.reference_for(dirs, bands)
    for length in lengths:
        got = run_variant(bands, "hessian", precision, dirs * length, "_normalized")
        for k, (kind, g, r) in enumerate(zip(S.LEVELS, got, ref)):
            S.assert_close(kind, g * length ** k, r, precision, bands, what=f"HLSL normalized |v|={length}")
    big = 1e300 if precision == "double" else 1e38
    bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0, 1], [np.inf, 0, 0], [0, -np.inf, 0], [0.0, 0.6, 0.8], [big, 0, 0]])
    got = run_variant(bands, "hessian", precision, bad, "_normalized")
    for arr in got:
        assert np.isnan(arr[:4]).all() and np.isfinite(arr[4]).all()
    assert np.isfinite(got[0][5]).all()  # huge but finite: still a direction


@pytest.mark.parametrize("bands", [2, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_contracted_equals_the_contracted_reference(bands, precision):
    xyz = directions(precision)
    coeffs = np.random.default_rng(bands).normal(size=bands * bands)
    if precision == "float":
        coeffs = coeffs.astype(np.float32).astype(np.float64)
    want = S.contracted_reference(xyz, coeffs, bands)
    for variant, length in (("_contract", 1.0), ("_contract_normalized", 3.5)):
        for level in S.LEVELS if variant == "_contract" else ("hessian",):
            got = run_variant(bands, level, precision, xyz * length, variant, coeffs)
            S.assert_contracted(got, want, coeffs, precision, bands, length, what=f"HLSL {variant} {level}")


# --- packed Hessians: shh_sh_hessian_packed[_normalized|_contract|_contract_normalized]_<L> ---

def upper_triangle(hess):
    """Full Hessians (..., 3, 3) in the packed layout (..., 6) of derive.conventions.PACKED_HESSIAN."""
    rows, cols = zip(*PACKED_HESSIAN)
    return hess[..., rows, cols]


def assert_same_bits(full, packed, what):
    """The packed kernel does the full one's arithmetic: every output identical, NaN where it has NaN."""
    for kind, f, p in zip(S.LEVELS, full[:2] + [upper_triangle(full[2])], packed):
        np.testing.assert_array_equal(p, f, err_msg=f"{what} {kind}")


@pytest.mark.parametrize("bands", EXECUTED_BANDS)
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_packed_hessian_is_the_full_upper_triangle(bands, precision):
    xyz = directions(precision)
    packed = run_variant(bands, "hessian", precision, xyz, "_packed")
    assert packed[2].shape == (len(xyz), bands * bands, 6)
    assert_same_bits(run_variant(bands, "hessian", precision, xyz), packed, f"HLSL packed L={bands}")
    ref = S.reference_for(xyz, bands)
    for kind, g, r in zip(S.LEVELS, packed, ref[:2] + (upper_triangle(ref[2]),)):
        S.assert_close(kind, g, r, precision, bands, what="HLSL packed")


@pytest.mark.parametrize("bands", [1, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_packed_normalized_is_the_full_upper_triangle(bands, precision):
    dirs = directions(precision)
    tiny, huge = (1e-150, 1e150) if precision == "double" else (1e-15, 1e15)
    bad = np.array([[0.0, 0.0, 0.0], [np.nan, 0, 1], [np.inf, 0, 0]])
    xyz = np.concatenate([dirs * 7.25, dirs * tiny, dirs * huge, bad])
    packed = run_variant(bands, "hessian", precision, xyz, "_packed_normalized")
    assert_same_bits(run_variant(bands, "hessian", precision, xyz, "_normalized"), packed,
                     f"HLSL packed normalized L={bands}")
    assert all(np.isnan(arr[-3:]).all() and np.isfinite(arr[:-3]).all() for arr in packed)


@pytest.mark.parametrize("bands", [2, 4])
@pytest.mark.parametrize("precision", ["float", "double"])
def test_hlsl_packed_contracted_is_the_full_upper_triangle(bands, precision):
    xyz = directions(precision)
    coeffs = np.random.default_rng(bands).normal(size=bands * bands)
    if precision == "float":
        coeffs = coeffs.astype(np.float32).astype(np.float64)
    f, g, h = S.contracted_reference(xyz, coeffs, bands)
    want = (f, g, upper_triangle(h))
    for variant, length in (("_contract", 1.0), ("_contract_normalized", 3.5)):
        packed = run_variant(bands, "hessian", precision, xyz * length, "_packed" + variant, coeffs)
        assert packed[2].shape == (len(xyz), 1, 6)
        full = run_variant(bands, "hessian", precision, xyz * length, variant, coeffs)
        assert_same_bits(full, packed, f"HLSL packed{variant} L={bands}")
        S.assert_contracted(packed, want, coeffs, precision, bands, length, what=f"HLSL packed{variant}")

"""The HLSL execution path: glslang's HLSL front end to SPIR-V, run on Mesa's lavapipe by
tests/vulkan/compute.cpp.  Each property the HLSL backend relies on is checked in a real shader:
exact IEEE arithmetic in float and in double, double literals kept to 17 digits, the device that
ran, glslang's diagnostics passed through, and the double intrinsics glslang narrows to float."""
import os

import numpy as np
import pytest

import vulkan_support as V

LOCAL_SIZE = 64

SQUARE_PLUS_C = """
[[vk::push_constant]] cbuffer Params {{ uint count; }};
[[vk::binding(0)]] StructuredBuffer<{T}> x_in;
[[vk::binding(1)]] RWStructuredBuffer<{T}> y_out;

[numthreads({local_size}, 1, 1)]
void square_plus_c(uint3 id : SV_DispatchThreadID) {{
    uint i = id.x;
    if (i >= count) return;
    y_out[i] = x_in[i] * x_in[i] + {c};
}}
"""
# 17 significant digits with an L suffix (double); 9 with an f suffix (float).
C = {"float": ("float", "0.282094792f", np.float32), "double": ("double", "0.28209479177387814L", np.float64)}


def square_plus_c(precision, x, spare=3):
    """Run SQUARE_PLUS_C on x, with `spare` more elements in the output than the shader writes;
    returns the dispatch, the output and the literal c in the shader's precision."""
    T, c, dtype = C[precision]
    src = SQUARE_PLUS_C.format(T=T, c=c, local_size=LOCAL_SIZE)
    dispatch = V.run(V.compile_hlsl(src, "square_plus_c"), "square_plus_c", [x.astype(dtype)],
                     (len(x) + spare) * np.dtype(dtype).itemsize, len(x), LOCAL_SIZE)
    return dispatch, dispatch.view(dtype), dtype(float(c.rstrip("fL")))


def inputs(dtype):
    rng = np.random.default_rng(11)
    special = [0.0, -0.0, 1.0, -1.0, 1e-30, 3e18, -2.5, 0.1]
    return np.concatenate([special, rng.normal(size=1000), rng.uniform(-1e3, 1e3, 500)]).astype(dtype)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_square_plus_c_equals_numpy_exactly(precision):
    dtype = C[precision][2]
    x = inputs(dtype)
    _, out, c = square_plus_c(precision, x)
    want = x * x + c  # NumPy in the same precision, one rounding per operation
    assert out.dtype == want.dtype
    np.testing.assert_array_equal(out[:len(x)], want)
    # The shader stops at count: the runner's 0xFF fill (NaN) is left past the end.
    assert out[len(x):].tobytes() == b"\xff" * (3 * np.dtype(dtype).itemsize)


def test_empty_dispatch_writes_nothing():
    _, out, _ = square_plus_c("float", np.zeros(0, np.float32), spare=4)
    assert out.tobytes() == b"\xff" * 16


def test_double_shader_computes_in_double():
    x = np.array([1.0, 1.0 + 2.0 ** -52, 1e-6], np.float64)
    _, out, c = square_plus_c("double", x)
    # The literal keeps all 17 digits: 1*1 + c is 1 + the double c, not the float nearest to it.
    assert c == 0.28209479177387814 and c != np.float64(np.float32(c))
    assert out[0] == 1.0 + c
    # x^2 adds 2^-51 and 1e-12: both survive in double, both vanish in float.
    np.testing.assert_array_equal(out[:3], x * x + c)
    assert out[1] != out[0] and out[2] != c


def test_reported_device():
    dispatch, _, _ = square_plus_c("float", np.ones(4, np.float32))
    assert dispatch.device in dispatch.devices
    expected = os.environ.get("SHH_VULKAN_DEVICE", "llvmpipe")  # lavapipe calls itself llvmpipe
    assert expected in dispatch.device, dispatch.device


def test_hlsl_syntax_error_raises_glslang_message():
    src = SQUARE_PLUS_C.format(T="float", c="0.5f", local_size=LOCAL_SIZE).replace("y_out[i] =", "y_out[i] = = ")
    with pytest.raises(V.HlslError) as info:
        V.compile_hlsl(src, "square_plus_c")
    message = str(info.value)
    assert "ERROR:" in message and "HLSL parsing failed" in message, message


def test_runner_names_what_is_wrong():
    T, c, _ = C["float"]
    src = SQUARE_PLUS_C.format(T=T, c=c, local_size=LOCAL_SIZE)
    spirv = V.compile_hlsl(src, "square_plus_c")
    x = [np.zeros(4, np.float32)]
    with pytest.raises(RuntimeError, match="no entry point named 'main'"):
        V.run(spirv, "main", x, 16, 4, LOCAL_SIZE)
    with pytest.raises(RuntimeError, match="numthreads is 64"):
        V.run(spirv, "square_plus_c", x, 16, 4, 32)
    # glslang ignores [[vk::push_constant]] on a plain struct global; the runner says so.
    no_push = src.replace("[[vk::push_constant]] cbuffer Params { uint count; };",
                          "struct Params { uint count; };\n[[vk::push_constant]] Params params;\n"
                          "#define count params.count")
    with pytest.raises(RuntimeError, match="declares a uniform buffer"):
        V.run(V.compile_hlsl(no_push, "square_plus_c"), "square_plus_c", x, 16, 4, LOCAL_SIZE)


NARROWING = """
[[vk::push_constant]] cbuffer Params { uint count; };
[[vk::binding(0)]] StructuredBuffer<double> x_in;
[[vk::binding(1)]] RWStructuredBuffer<double> y_out;

[numthreads(1, 1, 1)]
void narrowing(uint3 id : SV_DispatchThreadID) {
    double a = x_in[0], b = x_in[1];
    y_out[0] = max(a, b);
    y_out[1] = a > b ? a : b;
    y_out[2] = sqrt(x_in[3]);
    y_out[3] = isinf(x_in[2]) ? 1.0L : 0.0L;
    y_out[4] = abs(-a);
    y_out[5] = fma(a, 1.0L, b);
}
"""


def test_glslang_narrows_double_intrinsics_to_float():
    """glslang's HLSL front end (11:12.0.0) evaluates max, min, clamp, dot, length, sqrt, rsqrt,
    normalize, isnan, isinf, any, all, sign, floor, cross, lerp, saturate of a double in float,
    without a warning; abs, fma, mad, rcp, asdouble and the operators stay double.  The HLSL
    backend must therefore write double kernels without those intrinsics.  If this test fails,
    glslang has learnt double overloads and the workarounds can go."""
    a, b, huge, two = 1.0 + 1e-12, 1.0, 1e300, 2.0
    spirv = V.compile_hlsl(NARROWING, "narrowing")
    out = V.run(spirv, "narrowing", [np.array([a, b, huge, two])], 6 * 8, 1, 1).view(np.float64)
    assert out[0] == 1.0                                    # max: a became the float 1.0
    assert out[1] == a                                      # a comparison stays double
    assert out[2] == np.float32(np.sqrt(two)) != np.sqrt(two)  # sqrt in float
    assert out[3] == 1.0                                    # isinf(1e300): the float conversion overflowed
    assert out[4] == a and out[5] == a + b                  # abs and fma keep double

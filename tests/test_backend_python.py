"""shh_kernels, both of its paths (the compiled kernels, backend="native", and the generated NumPy kernels,
backend="numpy"): every level, float64 and float32, against the reference; the compiled kernels at
every L to 16, the NumPy ones at every L to 8 and at 16 (a NumPy kernel prints its degree blocks one
after the other, the same text at every L, so L = 16 runs every block of L = 9-15)."""
import numpy as np
import pytest
import shh_kernels

import support as S
from derive.conventions import MAX_BANDS, PACKED_HESSIAN

BACKENDS = ("numpy", "native")
FUNCS = {"value": shh_kernels.sh, "grad": shh_kernels.sh_grad, "hessian": shh_kernels.sh_hessian}


EVERY_L = [(b, "native") for b in range(1, MAX_BANDS + 1)] + [(b, "numpy") for b in list(range(1, 9)) + [MAX_BANDS]]


def check_every_level(xyz, ref, bands, backend, precision):
    """Every level's kernel on ``xyz`` keeps its dtype and matches ``ref`` within the bound."""
    dtype = np.float64 if precision == "double" else np.float32
    for level, fn in FUNCS.items():
        got = fn(xyz, bands, backend=backend)
        got = got if isinstance(got, tuple) else (got,)
        assert all(g.dtype == dtype for g in got)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, precision, bands, what=f"{backend} {precision} {level}-level")


@pytest.mark.parametrize("bands, backend", EVERY_L)
def test_python_matches_reference(bands, backend):
    xyz = S.all_directions()
    check_every_level(xyz, S.reference_for(xyz, bands), bands, backend, "double")


@pytest.mark.parametrize("bands, backend", [(b, "numpy") for b in (1, 4, 8)] +
                         [(b, "native") for b in range(1, MAX_BANDS + 1)])
def test_python_float32_inputs_stay_float32(bands, backend):
    xyz32 = S.all_directions().astype(np.float32)
    check_every_level(xyz32, S.reference_for(S.unit(xyz32.astype(np.float64)), bands), bands, backend, "float")


@pytest.mark.parametrize("backend", BACKENDS)
def test_python_shapes_and_empty_input(backend):
    y, g, h = shh_kernels.sh_hessian(np.zeros((0, 3)), 3, backend=backend)
    assert y.shape == (0, 9) and g.shape == (0, 9, 3) and h.shape == (0, 9, 3, 3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_python_bad_input_is_named(backend):
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        shh_kernels.sh(np.zeros((4, 2)), 2, backend=backend)
    with pytest.raises(ValueError, match=r"rows \[1\] are zero, NaN or Inf"):
        shh_kernels.sh(np.array([[0, 0, 1.0], [np.nan, 0, 0]]), 2, backend=backend)
    with pytest.raises(ValueError, match=r"rows \[0\] are not unit vectors .*normalize=True"):
        shh_kernels.sh(np.array([[0, 0, 2.0], [0, 0, 1.0]]), 2, backend=backend)
    with pytest.raises(ValueError, match="bands must be one of"):
        shh_kernels.sh(np.array([[0, 0, 1.0]]), MAX_BANDS + 1, backend=backend)


# --- packed Hessians: sh_hessian(..., packed=True), sh_hessian_contract(..., packed=True) ---

def upper_triangle(hess):
    """Full Hessians (..., 3, 3) in the packed layout (..., 6) of derive.conventions.PACKED_HESSIAN."""
    rows, cols = zip(*PACKED_HESSIAN)
    return hess[..., rows, cols]


def test_python_packed_order_is_the_convention():
    assert shh_kernels._Store.PACKED == {ab: k for k, ab in enumerate(PACKED_HESSIAN)}


@pytest.mark.parametrize("bands", [1, 2, 3, 4])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("backend", BACKENDS)
def test_python_packed_hessian_is_the_full_upper_triangle(bands, dtype, backend):
    precision = "double" if dtype == np.float64 else "float"
    xyz = S.all_directions().astype(dtype)
    ref = S.reference_for(S.unit(xyz.astype(np.float64)), bands)
    tiny = 1e-150 if dtype == np.float64 else 1e-15  # 1/|v|^2 stays finite
    for normalize, length in ((False, 1.0), (True, tiny), (True, 7.25)):
        full = shh_kernels.sh_hessian(xyz * dtype(length), bands, normalize=normalize, backend=backend)
        packed = shh_kernels.sh_hessian(xyz * dtype(length), bands, normalize=normalize, packed=True, backend=backend)
        assert packed[2].shape == (len(xyz), bands * bands, 6) and all(p.dtype == dtype for p in packed)
        # the same arithmetic, stored in six places instead of nine: identical bits
        for f, p in zip(full[:2] + (upper_triangle(full[2]),), packed):
            np.testing.assert_array_equal(p, f)
        for k, (kind, g, r) in enumerate(zip(S.LEVELS, packed, ref[:2] + (upper_triangle(ref[2]),))):
            S.assert_close(kind, g * length ** k, r, precision, bands, what=f"{backend} packed |v|={length}")


@pytest.mark.parametrize("bands", [2, 4])
@pytest.mark.parametrize("backend", BACKENDS)
def test_python_packed_contracted_is_the_full_upper_triangle(bands, backend):
    xyz = S.all_directions()
    table = np.random.default_rng(bands).normal(size=(3, bands * bands))
    for coeffs in (table, table[1]):  # C channels, and one without the channel axis
        for normalize, length in ((False, 1.0), (True, 3.5)):
            full = shh_kernels.sh_hessian_contract(xyz * length, coeffs, normalize=normalize, backend=backend)
            packed = shh_kernels.sh_hessian_contract(xyz * length, coeffs, normalize=normalize, packed=True, backend=backend)
            assert packed[2].shape == full[2].shape[:-2] + (6,)
            for f, p in zip(full[:2] + (upper_triangle(full[2]),), packed):
                np.testing.assert_array_equal(p, f)
    for c in table:
        want = S.contracted_reference(xyz, c, bands)
        got = shh_kernels.sh_hessian_contract(xyz, c, packed=True, backend=backend)
        S.assert_contracted([g[:, None] for g in got], want[:2] + (upper_triangle(want[2]),), c, "double", bands,
                            what=f"{backend} packed contract")


@pytest.mark.parametrize("backend", BACKENDS)
def test_python_packed_shapes_and_empty_input(backend):
    y, g, h = shh_kernels.sh_hessian(np.zeros((0, 3)), 3, packed=True, backend=backend)
    assert y.shape == (0, 9) and g.shape == (0, 9, 3) and h.shape == (0, 9, 6)
    f, g, h = shh_kernels.sh_hessian_contract(np.zeros((0, 3)), np.ones((2, 9)), packed=True, backend=backend)
    assert f.shape == (0, 2) and g.shape == (0, 2, 3) and h.shape == (0, 2, 6)

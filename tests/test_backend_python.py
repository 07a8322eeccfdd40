"""Python (NumPy) backend: every L to 16, every level, float64 and float32, against the reference."""
import numpy as np
import pytest
import shh_kernels

import support as S
from derive.conventions import MAX_BANDS

FUNCS = {"value": shh_kernels.sh, "grad": shh_kernels.sh_grad, "hessian": shh_kernels.sh_hessian}


@pytest.mark.parametrize("bands", range(1, MAX_BANDS + 1))
def test_python_matches_reference(bands):
    xyz = S.all_directions()
    ref = S.reference_for(xyz, bands)
    for level, fn in FUNCS.items():
        got = fn(xyz, bands)
        got = got if isinstance(got, tuple) else (got,)
        assert all(g.dtype == np.float64 for g in got)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, "double", bands, what=f"NumPy {level}-level")


@pytest.mark.parametrize("bands", [1, 4, 8])
def test_python_float32_inputs_stay_float32(bands):
    xyz32 = S.all_directions().astype(np.float32)
    ref = S.reference_for(S.unit(xyz32.astype(np.float64)), bands)
    got = shh_kernels.sh_hessian(xyz32, bands)
    assert all(g.dtype == np.float32 for g in got)
    for kind, g, r in zip(S.LEVELS, got, ref):
        S.assert_close(kind, g, r, "float", bands, what="NumPy float32")


def test_python_shapes_and_empty_input():
    y, g, h = shh_kernels.sh_hessian(np.zeros((0, 3)), 3)
    assert y.shape == (0, 9) and g.shape == (0, 9, 3) and h.shape == (0, 9, 3, 3)


def test_python_bad_input_is_named():
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        shh_kernels.sh(np.zeros((4, 2)), 2)
    with pytest.raises(ValueError, match=r"rows \[1\] are zero, NaN or Inf"):
        shh_kernels.sh(np.array([[0, 0, 1.0], [np.nan, 0, 0]]), 2)
    with pytest.raises(ValueError, match=r"rows \[0\] are not unit vectors .*normalize=True"):
        shh_kernels.sh(np.array([[0, 0, 2.0], [0, 0, 1.0]]), 2)
    with pytest.raises(ValueError, match="bands must be one of"):
        shh_kernels.sh(np.array([[0, 0, 1.0]]), MAX_BANDS + 1)

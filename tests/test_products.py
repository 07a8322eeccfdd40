"""shh_products.hpp (templates/cpp/runtime): sh_vjp, sh_jvp and sh_hvp are the full kernels'
gradients and Hessians contracted, to 1e-12 relative in double, at L = 1-4, 8 and 16, on random points
of any length and on the hard directions (poles, near them, axes), for any point count (the padded
last register) (L = 5-7 are left out: the degree blocks are the same text at every L, so L = 8 runs
every block of L = 7); a zero, Inf or NaN point gives a NaN row and is counted, and a NaN in a vector stays
in its own row.

The reference is shh_kernels' NumPy backend: sh_hessian(normalize=True) contracted with einsum."""
from __future__ import annotations

import ctypes

import numpy as np
import pytest

import support as S
import shh_kernels
from derive import compile_cache

BANDS = (1, 2, 3, 4, 8, 16)
LIBRARIES = ((1, 4), (8, 8), (16, 16))   # (lmin, lmax) of each harness
VJP, JVP, HVP = 0, 1, 2


def _build(lmin: int, lmax: int):
    # -O1: the products inline whole kernels; beyond L = 8 their degree blocks are outlined and the
    # harness is double only (as tests/support.py's harnesses are: the same expressions, a fraction of
    # GCC's time)
    flags = [*S.CXXFLAGS, "-O1", f"-I{S.GENERATED / 'cpp'}", f"-DSHH_MAX_BANDS={lmax}",
             f"-DSHH_HARNESS_LMIN={lmin}", f"-DSHH_HARNESS_LMAX={lmax}"]
    if lmax > S.OUTLINE_ABOVE_BANDS:
        flags += ["-DSHH_OUTLINE_FROM_LEVEL=1", "-DSHH_HARNESS_DOUBLE_ONLY"]
    return ctypes.CDLL(str(compile_cache.build([S.ROOT / "tests" / "cpp" / "products.cpp"], flags, kind="shared",
                                               cache_dir=S.BUILD, name=f"products-L{lmin:02d}-{lmax:02d}")))


@pytest.fixture(scope="module")
def libraries():
    return {span: _build(*span) for span in LIBRARIES}


def _call(libraries, bands, which, xyz, cot=None, tangent=None, precision="double", second=True):
    lib = next(lib for (lo, hi), lib in libraries.items() if lo <= bands <= hi)
    dtype, ctype = (np.float64, ctypes.c_double) if precision == "double" else (np.float32, ctypes.c_float)
    fn = getattr(lib, f"shh_products_{precision}")
    fn.restype = ctypes.c_long
    n, size = len(xyz), bands * bands
    xyz = np.ascontiguousarray(xyz, dtype)
    cot = np.ascontiguousarray(np.zeros((n, size)) if cot is None else cot, dtype)
    tangent = np.ascontiguousarray(np.zeros((n, 3)) if tangent is None else tangent, dtype)
    a = np.zeros((n, size) if which == JVP else (n, 3), dtype)
    b = (np.zeros(n, dtype) if which == VJP else np.zeros((n, size) if which == JVP else (n, 3), dtype)) \
        if second else None
    ptr = lambda x: None if x is None else x.ctypes.data_as(ctypes.POINTER(ctype))
    bad = fn(bands, which, ptr(xyz), ctypes.c_size_t(n), ptr(cot), ptr(tangent), ptr(a), ptr(b))
    assert bad >= 0, f"no products for L = {bands}"
    return a, b, bad


def _inputs(bands, n, seed):
    rng = np.random.default_rng(seed)
    xyz = np.concatenate([S.random_directions(n, seed) * rng.uniform(0.05, 20.0, (n, 1)), S.hard_directions()])
    return xyz, rng.normal(size=(len(xyz), bands * bands)), rng.normal(size=(len(xyz), 3))


def _reference(bands, xyz, cot, tangent):
    y, g, h = shh_kernels.sh_hessian(xyz, bands, normalize=True, backend="numpy")
    return dict(value=np.einsum("pi,pi->p", cot, y), ylm=y, vjp=np.einsum("pi,pia->pa", cot, g),
                jvp=np.einsum("pa,pia->pi", tangent, g), hvp=np.einsum("pi,piab,pb->pa", cot, h, tangent))


def _relative(got, want):
    """The largest error over the largest |reference| (at L = 1 the derivatives are exactly zero)."""
    error, scale = float(np.abs(got - want).max()), float(np.abs(want).max())
    return error / scale if scale > 0 else (0.0 if error == 0 else np.inf)


@pytest.mark.parametrize("bands", BANDS)
def test_the_products_are_the_full_kernels_contracted(libraries, bands):
    for n in (1, 7, 40):                       # one register, a padded one, several
        xyz, cot, tangent = _inputs(bands, n, seed=bands + n)
        want = _reference(bands, xyz, cot, tangent)
        vjp, value, bad = _call(libraries, bands, VJP, xyz, cot=cot)
        assert bad == 0
        assert _relative(vjp, want["vjp"]) <= 1e-12 and _relative(value, want["value"]) <= 1e-12
        jvp, ylm, _ = _call(libraries, bands, JVP, xyz, tangent=tangent)
        assert _relative(jvp, want["jvp"]) <= 1e-12 and _relative(ylm, want["ylm"]) <= 1e-12
        hvp, vjp_too, _ = _call(libraries, bands, HVP, xyz, cot=cot, tangent=tangent)
        assert _relative(hvp, want["hvp"]) <= 1e-12 and _relative(vjp_too, want["vjp"]) <= 1e-12
        # the optional outputs change nothing of the others
        alone, _, _ = _call(libraries, bands, HVP, xyz, cot=cot, tangent=tangent, second=False)
        assert np.array_equal(alone, hvp)


@pytest.mark.parametrize("bands", (2, 4, 8))
def test_float_products_are_the_double_ones_to_float_rounding(libraries, bands):
    xyz, cot, tangent = _inputs(bands, 9, seed=3)
    want = _reference(bands, xyz, cot, tangent)
    for which, name in ((VJP, "vjp"), (JVP, "jvp"), (HVP, "hvp")):
        got, _, bad = _call(libraries, bands, which, xyz, cot=cot, tangent=tangent, precision="float")
        assert bad == 0
        # float rounding, summed over the L^2 terms of a contraction (and 3 axes)
        assert _relative(got, want[name]) <= 2e-6 * bands, name


@pytest.mark.parametrize("bands", (4, 16))
def test_bad_points_are_nan_rows_that_are_counted_and_vectors_stay_in_their_rows(libraries, bands):
    xyz, cot, tangent = _inputs(bands, 10, seed=5)
    xyz[[1, 4, 9]] = [[0.0, 0.0, 0.0], [np.inf, 1.0, 0.0], [np.nan, 0.0, 1.0]]
    cot[6, 2] = np.nan
    good = np.setdiff1d(np.arange(len(xyz)), [1, 4, 6, 9])
    want = _reference(bands, xyz[good], cot[good], tangent[good])
    for which, name in ((VJP, "vjp"), (JVP, "jvp"), (HVP, "hvp")):
        got, second, bad = _call(libraries, bands, which, xyz, cot=cot, tangent=tangent)
        assert bad == 3, name
        assert np.isnan(got[[1, 4, 9]]).all() and np.isnan(second[[1, 4, 9]]).all(), name
        assert _relative(got[good], want[name]) <= 1e-12, name
        if which != JVP:                        # the jvp reads no cotangent
            assert np.isnan(got[6]).any()
        else:
            assert np.isfinite(got[6]).all()

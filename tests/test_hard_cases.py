"""Hard cases that must stay stable: a permanent suite over every backend entry point.

Directions: exactly at the poles and 1e-15 .. 1e-3 from them, on the equator, along each axis,
the eight octant diagonals (``derive.bench.accuracy.hard_directions``), for every L to 16 in
double and to 8 in float; inputs of any length through the normalising entry points; zero, NaN
and Inf rows; the contracted kernels.  Every L to 16 runs through the compiled binding (the
installed kernels, every level); the headers compiled here run at every L to 8 and at 16, each
harness built once (the AoS batch and the other entry points share a library where both are
tested).

The error bound (``support.tolerance``), written down: for band l, with s_l = sqrt((2l+1)/(4 pi))
the size of the band and eps the unit roundoff of the precision,

    |error of a k-th derivative| <= 8 (l + 1) eps s_l (l + 1)^k          (k = 0, 1, 2).

Why it holds: Q_l^m comes from l - m steps of a three-term recurrence whose coefficients are
at most 2 in size on the unit sphere; forward recurrence for Legendre-type functions on
|z| <= 1 is stable, so each step adds a few ulps of s_l and the error grows at most linearly
in l.  c_m, s_m are m complex products (again linear).  A derivative is a degree-l polynomial
derivative, whose size is at most about (l + 1) times the value's (Bernstein/Markov for
the sphere), and the kernels form it from the same rounded Q's, so each derivative order
multiplies the bound by (l + 1).  Nothing divides: at the poles the SSH formulas are
polynomials like everywhere else, so the bound has no 1/sin(theta) factor (SCD's has; see
paper_checks/bench.md).  The normalising entry points add one term (``radial_allowance``):
their unit vector is off the sphere by up to 2 ulps, which the r^2 = 1 recurrence turns into
up to l (l + 1) / 2 * 2 eps s_l (the slope P_l'(1) of Y_l^0 at the pole); the tests take the
reference at the direction of the input vector as given, rounded or not.  Measured: the L = 16
normalising block entry errs by up to 134 ulps of s_l near the pole (l = 15), within
8 (l + 1) + l (l + 1) = 368.  The worst measured
error is about 2 (l + 1) ulps of s_l, a quarter of the bound.
"""
import numpy as np
import pytest
import shh_kernels

PYTHON_BACKENDS = ("numpy", "native")  # shh_kernels' two paths

import support as S
from derive.bench import accuracy
from derive.conventions import MAX_BANDS

DOUBLE_BANDS = list(range(1, MAX_BANDS + 1))
FLOAT_BANDS = list(range(1, 9))
# The other entry points share the kernels the AoS batch runs at every L; they are checked at
# L <= 8 (every entry, every level) and at L = 16 (the double Hessian of the normalising block
# entries, plain and contracted: see support.entries_flags).
ENTRY_BANDS = [1, 2, 3, 4, 5, 8, 16]
BIG_ENTRIES = ("normalized_block", "contract_normalized_block")
NAMES, HARD = accuracy.hard_directions()


# The headers compiled here for the AoS batch: every L to 8, and 16. Between them the compiled
# binding carries every level at every L (test_python_is_stable_on_the_hard_set): a harness per L
# of 9-15 would add minutes of compiling and no code path the binding does not run.
BATCH_BANDS = list(range(1, 9)) + [MAX_BANDS]


@pytest.fixture(scope="module")
def libs():
    return {b: S.CppKernels(p) for b, p in S.build_all(ENTRY_BANDS, entries=True).items()}


@pytest.fixture(scope="module")
def batch_libs(libs):
    """The harnesses the AoS batch runs from: the entry-point builds, which carry it too, where
    there is one; batch-only builds for the other band counts."""
    others = [b for b in BATCH_BANDS if b not in libs]
    return {**libs, **{b: S.CppKernels(p) for b, p in S.build_all(others).items()}}


def reference(xyz, bands):
    return accuracy.reference(np.ascontiguousarray(xyz, dtype=np.float64), bands, dps=40)


def as_precision(xyz, precision):
    # float kernels see float inputs: the reference is taken at the rounded direction
    return S.unit(xyz.astype(np.float32).astype(np.float64)) if precision == "float" else xyz


def radial_allowance(kind, precision, bands):
    """What normalising adds to the bound: the computed unit vector is off the sphere by up to
    2 ulps, and the kernels, which use r^2 = 1, turn a radial error d into at most
    P_l'(1) d = l (l + 1) / 2 d relative to the band's size (at the poles, where Y_l^0 = P_l(z)),
    times (l + 1) per derivative order as in the main bound."""
    s, l = S.band_scale(bands)
    order = S.LEVELS.index(kind)
    return 2 * S.EPS[precision] * l * (l + 1) / 2 * s * (l + 1.0) ** order


def check(got, ref, precision, bands, what, scale=None):
    """Every output finite and within the bound; ``scale`` (the input lengths) marks a
    normalising entry point: derivatives are scaled back and the radial allowance is added."""
    for kind, g, r in zip(S.LEVELS, got, ref):
        assert np.isfinite(g).all(), f"{what}: non-finite {kind}"
        if scale is None:
            S.assert_close(kind, g, r, precision, bands, what=what)
            continue
        k = S.LEVELS.index(kind)
        g = g.astype(np.float64) * scale.reshape((-1,) + (1,) * (g.ndim - 1)) ** k
        tol = S.tolerance(kind, precision, bands) + radial_allowance(kind, precision, bands)
        err = np.abs(g - r)
        worst = np.unravel_index(np.argmax(err / tol.reshape((1, -1) + (1,) * (g.ndim - 2))), err.shape)
        assert (err <= tol.reshape((1, -1) + (1,) * (g.ndim - 2))).all(), (
            f"{what} {kind} L={bands} {precision}: error {err[worst]:.3e} > {tol[worst[1]]:.3e} at {worst}")


def test_the_hard_set_is_what_it_claims():
    assert len(HARD) >= 40 and np.allclose(np.linalg.norm(HARD, axis=1), 1, atol=1e-15)
    assert [0.0, 0.0, 1.0] in HARD.tolist() and [0.0, 0.0, -1.0] in HARD.tolist()
    sin_theta = np.hypot(HARD[:, 0], HARD[:, 1])
    for eps in (1e-15, 1e-12, 1e-9, 1e-6, 1e-3):
        assert np.isclose(sin_theta, eps, rtol=1e-12).sum() >= 4, eps  # near both poles, two azimuths


@pytest.mark.parametrize("precision, bands", [("double", b) for b in BATCH_BANDS] +
                         [("float", b) for b in FLOAT_BANDS])
def test_the_cpp_batch_is_stable_on_the_hard_set(batch_libs, precision, bands):
    xyz = as_precision(HARD, precision)
    ref = reference(xyz, bands)
    for level in S.LEVELS:
        check(batch_libs[bands](bands, level, xyz, precision), ref, precision, bands, f"AoS batch {level}")


@pytest.mark.parametrize("precision, bands", [("double", b) for b in ENTRY_BANDS] +
                         [("float", b) for b in ENTRY_BANDS if b in FLOAT_BANDS])
def test_every_other_cpp_entry_point_is_stable_on_the_hard_set(libs, precision, bands):
    xyz = as_precision(HARD, precision)
    ref = reference(xyz, bands)
    for level in S.LEVELS if bands <= 8 else ("hessian",):
        for entry in ("normalized", "block", "normalized_block") if bands <= 8 else ("normalized_block",):
            got, bad = libs[bands].entry(entry, bands, level, xyz, precision)
            assert bad == 0
            check(got, ref, precision, bands, f"{entry} {level}")


@pytest.mark.parametrize("bands", DOUBLE_BANDS)
@pytest.mark.parametrize("backend", PYTHON_BACKENDS)
def test_python_is_stable_on_the_hard_set(bands, backend):
    ref = reference(HARD, bands)
    check((shh_kernels.sh(HARD, bands, backend=backend),), ref[:1], "double", bands, f"{backend} value")
    check(shh_kernels.sh_grad(HARD, bands, backend=backend), ref[:2], "double", bands, f"{backend} grad")
    check(shh_kernels.sh_hessian(HARD, bands, backend=backend), ref, "double", bands, backend)
    check(shh_kernels.sh_hessian(HARD * 3.0, bands, normalize=True, backend=backend), ref, "double", bands,
          f"{backend} normalize", scale=np.full(len(HARD), 3.0))


@pytest.mark.parametrize("bands", [1, 4, 8, 16])
def test_native_float32_is_stable_on_the_hard_set(bands):
    ref = reference(as_precision(HARD, "float"), bands)
    got = shh_kernels.sh_hessian(as_precision(HARD, "float").astype(np.float32), bands, normalize=True,
                                 backend="native")
    assert all(g.dtype == np.float32 for g in got)
    check(got, ref, "float", bands, "native float32")


# Lengths the normalising entry points must take. Scaling by a power of two keeps the direction
# exactly; the others round it, so their reference is taken at the rounded vector itself (the
# reference normalises each row at 40 digits).
EXACT_LENGTHS = {"double": [2.0 ** -500, 0.5, 1.0, 2.0 ** 500], "float": [2.0 ** -60, 0.5, 1.0, 2.0 ** 60]}
ROUNDED_LENGTHS = {"double": [1e-150, 7.25e-3, 7.25, 1e150], "float": [1e-15, 7.25e-3, 7.25, 1e15]}


def scaled_inputs(precision):
    """(vectors, their reference rows, their lengths): the hard set at every length above."""
    dtype = np.float64 if precision == "double" else np.float32
    base = as_precision(HARD, precision)
    vectors, rows = [], []
    for length in EXACT_LENGTHS[precision]:
        vectors.append((base * length).astype(dtype).astype(np.float64))
        rows.append(base)                    # the same direction, exactly
    for length in ROUNDED_LENGTHS[precision]:
        v = (base * length).astype(dtype).astype(np.float64)
        vectors.append(v)
        rows.append(v)                       # the rounded vector's own direction
    vectors = np.concatenate(vectors)
    big = np.abs(vectors).max(axis=1, keepdims=True)
    norms = np.linalg.norm(vectors / big, axis=1) * big[:, 0]
    return vectors, rows, norms


@pytest.mark.parametrize("precision, bands", [("double", 1), ("double", 4), ("double", 8), ("double", 16),
                                              ("float", 3), ("float", 8)])
def test_normalising_entry_points_take_any_length(libs, precision, bands):
    vectors, rows, norms = scaled_inputs(precision)
    parts = [reference(r, bands) for r in rows]
    ref = tuple(np.concatenate([p[k] for p in parts]) for k in range(3))
    lib = libs[bands]
    for entry in ("normalized", "normalized_block") if bands <= 8 else ("normalized_block",):
        got, bad = lib.entry(entry, bands, "hessian", vectors, precision)
        assert bad == 0
        check(got, ref, precision, bands, f"C++ {entry}", scale=norms)
    if precision == "double":
        for backend in PYTHON_BACKENDS:
            check(shh_kernels.sh_hessian(vectors, bands, normalize=True, backend=backend), ref, precision, bands,
                  backend, scale=norms)
    else:  # the native kernels take float32 arrays as they are
        got = shh_kernels.sh_hessian(vectors.astype(np.float32), bands, normalize=True, backend="native")
        check(got, ref, precision, bands, "native float32", scale=norms)


@pytest.mark.parametrize("precision", ["double", "float"])
def test_cpp_zero_nan_inf_rows_are_reported_and_all_nan(libs, precision):
    bands = 5
    xyz = np.array([[0.6, 0.0, 0.8], [0, 0, 0], [np.nan, 0, 1], [0.0, -0.0, 0.0], [np.inf, 0, 0],
                    [1.0, 2.0, 3.0], [0, -np.inf, np.inf]] + [[0.0, 0.6, -0.8]] * 20)  # 27 rows: two blocks
    invalid = [1, 2, 3, 4, 6]
    good = [i for i in range(len(xyz)) if i not in invalid]
    ref = reference(S.unit(xyz[good]), bands)
    norms = np.linalg.norm(xyz[good], axis=1)
    lib = libs[bands]
    for entry in ("normalized", "normalized_block", "contract_normalized_block"):
        coeffs = np.random.default_rng(3).normal(size=(3, bands * bands))
        got, bad = lib.entry(entry, bands, "hessian", xyz, precision, coeffs)
        assert bad == len(invalid), entry
        for arr in got:
            assert np.isnan(arr[invalid]).all(), entry  # every output of an invalid row is NaN
            assert np.isfinite(arr[good]).all(), entry  # and only those
        if entry != "contract_normalized_block":
            check(tuple(a[good] for a in got), ref, precision, bands, entry, scale=norms)


@pytest.mark.parametrize("backend", PYTHON_BACKENDS)
def test_python_zero_nan_inf_rows_raise_naming_them(backend):
    xyz = np.array([[0.6, 0.0, 0.8], [0, 0, 0], [np.nan, 0, 1], [0.0, 0.0, 1.0], [np.inf, 0, 0]])
    for fn in (lambda v: shh_kernels.sh(v, 3, normalize=True, backend=backend),
               lambda v: shh_kernels.sh_hessian(v, 3, backend=backend),
               lambda v: shh_kernels.sh_hessian_contract(v, np.ones(9), normalize=True, backend=backend)):
        for dtype in (np.float64, np.float32):
            with pytest.raises(ValueError, match=r"rows \[1, 2, 4\] are zero, NaN or Inf"):
                fn(xyz.astype(dtype))
    with pytest.raises(ValueError, match="coeffs must have shape"):
        shh_kernels.sh_contract(xyz[:1], np.ones(8), backend=backend)
    with pytest.raises(ValueError, match="coeffs contain NaN or Inf"):
        shh_kernels.sh_contract(xyz[:1], np.full(9, np.nan), backend=backend)


def contraction(ref, coeffs):
    values, grads, hessians = ref
    return (values @ coeffs.T, np.einsum("pia,ci->pca", grads, coeffs), np.einsum("piab,ci->pcab", hessians, coeffs))


def assert_contraction_close(got, want, coeffs, precision, bands, what):
    """|error| <= sum_i |c_i| * (the per-harmonic bound): the contraction adds one rounding per term."""
    for kind, g, w in zip(S.LEVELS, got, want):
        tol = np.abs(coeffs) @ S.tolerance(kind, precision, bands) * 2
        err = np.abs(g.astype(np.float64) - w)
        assert (err <= tol.reshape((1, -1) + (1,) * (err.ndim - 2))).all(), (what, kind, err.max(), tol.min())


@pytest.mark.parametrize("precision, bands", [(p, b) for p in ("double", "float") for b in (1, 2, 5, 8)] +
                         [("double", 16)])
def test_contracted_kernels_equal_the_contracted_reference(libs, bands, precision):
    xyz = as_precision(np.concatenate([HARD, S.random_directions(12, seed=8)]), precision)
    coeffs = np.random.default_rng(bands).normal(size=(3, bands * bands))
    if precision == "float":
        coeffs = coeffs.astype(np.float32).astype(np.float64)
    ref = reference(xyz, bands)
    want = contraction(ref, coeffs)
    for level in S.LEVELS if bands <= 8 else ("hessian",):
        n = S.LEVELS.index(level) + 1
        if bands <= 8:
            got, bad = libs[bands].entry("contract", bands, level, xyz, precision, coeffs)
            assert_contraction_close(got, want[:n], coeffs, precision, bands, f"C++ contract {level}")
        got, bad = libs[bands].entry("contract_normalized_block", bands, level, xyz * 2.5, precision, coeffs)
        assert bad == 0
        scaled = tuple(g * 2.5 ** k for k, g in enumerate(got))
        assert_contraction_close(scaled, want[:n], coeffs, precision, bands, f"C++ contract block {level}")
    for backend in PYTHON_BACKENDS if precision == "double" else ("native",):
        dtype = np.float64 if precision == "double" else np.float32
        f, g, h = shh_kernels.sh_hessian_contract(xyz.astype(dtype), coeffs, backend=backend)
        assert_contraction_close((f, g, h), want, coeffs, precision, bands, f"{backend} contract")
        scaled = shh_kernels.sh_hessian_contract(xyz.astype(dtype) * 2.5, coeffs, normalize=True, backend=backend)
        assert_contraction_close(tuple(a * 2.5 ** k for k, a in enumerate(scaled)), want, coeffs, precision, bands,
                                 f"{backend} contract normalize")
        f1, g1, h1 = shh_kernels.sh_hessian_contract(xyz.astype(dtype), coeffs[1], backend=backend)  # no channel axis
        assert f1.shape == (len(xyz),) and g1.shape == (len(xyz), 3) and h1.shape == (len(xyz), 3, 3)
        np.testing.assert_allclose(h1, h[:, 1], rtol=0, atol=(1e-12 if precision == "double" else 1e-5) * np.abs(h).max())


@pytest.mark.parametrize("flags, tag", [(["-march=native"], "native"), (["-DSHH_SIMD_BYTES=0"], "scalar")])
def test_block_path_at_other_simd_widths(flags, tag):
    """The blocked entry points at the build machine's widest vectors and with SIMD off."""
    libs = {b: S.CppKernels(p) for b, p in S.build_all([5], extra_flags=flags, tag=tag, entries=True).items()}
    for bands, lib in libs.items():
        for precision in ("double", "float"):
            xyz = as_precision(np.concatenate([HARD, S.random_directions(21, seed=2)]), precision)
            ref = reference(xyz, bands)
            got, bad = lib.entry("normalized_block", bands, "hessian", xyz * 0.75, precision)
            assert bad == 0
            check(got, ref, precision, bands, f"{tag} block", scale=np.full(len(xyz), 0.75))

"""The lighting program (derive.codegen.lighting) and its emitted kernels: shh::light_sum
(generated/cpp/shh_lighting.hpp over lighting/shh_lNN.hpp), the NumPy runtime
shh_kernels.lighting, and the GLSL and HLSL shh_light_* functions.

Every expectation is independent of the code under test:

* derive.spherical_light's symbolic forms (sh_coefficient*, frozen_coefficient*), against which
  derive.codegen.lighting.prove_program runs the program as printed, exactly, at rational
  geometries; and its mpmath evaluator at 40 digits, against which the program runs at 40 digits;
* the same mpmath evaluator (30 digits, its own hard-case handling) for single lights at every
  level in the emitted kernels, including the hard cases of tests/test_hard_cases_lights.py (far
  lights to d/r = 1e12, tangency gaps to 1e-12), and for the guard shells (frozen_at);
* for many lights with RGB radiance, the C++ kernel against the NumPy runtime (both printed from
  the one program, in different arithmetic: different bytes, the same numbers to rounding);
* the geometry of inside / on-the-surface pairs (decided exactly in binary), and a run
  without those pairs;
* derive.codegen.lighting.prove: the recurrences, constants and factors equal the forms of
  derive.spherical_light, exactly (SymPy).

"Relative to scale": the error of every entry is bounded by tol times the largest |reference|
of the same kind (value, gradient, Hessian) and degree l, so that vanishing entries are not
divided by and no degree hides behind a larger one.  The C++ drivers are compiled once per
(L, precision) through the project's compile cache (build/tests), so reruns do not compile.
"""
from __future__ import annotations

import concurrent.futures
import math
import os
import re
import subprocess

import mpmath
import numpy as np
import pytest
import sympy as sp

import support as S
from derive import spherical_light as SL
from derive.codegen import lighting as LK
from derive.codegen.printers import nearest_float32
from derive.conventions import MAX_BANDS, Level, degrees_of_coefficients
from derive.codegen.ir import X as WX, Y as WY, Z as WZ
import shh_kernels.lighting as NL
import shh_kernels.native

HEADER = S.GENERATED / "cpp" / "shh_lighting.hpp"
FORMS = ("full", "packed", "diagonal")
PACKED = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
TOL = {"double": 1e-12, "float": 1e-5}

# The driver: reads "n_points n_lights has_active" and the arrays from stdin, runs light_sum
# (split over n_threads threads by points, as a caller would), prints the count of bad pairs,
# first_bad (-1: not set) and the outputs, each written beforehand with a sentinel (-7).
DRIVER = r"""
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <vector>
#include "shh_lighting.hpp"

using T = LS_SCALAR;
constexpr int L = LS_BANDS;
using shh::HessianForm;
using shh::Level;

template <Level level, HessianForm form>
std::size_t run(const T* p, std::size_t n, const T* c, const T* r, const T* rad, std::size_t m, const unsigned char* a,
                T* v, T* g, T* h, std::size_t* fb, const shh::Shells<T>* sh) {
    return shh::light_sum<L, T, level, form>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
}

std::size_t call(int level, int form, const T* p, std::size_t n, const T* c, const T* r, const T* rad, std::size_t m,
                 const unsigned char* a, T* v, T* g, T* h, std::size_t* fb, const shh::Shells<T>* sh) {
    if (level == 0) return run<Level::value, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
    if (level == 1) return run<Level::grad, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
    if (form == 1) return run<Level::hessian, HessianForm::packed>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
    if (form == 2) return run<Level::hessian, HessianForm::diagonal>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
    if (form != 0) std::exit(5);
    return run<Level::hessian, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb, sh);
}

int main(int argc, char** argv) {
    if (argc != 4) return 2;
    const int level = std::atoi(argv[1]), form = std::atoi(argv[2]), threads = std::atoi(argv[3]);
    std::size_t n, m;
    int has_active, has_shells;
    if (std::scanf("%zu %zu %d %d", &n, &m, &has_active, &has_shells) != 4) return 3;
    std::vector<T> pts(3 * n), c(3 * m), r(m), rad(3 * m), clearance(has_shells ? m : 0), support(has_shells ? n : 0);
    for (auto* a : {&pts, &c, &r, &rad, &clearance, &support})
        for (auto& x : *a) {
            double d;
            if (std::scanf("%lf", &d) != 1) return 3;
            x = T(d);
        }
    std::vector<unsigned char> act(has_active ? n * m : 0);
    for (auto& x : act) {
        int k;
        if (std::scanf("%d", &k) != 1) return 3;
        x = (unsigned char)k;
    }
    const std::size_t N = std::size_t(L) * L, HE = form == 0 ? 9 : (form == 1 ? 6 : 3);
    std::vector<T> v(n * 3 * N, T(-7)), g(n * 3 * N * 3, T(-7)), h(n * 3 * N * HE, T(-7));
    std::vector<std::size_t> bad(threads, 0), fb(threads, std::size_t(-1));
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
        const std::size_t lo = n * t / threads, hi = n * (t + 1) / threads;
        pool.emplace_back([&, t, lo, hi] {
            const shh::Shells<T> range_shells{clearance.data(), support.data() + lo, T(1.25)};
            bad[t] = call(level, form, pts.data() + 3 * lo, hi - lo, c.data(), r.data(), rad.data(), m,
                          has_active ? act.data() + lo * m : nullptr, v.data() + lo * 3 * N, g.data() + lo * 3 * N * 3,
                          h.data() + lo * 3 * N * HE, &fb[t], has_shells ? &range_shells : nullptr);
            if (fb[t] != std::size_t(-1)) fb[t] += lo * m;
        });
    }
    for (auto& th : pool) th.join();
    std::size_t total = 0;
    long long first = -1;
    for (int t = 0; t < threads; ++t) {
        total += bad[t];
        if (first < 0 && fb[t] != std::size_t(-1)) first = (long long)fb[t];
    }
    std::printf("%zu %lld\n", total, first);
    const char* fmt = sizeof(T) == 8 ? "%.17g\n" : "%.9g\n";
    for (T x : v) std::printf(fmt, double(x));
    if (level >= 1)
        for (T x : g) std::printf(fmt, double(x));
    if (level == 2)
        for (T x : h) std::printf(fmt, double(x));
    return 0;
}
"""

# (bands, precision): the drivers built (L = 16 runs the kernels the install compiled, through the
# binding: test_sixteen_bands_match_mpmath_values_and_their_own_differences)
DRIVERS = ((1, "double"), (4, "double"), (8, "double"), (4, "float"), (8, "float"))


def _flags(bands, precision):
    return [f"-DLS_BANDS={bands}", f"-DLS_SCALAR={precision}", f"-DSHH_MAX_BANDS={bands}", "-pthread"]


@pytest.fixture(scope="module")
def drivers():
    S.BUILD.mkdir(parents=True, exist_ok=True)
    source = S.BUILD / "lighting_driver.cpp"   # a fixed path: the compile cache keys on it
    if not source.exists() or source.read_text() != DRIVER:
        tmp = source.with_name(f".{source.name}.{os.getpid()}.tmp")
        tmp.write_text(DRIVER)
        tmp.replace(source)
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:  # the largest first
        futures = {key: pool.submit(S.build_program, source, _flags(*key), f"lighting-L{key[0]:02d}-{key[1]}")
                   for key in sorted(DRIVERS, key=lambda k: -k[0])}
        return {key: f.result() for key, f in futures.items()}


class Result:
    def __init__(self, bad, first_bad, values, grads, hess):
        self.bad, self.first_bad, self.values, self.grads, self.hess = bad, first_bad, values, grads, hess


def light_sum(drivers, bands, precision, level, points, centers, radii, radiance, active=None, form="full",
              threads=1, clearance=None, support=None) -> Result:
    """Runs the driver; values (n, 3, B), grads (n, 3, B, 3), hess (n, 3, B, 3, 3) (full), (n, 3, B, 6)
    (packed) or (n, 3, B, 3) (diagonal), B = bands^2. ``clearance`` (and ``support``, default inf)
    add the guard shells (floor 1.25)."""
    level = Level.parse(level)
    points, centers = np.asarray(points, float).reshape(-1, 3), np.asarray(centers, float).reshape(-1, 3)
    radii, radiance = np.asarray(radii, float).ravel(), np.asarray(radiance, float).reshape(-1, 3)
    n, m = len(points), len(radii)
    shells = []
    if clearance is not None:
        shells = [np.asarray(clearance, float).ravel(),
                  np.full(n, np.inf) if support is None else np.asarray(support, float).ravel()]
    lines = [f"{n} {m} {0 if active is None else 1} {1 if shells else 0}"]
    lines += [" ".join(repr(float(v)) for v in a.ravel()) for a in (points, centers, radii, radiance, *shells)]
    if active is not None:
        lines.append(" ".join(str(int(bool(v))) for v in np.asarray(active).ravel()))
    proc = subprocess.run([str(drivers[bands, precision]), str(level.order), str(FORMS.index(form)), str(threads)],
                          input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.split()
    bad, first = int(out[0]), int(out[1])
    data = np.array(out[2:], float)
    size = bands * bands
    counts = [n * 3 * size, n * 3 * size * 3, n * 3 * size * {"full": 9, "packed": 6, "diagonal": 3}[form]]
    counts = counts[:level.order + 1]
    assert len(data) == sum(counts)
    parts = np.split(data, np.cumsum(counts)[:-1])
    values = parts[0].reshape(n, 3, size)
    grads = parts[1].reshape(n, 3, size, 3) if level.order >= 1 else None
    hess = None
    if level is Level.HESSIAN:
        hess = parts[2].reshape((n, 3, size) + ((3, 3) if form == "full" else ((6,) if form == "packed" else (3,))))
    return Result(bad, first, values, grads, hess)


# ------------------------------------------------------------------ comparing


def _by_degree(bands):
    return np.array(degrees_of_coefficients(bands))


def assert_relative_to_scale(got, want, bands, tol, what="", per_degree=True):
    """|got - want| <= tol * (largest |want| of the same degree l, or of every degree) + a floor
    of 1e-300, for arrays whose axis -2 (values: -1) is the coefficient; got finite."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    assert np.isfinite(got).all(), what
    coefficient_axis = got.ndim - 1 if what.startswith("value") else got.ndim - 2
    ls = _by_degree(bands)
    g = np.moveaxis(got, coefficient_axis, 0).reshape(len(ls), -1)
    w = np.moveaxis(want, coefficient_axis, 0).reshape(len(ls), -1)
    for l in range(bands):
        rows = ls == l
        scale = np.abs(w[rows] if per_degree else w).max()
        err = np.abs(g[rows] - w[rows]).max()
        assert err <= tol * scale + 1e-300, f"{what} l={l}: error {err:.3e} > {tol:.0e} * scale {scale:.3e}"


def _mp_reference(bands, x, y, r, level):
    ref = SL.evaluate(bands - 1, list(x), list(y), r, level, dps=30)
    as_float = lambda v: np.array(v, dtype=object).astype(float)
    return (as_float(ref.values), None if ref.gradients is None else as_float(ref.gradients),
            None if ref.hessians is None else as_float(ref.hessians))


# ------------------------------------------------------------- single lights vs mpmath


def _at_distance(x, direction, d_over_r, r):
    """(x, y, r) with y = x + (d/r) r unit(direction), rounded to floats."""
    with mpmath.workdps(50):
        u = [mpmath.mpf(c) for c in direction]
        norm = mpmath.sqrt(sum(c * c for c in u))
        d = mpmath.mpf(d_over_r) * mpmath.mpf(r)
        return tuple(x), tuple(float(mpmath.mpf(a) + d * c / norm) for a, c in zip(x, u)), float(r)


def _alpha(x, y, r):
    """The realised cap cosine of float inputs (50 digits)."""
    with mpmath.workdps(50):
        d2 = sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(x, y))
        return float(mpmath.sqrt(1 - mpmath.mpf(r) ** 2 / d2))


X0, Y0 = (0.1, -0.2, 0.3), (0.4, 0.2, -0.9)     # tests/test_hard_cases_lights.py's generic geometry
D0 = math.dist(X0, Y0)
CASES = {
    "generic": ((0.1, -0.2, 0.3), (0.7, 0.4, 1.5), 0.4),
    "pole": ((0.25, -0.5, 0.0), (0.25, -0.5, 1.0), 0.3),            # w = +z exactly
    "far_1e3": _at_distance((0.3, 0.1, -0.2), (0.3, -0.8, 0.5), 1e3, 3e-3),
    "far_1e6": _at_distance((0.3, 0.1, -0.2), (-0.5, 0.4, 0.2), 1e6, 2e-6),
    "far_1e12": (X0, Y0, D0 * 1e-12),
    # around the switches (alpha = 1/2 for the values, 1/5 for c3 of odd l), both sides
    "alpha_0.49": _at_distance((0.2, 0.1, -0.3), (0.6, -0.1, 0.9), 1 / math.sqrt(1 - 0.49**2), 0.7),
    "alpha_0.51": _at_distance((0.2, 0.1, -0.3), (0.6, -0.1, 0.9), 1 / math.sqrt(1 - 0.51**2), 0.7),
    "alpha_0.19": _at_distance((0.2, 0.1, -0.3), (-0.4, 0.8, 0.1), 1 / math.sqrt(1 - 0.19**2), 0.7),
    "alpha_0.21": _at_distance((0.2, 0.1, -0.3), (-0.4, 0.8, 0.1), 1 / math.sqrt(1 - 0.21**2), 0.7),
    "tangent_1e-2": (X0, Y0, D0 / (1 + 1e-2)),
    "tangent_1e-6": (X0, Y0, D0 / (1 + 1e-6)),
    "tangent_1e-12": (X0, Y0, D0 / (1 + 1e-12)),
}


def test_the_cases_are_what_they_claim():
    for name in ("alpha_0.49", "alpha_0.51", "alpha_0.19", "alpha_0.21"):
        assert _alpha(*CASES[name]) == pytest.approx(float(name.split("_")[1]), rel=1e-9)
    assert math.dist(*CASES["far_1e6"][:2]) / CASES["far_1e6"][2] == pytest.approx(1e6, rel=1e-9)
    assert math.dist(*CASES["far_1e12"][:2]) / CASES["far_1e12"][2] == pytest.approx(1e12, rel=1e-9)
    assert _alpha(*CASES["tangent_1e-12"]) == pytest.approx(math.sqrt(2e-12), rel=1e-3)


# a light's radiance, in powers of two: each channel is exactly a scaled copy of L
RGB = (0.5, 1.0, 2.0)


@pytest.mark.parametrize("bands", [1, 4, 8])
@pytest.mark.parametrize("level", list(Level))
def test_single_lights_match_mpmath_double(drivers, bands, level):
    for name, (x, y, r) in CASES.items():
        got = light_sum(drivers, bands, "double", level, [x], [y], [r], [RGB])
        assert got.bad == 0 and got.first_bad == -1, name
        ref = _mp_reference(bands, x, y, r, level)
        for c, k in enumerate(RGB):
            assert_relative_to_scale(got.values[0, c], k * ref[0], bands, TOL["double"], f"values {name} c={c}")
            if level.includes(Level.GRAD):
                assert_relative_to_scale(got.grads[0, c], k * ref[1], bands, TOL["double"], f"grads {name} c={c}")
            if level is Level.HESSIAN:
                assert_relative_to_scale(got.hess[0, c].reshape(-1, 9), k * ref[2].reshape(-1, 9), bands,
                                         TOL["double"], f"hess {name} c={c}")
        # the channels are exact multiples: one light, radiance in powers of two
        assert np.array_equal(got.values[0, 0] * 2, got.values[0, 1]) and np.array_equal(
            got.values[0, 1] * 2, got.values[0, 2])


def _stencil(x, h):
    """x, then x -+ 2h, x -+ h along each axis (the fourth-order central difference)."""
    points = [np.asarray(x, float)]
    for a in range(3):
        for k in (-2, -1, 1, 2):
            points.append(points[0] + k * h * np.eye(3)[a])
    return np.array(points)


def _central_difference(f, h):
    """d/dx_a of f at the stencil's centre, from f at _stencil's points (axis 0): (..., 3) last."""
    parts = [(f[1 + 4 * a] - 8 * f[2 + 4 * a] + 8 * f[3 + 4 * a] - f[4 + 4 * a]) / (12 * h) for a in range(3)]
    return np.stack(parts, axis=-1)


def _installed_light_sum(bands, level, points, centers, radii, radiance) -> Result:
    """The lighting kernels the install compiled (shh_kernels.native.light_sum, -O3), as a Result."""
    values, grads, hess = shh_kernels.native.light_sum(np.asarray(points, float), np.asarray(centers, float),
                                                       np.asarray(radii, float), np.asarray(radiance, float),
                                                       bands, Level.parse(level).value)
    return Result(0, -1, values, grads, hess)


def test_sixteen_bands_match_mpmath_values_and_their_own_differences():
    """L = 16, the kernels the install compiled: values against mpmath in every case (mpmath's
    gradient and Hessian at l = 15 take a minute to build); gradients and Hessians against
    fourth-order central differences of the values and gradients, h = 1e-3 (d - r) (truncation
    ~ (h l/(d - r))^4 < 1e-7, rounding ~ eps (d - r)/h = 1e-13), except where d - r is too small
    for a difference step."""
    for name, (x, y, r) in CASES.items():
        d = math.dist(x, y)
        h = 1e-3 * (d - r)
        points = _stencil(x, h)
        got = _installed_light_sum(16, "hessian", points, [y], [r], [(1.0, 1.0, 1.0)])
        assert got.bad == 0
        ref = _mp_reference(16, x, y, r, "value")
        assert_relative_to_scale(got.values[0, 0], ref[0], 16, TOL["double"], f"values {name}")
        if name not in ("tangent_1e-6", "tangent_1e-12"):
            assert_relative_to_scale(got.grads[0, 0], _central_difference(got.values[:, 0], h), 16, 1e-6,
                                     f"grads {name}")
            assert_relative_to_scale(got.hess[0, 0], _central_difference(got.grads[:, 0], h), 16, 1e-6,
                                     f"hess {name}")
        for level in (Level.VALUE, Level.GRAD):  # the lower levels: the same numbers (to the kernels' rounding)
            low = _installed_light_sum(16, level, points, [y], [r], [(1.0, 1.0, 1.0)])
            assert_relative_to_scale(low.values[0, 0], got.values[0, 0], 16, 1e-14, f"values {name} {level}")
            if low.grads is not None:
                assert_relative_to_scale(low.grads[0, 0], got.grads[0, 0], 16, 1e-14, f"grads {name}")


@pytest.mark.parametrize("bands", [4, 8])
@pytest.mark.parametrize("level", list(Level))
def test_single_lights_match_mpmath_float(drivers, bands, level):
    """float: the reference at the float-rounded inputs, so that the test measures the kernel,
    not the rounding of the geometry; relative to the scale of every degree, as a degree whose
    P_{l-1} - P_{l+1} is near a root (l = 7 at alpha = 0.21, 1e-3 of its neighbours' size)
    keeps few of float's 24 bits in any form."""
    for name, (x, y, r) in CASES.items():
        x, y = (tuple(float(np.float32(c)) for c in v) for v in (x, y))
        r = float(np.float32(r))
        with mpmath.workdps(60):
            if sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(x, y)) <= mpmath.mpf(r) ** 2:
                continue   # tangent_1e-12: rounding to float put x on or inside the light
        got = light_sum(drivers, bands, "float", level, [x], [y], [r], [RGB])
        assert got.bad == 0, name
        ref = _mp_reference(bands, x, y, r, level)
        tol = dict(tol=TOL["float"], per_degree=False)
        for c, k in enumerate(RGB):
            assert_relative_to_scale(got.values[0, c], k * ref[0], bands, what=f"values {name}", **tol)
            if level.includes(Level.GRAD):
                assert_relative_to_scale(got.grads[0, c], k * ref[1], bands, what=f"grads {name}", **tol)
            if level is Level.HESSIAN:
                assert_relative_to_scale(got.hess[0, c].reshape(-1, 9), k * ref[2].reshape(-1, 9), bands,
                                         what=f"hess {name}", **tol)


# ------------------------------------------------------------ many lights vs NumPy


def _scene(seed, n_points=6, n_lights=45):
    """Points in a box; lights around it at distances from 1.05 r (near) to 1e5 r (far), radii
    0.05 .. 0.8, RGB radiance; no light contains a point."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.5, 0.5, (n_points, 3))
    centers, radii = [], []
    while len(radii) < n_lights:
        c = rng.uniform(-3, 3, 3) * (1e4 if len(radii) % 9 == 0 else 1)
        r = rng.uniform(0.05, 0.8)
        if np.linalg.norm(points - c, axis=1).min() > 1.05 * r:
            centers.append(c), radii.append(r)
    return points, np.array(centers), np.array(radii), rng.uniform(0, 2, (n_lights, 3))


def _numpy_sum(points, centers, radii, radiance, bands, level, active=None, clearance=None, support=None):
    """The NumPy runtime shh_kernels.lighting.light_sum: the same program printed for NumPy."""
    values, grads, hess, bad, first = NL.light_sum(points, centers, radii, radiance, bands, str(level), "full", active,
                                                   clearance, support)
    assert bad == 0
    return values, grads, hess


@pytest.mark.parametrize("bands", [4, 8])
@pytest.mark.parametrize("masked", [False, True])
def test_many_lights_match_the_numpy_runtime(drivers, bands, masked):
    points, centers, radii, radiance = _scene(11 + bands)
    active = np.random.default_rng(5).random((len(points), len(radii))) < 0.6 if masked else None
    if masked:
        active[0] = False        # a point with no light at all: zero outputs
    rv, rg, rh = _numpy_sum(points, centers, radii, radiance, bands, "hessian", active)
    if masked:
        assert not rv[0].any()
    full = light_sum(drivers, bands, "double", "hessian", points, centers, radii, radiance, active)
    assert full.bad == 0 and full.first_bad == -1
    for p in range(len(points)):
        for c in range(3):
            assert_relative_to_scale(full.values[p, c], rv[p, c], bands, 1e-12, f"values p={p} c={c}")
            assert_relative_to_scale(full.grads[p, c], rg[p, c], bands, 1e-12, f"grads p={p} c={c}")
            assert_relative_to_scale(full.hess[p, c], rh[p, c], bands, 1e-12, f"hess p={p} c={c}")
    if masked:
        assert not full.values[0].any() and not full.grads[0].any() and not full.hess[0].any()
    # packed and diagonal: the same kernel and arithmetic, fewer of the numbers
    packed = light_sum(drivers, bands, "double", "hessian", points, centers, radii, radiance, active, form="packed")
    diagonal = light_sum(drivers, bands, "double", "hessian", points, centers, radii, radiance, active, form="diagonal")
    a, b = zip(*PACKED)
    assert np.array_equal(packed.hess, full.hess[..., a, b])
    assert np.array_equal(diagonal.hess, full.hess[..., [0, 1, 2], [0, 1, 2]])
    for other in (packed, diagonal):
        assert np.array_equal(other.values, full.values) and np.array_equal(other.grads, full.grads)
    # the SSH kernels of each level round a little differently (their own CSE): not the same bytes
    grad = light_sum(drivers, bands, "double", "grad", points, centers, radii, radiance, active)
    value = light_sum(drivers, bands, "double", "value", points, centers, radii, radiance, active)
    for p in range(len(points)):
        for c in range(3):
            assert_relative_to_scale(grad.values[p, c], full.values[p, c], bands, 1e-14, "values (grad)")
            assert_relative_to_scale(grad.grads[p, c], full.grads[p, c], bands, 1e-14, "grads (grad)")
            assert_relative_to_scale(value.values[p, c], full.values[p, c], bands, 1e-14, "values (value)")


def test_many_lights_in_float(drivers):
    points, centers, radii, radiance = _scene(3)
    points, centers, radii, radiance = (np.float32(a).astype(float) for a in (points, centers, radii, radiance))
    rv, rg, rh = _numpy_sum(points, centers, radii, radiance, 4, "hessian")
    got = light_sum(drivers, 4, "float", "hessian", points, centers, radii, radiance)
    for p in range(len(points)):
        for c in range(3):
            assert_relative_to_scale(got.values[p, c], rv[p, c], 4, 1e-5, "values")
            assert_relative_to_scale(got.grads[p, c], rg[p, c], 4, 1e-5, "grads")
            assert_relative_to_scale(got.hess[p, c], rh[p, c], 4, 1e-5, "hess")


def test_threads_give_the_same_bytes(drivers):
    """Thread-safe, no global state: points split over 3 threads give the single thread's bytes."""
    points, centers, radii, radiance = _scene(7, n_points=9, n_lights=70)
    one = light_sum(drivers, 4, "double", "hessian", points, centers, radii, radiance, threads=1)
    three = light_sum(drivers, 4, "double", "hessian", points, centers, radii, radiance, threads=3)
    for a, b in ((one.values, three.values), (one.grads, three.grads), (one.hess, three.hess)):
        assert np.array_equal(a, b)


def test_empty_inputs_zero_the_outputs(drivers):
    got = light_sum(drivers, 4, "double", "hessian", [(0.0, 0.0, 0.0)], np.zeros((0, 3)), [], np.zeros((0, 3)))
    assert got.bad == 0 and got.first_bad == -1
    assert not got.values.any() and not got.grads.any() and not got.hess.any()   # the sentinel -7 is gone
    got = light_sum(drivers, 4, "double", "grad", np.zeros((0, 3)), [(0.0, 0.0, 5.0)], [1.0], [RGB])
    assert got.bad == 0 and got.values.shape == (0, 3, 16)


# --------------------------------------------------------- inside and on the surface


# |y - x| = r exactly in binary (tests/test_hard_cases_lights.py): 3-4-5, 1-2-2 | 3, 2-3-6 | 7, scaled
SURFACE = [((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), 5.0), ((0.5, -1.0, 0.25), (1.5, 1.0, 2.25), 3.0),
           ((1.0, 1.0, 1.0), (3.0, -2.0, 7.0), 7.0), ((0.0, 0.0, 0.0), (0.375, -0.25, 0.75), 0.875)]


def _inside():
    just_inside = float(mpmath.mpf(D0) / (1 - mpmath.mpf("1e-12")))
    return [(X0, X0, 0.5), (X0, Y0, 2.0), (X0, Y0, just_inside),
            ((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), float(np.nextafter(5.0, 6.0)))]   # r one ulp above d = 5


@pytest.mark.parametrize("level", list(Level))
def test_points_inside_or_on_a_light_are_counted_and_left_out(drivers, level):
    """Each bad (x, y, r) is put among good lights at the same point: the count and first_bad
    name exactly the bad pairs; the sums equal a run without them (the same bytes: the good
    pairs run in the same order) and are finite."""
    bad_cases = SURFACE + _inside()
    for k, (x, y, r) in enumerate(bad_cases):
        with mpmath.workdps(60):   # inside or on, exactly
            assert sum((mpmath.mpf(b) - mpmath.mpf(a)) ** 2 for a, b in zip(x, y)) <= mpmath.mpf(r) ** 2
        good_c = [tuple(np.add(x, (0.3, 0.9 * (1 + k), 2.0 * r + 1.5))), tuple(np.add(x, (-40.0, 2.0, 1.0)))]
        good_r = [0.25, 1.5]
        # a second point, with one bad pair of its own too: first_bad is the first over (p, j)
        x2 = tuple(np.add(x, (0.01, -0.02, 0.0)))
        centers = [good_c[0], y, good_c[1], y]
        radii = [good_r[0], r, good_r[1], 1e6]
        radiance = [RGB, (1.0, 1.0, 1.0), (0.25, 3.0, 1.0), (9.0, 9.0, 9.0)]
        points = [x, x2]
        active = np.array([[1, 1, 1, 0], [1, 0, 1, 1]], bool)      # point 0: light 1 bad; point 1: light 3 bad
        got = light_sum(drivers, 4, "double", level, points, centers, radii, radiance, active)
        assert got.bad == 2 and got.first_bad == 1, (k, got.bad, got.first_bad)
        clean = np.array([[1, 0, 1, 0], [1, 0, 1, 0]], bool)
        want = light_sum(drivers, 4, "double", level, points, centers, radii, radiance, clean)
        assert want.bad == 0
        assert want.first_bad == -1   # the mask also keeps bad pairs out of the count
        for a, b in ((got.values, want.values), (got.grads, want.grads), (got.hess, want.hess)):
            assert (a is None and b is None) or (np.isfinite(a).all() and np.array_equal(a, b))


def test_just_outside_the_surface_is_a_light(drivers):
    """r one ulp below d = 5: outside (d^2 - r^2 = 8.9e-15 > 0, decided without cancellation),
    finite, the hemisphere to ~sqrt(2 gap) (L_0^0 = sqrt(pi) (1 - alpha))."""
    x, y = (0.0, 0.0, 0.0), (3.0, 4.0, 0.0)
    r = float(np.nextafter(5.0, 0.0))
    got = light_sum(drivers, 4, "double", "hessian", [x], [y], [r], [(1.0, 1.0, 1.0)])
    assert got.bad == 0
    for a in (got.values, got.grads, got.hess):
        assert np.isfinite(a).all()
    ref = _mp_reference(4, x, y, r, "hessian")
    assert_relative_to_scale(got.values[0, 0], ref[0], 4, 1e-12, "values")
    # the derivatives ~ gap^(-1/2), gap^(-3/2) at a gap of 1.8e-16, the inputs' last bit
    assert_relative_to_scale(got.grads[0, 0], ref[1], 4, 1e-12, "grads")
    assert_relative_to_scale(got.hess[0, 0].reshape(-1, 9), ref[2].reshape(-1, 9), 4, 1e-12, "hess")


# ---------------------------------------------------------------- the generator


def test_printed_forms_are_proved():
    """The recurrences, constants, tangency polynomials and product-rule factors equal
    derive.spherical_light's forms for every l < MAX_BANDS, exactly."""
    assert LK.prove(MAX_BANDS) > 130


def test_the_program_as_printed_is_the_derivation_exactly():
    """The lighting program's steps (what every backend prints), run exactly at rational
    geometries on every branch of its switches, give spherical_light's sh_coefficient, gradient
    and Hessian, and with slope = 0 its frozen_coefficient's, for l <= 3."""
    assert LK.prove_program(3) == 3 * 2 * 16 * 13


def _program_inputs(x, y, r, frozen=None):
    u = [mpmath.mpf(b) - mpmath.mpf(a) for a, b in zip(x, y)]
    d = mpmath.sqrt(sum(c * c for c in u))
    rho = mpmath.mpf(r) ** 2 / (d if frozen is None else mpmath.mpf(frozen)) ** 2
    return {WX: u[0] / d, WY: u[1] / d, WZ: u[2] / d, LK.INV_D: 1 / d, LK.RHO: rho, LK.ALPHA: mpmath.sqrt(1 - rho),
            LK.SLOPE: 0 if frozen else 1}


@pytest.mark.parametrize("bands", [2, 5, 8])
def test_the_program_matches_the_mpmath_evaluator_at_40_digits(bands):
    """The program run at 40 digits (ir.run_blocks in mpmath) against derive.spherical_light.evaluate
    at 40 digits: values, gradients and Hessians within 1e-36 of scale, at a generic light, a far
    small one, one near tangency (both switches' other branches) and a frozen one (a guard shell)."""
    cases = [((0.1, -0.2, 0.3), (0.7, 0.4, 1.5), 0.4, None), (X0, Y0, D0 * 1e-3, None),
             (X0, Y0, D0 / (1 + 1e-6), None), ((0.1, -0.2, 0.3), (0.7, 0.4, 1.5), 0.4, 1.7)]
    with mpmath.workdps(40):
        for x, y, r, frozen in cases:
            got = LK.program_outputs(bands, "hessian", _program_inputs(x, y, r, frozen), number=LK.mp_number(40))
            ref = SL.evaluate(bands - 1, x, y, r, "hessian", dps=40, frozen_at=frozen)
            size = bands * bands
            tables = [(np.array([got["y", i] for i in range(size)], dtype=object), np.array(ref.values, dtype=object)),
                      (np.array([[got["g", i, a] for a in range(3)] for i in range(size)], dtype=object),
                       np.array(ref.gradients, dtype=object)),
                      (np.array([[[got["h", i, a, b] for b in range(3)] for a in range(3)] for i in range(size)],
                                dtype=object), np.array(ref.hessians, dtype=object))]
            for kind, (g, w) in zip(("values", "grads", "hess"), tables):
                scale = max(abs(v) for v in w.ravel())
                err = max(abs(a - b) for a, b in zip(g.ravel(), w.ravel()))
                assert err <= mpmath.mpf("1e-36") * scale, (kind, x, y, r, frozen, float(err), float(scale))


def _literal(value, precision):
    from derive.codegen.printers import decimal_digits
    return decimal_digits(value, precision) + ("f" if precision == "float" else "")


def test_the_lighting_files_print_the_derived_constants_correctly_rounded():
    """2 pi/(2l+1) and -2 pi (the zonal and slope constants derive.codegen.lighting solves for) appear
    in each degree's C++ block as the correctly rounded double and float literals, and in the NumPy
    kernel as the double one; every file names its generator."""
    for l in (0, 3, 15):
        text = (S.GENERATED / "cpp" / "lighting" / f"shh_l{l + 1:02d}.hpp").read_text()
        zonal, slope = LK.zonal_constant(l), LK.slope_constant(l)
        assert sp.simplify(zonal - 2 * sp.pi / (2 * l + 1)) == 0 and sp.simplify(slope + 2 * sp.pi) == 0
        for precision in ("double", "float"):
            assert _literal(zonal, precision) in text, (l, precision)
            assert _literal(-slope, precision) in text, (l, precision)
        assert "Generated by derive.codegen" in text and "DO NOT EDIT BY HAND" in text
        py = (S.GENERATED / "python" / "shh_kernels" / "lighting" / f"l{l + 1:02d}.py").read_text()
        assert _literal(zonal, "double") in py
    runtime = (S.GENERATED / "cpp" / "shh_lighting.hpp").read_text()
    assert "Generated by derive.codegen (templates/cpp/runtime/shh_lighting.hpp, copied)" in runtime


def test_the_tangency_switch_bounds_rounding():
    """At TANGENCY_SWITCH = 1/5, c3 of odd l <= 15 amplifies rounding by less than 16 (relative
    to the largest |c3_l| on [0, 1]) on either side: the direct 2 pi (P_l - alpha P'_l)/alpha^3
    above it (its terms 2 pi (|P_l| + alpha |P'_l|)/alpha^3), the polynomial in alpha^2 below it
    (its terms sum_j |e_j| alpha^2j); each grows beyond the switch (the direct one as alpha^-3)."""
    switch = LK.TANGENCY_SWITCH
    with mpmath.workdps(40):
        grid = [mpmath.mpf(a) for a in np.linspace(0.005, 1.0, 200)]
        for l in range(3, MAX_BANDS, 2):
            coeffs = [mpmath.mpf(sp.N(e, 40)) for e in LK.tangency_polynomial(l)]
            scale = max(abs(sum(c * a ** (2 * j) for j, c in enumerate(coeffs))) for a in grid)
            for a in grid:
                p, dp = mpmath.legendre(l, a), mpmath.diff(lambda t: mpmath.legendre(l, t), a)
                direct = 2 * mpmath.pi * (abs(p) + abs(a * dp)) / a**3 / scale
                poly = sum(abs(c) * a ** (2 * j) for j, c in enumerate(coeffs)) / scale
                assert (direct if a >= switch else poly) < 16, (l, float(a), float(direct), float(poly))
            near_zero = grid[0]
            assert 2 * mpmath.pi * abs(mpmath.legendre(l, near_zero)) / near_zero**3 / scale > 100   # why not direct


def test_the_lighting_program_is_emitted_wherever_ssh_is():
    from derive.codegen.emit import programs
    from derive.codegen.options import GenerateOptions
    assert "lighting" in programs(GenerateOptions(bands=(1, 2)))
    assert "lighting" not in programs(GenerateOptions(methods=("scd",)))
    files = LK_render(GenerateOptions(bands=(2,), backends=("python",)))
    assert "python/shh_kernels/lighting/l02.py" in files and "cpp/shh_lighting.hpp" not in files


def LK_render(options):
    from derive.codegen.emit import render_all
    return render_all(options, workers=1)


# ------------------------------------------------------------- the NumPy runtime, guard shells


@pytest.mark.parametrize("bands", [1, 4, 8])
def test_the_numpy_runtime_matches_mpmath(bands):
    """shh_kernels.lighting (the program printed for NumPy, and its own gap_squared by TwoSum and
    TwoProduct) against the mpmath evaluator in every hard case, at the Hessian level (its values
    and gradients are those of the lower levels' kernels, the same program)."""
    for name, (x, y, r) in CASES.items():
        got = _numpy_sum([x], [y], [r], [RGB], bands, "hessian")
        ref = _mp_reference(bands, x, y, r, "hessian")
        for c, k in enumerate(RGB):
            assert_relative_to_scale(got[0][0, c], k * ref[0], bands, TOL["double"], f"values {name}")
            assert_relative_to_scale(got[1][0, c], k * ref[1], bands, TOL["double"], f"grads {name}")
            assert_relative_to_scale(got[2][0, c].reshape(-1, 9), k * ref[2].reshape(-1, 9), bands, TOL["double"],
                                     f"hess {name}")


def _frozen_reference(bands, x, y, r, R):
    ref = SL.evaluate(bands - 1, list(x), list(y), r, "hessian", dps=30, frozen_at=R)
    as_float = lambda v: np.array(v, dtype=object).astype(float)
    return as_float(ref.values), as_float(ref.gradients), as_float(ref.hessians)


def test_guard_shells_give_the_light_as_seen_from_the_shell(drivers):
    """Points at 0 (the centre: direction +z), 0.3 r, 1.1 r (inside the light) and 1.9 r (outside
    it, inside the shell) of a light with clearance 2.5 r: each takes F = f_l(R) Y(w(x)) with
    R = min(clearance, max(1.25 r, support)) (spherical_light.evaluate(frozen_at=R)); a point at
    3 r, outside the shell, the light itself; support 1.5 r shrinks the shell (R = 1.5 r).  C++ and
    the NumPy runtime alike; nothing is counted as inside."""
    y, r = np.array([0.4, -0.3, 0.9]), 0.2
    clearance = 2.5 * r
    direction = S.unit([0.3, -0.6, 0.74])
    distances = [0.0, 0.3 * r, 1.1 * r, 1.9 * r, 3.0 * r]
    points = np.array([y - t * direction for t in distances])
    for support, R in ((None, clearance), (1.5 * r, 1.5 * r)):
        sup = None if support is None else np.full(len(points), support)
        got = light_sum(drivers, 4, "double", "hessian", points, [y], [r], [RGB], clearance=[clearance], support=sup)
        numpy = _numpy_sum(points, [y], [r], [RGB], 4, "hessian", clearance=[clearance], support=sup)
        assert got.bad == 0
        for k, t in enumerate(distances):
            x = points[k] if t > 0 else y - np.array([0.0, 0.0, R])       # the centre: as if on the shell along +z
            ref = _frozen_reference(4, x, y, r, R) if t < R else _mp_reference(4, points[k], y, r, "hessian")
            for values, grads, hess in ((got.values, got.grads, got.hess), numpy):
                assert_relative_to_scale(values[k, 2], 2.0 * ref[0], 4, TOL["double"], f"values t={t}")
                assert_relative_to_scale(grads[k, 2], 2.0 * ref[1], 4, TOL["double"], f"grads t={t}")
                assert_relative_to_scale(hess[k, 2].reshape(-1, 9), 2.0 * ref[2].reshape(-1, 9), 4, TOL["double"],
                                         f"hess t={t}")


# ----------------------------------------------------------------- the shading languages

GLSL_LIGHT = """#version 450
{source}
layout(local_size_x = 1) in;
layout(std430, binding = 0) readonly buffer Pairs {{ {S} pairs[]; }};
layout(std430, binding = 1) writeonly buffer Results {{ {S} results[]; }};
void main() {{
    uint p = gl_GlobalInvocationID.x;
    {V} x = {V}(pairs[7u * p], pairs[7u * p + 1u], pairs[7u * p + 2u]);
    {V} c = {V}(pairs[7u * p + 3u], pairs[7u * p + 4u], pairs[7u * p + 5u]);
    {V} w;
    {S} inv_d, rho, alpha;
    shh_light_geometry{fn}(x, c, pairs[7u * p + 6u], w, inv_d, rho, alpha);
    {S} L[{n}];
    {V} grad[{n}];
    {M} hess[{n}];
    shh_light_hessian_{bands}{fn}(w, inv_d, rho, alpha, {S}(1), L, grad, hess);
    for (uint i = 0u; i < {n}u; ++i) {{
        results[13u * ({n}u * p + i)] = L[i];
        for (uint a = 0u; a < 3u; ++a) results[13u * ({n}u * p + i) + 1u + a] = grad[i][a];
        for (uint a = 0u; a < 3u; ++a)
            for (uint b = 0u; b < 3u; ++b) results[13u * ({n}u * p + i) + 4u + 3u * a + b] = hess[i][a][b];
    }}
}}
"""

SHADER_CASES = ("generic", "pole", "alpha_0.49", "alpha_0.19", "far_1e3")


def _shader_reference(bands, precision):
    pairs, refs = [], []
    for name in SHADER_CASES:
        x, y, r = CASES[name]
        if precision == "float":
            x, y = (tuple(float(np.float32(c)) for c in v) for v in (x, y))
            r = float(np.float32(r))
        pairs.append(list(x) + list(y) + [r])
        refs.append(_mp_reference(bands, x, y, r, "hessian"))
    return np.array(pairs), refs


def _check_shader_results(results, refs, bands, precision, what):
    size = bands * bands
    out = np.asarray(results, float).reshape(len(refs), size, 13)
    for (values, grads, hess), got, name in zip(refs, out, SHADER_CASES):
        tol = dict(tol=TOL[precision] * (1 if precision == "double" else 10), per_degree=precision == "double")
        assert_relative_to_scale(got[:, 0], values, bands, what=f"{what} values {name}", **tol)
        assert_relative_to_scale(got[:, 1:4], grads, bands, what=f"{what} grads {name}", **tol)
        assert_relative_to_scale(got[:, 4:].reshape(-1, 9), hess.reshape(-1, 9), bands, what=f"{what} hess {name}", **tol)


@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_glsl_lighting_kernel_runs_on_llvmpipe(precision):
    moderngl = pytest.importorskip("moderngl")
    bands = 4
    dtype = np.float64 if precision == "double" else np.float32
    types = {"float": ("float", "vec3", "mat3", ""), "double": ("double", "dvec3", "dmat3", "_d")}[precision]
    source = (S.GENERATED / "glsl" / f"shh_light_l{bands:02d}{'_double' if precision == 'double' else ''}.glsl").read_text()
    shader = GLSL_LIGHT.format(source=source, S=types[0], V=types[1], M=types[2], fn=types[3], bands=bands,
                               n=bands * bands)
    pairs, refs = _shader_reference(bands, precision)
    ctx = moderngl.create_standalone_context(backend="egl", require=450)
    try:
        program = ctx.compute_shader(shader)
        src = ctx.buffer(np.ascontiguousarray(pairs, dtype=dtype).tobytes())
        dst = ctx.buffer(reserve=len(pairs) * bands * bands * 13 * np.dtype(dtype).itemsize)
        src.bind_to_storage_buffer(0)
        dst.bind_to_storage_buffer(1)
        program.run(len(pairs))
        results = np.frombuffer(dst.read(), dtype=dtype)
    finally:
        ctx.release()
    _check_shader_results(results, refs, bands, precision, "GLSL")


HLSL_LIGHT = """{source}
[[vk::push_constant]] cbuffer Params {{ uint count; }};
[[vk::binding(0)]] StructuredBuffer<{S}> pairs;
[[vk::binding(1)]] RWStructuredBuffer<{S}> results;
[numthreads(1, 1, 1)] void entry(uint3 id : SV_DispatchThreadID) {{
    uint p = id.x;
    if (p >= count) return;
    {V} x = {V}(pairs[7 * p], pairs[7 * p + 1], pairs[7 * p + 2]);
    {V} c = {V}(pairs[7 * p + 3], pairs[7 * p + 4], pairs[7 * p + 5]);
    {V} w;
    {S} inv_d, rho, alpha;
    shh_light_geometry{fn}(x, c, pairs[7 * p + 6], w, inv_d, rho, alpha);
    {S} L[{n}];
    {V} grad[{n}];
    {M} hess[{n}];
    shh_light_hessian_{bands}{fn}(w, inv_d, rho, alpha, ({S})1, L, grad, hess);
    for (uint i = 0; i < {n}; ++i) {{
        results[13 * ({n} * p + i)] = L[i];
        for (uint a = 0; a < 3; ++a) results[13 * ({n} * p + i) + 1 + a] = grad[i][a];
        for (uint a = 0; a < 3; ++a)
            for (uint b = 0; b < 3; ++b) results[13 * ({n} * p + i) + 4 + 3 * a + b] = hess[i][a][b];
    }}
}}
"""


@pytest.mark.parametrize("precision", ["float", "double"])
def test_the_hlsl_lighting_kernel_runs_on_lavapipe(precision):
    import vulkan_support as VK
    bands = 4
    dtype = np.float64 if precision == "double" else np.float32
    types = {"float": ("float", "float3", "float3x3", ""), "double": ("double", "double3", "double3x3", "_d")}[precision]
    include = S.GENERATED / "hlsl" / f"shh_light_l{bands:02d}{'_double' if precision == 'double' else ''}.hlsl"
    source = HLSL_LIGHT.format(source=include.read_text(), S=types[0], V=types[1], M=types[2], fn=types[3], bands=bands,
                               n=bands * bands)
    pairs, refs = _shader_reference(bands, precision)
    spirv = VK.compile_hlsl(source, "entry")
    out = VK.run(spirv, "entry", [np.ascontiguousarray(pairs, dtype=dtype)],
                 len(pairs) * bands * bands * 13 * np.dtype(dtype).itemsize, len(pairs), 1)
    _check_shader_results(out.view(dtype), refs, bands, precision, "HLSL")

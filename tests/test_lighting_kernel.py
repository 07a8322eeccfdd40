"""shh::light_sum (generated/cpp/shh_lighting.hpp): the C++ lighting kernel of spherical lights.

Every expectation is independent of the C++ code under test:

* the mpmath evaluator of derive.spherical_light (30 digits, its own hard-case handling),
  for single lights at every level, including the hard cases of
  tests/test_hard_cases_lights.py (far lights to d/r = 1e12, tangency gaps to 1e-12);
* the NumPy lighting of derive.scene.lighting for many lights with RGB radiance;
* the geometry of inside / on-the-surface pairs (decided exactly in binary), and a run
  without those pairs;
* derive.codegen.lighting.prove: the printed recurrences, constants and expressions equal
  the forms of derive.spherical_light, exactly (SymPy).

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
from derive.scene import lighting as NL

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
                T* v, T* g, T* h, std::size_t* fb) {
    return shh::light_sum<L, T, level, form>(p, n, c, r, rad, m, a, v, g, h, fb);
}

std::size_t call(int level, int form, const T* p, std::size_t n, const T* c, const T* r, const T* rad, std::size_t m,
                 const unsigned char* a, T* v, T* g, T* h, std::size_t* fb) {
    if (level == 0) return run<Level::value, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb);
    if (level == 1) return run<Level::grad, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb);
#ifndef LS_FULL_ONLY
    if (form == 1) return run<Level::hessian, HessianForm::packed>(p, n, c, r, rad, m, a, v, g, h, fb);
    if (form == 2) return run<Level::hessian, HessianForm::diagonal>(p, n, c, r, rad, m, a, v, g, h, fb);
#endif
    if (form != 0) std::exit(5);
    return run<Level::hessian, HessianForm::full>(p, n, c, r, rad, m, a, v, g, h, fb);
}

int main(int argc, char** argv) {
    if (argc != 4) return 2;
    const int level = std::atoi(argv[1]), form = std::atoi(argv[2]), threads = std::atoi(argv[3]);
    std::size_t n, m;
    int has_active;
    if (std::scanf("%zu %zu %d", &n, &m, &has_active) != 3) return 3;
    std::vector<T> pts(3 * n), c(3 * m), r(m), rad(3 * m);
    for (auto* a : {&pts, &c, &r, &rad})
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
            bad[t] = call(level, form, pts.data() + 3 * lo, hi - lo, c.data(), r.data(), rad.data(), m,
                          has_active ? act.data() + lo * m : nullptr, v.data() + lo * 3 * N, g.data() + lo * 3 * N * 3,
                          h.data() + lo * 3 * N * HE, &fb[t]);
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

# (bands, precision): the drivers built; beyond L = 8 only the full Hessian and -O1 (compile time)
DRIVERS = ((1, "double"), (4, "double"), (8, "double"), (16, "double"), (4, "float"), (8, "float"))


def _flags(bands, precision):
    flags = [f"-DLS_BANDS={bands}", f"-DLS_SCALAR={precision}", f"-DSHH_MAX_BANDS={bands}", "-pthread"]
    return flags + (["-O1", "-DLS_FULL_ONLY"] if bands > 8 else [])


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
              threads=1) -> Result:
    """Runs the driver; values (n, 3, B), grads (n, 3, B, 3), hess (n, 3, B, 3, 3) (full), (n, 3, B, 6)
    (packed) or (n, 3, B, 3) (diagonal), B = bands^2."""
    level = Level.parse(level)
    points, centers = np.asarray(points, float).reshape(-1, 3), np.asarray(centers, float).reshape(-1, 3)
    radii, radiance = np.asarray(radii, float).ravel(), np.asarray(radiance, float).reshape(-1, 3)
    n, m = len(points), len(radii)
    lines = [f"{n} {m} {0 if active is None else 1}"]
    lines += [" ".join(repr(float(v)) for v in a.ravel()) for a in (points, centers, radii, radiance)]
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


def test_sixteen_bands_match_mpmath_values_and_their_own_differences(drivers):
    """L = 16: values against mpmath in every case (mpmath's gradient and Hessian at l = 15 take
    a minute to build); gradients and Hessians against fourth-order central differences of the
    values and gradients, h = 1e-3 (d - r) (truncation ~ (h l/(d - r))^4 < 1e-7, rounding
    ~ eps (d - r)/h = 1e-13), except where d - r is too small for a difference step."""
    for name, (x, y, r) in CASES.items():
        d = math.dist(x, y)
        h = 1e-3 * (d - r)
        points = _stencil(x, h)
        got = light_sum(drivers, 16, "double", "hessian", points, [y], [r], [(1.0, 1.0, 1.0)])
        assert got.bad == 0
        ref = _mp_reference(16, x, y, r, "value")
        assert_relative_to_scale(got.values[0, 0], ref[0], 16, TOL["double"], f"values {name}")
        if name not in ("tangent_1e-6", "tangent_1e-12"):
            assert_relative_to_scale(got.grads[0, 0], _central_difference(got.values[:, 0], h), 16, 1e-6,
                                     f"grads {name}")
            assert_relative_to_scale(got.hess[0, 0], _central_difference(got.grads[:, 0], h), 16, 1e-6,
                                     f"hess {name}")
        for level in (Level.VALUE, Level.GRAD):  # the lower levels: the same numbers (to the kernels' rounding)
            low = light_sum(drivers, 16, "double", level, points, [y], [r], [(1.0, 1.0, 1.0)])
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


def _numpy_kernels():
    """The NumPy SH kernels for derive.scene.lighting: its compiled path is this very C++ kernel
    (where shh_kernels is built with it), which would make the comparison circular."""
    try:
        return NL.KernelCalls(backend="numpy")
    except TypeError:   # a lighting module without the compiled path: NumPy only
        return NL.KernelCalls()


def _numpy_sum(points, centers, radii, radiance, bands, level, active=None):
    """derive.scene.lighting.evaluate with the NumPy kernels, one point at a time with its active lights."""
    kernels = _numpy_kernels()
    out = []
    for p in range(len(points)):
        keep = np.ones(len(radii), bool) if active is None else active[p]
        lights = NL.Lights(centers[keep], radii[keep], radiance[keep])
        out.append(NL.evaluate(kernels, lights, points[p:p + 1], bands, level))
    stack = lambda name: None if getattr(out[0], name) is None else np.concatenate([getattr(o, name) for o in out])
    return stack("values"), stack("gradients"), stack("hessians")


@pytest.mark.parametrize("bands", [4, 8])
@pytest.mark.parametrize("masked", [False, True])
def test_many_lights_match_numpy_lighting(drivers, bands, masked):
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
    """The recurrences, constants, tangency polynomials and product-rule factors the header
    prints equal derive.spherical_light's forms for every l < MAX_BANDS, exactly."""
    assert LK.prove(MAX_BANDS) > 300


def _table(text, scalar, name):
    block = re.search(r"struct Degrees<%s> \{(.*?)\n\};" % scalar, text, re.S).group(1)
    body = re.search(r"static constexpr T %s\[\d+\] = \{(.*?)\};" % name, block, re.S).group(1)
    parse = np.float64 if scalar == "double" else np.float32
    return [parse(v.strip().rstrip("f")) for v in body.split(",")]


def test_header_prints_the_derived_constants_correctly_rounded():
    text = HEADER.read_text()
    bands = MAX_BANDS
    exact = {"zonal": [LK.zonal_constant(l) for l in range(bands)],
             "slope": [LK.slope_constant(l) for l in range(bands)],
             "rec_a": [0] + [LK.legendre_recurrence(n)[0] for n in range(1, bands + 1)],
             "rec_b": [0] + [LK.legendre_recurrence(n)[1] for n in range(1, bands + 1)],
             "rec_c": [0] + [LK.derivative_recurrence(n) for n in range(1, bands + 1)]}
    # the values themselves, as spherical_light states them
    assert all(sp.simplify(k - 2 * sp.pi / (2 * l + 1)) == 0 for l, k in enumerate(exact["zonal"]))
    assert all(sp.simplify(k + 2 * sp.pi) == 0 for k in exact["slope"])
    for name, values in exact.items():
        assert _table(text, "double", name) == [float(sp.N(v, 50)) for v in values], name
        assert _table(text, "float", name) == [nearest_float32(sp.sympify(v)) for v in values], name
    assert "Generated by derive.codegen" in text and "DO NOT EDIT BY HAND" in text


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


def test_the_header_is_written_with_the_ssh_kernels_of_every_level():
    from derive.codegen.emit import GenerateOptions
    assert LK.wanted(GenerateOptions(bands=(1, 2, 3, 4)))
    assert not LK.wanted(GenerateOptions(levels=("value", "grad")))
    assert not LK.wanted(GenerateOptions(methods=("scd",)))
    assert not LK.wanted(GenerateOptions(backends=("python",)))
    assert LK.lighting_bands(GenerateOptions(bands=(2, 5))) == 5

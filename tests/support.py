"""Shared by the backend tests: directions, the reference, tolerances, building the C++ harness."""
from __future__ import annotations

import concurrent.futures
import ctypes
import os
import pathlib

import numpy as np

from derive import compile_cache, reference
from derive.codegen.methods import METHODS
from derive.conventions import LEVELS, Level, degrees_of_coefficients

ROOT = pathlib.Path(__file__).resolve().parents[1]
GENERATED = ROOT / "generated"
# what an editable install builds inside generated/ (git ignores it): the kernel libraries that
# pip install compiles into the package's kernels/ folder (setup.py), not emitted code
BUILD_OUTPUTS = ("python/shh_kernels/kernels",)


def generated_files():
    """The emitted files under generated/: no __pycache__, no build outputs."""
    for p in sorted(GENERATED.rglob("*")):
        rel = p.relative_to(GENERATED).as_posix()
        if p.is_file() and "__pycache__" not in p.parts and not any(rel.startswith(b + "/") for b in BUILD_OUTPUTS):
            yield p
BUILD = ROOT / "build" / "tests"
EPS = {"double": np.finfo(np.float64).eps, "float": np.finfo(np.float32).eps}


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def hard_directions() -> np.ndarray:
    """Poles, points 1e-12 .. 1e-3 from them, the equator, the axes, the octant diagonals."""
    rows = [[0, 0, 1], [0, 0, -1]]
    for d in (1e-12, 1e-9, 1e-6, 1e-3):
        for pole in (1, -1):
            rows += [[d, 0, pole], [0, d, pole], [d * 0.6, -d * 0.8, pole]]
    for phi in np.linspace(0, 2 * np.pi, 7, endpoint=False):
        rows.append([np.cos(phi), np.sin(phi), 0])
    rows += [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]
    rows += [[sx, sy, sz] for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)]
    return unit(rows)


def random_directions(n=24, seed=7) -> np.ndarray:
    return unit(np.random.default_rng(seed).normal(size=(n, 3)))


def all_directions() -> np.ndarray:
    return np.concatenate([random_directions(), hard_directions()])


def away_from_poles(xyz, min_sin_theta=1e-3) -> np.ndarray:
    """The directions where SCD is defined: sin(theta) >= min_sin_theta."""
    return xyz[np.hypot(xyz[:, 0], xyz[:, 1]) >= min_sin_theta]


_REFERENCE_CACHE: dict = {}


def reference_for(xyz: np.ndarray, bands: int, condon_shortley=True):
    key = (xyz.tobytes(), bands, condon_shortley)
    if key not in _REFERENCE_CACHE:
        _REFERENCE_CACHE[key] = reference.evaluate(xyz, bands, condon_shortley=condon_shortley)
    return _REFERENCE_CACHE[key]


def band_scale(bands: int) -> np.ndarray:
    """Per coefficient, sqrt((2l+1)/(4 pi)): the size of band l (max |Y_l^0| on the sphere)."""
    l = np.array(degrees_of_coefficients(bands))
    return np.sqrt((2 * l + 1) / (4 * np.pi)), l


def tolerance(kind: str, precision: str, bands: int) -> np.ndarray:
    """Absolute error allowed per coefficient, relative to the magnitude of the quantity.

    A value of band l has size s_l = sqrt((2l+1)/(4 pi)); each derivative brings a factor of
    about l + 1 (a degree-l polynomial).  The recurrence for Q_l^m takes l - m steps, each
    adding a rounding error of a few ulps of terms of size s_l, so the error grows at most
    linearly in l: we allow 8 (l + 1) ulps of the scaled size.  The worst measured error is
    about 2 (l + 1) ulps (double values at L = 16, C++ kernels)."""
    s, l = band_scale(bands)
    order = Level(kind).order
    return 8.0 * (l + 1) * EPS[precision] * s * (l + 1.0) ** order


def assert_close(kind, got, want, precision, bands, what=""):
    tol = tolerance(kind, precision, bands)
    shape = (1, -1) + (1,) * (got.ndim - 2)
    err = np.abs(got.astype(np.float64) - want)
    bad = err > tol.reshape(shape)
    if bad.any():
        idx = np.argwhere(bad)[0]
        raise AssertionError(f"{what} {kind} L={bands} {precision}: error {err[tuple(idx)]:.3e} > "
                             f"{tol[idx[1]]:.3e} at point {idx[0]}, coefficient {idx[1]} (got {got[tuple(idx)]}, "
                             f"want {want[tuple(idx)]})")


def contracted_reference(xyz, coeffs, bands):
    """f = sum_i coeffs[i] Y_i, its gradient and Hessian from the reference, for one channel."""
    y, g, h = reference_for(xyz, bands)
    return y @ coeffs, np.einsum("pia,i->pa", g, coeffs), np.einsum("piab,i->pab", h, coeffs)


def assert_contracted(got, want, coeffs, precision, bands, length=1.0, what=""):
    """A contracted kernel's outputs (one channel) at inputs of ``length`` against the reference:
    each derivative order k scaled back by length**k; bound: 2 sum_i |c_i| tolerance_i."""
    for k, (kind, g, w) in enumerate(zip(LEVELS, got, want)):
        tol = 2 * np.abs(coeffs) @ tolerance(kind, precision, bands)
        err = np.abs(g[:, 0] * length ** k - w)
        assert (err <= tol).all(), (what, kind, err.max(), tol)


# --- the C++ harness -----------------------------------------------------------

CXXFLAGS = ["-std=c++17", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def method_flags(method: str) -> list[str]:
    """How tests/cpp/harness.cpp picks a method: its header and namespace (SHH_HEADER, SHH_NS)."""
    m = METHODS[method]
    return [f'-DSHH_HEADER="{m.cpp_header}"', f"-DSHH_NS={m.cpp_namespace}"]


# The entries harness (normalising, blocked and contracted entry points) instantiates many more
# kernels; -O1 compiles it about 8x faster than -O2 (an L = 16 Hessian block entry: 10 s against
# 85 s) and changes no result (no fast-math either way).
# Beyond L = 8 only the double Hessian of the two normalising block entries (plain and contracted).
def entries_flags(bands: int) -> tuple:
    if bands <= 8:
        return ("-O1", "-DSHH_HARNESS_ENTRIES")
    return ("-O1", "-DSHH_HARNESS_ENTRIES", "-DSHH_HARNESS_ENTRY_LEVELS=4", "-DSHH_HARNESS_ENTRY_KINDS=20",
            "-DSHH_HARNESS_ENTRY_DOUBLE_ONLY")


# Above L = 8 the harness compiles the gradient and Hessian kernels with their degree blocks
# outlined (SHH_OUTLINE_FROM_LEVEL, shh_runtime.hpp), at -O1: the same expressions in the same
# order, and no fast-math at any level, so the same results, in a fraction of GCC's time (the
# L = 16 harness at -O2: 55 s outlined, over 5 minutes inlined). L <= 8 and every value kernel
# are tested inlined, as users compile them.
OUTLINE_ABOVE_BANDS = 8


def outline_flags(bands: int) -> list[str]:
    return ["-O1", "-DSHH_OUTLINE_FROM_LEVEL=1"] if bands > OUTLINE_ABOVE_BANDS else []


def build_harness(bands: int, extra_flags=(), tag="o2", method="ssh") -> pathlib.Path:
    """Compile tests/cpp/harness.cpp for one band count into a shared library (cached by content);
    SHH_MAX_BANDS keeps the bands above it out of the translation unit."""
    flags = (CXXFLAGS + method_flags(method) + outline_flags(bands) + list(extra_flags) +
             [f"-I{GENERATED / 'cpp'}", f"-DSHH_MAX_BANDS={bands}", f"-DSHH_HARNESS_LMIN={bands}",
              f"-DSHH_HARNESS_LMAX={bands}"])
    return compile_cache.build([ROOT / "tests" / "cpp" / "harness.cpp"], flags, kind="shared", cache_dir=BUILD,
                               name=f"harness-{method}-{tag}-L{bands:02d}")


def build_program(source, extra_flags=(), name=None) -> pathlib.Path:
    """Compile one C++ program against the generated headers (cached by content)."""
    flags = CXXFLAGS + list(extra_flags) + [f"-I{GENERATED / 'cpp'}"]
    return compile_cache.build([source], flags, cache_dir=BUILD, name=name)


def build_all(bands_list, extra_flags=(), tag="o2", method="ssh", entries=False) -> dict[int, pathlib.Path]:
    # Largest first: the L = 16 unit dominates; two workers use the machine's two cores.
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 2)) as pool:
        futures = {b: pool.submit(build_harness, b, tuple(extra_flags) + (entries_flags(b) if entries else ()),
                                  tag + ("-entries" if entries else ""), method)
                   for b in sorted(bands_list, reverse=True)}
        return {b: f.result() for b, f in sorted(futures.items())}


class CppKernels:
    """ctypes front end of a harness library."""

    def __init__(self, path):
        self.lib = ctypes.CDLL(str(path))

    def __call__(self, bands, level, xyz, precision="double"):
        dtype = np.float64 if precision == "double" else np.float32
        ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        fn = getattr(self.lib, f"shh_eval_{precision}")
        xyz = np.ascontiguousarray(xyz, dtype=dtype)
        n, size = len(xyz), bands * bands
        ylm = np.zeros((n, size), dtype)
        grad = np.zeros((n, size, 3), dtype)
        hess = np.zeros((n, size, 3, 3), dtype)
        ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctype))
        rc = fn(bands, LEVELS.index(level), ptr(xyz), ctypes.c_size_t(n), ptr(ylm), ptr(grad), ptr(hess))
        assert rc == 0, f"harness has no kernel for L = {bands}"
        return (ylm, grad, hess)[:Level(level).order + 1]

    ENTRIES = {"normalized": 0, "block": 1, "normalized_block": 2, "contract": 3, "contract_normalized_block": 4}
    CHANNELS = 3

    def entry(self, name, bands, level, xyz, precision="double", coeffs=None):
        """Another entry point (see harness.cpp): (outputs in AoS layout, invalid rows reported)."""
        dtype = np.float64 if precision == "double" else np.float32
        ctype = ctypes.c_double if precision == "double" else ctypes.c_float
        fn = getattr(self.lib, f"shh_entry_{precision}")
        fn.restype = ctypes.c_long
        xyz = np.ascontiguousarray(xyz, dtype=dtype)
        n, size = len(xyz), bands * bands
        k = self.CHANNELS if name.startswith("contract") else size
        out = (np.zeros((n, k), dtype), np.zeros((n, k, 3), dtype), np.zeros((n, k, 3, 3), dtype))
        c = np.ascontiguousarray(np.zeros((self.CHANNELS, size)) if coeffs is None else coeffs, dtype=dtype)
        ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctype))
        bad = fn(bands, LEVELS.index(level), self.ENTRIES[name], ptr(xyz), ctypes.c_size_t(n), ptr(c),
                 *(ptr(a) for a in out))
        assert bad != -1, f"harness has no kernel for L = {bands}"
        assert bad != -2, f"harness built without the {level} entries (see entries_flags)"
        return out[:LEVELS.index(level) + 1], bad

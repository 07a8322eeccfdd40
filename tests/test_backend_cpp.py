"""C++ backend: compiled with -Wall -Wextra -Werror -pedantic, run through ctypes, checked
against the high-precision reference at every L to 8 and at 16, every level, float and double.
L = 9-15 run through the compiled binding (tests/test_backend_python.py, both precisions, every
level): the same headers, whose degree blocks are the same at every L, so a harness per L there
bought minutes of compiling and no code that L = 16 does not run."""
import subprocess

import numpy as np
import pytest

import support as S
from derive.conventions import MAX_BANDS

BANDS = list(range(1, 9)) + [MAX_BANDS]
# the band counts whose harness is built here at the default flags (-O2 inlined, as users compile
# them); the others share the entry-point harnesses of tests/test_hard_cases.py (the same kernels
# at -O1, the compile cache builds each once)
PLAIN_BANDS = (6, 7, 8)


@pytest.fixture(scope="module")
def libs():
    entries = [b for b in BANDS if b not in PLAIN_BANDS]
    built = {**S.build_all(PLAIN_BANDS), **S.build_all(entries, entries=True)}
    return {b: S.CppKernels(p) for b, p in sorted(built.items())}


def directions(precision):
    xyz = S.all_directions()
    # float kernels see float inputs: the reference is taken at the rounded direction
    return S.unit(xyz.astype(np.float32).astype(np.float64)) if precision == "float" else xyz


@pytest.mark.parametrize("bands", BANDS)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_cpp_matches_reference(libs, bands, precision):
    xyz = directions(precision)
    ref = S.reference_for(xyz, bands)
    for level in S.LEVELS:
        got = libs[bands](bands, level, xyz, precision)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, precision, bands, what=f"C++ {level}-level")


@pytest.mark.parametrize("bands", [2, 5, 8, 16])
def test_cpp_unit_sphere_invariants(libs, bands):
    xyz = S.all_directions()
    y, g, h = libs[bands](bands, "hessian", xyz, "double")
    s, l = S.band_scale(bands)
    tol = 16 * (l + 1) ** 3 * S.EPS["double"] * s  # Hessian-sized quantities
    np.testing.assert_array_equal(h, np.swapaxes(h, -1, -2))
    assert (np.abs(np.einsum("pia,pa->pi", g, xyz)) <= tol).all()
    assert (np.abs(np.einsum("piab,pb->pia", h, xyz) + g) <= tol[None, :, None]).all()
    assert (np.abs(np.trace(h, axis1=-2, axis2=-1) + l * (l + 1) * y) <= tol).all()


def _compile_and_run(source, flags, name):
    exe = S.build_program(S.ROOT / "tests" / "cpp" / source, flags, name)
    return subprocess.run([str(exe)], capture_output=True, text=True)


def test_cpp_under_address_and_undefined_sanitizers():
    # -O1, as AddressSanitizer's documentation advises: 30 s to compile here, against 49 s at -O2
    r = _compile_and_run("sanitize_main.cpp",
                         ["-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"],
                         "sanitize")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr
    assert r.stdout.count("0 violations") == 6, r.stdout


def test_glm_overload_with_the_supplement_signature():
    r = _compile_and_run("glm_main.cpp", [], "glm")
    assert r.returncode == 0, r.stderr
    rows = np.array([[float(v) for v in line.split()] for line in r.stdout.splitlines()])
    xyz = S.unit(np.array([[0.36, 0.48, 0.8]], dtype=np.float32).astype(np.float64))
    y, g, h = S.reference_for(xyz, 4)
    S.assert_close("value", rows[None, :, 0], y, "float", 4, "glm")
    S.assert_close("grad", rows[None, :, 1:4], g, "float", 4, "glm")
    S.assert_close("hessian", rows[None, :, 4:].reshape(1, 16, 3, 3), h, "float", 4, "glm")


def test_a_missing_band_count_is_a_compile_error(tmp_path):
    cmd = ["g++", "-std=c++17", "-fsyntax-only", f"-I{S.GENERATED / 'cpp'}",
           str(S.ROOT / "tests" / "cpp" / "missing_kernel.cpp")]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode != 0 and "L must be 1 .. 16 for the ssh method" in r.stderr


# SSE2 (the default build) and the build machine's widest vectors; with the default row
# buffer (L <= 5 transposed whole) and with none (a degree at a time through the ring of 2L - 1
# slots, which wraps at L = 5). L <= 5 at -O1 keeps the three builds short; the layout code is the
# same for every L (the L = 16 rows are checked against the reference by test_hard_cases).
# (With SIMD off the AoS entries are the per-point ones.)
AOS_BUILDS = [([], "sse2"), (["-march=native"], "native"),
              (["-march=native", "-DSHH_ROW_BUFFER_BYTES=0"], "native-ring")]


@pytest.mark.parametrize("flags, tag", AOS_BUILDS, ids=[t for _, t in AOS_BUILDS])
def test_aos_batch_rows_equal_the_blocked_layout_bit_for_bit(flags, tag):
    r = _compile_and_run("aos_rows.cpp", ["-O1", "-ffp-contract=off"] + flags, f"aos-rows-{tag}")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count(" 0 mismatches") == 8 and "violations: 0" in r.stdout, r.stdout

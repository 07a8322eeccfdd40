"""The benchmark's support code: test directions, error metrics, the Python peers against the
mpmath reference, and the machine probe."""
import math
import shutil

import numpy as np
import pytest

from derive.bench import accuracy as A
from derive.bench import peers as P

BANDS = 5


# --- directions ---------------------------------------------------------------------

def test_hard_directions_are_unit_deterministic_and_cover_the_cases():
    names, xyz = A.hard_directions()
    names2, xyz2 = A.hard_directions()
    assert names == names2 and np.array_equal(xyz, xyz2)
    assert xyz.dtype == np.float64 and xyz.shape == (len(names), 3) and 40 <= len(names) <= 60
    assert len(set(names)) == len(names)
    np.testing.assert_allclose(np.linalg.norm(xyz, axis=1), 1.0, rtol=0, atol=2e-16)
    rows = [tuple(r) for r in xyz]
    assert (0.0, 0.0, 1.0) in rows and (0.0, 0.0, -1.0) in rows  # exact poles
    rho = np.hypot(xyz[:, 0], xyz[:, 1])
    for eps in (1e-15, 1e-12, 1e-9, 1e-6, 1e-3):
        for sign in (1.0, -1.0):
            near = (np.abs(rho - eps) <= 1e-15 * eps) & (np.sign(xyz[:, 2]) == sign)
            on_x = near & (xyz[:, 1] == 0) & (xyz[:, 0] == eps)
            rotated = near & (xyz[:, 1] != 0)
            assert on_x.sum() == 1 and rotated.sum() == 1, (eps, sign)
            np.testing.assert_allclose(np.abs(xyz[near, 2]), math.sqrt(1 - eps * eps), rtol=1e-16)
    equator = xyz[xyz[:, 2] == 0]
    assert len(equator) >= 8
    for axis in np.eye(3):
        for s in (1.0, -1.0):
            assert tuple(s * axis) in rows
    diag = xyz[np.all(np.isclose(np.abs(xyz), 1 / math.sqrt(3), rtol=0, atol=1e-15), axis=1)]
    assert len({tuple(np.sign(r)) for r in diag}) == 8


def test_random_directions_seeded_unit():
    a, b, c = A.random_directions(50, 1), A.random_directions(50, 1), A.random_directions(50, 2)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-15)


# --- the reference and the metrics --------------------------------------------------

def test_reference_cached_and_sliced():
    xyz = A.random_directions(3, 11)
    big = A.reference(xyz, 4)
    assert A.reference(xyz, 4)[0] is big[0] or np.shares_memory(A.reference(xyz, 4)[0], big[0])
    small = A.reference(xyz, 2)
    for s, b in zip(small, A.slice_bands(big, 2)):
        assert np.array_equal(s, b)
    assert [a.shape for a in small] == [(3, 4), (3, 4, 3), (3, 4, 3, 3)]
    with pytest.raises(ValueError):
        A.slice_bands(small, 3)


def test_errors_zero_for_identical_input():
    xyz = A.random_directions(4, 3)
    ref = A.reference(xyz, 3)
    e = A.errors(tuple(a.copy() for a in ref), ref, "hessian")
    for key in ("max_abs_err", "rms_abs_err", "max_rel_err", "rms_rel_err"):
        assert e[key] == 0.0
    assert e["n_nonfinite"] == 0 and e["n_entries"] == sum(a.size for a in ref)
    assert set(A.KINDS) <= set(e) and e["grad"]["max_rel"] == 0.0


def test_errors_known_relative_error():
    ref = (np.array([[0.5, 0.1, -0.4, 0.2]]),)  # L = 2: band 0 = [0.5], band 1 = [0.1, -0.4, 0.2]
    got = (ref[0].copy(),)
    got[0][0, 1] += 0.04  # band-1 scale is 0.4 -> relative error 0.1
    e = A.errors(got, ref, "value")
    assert e["max_abs_err"] == pytest.approx(0.04, rel=1e-12)
    assert e["max_rel_err"] == pytest.approx(0.1, rel=1e-12)
    assert e["rms_abs_err"] == pytest.approx(0.04 / 2, rel=1e-12)  # one of four entries
    assert e["rms_rel_err"] == pytest.approx(0.1 / 2, rel=1e-12)
    assert e["value"]["max_rel"] == pytest.approx(0.1, rel=1e-12)
    assert e["worst"] == {"kind": "value", "point": 0, "index": 1, "component": []}
    # gradients: scale is the band's max over m and components, per point
    g_ref = np.zeros((2, 4, 3))
    g_ref[:, 1:, :] = [[1.0, -2.0, 0.5]] * 3
    g_ref[1] *= 10
    g_got = g_ref.copy()
    g_got[1, 3, 2] += 0.2  # point 1's band-1 scale is 20 -> 0.01
    e = A.errors((np.ones((2, 4)), g_got), (np.ones((2, 4)), g_ref), "grad")
    assert e["grad"]["max_rel"] == pytest.approx(0.01, rel=1e-12) and e["value"]["max_rel"] == 0.0
    assert e["max_abs_err"] == pytest.approx(0.2, rel=1e-12)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_errors_nonfinite_is_inf(bad):
    xyz = A.random_directions(3, 4)
    ref = A.reference(xyz, 3)
    got = [a.copy() for a in ref]
    got[2][1, 5, 0, 2] = bad
    got[2][2, 0, 1, 1] = bad
    e = A.errors(tuple(got), ref, "hessian")
    assert e["n_nonfinite"] == 2 and e["hessian"]["n_nonfinite"] == 2
    for key in ("max_abs_err", "rms_abs_err", "max_rel_err", "rms_rel_err"):
        assert e[key] == math.inf
    assert e["hessian"]["max_rel"] == math.inf and e["value"]["max_rel"] == 0.0
    assert e["worst"]["kind"] == "hessian" and e["worst"]["point"] == 1
    # a value-level comparison does not look at the Hessians
    assert A.errors(tuple(got), ref, "value")["max_abs_err"] == 0.0


# --- the Python peers ---------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(P.PYTHON_METHODS))
@pytest.mark.parametrize("level", A.LEVELS)
def test_python_peers_agree_with_reference(name, level):
    if name == "sphericart-python":
        pytest.importorskip("sphericart")
    xyz = A.random_directions(20, 12)
    if name == "scipy":
        xyz = xyz[np.hypot(xyz[:, 0], xyz[:, 1]) > 0.05]
    got = P.PYTHON_METHODS[name](xyz, BANDS, level)
    n = A.LEVELS.index(level) + 1
    assert len(got) == n
    ref = A.reference(xyz, BANDS)
    for g, r in zip(got, ref):
        assert g.shape == r.shape and g.dtype == np.float64
    e = A.errors(got, ref, level)
    assert e["n_nonfinite"] == 0
    assert e["max_rel_err"] < 1e-10, e


def test_scipy_nan_at_exact_poles_finite_near():
    names, xyz = A.hard_directions()
    v, g, h = P.scipy_sph_harm(xyz, 3, "hessian")
    pole = np.hypot(xyz[:, 0], xyz[:, 1]) == 0
    assert pole.sum() == 4  # the two poles and the +z / -z axes
    assert np.isfinite(v).all()
    assert np.isnan(g[pole]).all() and np.isnan(h[pole]).all()
    assert np.isfinite(g[~pole]).all() and np.isfinite(h[~pole]).all()


def test_sphericart_unconverted_is_sphericart_convention():
    pytest.importorskip("sphericart")
    xyz = A.random_directions(5, 2)
    v, g, h = P.sphericart_python(xyz, 3, "hessian", convert=False)
    assert g.shape == (5, 3, 9) and h.shape == (5, 3, 3, 9)
    ours = P.sphericart_python(xyz, 3, "hessian")
    sign = np.array([(-1.0) ** abs(m) for l in range(3) for m in range(-l, l + 1)])
    np.testing.assert_array_equal(np.moveaxis(g, 1, 2) * sign[:, None], ours[1])


def test_sphericart_cpp_paths():
    pytest.importorskip("sphericart")
    paths = P.sphericart_cpp_paths()
    assert paths["libname"] == "sphericart"
    import pathlib
    assert (pathlib.Path(paths["include"]) / "sphericart.hpp").is_file()
    assert (pathlib.Path(paths["lib"]) / "libsphericart.so").is_file()


def test_time_python_positive():
    t = P.time_python(P.numpy_shh, A.random_directions(64, 1), 4, "grad", 3)
    assert math.isfinite(t) and t > 0


# --- the machine probe --------------------------------------------------------------

@pytest.mark.skipif(shutil.which("g++") is None, reason="g++ not installed")
def test_machine_measure_positive_finite(tmp_path):
    from derive import machine
    m = machine.measure(tmp_path, stream_bytes=64 << 20, reps=3)
    numbers = [m["flops_per_ns"][p] for p in ("double", "float")]
    numbers += [m["fp_instr_slots_per_ns"][p] for p in ("double", "float")]
    numbers += [m["write_bytes_per_ns"][b][t] for b in ("cache", "stream") for t in ("one_thread", "all_threads")]
    assert all(math.isfinite(x) and x > 0 for x in numbers), m
    for p in ("double", "float"):
        assert m["flops_per_ns"][p] == pytest.approx(2 * m["fp_instr_slots_per_ns"][p], rel=1e-4)
    assert m["threads"] >= 1 and "scalar" in m["fma_by_width"]

"""The compiled path of shh_kernels (extension shh_native, shh_kernels.native): what the NumPy
path does not have. Memory (zero copy, out=, copies of awkward inputs, refusal of awkward
outputs), threads and the GIL, both Condon-Shortley conventions, kernels compiled on first use,
and the NumPy fallback. The reference checks of both paths are in test_backend_python.py and
test_hard_cases.py."""
import pathlib
import threading
import time
import warnings

import numpy as np
import pytest
import shh_kernels
from shh_kernels import native

import support as S
from derive.conventions import PACKED_HESSIAN

pytestmark = pytest.mark.skipif(not native.available(), reason=f"shh_native not built: {native.IMPORT_ERROR}")

ENTRIES = ("sh", "sh_grad", "sh_hessian")


def call(name, xyz, bands, **kw):
    result = getattr(shh_kernels, name)(xyz, bands, **kw)
    return result if isinstance(result, tuple) else (result,)


def test_native_is_the_default_and_every_band_is_built_at_install():
    """pip install compiled every band count and level into shh_kernels/kernels; a first call loads
    its library (the extension opens it), and no compile happens."""
    from shh_kernels import _native_build
    assert set(native.INSTALL_BANDS) == set(range(1, 17))
    expected = {f"{part.name}.so" for bands in native.INSTALL_BANDS for part in _native_build.parts(bands)}
    assert len(expected) == 8 + 8 * 4     # one library per band count to L = 8, four beyond
    assert {p.name for p in native.library_dir().glob("*.so")} == expected    # nothing stale beside them
    for bands in native.INSTALL_BANDS:
        for level in (0, 1, 2, _native_build.LIGHTING):    # each level's library is one of the band's
            assert _native_build.part_for(bands, level) in _native_build.parts(bands), (bands, level)
    for bands in (1, 8, 9, 16):
        for slot in native.SLOTS.values():
            for dtype in (np.float64, np.float32):
                native.ensure(bands, slot, dtype)
                assert native._extension.available(bands, slot, dtype == np.float64)
    assert all(pathlib.Path(path).parent == native.library_dir() for path in native._libraries.values())
    xyz = S.random_directions(40)
    for name in ENTRIES:
        for a, b in zip(call(name, xyz, 5), call(name, xyz, 5, backend="native")):
            np.testing.assert_array_equal(a, b)


def test_the_makefile_s_ahead_compile_fills_the_cache_entries_the_install_takes(monkeypatch):
    """_native_build.py run as a script (the Makefile, while pip fetches) compiles what setup.py
    asks the compile cache for: the same parts, the same keys, so the install compiles nothing."""
    from shh_kernels import _compile_cache, _native_build as nb
    monkeypatch.chdir(S.ROOT)
    assert nb.checkout_parts() == [part for bands in range(16, 0, -1) for part in nb.parts(bands)]
    before = set(_compile_cache.default_cache_dir().glob("shh_native_l01-*.so"))
    path = nb.compile_library(_compile_cache, nb.Part(1))
    assert path in before, "the install's library is not under the key the ahead compile uses"
    assert path.read_bytes() == (native.library_dir() / "shh_native_l01.so").read_bytes()


def test_only_the_long_parts_beyond_eight_bands_are_outlined():
    from shh_kernels import _native_build as nb
    env = {nb.FLAGS_ENV: "-O2 -mavx2"}
    assert nb.flags(nb.Part(8), env) == ["-O2", "-mavx2"]
    for level in (0, 1):
        assert nb.flags(nb.Part(9, level), env) == ["-O2", "-mavx2"]
    for level in (2, nb.LIGHTING):
        assert nb.flags(nb.Part(16, level), env) == ["-O2", "-mavx2", "-DSHH_OUTLINE_FROM_LEVEL=2"]
    assert nb.flags(nb.Part(3), {}) == ["-O3", "-march=native"]
    whole, level2 = (nb.command_flags(p, [], "inc", "src") for p in (nb.Part(8), nb.Part(9, 2)))
    assert not any(f.startswith("-DSHH_NATIVE_LEVEL") for f in whole) and "-DSHH_NATIVE_LEVEL=2" in level2


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_threads_give_the_same_bits(dtype):
    xyz = S.random_directions(1000, seed=3).astype(dtype)   # not a multiple of the 64-point grain
    for name in ENTRIES:
        one = call(name, xyz, 6)
        for threads in (0, 2, 3, 7):
            for a, b in zip(one, call(name, xyz, 6, threads=threads)):
                np.testing.assert_array_equal(a, b)
    coeffs = np.random.default_rng(1).normal(size=(3, 36))
    one = shh_kernels.sh_hessian_contract(xyz, coeffs)
    for a, b in zip(one, shh_kernels.sh_hessian_contract(xyz, coeffs, threads=3)):
        np.testing.assert_array_equal(a, b)


def test_packed_is_the_full_upper_triangle_bit_for_bit():
    xyz = S.all_directions()
    rows, cols = zip(*PACKED_HESSIAN)
    for normalize, scale in ((False, 1.0), (True, 3.0)):
        full = shh_kernels.sh_hessian(xyz * scale, 7, normalize=normalize)
        packed = shh_kernels.sh_hessian(xyz * scale, 7, normalize=normalize, packed=True)
        assert packed[2].shape == (len(xyz), 49, 6)
        np.testing.assert_array_equal(packed[0], full[0])
        np.testing.assert_array_equal(packed[1], full[1])
        np.testing.assert_array_equal(packed[2], full[2][..., rows, cols])


@pytest.mark.parametrize("bands", [1, 2, 5, 8])
def test_both_condon_shortley_conventions_match_the_reference(bands):
    xyz = S.all_directions()
    ref = S.reference_for(xyz, bands, condon_shortley=False)
    for backend in ("native", "numpy"):
        got = shh_kernels.sh_hessian(xyz, bands, condon_shortley=False, backend=backend)
        for kind, g, r in zip(S.LEVELS, got, ref):
            S.assert_close(kind, g, r, "double", bands, what=f"{backend} without Condon-Shortley")
    coeffs = np.random.default_rng(bands).normal(size=bands * bands)
    want = (ref[0] @ coeffs, np.einsum("pia,i->pa", ref[1], coeffs), np.einsum("piab,i->pab", ref[2], coeffs))
    for backend in ("native", "numpy"):
        got = shh_kernels.sh_hessian_contract(xyz, coeffs, condon_shortley=False, backend=backend)
        S.assert_contracted([g[:, None] for g in got], want, coeffs, "double", bands, what=backend)


def test_out_arrays_are_written_in_place():
    xyz = S.random_directions(100)
    out = (np.empty((100, 16)), np.empty((100, 16, 3)), np.empty((100, 16, 6)))
    got = shh_kernels.sh_hessian(xyz, 4, packed=True, out=out)
    assert all(g is o for g, o in zip(got, out))
    for a, b in zip(got, shh_kernels.sh_hessian(xyz, 4, packed=True)):
        np.testing.assert_array_equal(a, b)
    single = np.empty((100, 16), np.float32)
    assert shh_kernels.sh(xyz.astype(np.float32), 4, out=single) is single
    f = (np.empty((100, 2)),)
    assert shh_kernels.sh_contract(xyz, np.ones((2, 16)), out=f[0]) is f[0]
    # the NumPy path honours out= too
    out2 = tuple(np.empty_like(a) for a in out)
    got2 = shh_kernels.sh_hessian(xyz, 4, packed=True, out=out2, backend="numpy")
    assert all(g is o for g, o in zip(got2, out2))


def test_awkward_inputs_are_copied_and_give_the_same_numbers():
    xyz = S.random_directions(50)
    want = shh_kernels.sh_grad(xyz, 4)
    strided = np.asfortranarray(xyz)                     # not C-contiguous
    read_only = xyz.copy()
    read_only.flags.writeable = False                    # read in place: inputs are only read
    raw = np.zeros(xyz.nbytes + 1, np.uint8)             # misaligned by one byte
    misaligned = np.frombuffer(raw.data, dtype=np.float64, count=xyz.size, offset=1).reshape(xyz.shape)
    misaligned[...] = xyz
    assert not misaligned.flags.aligned
    swapped = xyz.astype(">f8")                          # byte-swapped
    for given in (strided, read_only, misaligned, swapped, xyz.tolist()):
        for a, b in zip(shh_kernels.sh_grad(given, 4), want):
            np.testing.assert_array_equal(a, b)
    assert native.points(read_only) is read_only         # zero copy when nothing is awkward


def test_bad_inputs_are_named():
    xyz = S.random_directions(10)
    with pytest.raises(TypeError, match="xyz must be float32 or float64.*complex128"):
        shh_kernels.sh(xyz.astype(complex), 3)
    with pytest.raises(TypeError, match="dtype object"):
        shh_kernels.sh(np.array([[0, 0, 1], [0, 1, None]], dtype=object), 3)
    with pytest.raises(ValueError, match=r"shape \(N, 3\), got \(10, 3, 1\)"):
        shh_kernels.sh(xyz[..., None], 3)
    with pytest.raises(ValueError, match="bands must be one of"):
        shh_kernels.sh(xyz, 0)
    with pytest.raises(ValueError, match="threads must be an integer >= 0"):
        shh_kernels.sh(xyz, 3, threads=-1)
    with pytest.raises(ValueError, match="threads=2: the NumPy kernels run on one thread"):
        shh_kernels.sh(xyz, 3, threads=2, backend="numpy")
    with pytest.raises(ValueError, match="backend must be one of"):
        shh_kernels.sh(xyz, 3, backend="cuda")
    with pytest.raises(ValueError, match=r"rows \[0, 1, 2, 3, 4, 5, 6, 7, 8, 9\] are not unit vectors"):
        shh_kernels.sh(2 * xyz, 3)
    with pytest.raises(TypeError, match="coeffs must be real numbers"):
        shh_kernels.sh_contract(xyz, np.ones(9, complex))


def test_bad_out_arrays_are_refused_and_named():
    xyz = S.random_directions(10)
    good = (np.empty((10, 9)), np.empty((10, 9, 3)))
    cases = [
        ((good[0],), TypeError, r"out must be a tuple of 2 arrays \(ylm, grad\)"),
        ((good[0], np.empty((10, 9, 3), np.float32)), TypeError, "out grad must have the dtype of xyz"),
        ((good[0], np.empty((10, 9, 4))), ValueError, r"out grad must have shape \(10, 9, 3\)"),
        ((good[0], np.empty((10, 3, 9)).transpose(0, 2, 1)), ValueError, "out grad must be C-contiguous"),
        ((good[0], [[0.0]]), TypeError, "out grad must be a NumPy array"),
    ]
    shared = np.empty(270)
    cases.append(((shared[:90].reshape(10, 9), shared.reshape(10, 9, 3)), ValueError, "the out arrays overlap"))
    read_only = np.empty((10, 9, 3))
    read_only.flags.writeable = False
    cases.append(((good[0], read_only), ValueError, "out grad must be writable"))
    for out, error, message in cases:
        with pytest.raises(error, match=message):
            shh_kernels.sh_grad(xyz, 3, out=out)
    whole = np.tile([0.0, 0.0, 1.0], 10)                 # ten unit rows; out would be their first ten numbers
    with pytest.raises(ValueError, match="out ylm overlaps xyz"):
        shh_kernels.sh(whole.reshape(10, 3), 1, out=whole[:10].reshape(10, 1))


def test_the_compiled_call_checks_every_argument_itself():
    """shh_native trusts no caller: a direct call with a wrong argument is the public API's error, not
    a stray write (the checks are in the compiled call; shh_kernels.native words them)."""
    xyz = S.random_directions(10)
    with pytest.raises(ValueError, match=r"out ylm must have shape \(10, 9\), got \(10, 8\)"):
        native._extension.evaluate(xyz, 3, 0, False, False, 1, np.empty((10, 8)))
    with pytest.raises(TypeError, match="out must be a tuple of 2 arrays"):
        native._extension.evaluate(xyz, 3, 1, False, False, 1, np.empty((10, 9)))
    with pytest.raises(TypeError, match="float32 or float64"):
        native._extension.evaluate(xyz.astype(np.complex128), 3, 0, False, False, 1, None)
    with pytest.raises(ValueError, match="bands must be one of"):
        native._extension.evaluate(xyz, 0, 0, False, False, 1, None)
    with pytest.raises(ValueError, match="threads must be an integer >= 0"):
        native._extension.evaluate(xyz, 3, 0, False, False, -1, None)
    with pytest.raises(ValueError, match="coeffs contain NaN or Inf"):
        native._extension.contract(xyz, np.full(9, np.nan), 0, False, False, 1, None)
    with pytest.raises(ValueError, match="no kernel slot"):
        native._extension.evaluate(xyz, 3, 7, False, False, 1, None)
    # NumPy integers are accepted where Python ints are, as before
    np.testing.assert_array_equal(native._extension.evaluate(xyz, np.int64(3), 0, False, False, np.int32(1), None)[0],
                                  shh_kernels.sh(xyz, 3))


def test_a_refused_row_leaves_the_callers_out_untouched():
    xyz = S.random_directions(100)
    xyz[57] = np.nan
    for normalize in (False, True):
        out = np.full((100, 16), 7.0)
        with pytest.raises(ValueError, match=r"xyz rows \[57\] are zero, NaN or Inf"):
            shh_kernels.sh(xyz, 4, normalize=normalize, out=out)
        assert (out == 7.0).all()
        with pytest.raises(ValueError, match=r"xyz rows \[57\] are zero, NaN or Inf"):
            shh_kernels.sh(xyz, 4, normalize=normalize)      # new outputs: the kernels' own count finds it


def test_the_gil_is_released_while_the_kernels_run():
    """A Python thread keeps running while another is inside a long native call: the largest
    pause it sees is far below the call's duration (it would be the whole call with the GIL held)."""
    xyz = S.random_directions(200_000, seed=5)
    start = time.perf_counter()
    shh_kernels.sh_hessian(xyz, 8)
    duration = time.perf_counter() - start
    worker = threading.Thread(target=shh_kernels.sh_hessian, args=(xyz, 8))
    worker.start()
    last, largest_pause = time.perf_counter(), 0.0
    while worker.is_alive():
        now = time.perf_counter()
        largest_pause, last = max(largest_pause, now - last), now
    worker.join()
    assert duration > 0.05, duration
    assert largest_pause < 0.5 * duration, (largest_pause, duration)


FIRST_USE = """
import pathlib, sys
import numpy as np
import shh_kernels
from shh_kernels import native
native.library_dir = lambda: pathlib.Path(sys.argv[1])      # as if pip install had compiled nothing
xyz = np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]])
print(repr(shh_kernels.sh(xyz, 9).tolist()))
print(list(native._libraries.values()))
"""


def test_a_library_missing_from_the_install_is_compiled_on_first_use(tmp_path):
    """A checkout regenerated after its install lacks libraries: the first call compiles the one it
    needs into the compile cache (at the users' default flags) and loads it; a second process finds
    it there and compiles nothing."""
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k not in (native.LAZY_FLAGS_ENV, native.FLAGS_ENV)}
    env["SHH_CACHE_DIR"] = str(tmp_path / "cache")
    empty = tmp_path / "no-libraries"
    empty.mkdir()
    runs = [subprocess.run([sys.executable, "-c", FIRST_USE, str(empty)], capture_output=True, text=True, env=env)
            for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert "compiling the native sh kernels of L = 9 once" in runs[0].stderr
    assert "compiling" not in runs[1].stderr
    built = sorted((tmp_path / "cache").glob("shh_native_l09_level0-*.so"))
    assert len(built) == 1 and runs[0].stdout.splitlines()[1] == repr([str(built[0])])
    assert runs[0].stdout.splitlines()[0] == repr(shh_kernels.sh(np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0]]), 9).tolist())


def test_without_the_extension_numpy_runs_with_a_warning(monkeypatch):
    xyz = S.random_directions(20)
    want = shh_kernels.sh_grad(xyz, 3, backend="numpy")
    monkeypatch.setattr(native, "_extension", None)
    monkeypatch.setattr(native, "IMPORT_ERROR", ImportError("no shh_native here"))
    monkeypatch.setattr(shh_kernels, "_warned", [])
    with pytest.warns(RuntimeWarning, match="shh_native is not available.*no shh_native here.*NumPy kernels"):
        got = shh_kernels.sh_grad(xyz, 3)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("error")      # once only
        shh_kernels.sh_grad(xyz, 3)
    with pytest.raises(RuntimeError, match="backend='native'.*not available"):
        shh_kernels.sh(xyz, 3, backend="native")


# --- the lighting kernel: shh_kernels.light_sum (shh::light_sum through the extension) --------

def light_scene(seed=4, n_points=37, n_lights=11):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1, 1, size=(n_points, 3))
    centers = rng.uniform(-1, 1, size=(n_lights, 3)) * 3 + np.array([0, 0, 6.0])
    radii = rng.uniform(0.2, 1.0, size=n_lights)
    radiance = rng.uniform(0, 2, size=(n_lights, 3))
    return points, centers, radii, radiance


@pytest.mark.parametrize("bands", [1, 4])
def test_light_sum_equals_the_numpy_lighting(bands):
    from derive.scene.grid import lighting
    points, centers, radii, radiance = light_scene()
    lights = lighting.Lights(centers, radii, radiance)
    active = np.random.default_rng(9).random((len(points), len(centers))) < 0.7
    for level in ("value", "grad", "hessian"):
        want = lighting.evaluate(lighting.KernelCalls("numpy"), lights, points, bands, level)
        for form in ("full", "packed", "diagonal") if level == "hessian" else ("full",):
            got = shh_kernels.light_sum(points, centers, radii, radiance, bands, level, form=form, threads=2)
            scale = np.abs(want.values).max()
            np.testing.assert_allclose(got[0], want.values, rtol=0, atol=1e-13 * scale)
            if level != "value":
                np.testing.assert_allclose(got[1], want.gradients, rtol=0, atol=1e-12 * np.abs(want.gradients).max())
            if level == "hessian":
                full = want.hessians
                expect = {"full": full, "packed": full[..., [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]],
                          "diagonal": full[..., [0, 1, 2], [0, 1, 2]]}[form]
                np.testing.assert_allclose(got[2], expect, rtol=0, atol=1e-12 * np.abs(full).max())
    # a mask: the sum over the active pairs only, one point at a time
    got = shh_kernels.light_sum(points, centers, radii, radiance, bands, "grad", active=active)
    for p in (0, 5, 36):
        sel = active[p]
        one = lighting.evaluate(lighting.KernelCalls("numpy"),
                                lighting.Lights(centers[sel], radii[sel], radiance[sel]), points[p:p + 1], bands, "grad")
        np.testing.assert_allclose(got[0][p], one.values[0], rtol=0, atol=1e-13 * np.abs(one.values).max())
        np.testing.assert_allclose(got[1][p], one.gradients[0], rtol=0, atol=1e-12 * np.abs(one.gradients).max())


def test_light_sum_bad_input_is_named():
    points, centers, radii, radiance = light_scene()
    inside = points.copy()
    inside[3] = centers[2]
    with pytest.raises(ValueError, match=r"inside or on the light at .*point 3, light 2"):
        shh_kernels.light_sum(inside, centers, radii, radiance, 3, "value")
    active = np.ones((len(points), len(centers)), bool)
    active[3] = np.linalg.norm(inside[3] - centers, axis=1) > radii    # the pairs with point 3 inside left out
    shh_kernels.light_sum(inside, centers, radii, radiance, 3, "value", active=active)
    with pytest.raises(ValueError, match=r"radii must have shape \(11\)"):
        shh_kernels.light_sum(points, centers, radii[:5], radiance, 3)
    with pytest.raises(ValueError, match="radii must be > 0"):
        shh_kernels.light_sum(points, centers, -radii, radiance, 3)
    with pytest.raises(ValueError, match="centers contain NaN or Inf"):
        shh_kernels.light_sum(points, centers * np.nan, radii, radiance, 3)
    with pytest.raises(ValueError, match="form must be one of"):
        shh_kernels.light_sum(points, centers, radii, radiance, 3, "hessian", form="trace")
    with pytest.raises(ValueError, match="active must be a bool array"):
        shh_kernels.light_sum(points, centers, radii, radiance, 3, active=np.ones((2, 2), bool))


RUNTIME_ALONE = """
import importlib.abc, json, sys
import numpy as np

class NoGenerator(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "derive" or name.startswith("derive."):
            raise ImportError(f"the runtime imported the generator: {name}")
        return None

sys.meta_path.insert(0, NoGenerator())
import shh_kernels, shh_kernels.native
xyz = np.array([[0.36, 0.48, 0.8], [0.0, 0.6, 0.8]])
native = shh_kernels.sh(xyz, 9, backend="native")          # L = 9: compiled on first use
numpy_path = shh_kernels.sh(xyz, 9, backend="numpy")
print(json.dumps({"error": float(np.abs(native - numpy_path).max()),
                  "derive_loaded": any(m == "derive" or m.startswith("derive.") for m in sys.modules)}))
"""


def test_the_runtime_imports_nothing_from_the_generator():
    """shh_kernels, with every import of derive refused, still compiles and runs a band count that
    pip install does not build (its compile cache is its own copy, shh_kernels._compile_cache)."""
    import json
    import os
    import subprocess
    import sys
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", RUNTIME_ALONE], capture_output=True, text=True, timeout=600,
                       cwd=S.ROOT / "tests", env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["error"] < 1e-14 and not got["derive_loaded"]
    import derive.compile_cache
    import shh_kernels._compile_cache
    # one source: the runtime's copy is the generator's file, line for line but the 4-line banner
    runtime = pathlib.Path(shh_kernels._compile_cache.__file__).read_text().splitlines()
    generator = pathlib.Path(derive.compile_cache.build.__code__.co_filename).read_text().splitlines()
    assert "Generated by derive.codegen" in runtime[2]
    assert runtime[:1] + runtime[5:] == generator

"""The C++ lighting grid builder (generated/cpp/shh_grid.hpp, run by `shh scene` through
derive.scene.grid.native_grid) against its NumPy oracle (derive.scene.grid.grid.GridBuilder, the same
algorithm step for step, lit by the NumPy lighting kernels): on small scenes, for every metric and
both hanging-vertex rules, the same leaves (virtual ones included), the same vertices constrained or
derived, the same vertices limited, values, gradients and twists within 1e-12; occupancy from
shading points the same; the bytes do not depend on the thread count; bad inputs are errors that
name them, from the C++ entry points and from the binding."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

import support as S
from derive.scene.grid import lighting, native_grid, strategies
from derive.scene.geometry import occupancy
from derive.scene.grid.grid import GridBuilder, GridDomain

pytestmark = pytest.mark.skipif(not native_grid.available(), reason="the compiled extension is not built")

BANDS = 3


def _scene(seed: int, sphere: bool):
    """Lights 2-6 radii above a floor (and around a ball), RGB radiance, their clearances."""
    rng = np.random.default_rng(seed)
    n = 14
    centers = np.c_[rng.uniform(-0.9, 0.9, (n, 2)), rng.uniform(0.08, 0.5, n)]
    radii = rng.uniform(0.02, 0.05, n)
    radiance = rng.uniform(0.2, 2.0, (n, 3))
    clearance = centers[:, 2].copy()                                          # the floor z = 0
    floor = np.array([[[-1.2, -1.2, 0], [1.2, -1.2, 0], [1.2, 1.2, 0]], [[-1.2, -1.2, 0], [1.2, 1.2, 0], [-1.2, 1.2, 0]]])
    occ = occupancy.Occupancy.of_triangles(floor)
    if sphere:
        ball = np.array([0.3, -0.2, 0.25, 0.2])
        keep = np.linalg.norm(centers - ball[:3], axis=1) > ball[3] + 2 * radii
        centers, radii, radiance = centers[keep], radii[keep], radiance[keep]
        clearance = np.minimum(centers[:, 2], np.abs(np.linalg.norm(centers - ball[:3], axis=1) - ball[3]))
        occ = occupancy.Occupancy.merge([occ, occupancy.Occupancy.of_spheres([ball])])
    lights = lighting.Lights(centers, radii, radiance, clearance)
    domain = GridDomain(np.array([-1.0, -1.0, -0.05]), np.array([1.0, 1.0, 0.75]), (2, 2, 1), 5)
    weights = np.abs(rng.uniform(0.1, 3.0, (3, BANDS)))
    peaks = lighting.light_peaks(lights, lighting.kernel_bound(weights))
    return domain, lights, occ, weights, (peaks, 1e-4)


def _builders(seed, sphere, scheme, metric, threads=2, **rules):
    domain, lights, occ, weights, cull = _scene(seed, sphere)
    rules.setdefault("display", (1.5, 2.2))        # display-referred metrics weigh by the tone map's slope
    oracle = GridBuilder(domain, lighting.KernelCalls("numpy"), lights, BANDS, weights, occ, cull,
                         scheme=scheme, metric=metric, **rules)
    native = native_grid.NativeGridBuilder(domain, lighting.KernelCalls(), lights, BANDS, weights, occ, cull,
                                           scheme=scheme, metric=metric, threads=threads, **rules)
    return oracle, native


def _assert_same(a, b):
    assert np.array_equal(a.leaf_level, b.leaf_level) and np.array_equal(a.leaf_ijk, b.leaf_ijk)
    assert np.array_equal(a.leaf_corners, b.leaf_corners)
    assert a.stats.stopped_by == b.stats.stopped_by
    assert a.stats.evaluated_vertices == b.stats.evaluated_vertices
    assert (a.stats.evaluated_pairs, a.stats.skipped_pairs) == (b.stats.evaluated_pairs, b.stats.skipped_pairs)
    assert a.stats.constrained_vertices == b.stats.constrained_vertices == len(b.constrained)
    assert a.stats.limited_vertices == b.stats.limited_vertices
    assert (a.stats.lit_vertices, a.stats.derived_vertices, a.stats.real_leaves, a.stats.oracle_pairs) == \
        (b.stats.lit_vertices, b.stats.derived_vertices, b.stats.real_leaves, b.stats.oracle_pairs)
    # the C++ may fuse lo + q h into one rounding (FMA): positions agree to an ulp
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=4e-16 * np.abs(a.positions).max())
    for name in ("values", "gradients", "twists", "leaf_estimate"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.abs(x - y).max() <= 1e-12 * max(np.abs(x).max(), 1e-300), name


# every metric with hermite (the scheme that reads them all) and its default estimated twists; lit
# twists, and both hanging rules with each; the other schemes with the metrics that read no twists
CASES = [("hermite", metric, "subdivide", "estimated") for metric in strategies.METRICS] + \
        [("hermite", "hermite_combined", "subdivide", "lit"), ("hermite", "eigen_absolute", "subdivide", "lit"),
         ("hermite", "diagonal", "constrain", "lit"), ("hermite", "hermite_combined", "constrain", "lit"),
         ("hermite", "hermite_combined", "constrain", "estimated"),
         ("trilinear", "diagonal", "subdivide", "estimated"), ("trilinear", "diagonal", "constrain", "estimated"),
         ("taylor_blend", "diagonal", "subdivide", "estimated"),
         ("taylor_blend", "light_distance", "subdivide", "estimated")]


@pytest.mark.parametrize("scheme, metric, hanging, twists", CASES)
def test_the_cpp_builder_gives_the_oracles_grid(scheme, metric, hanging, twists):
    from derive.scene.grid.grid import hanging_vertices
    for seed, sphere in ((1, False), (2, True)):
        oracle, native = _builders(seed, sphere, scheme, metric, hanging=hanging, twists=twists)
        # the lighting keeps Hessian twists exactly where a hermite grid lights them
        assert oracle.stores_twists == (scheme == "hermite" and twists == "lit")
        if seed == 1:
            a, b = oracle.uniform(3), native.uniform(3)
            _assert_same(a, b)
            assert b.stats.builder == "cpp" and b.leaf_estimate is None and b.stats.derived_vertices == 0
        a, b = oracle.adaptive(1e-3, 1200), native.adaptive(1e-3, 1200)
        _assert_same(a, b)
        assert len(np.unique(b.leaf_level)) >= 2                       # refined unevenly: not vacuous
        assert b.stats.lit_vertices <= 1200 < b.stats.evaluated_vertices + 19   # the budget counts used vertices
        if not strategies.scheme(scheme).continuous:
            assert b.stats.constrained_vertices == 0 and b.stats.leaves == b.stats.real_leaves
        elif hanging == "constrain":
            assert b.stats.constrained_vertices > 0
            # the constrained vertices are the oracle's hanging vertices
            assert np.array_equal(hanging_vertices(a)[0], b.constrained)
        else:
            # subdivide: no lit vertex hangs on any leaf (virtual ones included), the derived ones follow
            # the lit ones, and there are virtual leaves
            assert b.stats.derived_vertices == b.stats.constrained_vertices > 0
            assert np.array_equal(b.constrained, np.arange(b.stats.lit_vertices, b.stats.vertices))
            assert b.stats.leaves > b.stats.real_leaves
            hanging_now = hanging_vertices(b)[0]
            assert not np.any(hanging_now < b.stats.lit_vertices)
        # an adaptive hermite grid stores twists per vertex, lit or estimated
        assert (b.twists is not None) == (scheme == "hermite")
        if twists == "estimated":   # the lighting accumulates only the Hessian entries the metric reads
            assert oracle.hessian_form == native.hessian_form == strategies.metric(metric).hessian_form


def test_occupancy_from_shading_points_is_the_oracles_too():
    domain, lights, occ, weights, cull = _scene(6, True)
    rng = np.random.default_rng(6)
    points = np.c_[rng.uniform(-1, 1, (400, 2)), np.zeros(400)]               # hits on the floor
    oracle, native = _builders(6, True, "hermite", "hermite_combined", points=points)
    for a, b in ((oracle.uniform(3), native.uniform(3)), (oracle.adaptive(1e-3, 900), native.adaptive(1e-3, 900))):
        _assert_same(a, b)
        assert np.all(b.locate(points) >= 0)


def test_a_tolerance_stop_and_the_limiter_are_the_oracles_too():
    oracle, native = _builders(3, True, "hermite", "diagonal")
    a, b = oracle.adaptive(2e-2, 20000), native.adaptive(2e-2, 20000)
    _assert_same(a, b)
    assert b.stats.stopped_by in ("tolerance", "max depth")
    a, b = oracle.uniform(1), native.uniform(1)                       # coarse: the limiter is at work
    _assert_same(a, b)
    assert b.stats.limited_vertices > 0


@pytest.mark.parametrize("twist_limit", strategies.TWIST_LIMITS)
@pytest.mark.parametrize("twists", strategies.TWIST_SOURCES)
def test_each_limiter_rule_is_the_oracles_too(twist_limit, twists):
    oracle, native = _builders(4, True, "hermite", "hermite_combined", twist_limit=twist_limit, twists=twists)
    a, b = oracle.adaptive(1e-3, 900), native.adaptive(1e-3, 900)
    _assert_same(a, b)
    assert b.stats.limited_vertices > 0 and len(np.unique(b.leaf_level)) >= 2    # the limiter at work


def test_the_gradients_limiter_treats_an_adaptive_grid_as_a_uniform_one_on_the_same_lattice():
    # an adaptive grid held to the root cells' corners is the uniform grid of depth 0: the gradients
    # rule scales the same vertices by the same factors, and the twists follow from the limited
    # gradients; the joint rule (the default), which counts the estimated twists' reach, scales more
    # of them, and further (37% apart here)
    for twist_limit in ("gradients", "joint"):
        _, native = _builders(5, True, "hermite", "hermite_combined", twist_limit=twist_limit)
        uniform = native.uniform(0)
        adaptive = native.adaptive(1e-3, uniform.stats.evaluated_vertices)
        assert adaptive.stats.leaves == uniform.stats.leaves and np.array_equal(adaptive.positions, uniform.positions)
        assert uniform.stats.limited_vertices > 0
        # the adaptive grid's vertices are lit at the Hessian level: the same sums to a rounding
        apart = np.abs(adaptive.gradients - uniform.gradients).max() / np.abs(uniform.gradients).max()
        same = adaptive.stats.limited_vertices == uniform.stats.limited_vertices and apart <= 1e-12
        assert same == (twist_limit == "gradients"), (twist_limit, adaptive.stats.limited_vertices,
                                                      uniform.stats.limited_vertices)


def test_the_bytes_do_not_depend_on_the_thread_count():
    grids = []
    for threads in (1, 3):
        _, native = _builders(4, True, "hermite", "eigen_relative", threads=threads)
        grids.append((native.uniform(3), native.adaptive(1e-3, 2000)))
    for one, three in zip(*grids):
        for name in ("positions", "values", "gradients", "twists", "leaf_level", "leaf_ijk", "leaf_corners",
                     "leaf_estimate", "constrained"):
            x, y = getattr(one, name), getattr(three, name)
            assert (x is None) == (y is None)
            if x is not None:
                assert x.tobytes() == y.tobytes(), name


def test_bad_inputs_to_the_cpp_entry_points_are_errors_that_name_them(tmp_path):
    exe = S.build_program(S.ROOT / "tests" / "cpp" / "grid_builder_main.cpp", ["-O1", "-pthread"], "grid-builder")
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    said = dict(line.split(": ", 1) for line in out.stdout.splitlines())
    assert said.pop("good") == "built"
    want = {"no_lights": "no lights", "nan_centre": "light 0: its centre is not finite",
            "touching": "light 0 touches a receiver", "empty_occupancy": "empty occupancy",
            "zero_vertex_budget": "a zero vertex budget", "zero_time_budget": "a zero time budget",
            "negative_radius": "light 0: its radius must be > 0", "flat_box": "lo < hi",
            "uniform_too_deep": "uniform depth must be in 0..1, got 2"}
    assert set(said) == set(want)
    for case, words in want.items():
        assert words in said[case], (case, said[case])


def test_bad_inputs_to_the_binding_are_value_errors_that_name_them():
    domain, lights, occ, weights, cull = _scene(5, False)
    make = lambda lights=lights, occ=occ: native_grid.NativeGridBuilder(
        domain, lighting.KernelCalls(), lights, BANDS, weights, occ, None, scheme="hermite")
    with pytest.raises(ValueError, match="no lights"):
        make(lighting.Lights(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0))).uniform(2)
    bad = lights.centers.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="light 3: its centre is not finite"):
        make(lighting.Lights(bad, lights.radii, lights.radiance, lights.clearance)).adaptive(1e-3, 500)
    touching = lights.clearance.copy()
    touching[2] = 0.5 * lights.radii[2]
    with pytest.raises(ValueError, match="light 2 touches a receiver"):
        make(lighting.Lights(lights.centers, lights.radii, lights.radiance, touching)).uniform(1)
    with pytest.raises(ValueError, match="empty occupancy"):
        make(occ=occupancy.Occupancy(np.zeros((0, 3, 3)), np.zeros((0, 4)))).uniform(1)
    with pytest.raises(ValueError, match="a zero vertex budget"):
        make().adaptive(1e-3, 0)
    with pytest.raises(ValueError, match="a zero time budget"):
        make().adaptive(1e-3, 100, time_budget=0.0)
    with pytest.raises(ValueError, match="clearances"):
        native_grid.NativeGridBuilder(domain, lighting.KernelCalls(), lighting.Lights(lights.centers, lights.radii,
                                      lights.radiance), BANDS, weights, occ, None)
    # the oracle refuses the same budgets, with the same words
    oracle = GridBuilder(domain, lighting.KernelCalls("numpy"), lights, BANDS, weights, occ, cull)
    with pytest.raises(ValueError, match="a zero vertex budget"):
        oracle.adaptive(1e-3, 0)
    with pytest.raises(ValueError, match="a zero time budget"):
        oracle.adaptive(1e-3, 100, time_budget=0.0)


def test_the_option_ids_are_the_extensions_and_it_refuses_others(monkeypatch):
    """Python numbers no grid option: the ids come from the extension (shh_native.grid_enums(), the
    generated shh_grid_enums.hpp), in the order of the strategy registries; an id outside them is a
    ValueError that names the option, before anything is built."""
    ids = native_grid.option_ids()
    registries = {"Metric": strategies.METRICS, "Scheme": strategies.SCHEMES, "Hanging": strategies.HANGING_RULES,
                  "TwistLimit": strategies.TWIST_LIMITS, "TwistSource": strategies.TWIST_SOURCES}
    assert ids == {enum: {name: k for k, name in enumerate(names)} for enum, names in registries.items()}
    domain, lights, occ, weights, cull = _scene(5, False)
    builder = native_grid.NativeGridBuilder(domain, lighting.KernelCalls(), lights, BANDS, weights, occ, cull,
                                            scheme="hermite")
    for option, enum in (("metric", "Metric"), ("hanging", "Hanging"), ("twist_source", "TwistSource")):
        shifted = {e: dict(names) for e, names in ids.items()}
        shifted[enum] = {name: len(ids[enum]) for name in ids[enum]}      # one past the last id
        monkeypatch.setattr(native_grid, "option_ids", lambda shifted=shifted: shifted)
        with pytest.raises(ValueError, match=f"{option} must be an id of shh_native.grid_enums"):
            builder.uniform(1)

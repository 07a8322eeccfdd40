"""Guard shells (derive.scene.grid.lighting, shells=True): a grid vertex closer to a light than
R = min(clearance, max(1.25 r, support)) takes the light as seen from distance R in the actual
direction, on both kernel paths; receivers (never closer than the clearance) are untouched; a
scene with a light over a table renders with bounded grid lighting.

The expectations: derive.spherical_light's mpmath evaluator (frozen_at = R for the shells), the
lighting without shells where no pair is inside a shell, and the light's own lighting at its
clearance as the bound of what a vertex holds."""
from __future__ import annotations

import numpy as np
import pytest

from derive import spherical_light as SL
from derive.conventions import Level
from derive.scene.grid import lighting, native_grid
from derive.scene.geometry import occupancy
from derive.scene.run import simulate
from derive.scene.grid.lighting import GUARD_SHELL, KernelCalls, Lights
from derive.scene.run.planner import make_plan
from derive.scene.model.schema import load_scene, packaged_scenes, parse_scene

# light 0 is 0.5 from a receiver (its clearance), light 1 far from everything
LIGHTS = Lights(np.array([[0.0, 0.0, 0.5], [1.5, -0.5, 2.0]]), np.array([0.2, 0.3]),
                np.array([[2.0, 1.0, 0.5], [0.3, 0.6, 0.9]]), clearance=np.array([0.5, 2.0]))
BANDS = 4


def _backends():
    out = ["numpy"]
    if lighting.shh_kernels.native.available():
        out.append("native")
    return out


def _mp(x, y, r, frozen=None):
    ref = SL.evaluate(BANDS - 1, list(x), list(y), r, "hessian", dps=30, frozen_at=frozen)
    as_float = lambda v: np.array(v, dtype=object).astype(float)
    return as_float(ref.values), as_float(ref.gradients), as_float(ref.hessians)


@pytest.mark.parametrize("backend", _backends())
def test_a_point_within_the_shell_takes_the_light_as_seen_from_the_shell(backend):
    kernels = KernelCalls(backend)
    c, r = LIGHTS.centers[0], LIGHTS.radii[0]
    direction = np.array([0.36, 0.48, 0.8])
    # inside the light, on its surface, beyond it inside the shell, and beyond the shell
    t = np.array([0.5, 1.0, 1.6, 2.2]) * r
    points = c + t[:, None] * direction
    for support, R in ((np.full(4, 0.1), GUARD_SHELL * r), (np.full(4, 0.3), 0.3), (np.full(4, 5.0), 0.5)):
        got = lighting.evaluate(kernels, LIGHTS, points, BANDS, Level.HESSIAN, support=support, shells=True)
        assert got.evaluated_pairs == 8 and got.skipped_pairs == 0
        for k in range(len(points)):
            refs = []
            for j in range(2):      # each light's own shell: min(clearance, max(1.25 r, support))
                shell = min(LIGHTS.clearance[j], max(GUARD_SHELL * LIGHTS.radii[j], support[k]))
                d = np.linalg.norm(points[k] - LIGHTS.centers[j])
                refs.append(_mp(points[k], LIGHTS.centers[j], LIGHTS.radii[j], shell if d < shell else None))
            assert min(R, 0.5) == R and (t[k] < R) == (np.linalg.norm(points[k] - c) < R)
            for n, (a, kind) in enumerate(((got.values, "v"), (got.gradients, "g"), (got.hessians, "h"))):
                want = LIGHTS.radiance[0, 0] * refs[0][n] + LIGHTS.radiance[1, 0] * refs[1][n]
                assert np.abs(a[k, 0] - want).max() <= 1e-12 * np.abs(want).max(), (backend, R, k, kind)
    # beyond every shell, the shells change nothing; without them, inside a light is refused
    plain = lighting.evaluate(kernels, LIGHTS, points[3:], BANDS, Level.HESSIAN)
    shelled = lighting.evaluate(kernels, LIGHTS, points[3:], BANDS, Level.HESSIAN, support=np.full(1, 0.1),
                                shells=True)
    np.testing.assert_array_equal(shelled.values, plain.values)
    np.testing.assert_array_equal(shelled.hessians, plain.hessians)
    with pytest.raises(ValueError, match="inside or on"):
        lighting.evaluate(kernels, LIGHTS, points[:2], BANDS, Level.GRAD)
    with pytest.raises(ValueError, match="clearances"):
        lighting.evaluate(kernels, Lights(LIGHTS.centers, LIGHTS.radii, LIGHTS.radiance), points, BANDS,
                          Level.GRAD, shells=True)


def test_the_two_kernel_paths_agree_with_the_shells_and_culling():
    if "native" not in _backends():
        pytest.skip("the compiled extension is not built")
    rng = np.random.default_rng(2)
    points = rng.uniform(-0.4, 0.4, size=(300, 3)) + [0.0, 0.0, 0.5]
    peaks = lighting.light_peaks(LIGHTS, np.full(3, 0.3))
    out = [lighting.evaluate(KernelCalls(b), LIGHTS, points, BANDS, Level.GRAD, support=np.full(300, 0.05),
                             cull=(peaks, 1e-3), shells=True) for b in ("numpy", "native")]
    np.testing.assert_allclose(out[1].values, out[0].values, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out[1].gradients, out[0].gradients, rtol=1e-12, atol=1e-14)
    assert (out[0].evaluated_pairs, out[0].skipped_pairs) == (out[1].evaluated_pairs, out[1].skipped_pairs)
    assert out[0].evaluated_pairs + out[0].skipped_pairs == 600


@pytest.mark.parametrize("name", packaged_scenes())
def test_no_receiver_is_closer_to_a_light_than_its_clearance_so_shells_leave_receivers_alone(name):
    """Each light's clearance is its distance to the nearest receiver; at every shaded point of
    the scene (a coarse image) the distance to each light is at least its clearance, so the
    shells (R <= clearance) never change what a receiver sees."""
    import dataclasses
    from derive.scene.render import render
    scene = load_scene(name)
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=48, height=36))
    lights = Lights.from_scene(scene.lights, scene.receivers)
    assert np.all(lights.clearance > lights.radii)
    hits = render.trace(scene)
    d = np.linalg.norm(hits.position[:, None, :] - lights.centers[None], axis=2)
    assert np.all(d >= lights.clearance[None] * (1 - 1e-9))


TABLE = """
name = "bulb_over_a_table"
[camera]
position = [0.0, -2.6, 1.4]
target = [0.0, 0.0, 0.3]
fov = 45
width = 40
height = 30
[sh]
bands = 3
[grid]
min = [-1.0, -1.0, -0.05]
max = [1.0, 1.0, 0.8]
root = [2, 2, 1]
mode = "adaptive"
interpolation = "hermite"
uniform_depth = 2
max_depth = 4
tolerance = 0.01
max_vertices = 4000
[[lights]]
center = [0.1, 0.05, 0.45]
radius = 0.08
radiance = [3.0, 2.5, 2.0]
[[lights]]
center = [0.0, 0.0, 2.5]
radius = 0.4
radiance = [0.5, 0.5, 0.5]
[[receivers]]
type = "plane"
name = "table"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"""


def test_a_bulb_over_a_table_inside_the_grid_renders_with_bounded_lighting():
    scene = parse_scene(TABLE, "table.toml")
    result = simulate.run(scene, compare=True, repeats=1)
    for grid in (result.uniform, result.adaptive, result.adaptive_equal_vertices):
        assert np.isfinite(grid.error.psnr) and grid.error.psnr > 20, grid.error     # no blow-up near the bulb
    # the bulb alone, the cells around it kept (the surface of a sphere through the bulb), so that
    # vertices fall inside it
    plan = make_plan(scene, compare=True)
    domain, _, _ = simulate.grid_inputs(scene, plan)
    bulb = Lights.from_scene(scene.lights[:1], scene.receivers)
    assert bulb.clearance[0] == pytest.approx(0.45)
    around = occupancy.Occupancy.of_spheres([[0.1, 0.05, 0.45, 0.12]])
    builder = native_grid.NativeGridBuilder(domain, KernelCalls(), bulb, 3, plan.band_weights, around, None,
                                            scheme="hermite")
    grid = builder.uniform(3)
    d = np.linalg.norm(grid.positions - bulb.centers[0], axis=1)
    assert (d < bulb.radii[0]).any() and (d < bulb.clearance[0]).sum() > (d < bulb.radii[0]).sum()
    assert np.isfinite(grid.values).all() and np.isfinite(grid.gradients).all()
    # L_0^0 falls off with distance: no vertex holds more than the bulb seen from its shell,
    # R = min(clearance, max(1.25 r, support)), the support the diagonal of the coarsest cell using
    # the vertex, here every vertex's depth-3 cells (the table's nearest point sees the bulb from
    # the clearance)
    support = np.full(len(d), np.linalg.norm(domain.cell_size(3)))
    shell = np.minimum(bulb.clearance[0], np.maximum(GUARD_SHELL * bulb.radii[0], support))
    seen_from = np.maximum(d, shell)
    at = bulb.centers[0] - seen_from[:, None] * np.array([0.0, 0.0, 1.0])
    bound = lighting.evaluate(KernelCalls(), bulb, at, 3, Level.VALUE).values[:, :, 0]
    assert np.all(grid.values[:, :, 0] <= bound * (1 + 1e-12))
    assert (shell < bulb.clearance[0]).any() and (d < shell).any()     # both bounds at work
    assert grid.stats.builder == "cpp" and domain.max_depth == 4

"""Lights inside the grid domain (derive.scene.lighting.evaluate's guard shell): a vertex closer
than GUARD_SHELL r to a guarded light takes that light's lighting at the shell point, on both
kernel paths; points beyond the shell and scenes whose lights stay outside the domain are
untouched; a scene with a light over a table renders with bounded grid lighting."""
from __future__ import annotations

import numpy as np
import pytest

from derive.conventions import Level
from derive.scene import lighting, simulate
from derive.scene.lighting import GUARD_SHELL, KernelCalls, Lights
from derive.scene.schema import load_scene, packaged_scenes, parse_scene
from derive.scene.grid import GridBuilder, GridDomain

LIGHTS = Lights(np.array([[0.0, 0.0, 0.5], [1.5, -0.5, 2.0]]), np.array([0.2, 0.3]),
                np.array([[2.0, 1.0, 0.5], [0.3, 0.6, 0.9]]))
BANDS = 4


def _backends():
    out = ["numpy"]
    import shh_kernels
    if shh_kernels.native.available():
        out.append("native")
    return out


@pytest.mark.parametrize("backend", _backends())
@pytest.mark.parametrize("diagonal", [False, True])
def test_a_point_within_the_shell_takes_the_lighting_at_the_shell_point(backend, diagonal):
    kernels = KernelCalls(backend)
    c, r = LIGHTS.centers[0], LIGHTS.radii[0]
    direction = np.array([0.36, 0.48, 0.8])
    # the centre, inside, on the surface, between the surface and the shell, and beyond it
    points = np.array([c, c + 0.5 * r * direction, c + r * direction, c + 1.1 * r * direction,
                       c + 1.5 * r * direction])
    got = lighting.evaluate(kernels, LIGHTS, points, BANDS, Level.HESSIAN, diagonal=diagonal, guard=[0])
    shell = np.array([c + GUARD_SHELL * r * np.array([0.0, 0.0, 1.0])] + [c + GUARD_SHELL * r * direction] * 3
                     + [points[4]])
    # the guarded light at the shell points, the other light where the points are
    first = lighting.evaluate(kernels, Lights(LIGHTS.centers[:1], LIGHTS.radii[:1], LIGHTS.radiance[:1]),
                              shell, BANDS, Level.HESSIAN, diagonal=diagonal)
    second = lighting.evaluate(kernels, Lights(LIGHTS.centers[1:], LIGHTS.radii[1:], LIGHTS.radiance[1:]),
                               points, BANDS, Level.HESSIAN, diagonal=diagonal)
    for a, b1, b2 in ((got.values, first.values, second.values), (got.gradients, first.gradients, second.gradients),
                      (got.hessians, first.hessians, second.hessians)):
        # summing the two lights in another order: rounding relative to the largest entry
        np.testing.assert_allclose(a, b1 + b2, rtol=1e-12, atol=1e-13 * np.abs(b1 + b2).max())
    assert got.evaluated_pairs == 10 and got.skipped_pairs == 0
    # beyond the shell, guarding changes nothing, bit for bit
    plain = lighting.evaluate(kernels, LIGHTS, points[4:], BANDS, Level.HESSIAN, diagonal=diagonal)
    np.testing.assert_array_equal(got.values[4:], plain.values)
    np.testing.assert_array_equal(got.hessians[4:], plain.hessians)
    # without the guard, the lighting inside a light is refused, not made up
    with pytest.raises(ValueError, match="inside or on"):
        lighting.evaluate(kernels, LIGHTS, points[:2], BANDS, Level.GRAD)


def test_the_two_kernel_paths_agree_with_the_guard_and_culling():
    if "native" not in _backends():
        pytest.skip("the compiled extension is not built")
    rng = np.random.default_rng(2)
    points = rng.uniform(-0.4, 0.4, size=(300, 3)) + [0.0, 0.0, 0.5]
    peaks = lighting.light_peaks(LIGHTS, np.full(3, 0.3))
    out = [lighting.evaluate(KernelCalls(b), LIGHTS, points, BANDS, Level.GRAD, support=np.full(300, 0.05),
                             cull=(peaks, 1e-3), guard=[0]) for b in ("numpy", "native")]
    np.testing.assert_allclose(out[1].values, out[0].values, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(out[1].gradients, out[0].gradients, rtol=1e-12, atol=1e-14)
    assert (out[0].evaluated_pairs, out[0].skipped_pairs) == (out[1].evaluated_pairs, out[1].skipped_pairs)
    assert out[0].evaluated_pairs + out[0].skipped_pairs == 600


@pytest.mark.parametrize("backend", _backends())
def test_the_packed_hessian_form_is_the_full_hessians_six_entries(backend):
    """hessian_form="packed" (what an adaptive hermite grid reads), guard shells included."""
    rng = np.random.default_rng(5)
    points = np.vstack([LIGHTS.centers[0] + [0.0, 0.0, 0.22],            # inside light 0's shell
                        rng.uniform(-0.8, 0.8, size=(40, 3)) + [0.0, 0.0, 1.2]])
    points = points[np.linalg.norm(points[:, None] - LIGHTS.centers[None], axis=2).min(axis=1) > 0.21]
    kernels = KernelCalls(backend)
    full = lighting.evaluate(kernels, LIGHTS, points, BANDS, Level.HESSIAN, guard=[0])
    packed = lighting.evaluate(kernels, LIGHTS, points, BANDS, Level.HESSIAN, guard=[0], hessian_form="packed")
    assert packed.hessians.shape == full.hessians.shape[:3] + (6,)
    rows, cols = (0, 0, 0, 1, 1, 2), (0, 1, 2, 1, 2, 2)            # xx xy xz yy yz zz
    scale = np.abs(full.hessians).max()
    np.testing.assert_allclose(packed.hessians, full.hessians[..., rows, cols], rtol=1e-13, atol=1e-14 * scale)
    np.testing.assert_array_equal(packed.values, full.values)
    with pytest.raises(ValueError, match="hessian_form must be one of full, diagonal, packed, got 'upper'"):
        lighting.evaluate(kernels, LIGHTS, points, BANDS, Level.HESSIAN, hessian_form="upper")


@pytest.mark.parametrize("name", packaged_scenes())
def test_no_packaged_scene_has_a_light_in_its_domain_so_none_is_guarded(name):
    scene = load_scene(name)
    lights = Lights.from_scene(scene.lights)
    assert len(lighting.lights_reaching(lights, np.array(scene.grid.min), np.array(scene.grid.max))) == 0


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
    # the bulb alone, on every cell of the domain, so that vertices fall inside it
    bulb = Lights.from_scene(scene.lights[:1])
    kernels = KernelCalls()
    domain = GridDomain(np.array(scene.grid.min), np.array(scene.grid.max), tuple(scene.grid.root), scene.grid.max_depth)
    builder = GridBuilder(domain, kernels, bulb, 3, np.ones((3, 3)), lambda lo, hi: np.ones(len(lo), bool), None)
    assert list(builder.guard) == [0]
    grid = builder.uniform(3)
    d = np.linalg.norm(grid.positions - bulb.centers[0], axis=1)
    assert (d < bulb.radii[0]).any() and (d < GUARD_SHELL * bulb.radii[0]).sum() > (d < bulb.radii[0]).sum()
    assert np.isfinite(grid.values).all() and np.isfinite(grid.gradients).all()
    # L_0^0 falls off with distance: nowhere above its value at the shell
    shell = lighting.evaluate(kernels, bulb, bulb.centers + [[0.0, 0.0, GUARD_SHELL * bulb.radii[0]]], 3,
                              Level.VALUE).values[0, :, 0]
    assert np.all(grid.values[:, :, 0] <= shell * (1 + 1e-12))
    # near the bulb, the blend of the corners' Taylor expansions stays within its bound
    rng = np.random.default_rng(0)
    pts = bulb.centers[0] + rng.uniform(-0.25, 0.25, size=(2000, 3))
    leaves = grid.locate(pts)
    coeff = grid.interpolate(pts[leaves >= 0], leaves[leaves >= 0], scheme="taylor_blend")
    h = np.linalg.norm(domain.cell_size(3))
    bound = np.abs(grid.values).max() + h * np.linalg.norm(grid.gradients, axis=-1).max()
    assert np.isfinite(coeff).all() and np.abs(coeff).max() <= bound

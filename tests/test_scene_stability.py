"""Issue 21: a grid lit by small lights 2-5 radii from a mesh stays bounded, and its uniform PSNR
rises with depth (derive/scene/studies/stability.py; the full study is paper_checks/stability.md).

The scene is packaged ``near_lights`` made small: fewer lights, a coarser torus, a small image.
The same measurements show the rule before (the 1.25 r guard, no slope limiter) going negative on
it, so the scene is in the regime the fix is for and the assertions can fail.
"""
import numpy as np
import pytest

from derive.scene.grid import lighting, native_grid
from derive.scene.studies import stability
from derive.scene.model.schema import SCENES_DIR, parse_scene

pytestmark = pytest.mark.skipif(not native_grid.available(), reason="needs the compiled extension shh_native")

DEPTHS = range(4)


def small_near_lights():
    text = (SCENES_DIR / "near_lights.toml").read_text()
    for old, new in (("count = 300", "count = 80"), ("sections = 128", "sections = 48"),
                     ("width = 320", "width = 120"), ("height = 240", "height = 90")):
        assert old in text, old
        text = text.replace(old, new)
    return parse_scene(text, "near_lights_small.toml", SCENES_DIR)


@pytest.fixture(scope="module")
def rows():
    return stability.measure(small_near_lights(), DEPTHS, ("guard", stability.METHOD), threads=1)


def test_the_lights_sit_two_to_five_radii_from_the_mesh():
    scene = small_near_lights()
    lights = lighting.Lights.from_scene(scene.lights)
    ring = next(r for r in scene.receivers if r.name == "ring")
    distance = ring.clearance(lights.centers)
    ratio = distance / lights.radii
    assert len(lights.radii) == 80
    assert ratio.min() >= 1.5 and ratio.max() <= 5.0, (ratio.min(), ratio.max())
    assert np.median(ratio) >= 2.0


def test_the_method_stays_bounded_and_never_negative_where_the_reference_is_positive(rows):
    method = [r for r in rows if r.variant == stability.METHOD]
    assert sorted({(r.depth, r.grid) for r in method}) == sorted((d, g) for d in DEPTHS for g in ("adaptive", "uniform"))
    for r in method:
        assert r.negative_pixels == 0, r
        assert r.brightest_over_reference <= 1.05, r


def test_the_methods_uniform_psnr_rises_with_depth(rows):
    method = sorted((r for r in rows if r.variant == stability.METHOD and r.grid == "uniform"), key=lambda r: r.depth)
    assert stability.rises(method), [r.psnr_without_culling for r in method]
    assert method[-1].psnr_without_culling > method[0].psnr_without_culling + 6.0


def test_the_rule_before_shows_the_blotches_on_the_same_scene(rows):
    # what the shells and the limiter fix, measured on the same grids: the scene is in the regime
    # (negative pixels, an overshoot far above the reference, PSNR falling as the grid is refined)
    before = [r for r in rows if r.variant == "guard" and r.grid == "uniform"]
    assert sum(r.negative_pixels for r in before) > 0, before
    assert max(r.brightest_over_reference for r in before) > 1.2, before
    assert not stability.rises(before), [r.psnr_without_culling for r in before]
    assert sum(r.limited_vertices for r in before) == 0


def test_the_limiter_touches_fewer_vertices_as_the_grid_resolves_the_lights(rows):
    # at the root every vertex is near an unresolved light; refined, the limiter keeps to fewer
    method = [r for r in rows if r.variant == stability.METHOD]
    assert any(r.limited_vertices > 0 for r in method)
    for r in method:
        if r.depth >= 1:
            assert r.limited_vertices < r.vertices, r
    finest = [r for r in method if r.depth == max(DEPTHS) and r.grid == "uniform"]
    assert finest[0].limited_vertices < 0.2 * finest[0].vertices, finest

"""derive/scene/studies/calibration.py: a scene's dense uniform-grid PSNR curve, measured without any
adaptive grid (what the paper-regime scenes' lights are calibrated by)."""
import pytest

from derive.scene.studies import calibration
from derive.scene.grid import grid, native_grid
from derive.scene.model.schema import load_scene

pytestmark = pytest.mark.skipif(not native_grid.available(), reason="needs the compiled extension shh_native")


@pytest.fixture
def no_adaptive(monkeypatch):
    """Any adaptive build (C++ builder or its NumPy oracle) fails the test."""
    def refuse(self, *args, **kwargs):
        raise AssertionError("dense_curve built an adaptive grid")
    monkeypatch.setattr(native_grid.NativeGridBuilder, "adaptive", refuse)
    monkeypatch.setattr(grid.GridBuilder, "adaptive", refuse)


@pytest.mark.parametrize("dense", [True, False])
def test_dense_curve_rises_without_adaptive_grids(no_adaptive, dense):
    rows = calibration.dense_curve("default", levels=(0, 1), threads=2, width=64, dense=dense)
    assert [r["level"] for r in rows] == [0, 1]
    assert all(r["width"] == 64 and r["height"] == 48 and r["dense"] is dense for r in rows)
    scene = load_scene("default")
    assert rows[0]["cells"] == list(scene.grid.root)
    assert rows[1]["cells"] == [2 * r for r in scene.grid.root]
    assert rows[1]["vertices"] > rows[0]["vertices"]
    assert rows[1]["psnr"] > rows[0]["psnr"]


def test_dense_and_occupancy_grids_give_the_same_image(no_adaptive):
    dense = calibration.dense_curve("default", levels=(1,), threads=2, width=64)
    occupied = calibration.dense_curve("default", levels=(1,), threads=2, width=64, dense=False)
    assert dense[0]["vertices"] >= occupied[0]["vertices"]
    assert dense[0]["psnr"] == pytest.approx(occupied[0]["psnr"], abs=1e-6)


def test_width_keeps_the_aspect_ratio():
    scene = load_scene("default")
    small = calibration.at_width(scene, 64)
    assert (small.camera.width, small.camera.height) == (64, 48)
    assert calibration.at_width(scene, None) is scene
    assert calibration.at_width(scene, 10_000) is scene

"""shh view (derive/viewer): the WebGL2 page in headless Chromium shades the scene file's camera as
the C++ lookup shades it from the same grid file, its overlay and grid switch work, and a page
that cannot shade says why in words."""
import dataclasses
import io
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from derive.scene.grid import gridfile, lookup, packed as P
from derive.scene.model import schema
from derive.scene.render import render
from derive.scene.run.planner import make_plan
from derive.viewer import page, serve
from test_scene_planner import DIFFUSE, ONE_LIGHT, TINY

pytestmark = pytest.mark.skipif(serve._which(serve.BROWSERS) is None, reason="no Chromium: `make test` installs it")

PSNR_TARGET = 45.0   # dB, between the page's canvas (8 bits) and the C++ lookup's image


def small_scene():
    """The default scene at 96 x 72 with a glossy ball of exponent 2 (4 bands: a quick shader), and a
    coarse uniform grid (the root cells alone), so that the two grids' images differ by more than an 8-bit canvas.
    The page's adaptive grid is built to the scene's tolerance and vertex limit, not to the uniform
    grid's time: at equal time its grid, and so the test, would depend on the machine's speed."""
    scene = schema.load_scene("default")
    receivers = tuple(dataclasses.replace(r, material=dataclasses.replace(r.material, exponent=2.0))
                      if r.name == "ball" else r for r in scene.receivers)
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=96, height=72),
                               receivers=receivers,
                               grid=dataclasses.replace(scene.grid, uniform_depth=0, max_vertices=3000))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("view")
    page.write_page(small_scene(), out, "both", threads=2, equal_time=False)
    return out


@pytest.fixture(scope="module")
def browser(folder):
    with serve.serving(folder) as url, serve.Browser() as b:
        b.url = url
        yield b


def png(data: bytes) -> np.ndarray:
    import matplotlib.image
    return matplotlib.image.imread(io.BytesIO(data), format="png")[..., :3].astype(np.float64)


def cpp_image(folder, kind: str) -> np.ndarray:
    """The display image of the scene file's camera through the C++ lookup of the page's grid file."""
    scene = small_scene()
    hits = render.trace(scene)
    pixels = P.pack_pixels(hits, scene, make_plan(scene, compare=True))
    grid = gridfile.read_grid(folder / "grids" / f"{kind}.shhgrid").grid
    rgb, _, _ = lookup.native_shade(grid, pixels)
    return render.tone_map(render.assemble(hits, rgb, scene), scene.camera.exposure)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    return float(10 * np.log10(1 / np.mean((a - b) ** 2)))


def test_the_page_describes_what_it_shows(folder):
    scene = json.loads((folder / "scene.json").read_text())
    assert scene["bands"] == 4 and set(scene["grids"]) == {"adaptive", "uniform"}
    assert [s["name"] for s in scene["surfaces"]] == ["floor"] and [s["name"] for s in scene["spheres"]] == ["ball"]
    assert len(scene["lights"]) == len(small_scene().lights)
    for path in [*scene["grids"].values(), *scene["shaders"].values(), *scene["images"].values()]:
        assert (folder / path).is_file(), path
    assert {"reference", "adaptive_error", "uniform_error"} <= set(scene["images"])


@pytest.mark.parametrize("kind", ["adaptive", "uniform"])
def test_the_canvas_at_the_scene_camera_is_the_cpp_lookups_image(folder, browser, kind):
    state = browser.open(browser.url + f"?grid={kind}")
    assert state["ready"] and not state["error"] and state["grid"] == kind and state["frames"] >= 1
    got, want = png(browser.canvas_png()), cpp_image(folder, kind)
    other = cpp_image(folder, "uniform" if kind == "adaptive" else "adaptive")
    assert got.shape == want.shape == (72, 96, 3)
    figure = psnr(got, want)
    print(f"\n{kind}: canvas against the C++ lookup: PSNR {figure:.1f} dB (against the other grid's: "
          f"{psnr(got, other):.1f} dB)")
    assert figure >= PSNR_TARGET
    assert figure > psnr(got, other) + 3   # it is this grid's image, not the other's
    # and the lit image is not trivially black: the floor and the ball are shaded
    assert (want > 0.1).mean() > 0.2


def test_the_cell_overlay_and_the_grid_switch(folder, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select
    browser.open(browser.url)
    plain = png(browser.canvas_png())
    browser.driver.find_element(By.ID, "cells").click()
    browser.wait()
    assert browser.state()["cells"] is True
    overlaid = png(browser.canvas_png())
    changed = np.abs(overlaid - plain).max(axis=2) > 0.05
    assert 0.01 < changed.mean() < 0.9   # lines drawn over the scene, not a blank or a different frame
    browser.driver.find_element(By.ID, "cells").click()
    Select(browser.driver.find_element(By.ID, "grid")).select_by_value("uniform")
    state = browser.state()
    assert state["grid"] == "uniform" and state["cells"] is False
    switched = png(browser.canvas_png())
    assert psnr(switched, cpp_image(folder, "uniform")) >= max(PSNR_TARGET, psnr(switched, cpp_image(folder, "adaptive")) + 3)
    assert "uniform" in browser.text("side") and float(browser.text("frame").split()[1]) > 0


def test_the_camera_orbits_zooms_and_returns_to_the_scene_camera(browser):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.actions.wheel_input import ScrollOrigin
    from selenium.webdriver.common.by import By
    browser.open(browser.url)
    start = png(browser.canvas_png())
    canvas = browser.driver.find_element(By.ID, "view")
    ActionChains(browser.driver).click_and_hold(canvas).move_by_offset(30, 10).release().perform()
    browser.poll("window.shh.frames > 1 ? window.shh.frames : null")
    orbited = png(browser.canvas_png())
    assert np.abs(orbited - start).max(axis=2).mean() > 0.01    # the view moved
    frames = browser.state()["frames"]
    ActionChains(browser.driver).scroll_from_origin(ScrollOrigin.from_element(canvas), 0, 200).perform()
    browser.poll(f"window.shh.frames > {frames} ? window.shh.frames : null")   # the wheel zoomed
    assert np.abs(png(browser.canvas_png()) - orbited).max(axis=2).mean() > 0.01
    browser.driver.find_element(By.ID, "home").click()
    assert np.array_equal(png(browser.canvas_png()), start)     # the scene file's camera, exactly


def test_without_webgl2_the_page_says_so(folder):
    with serve.serving(folder) as url, serve.Browser(webgl=False) as b:
        state = b.open(url)
        assert not state["ready"] and "no WebGL2" in state["error"]
        assert "no WebGL2" in b.text("status")


def test_a_shader_that_fails_shows_the_drivers_log(folder, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    frag = broken / "shaders" / "shade.frag"
    frag.write_text(frag.read_text().replace("vec3 p = v_position;", "vec3 p = v_position + undeclared;"))
    with serve.serving(broken) as url, serve.Browser() as b:
        state = b.open(url)
        assert not state["ready"] and "shading fragment shader failed to compile" in state["error"]
        assert "undeclared" in b.text("status")   # the driver's log, as it gave it


def test_shh_view_writes_the_page_and_a_screenshot(tmp_path):
    """The command as a user runs it: a scene file, one grid, a screenshot at the camera's size."""
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY.format(mode="uniform", cull=0.001, lights=ONE_LIGHT, material=DIFFUSE))
    shot = tmp_path / "shot.png"
    r = subprocess.run([sys.executable, "-m", "derive.cli", "view", str(scene), "--grid", "uniform", "--out",
                        str(tmp_path / "page"), "--screenshot", str(shot), "--quiet", "--threads", "1"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "page" / "index.html").is_file() and (tmp_path / "page" / "grids" / "uniform.shhgrid").is_file()
    image = png(shot.read_bytes())
    assert image.shape == (18, 24, 3) and image.max() > 0.2

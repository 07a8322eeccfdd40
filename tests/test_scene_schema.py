"""Checks of derive.scene.model.schema: good scenes parse with the documented
defaults, light arrays expand in the documented order, and every kind of bad
input raises a SceneError naming the source, the key path and the value."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from derive.conventions import MAX_BANDS
from derive.scene.model import schema
from derive.scene.model.schema import (
    Camera, GridSettings, Light, Material, Outputs, Plane, SceneError, SHSettings, Sphere,
    load_scene, packaged_scenes, parse_scene,
)

CAMERA = """\
[camera]
position = [0, -6, 1]
target = [0, 0, 0]
fov = 40
width = 32
height = 24
"""
GRID = """\
[grid]
min = [-1, -1, -1]
max = [1, 1, 1]
"""
LIGHT = """\
[[lights]]
center = [0, 0, 3]
radius = 0.5
radiance = [1, 1, 1]
"""
PLANE = """\
[[receivers]]
type = "plane"
point = [0, 0, -2]
normal = [0, 0, 1]
"""
SPHERE = """\
[[receivers]]
type = "sphere"
center = [0, 0, 0]
radius = 0.5
"""


def scene_text(*, top: str = "", camera: str = CAMERA, grid: str = GRID, extra: str = "",
               lights: str = LIGHT, receivers: str = PLANE) -> str:
    """A small valid scene, any section of which a test may replace."""
    return "\n".join([top, camera, grid, extra, lights, receivers])


def parse(text: str):
    return parse_scene(text, "scene.toml")


# --------------------------------------------------------------------------
# Good scenes

def test_minimal_scene_gets_the_documented_defaults():
    scene = parse(scene_text())
    assert scene.name == "scene" and scene.description == "" and scene.source == "scene.toml"
    assert scene.camera == Camera(position=(0.0, -6.0, 1.0), target=(0.0, 0.0, 0.0),
                                  up=(0.0, 0.0, 1.0), fov=40.0, width=32, height=24,
                                  exposure=1.0)
    assert scene.sh == SHSettings(bands=None, band_tolerance=0.05)
    assert scene.grid == GridSettings(min=(-1.0, -1.0, -1.0), max=(1.0, 1.0, 1.0),
                                      root=(4, 4, 4), mode="adaptive", uniform_depth=2,
                                      max_depth=6, tolerance=0.01, max_vertices=200000,
                                      cull_tolerance=1e-3, interpolation="taylor_blend")
    assert scene.outputs == Outputs(image=True, grid_stats=True, irradiance=())
    assert scene.lights == (Light((0.0, 0.0, 3.0), 0.5, (1.0, 1.0, 1.0)),)
    assert scene.receivers == (Plane("plane0", (0.0, 0.0, -2.0), (0.0, 0.0, 1.0),
                                     Material((0.8, 0.8, 0.8), (0.0, 0.0, 0.0), None)),)
    assert not scene.receivers[0].material.glossy
    # Vectors come back as tuples of float, even when written as integers.
    assert all(type(c) is float for c in scene.camera.position)


FULL_SCENE = """\
name = "full"
description = "every key"

[camera]
position = [0, -6, 2]
target = [0, 0, 0]
up = [0, 1, 3]
fov = 35.5
width = 640
height = 480
exposure = 2.0

[sh]
bands = 8
band_tolerance = 0.01

[grid]
min = [-2, -2, -1]
max = [2, 2, 1]
root = [8, 8, 2]
mode = "uniform"
uniform_depth = 3
max_depth = 5
tolerance = 0.002
max_vertices = 1000
cull_tolerance = 0
interpolation = "hermite"
occupancy = "surfaces"

[outputs]
image = false
grid_stats = false

[[outputs.irradiance]]
position = [0, 0, 0]
normal = [0, 0, 5]

[[outputs.irradiance]]
position = [1, 0, 0]
normal = [3, 4, 0]

[[lights]]
center = [0, 0, 4]
radius = 0.25
radiance = [10, 5, 0]

[[light_arrays]]
min = [-1, -1, 3]
max = [1, 1, 3]
count = [2, 2, 1]
radius = 0.1
radiance = [1, 1, 1]

[[receivers]]
type = "plane"
name = "floor"
point = [0, 0, -1]
normal = [0, 0, 1]
material = { albedo = [0.5, 0.6, 0.7], specular = [0.1, 0.2, 0.3], exponent = 40 }

[[receivers]]
type = "sphere"
center = [0, 0, 0]
radius = 0.5
[receivers.material]
albedo = [0.2, 0.2, 0.2]
specular = [0, 0, 0]
exponent = 10
"""


def test_full_scene_reads_every_key():
    scene = parse(FULL_SCENE)
    assert (scene.name, scene.description) == ("full", "every key")
    assert scene.camera == Camera((0.0, -6.0, 2.0), (0.0, 0.0, 0.0), (0.0, 1.0, 3.0),
                                  35.5, 640, 480, 2.0)
    assert scene.sh == SHSettings(bands=8, band_tolerance=0.01)
    # hermite's default metric is its own error estimate (strategies.SCHEME_DEFAULT_METRIC)
    assert scene.grid == GridSettings((-2.0, -2.0, -1.0), (2.0, 2.0, 1.0), (8, 8, 2),
                                      "uniform", 3, 5, 0.002, 1000, 0.0, "hermite", "hermite_combined", "occupied",
                                      "surfaces")
    assert not scene.outputs.image and not scene.outputs.grid_stats
    normals = [p.normal for p in scene.outputs.irradiance]
    assert normals == [(0.0, 0.0, 1.0), (0.6, 0.8, 0.0)]
    assert [p.position for p in scene.outputs.irradiance] == [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]
    assert len(scene.lights) == 5 and scene.lights[0] == Light((0.0, 0.0, 4.0), 0.25,
                                                               (10.0, 5.0, 0.0))
    floor, ball = scene.receivers
    assert floor == Plane("floor", (0.0, 0.0, -1.0), (0.0, 0.0, 1.0),
                          Material((0.5, 0.6, 0.7), (0.1, 0.2, 0.3), 40.0))
    assert floor.material.glossy
    # Without a specular part the exponent is checked but not kept.
    assert ball == Sphere("sphere1", (0.0, 0.0, 0.0), 0.5,
                          Material((0.2, 0.2, 0.2), (0.0, 0.0, 0.0), None))


def test_scene_objects_are_frozen():
    scene = parse(scene_text())
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.camera.fov = 10.0  # type: ignore[misc]
    assert isinstance(scene.lights, tuple) and isinstance(scene.receivers, tuple)


LIGHT_ARRAYS = """\
[[light_arrays]]
min = [-1, -2, 3]
max = [1, 2, 5]
count = [2, 3, 2]
radius = 0.1
radiance = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 2, 2], [3, 3, 3]]

[[light_arrays]]
min = [5, 0, 0]
max = [5, 0, 0]
count = [1, 1, 1]
radius = 0.2
radiance = [4, 4, 4]
"""


def test_light_arrays_expand_in_order_with_cycled_radiance():
    scene = parse(scene_text(extra=LIGHT_ARRAYS))
    lights = scene.lights
    assert len(lights) == 1 + 12 + 1
    assert lights[0].center == (0.0, 0.0, 3.0)  # explicit lights come first
    array = lights[1:13]
    expected_centers = [(x, y, z) for z in (3.5, 4.5) for y in (-2 + 4 / 6, 0.0, 2 - 4 / 6)
                        for x in (-0.5, 0.5)]  # x fastest, then y, then z
    for light, want in zip(array, expected_centers):
        assert light.center == pytest.approx(want, abs=1e-15)
        assert light.radius == 0.1
    palette = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (2.0, 2.0, 2.0), (3.0, 3.0, 3.0)]
    assert [light.radiance for light in array] == [palette[i % 5] for i in range(12)]
    assert lights[13] == Light((5.0, 0.0, 0.0), 0.2, (4.0, 4.0, 4.0))


def test_light_array_lattice_points_follow_the_cell_centre_formula():
    extra = """\
[[light_arrays]]
min = [-3, -3, 2]
max = [3, 3, 2.5]
count = [3, 1, 4]
radius = 0.01
radiance = [1, 1, 1]
"""
    lights = parse(scene_text(extra=extra)).lights[1:]
    zs = [2 + 0.5 * (k + 0.5) / 4 for k in range(4)]
    xs = [-3 + 6 * (i + 0.5) / 3 for i in range(3)]
    assert [light.center for light in lights] == [(x, 0.0, z) for z in zs for x in xs]


def test_light_arrays_alone_are_enough_lights():
    extra = LIGHT_ARRAYS.split("\n\n")[1]
    scene = parse(scene_text(extra=extra, lights=""))
    assert scene.lights == (Light((5.0, 0.0, 0.0), 0.2, (4.0, 4.0, 4.0)),)


def test_boundaries_that_are_allowed():
    camera = CAMERA.replace("fov = 40", "fov = 179.9").replace("width = 32", "width = 4096")
    sh = f"[sh]\nbands = {MAX_BANDS}\n"
    receivers = PLANE + 'material = { albedo = [0.7, 0.35, 0], specular = [0.3, 0.65, 1], ' \
                        'exponent = 1 }\n'
    # A light near a box corner: clear of it in distance although every
    # coordinate is within one radius of the box.
    lights = LIGHT.replace("center = [0, 0, 3]", "center = [1.3, 1.3, 1.3]")
    scene = parse(scene_text(camera=camera, extra=sh, lights=lights, receivers=receivers))
    assert scene.camera.fov == 179.9 and scene.sh.bands == MAX_BANDS
    assert scene.receivers[0].material.exponent == 1.0
    assert parse(scene_text(extra='[sh]\nbands = "auto"\n')).sh.bands is None


def test_error_is_a_value_error_prefixed_by_source():
    with pytest.raises(ValueError, match=r"^my/file\.toml: camera\.fov: "):
        parse_scene(scene_text(camera=CAMERA.replace("fov = 40", "fov = -3")), "my/file.toml")


# --------------------------------------------------------------------------
# Bad scenes

def _replace(section: str, old: str, new: str) -> str:
    assert old in section, old
    return section.replace(old, new)


def cam(old: str, new: str) -> str:
    return scene_text(camera=_replace(CAMERA, old, new))


def grid(old: str, new: str) -> str:
    return scene_text(grid=_replace(GRID, old, new))


def light(old: str, new: str) -> str:
    return scene_text(lights=_replace(LIGHT, old, new))


def plane(extra_lines: str) -> str:
    return scene_text(receivers=PLANE + extra_lines)


def array(**keys: str) -> str:
    fields = {"min": "[-1, -1, 3]", "max": "[1, 1, 3]", "count": "[2, 2, 1]",
              "radius": "0.1", "radiance": "[1, 1, 1]", **keys}
    body = "".join(f"{k} = {v}\n" for k, v in fields.items())
    return scene_text(extra="[[light_arrays]]\n" + body)


# a plane inside the grid box [-1, 1]^3, for [[light_scatter]] around it
INNER_PLANE = _replace(PLANE, "[0, 0, -2]", "[0, 0, -0.5]")


def scatter(receivers: str = INNER_PLANE, **keys: str | None) -> str:
    """A scene with one [[light_scatter]] section; a key given as None is left out."""
    fields = {"around": '"plane0"', "count": "4", "radius": "0.05", "distance": "[0.2, 0.5]",
              "radiance": "[1, 1, 1]", **keys}
    body = "".join(f"{k} = {v}\n" for k, v in fields.items() if v is not None)
    return scene_text(extra="[[light_scatter]]\n" + body, receivers=receivers)


BAD_SCENES = [
    # (id, scene text, substrings the message must contain)
    ("syntax-error", "[camera\nfov = 1\n", ["scene.toml: invalid TOML", "line 1"]),
    ("syntax-bad-value", scene_text(top="name = \n"), ["scene.toml: invalid TOML", "line 1"]),
    ("unknown-key-suggestion", cam("position", "positon"),
     ["scene.toml: camera.positon: unknown key (did you mean 'position'?)"]),
    ("unknown-top-level-key", scene_text(top="lihgts = 1\n"),
     ["scene.toml: lihgts: unknown key (did you mean 'lights'?)"]),
    ("unknown-sh-key", scene_text(extra="[sh]\nband_tol = 0.1\n"),
     ["sh.band_tol: unknown key (did you mean 'band_tolerance'?)"]),
    ("unknown-key-no-match", light("radius", "zzz"),
     ["lights[0].zzz: unknown key (expected one of: center, radius, radiance)"]),
    ("fov-string", cam("fov = 40", 'fov = "wide"'),
     ['scene.toml: camera.fov: must be a number in (0, 180) degrees, got "wide"']),
    ("fov-zero", cam("fov = 40", "fov = 0"), ["camera.fov: must be in (0, 180) degrees, got 0"]),
    ("fov-180", cam("fov = 40", "fov = 180.0"), ["camera.fov: must be in (0, 180)", "got 180.0"]),
    ("bool-for-number", light("radius = 0.5", "radius = true"),
     ["lights[0].radius: must be a number > 0, got true"]),
    ("bool-for-int", cam("width = 32", "width = true"),
     ["camera.width: must be an integer in 1..4096, got true"]),
    ("float-for-int", cam("height = 24", "height = 24.5"),
     ["camera.height: must be an integer in 1..4096, got 24.5"]),
    ("width-too-large", cam("width = 32", "width = 4097"), ["camera.width", "got 4097"]),
    ("vector-length-2", light("[0, 0, 3]", "[0, 3]"),
     ["lights[0].center: must be a list of 3 finite numbers, got [0, 3]"]),
    ("vector-nan", light("[0, 0, 3]", "[nan, 0, 3]"), ["lights[0].center", "got [nan, 0, 3]"]),
    ("vector-inf", cam("[0, -6, 1]", "[0, -inf, 1]"), ["camera.position", "got [0, -inf, 1]"]),
    ("vector-bool", grid("min = [-1, -1, -1]", "min = [-1, false, -1]"),
     ["grid.min", "got [-1, false, -1]"]),
    ("vector-not-a-list", light("[0, 0, 3]", '"up"'), ["lights[0].center", 'got "up"']),
    ("negative-radius", light("radius = 0.5", "radius = -1.0"),
     ["scene.toml: lights[0].radius: must be > 0, got -1.0"]),
    ("nan-radius", light("radius = 0.5", "radius = nan"),
     ["lights[0].radius: must be a finite number > 0, got nan"]),
    ("negative-radiance", light("[1, 1, 1]", "[1, -0.5, 1]"),
     ["lights[0].radiance: must have every component >= 0, got [1.0, -0.5, 1.0]"]),
    ("dark-light", light("[1, 1, 1]", "[0, 0, 0]"),
     ["lights[0].radiance: must have at least one component > 0", "got [0.0, 0.0, 0.0]"]),
    ("bands-zero", scene_text(extra="[sh]\nbands = 0\n"),
     [f'sh.bands: must be "auto" or an integer in 1..{MAX_BANDS}, got 0']),
    ("bands-too-many", scene_text(extra=f"[sh]\nbands = {MAX_BANDS + 1}\n"), ["sh.bands", f"got {MAX_BANDS + 1}"]),
    ("bands-many", scene_text(extra='[sh]\nbands = "many"\n'), ["sh.bands", 'got "many"']),
    ("band-tolerance-one", scene_text(extra="[sh]\nband_tolerance = 1\n"),
     ["sh.band_tolerance: must be in (0, 1), got 1"]),
    ("grid-min-not-below-max", grid("max = [1, 1, 1]", "max = [1, -1, 1]"),
     ["grid.max: must exceed grid.min on every axis (axis y", "max [1.0, -1.0, 1.0]"]),
    ("max-depth-below-uniform", scene_text(grid=GRID + "uniform_depth = 4\nmax_depth = 3\n"),
     ["grid.max_depth: must be >= grid.uniform_depth (4), got 3"]),
    ("depth-too-large", scene_text(grid=GRID + "max_depth = 11\n"),
     ["grid.max_depth: must be an integer in 0..10, got 11"]),
    ("root-zero", scene_text(grid=GRID + "root = [4, 0, 4]\n"),
     ["grid.root: must be a list of 3 integers >= 1, got [4, 0, 4]"]),
    ("mode-unknown", scene_text(grid=GRID + 'mode = "octree"\n'),
     ['grid.mode: must be "adaptive" or "uniform" or "none", got "octree"']),
    ("interpolation-unknown", scene_text(grid=GRID + 'interpolation = "cubic"\n'),
     ['grid.interpolation: must be "taylor_blend" or "trilinear" or "hermite", got "cubic"']),
    ("max-vertices-small", scene_text(grid=GRID + "max_vertices = 7\n"),
     ["grid.max_vertices: must be an integer >= 8, got 7"]),
    ("cull-negative", scene_text(grid=GRID + "cull_tolerance = -0.1\n"),
     ["grid.cull_tolerance: must be >= 0, got -0.1"]),
    ("missing-camera", scene_text(camera=""), ["scene.toml: camera: required table missing"]),
    ("missing-grid", scene_text(grid=""), ["scene.toml: grid: required table missing"]),
    ("missing-fov", cam("fov = 40\n", ""),
     ["camera.fov: required key missing (expected a number in (0, 180) degrees)"]),
    ("camera-at-target", cam("position = [0, -6, 1]", "position = [0, 0, 0]"),
     ["camera.target: must differ from camera.position, got [0.0, 0.0, 0.0]"]),
    ("camera-up-parallel", cam("fov", "up = [0, 12, -2]\nfov"),
     ["camera.up: must not be parallel to the view direction", "got [0.0, 12.0, -2.0]"]),
    ("camera-up-zero", cam("fov", "up = [0, 0, 0]\nfov"),
     ["camera.up: must be non-zero, got [0.0, 0.0, 0.0]"]),
    ("no-lights", scene_text(lights=""),
     ["scene.toml: lights: the scene needs at least one light"]),
    ("too-many-lights", array(min="[-1, -1, 3]", max="[1, 1, 4]", count="[64, 64, 1]"),
     ["scene.toml: lights: at most 4096 lights", "got 4097"]),
    ("lights-not-array", scene_text(lights="[lights]\ncenter = [0, 0, 3]\n"),
     ["lights: must be an array of tables ([[lights]]), got {center = [0, 0, 3]}"]),
    ("no-receivers", scene_text(receivers=""),
     ["scene.toml: receivers: the scene needs at least one receiver"]),
    ("light-hits-plane", scene_text(receivers=_replace(PLANE, "[0, 0, -2]", "[0, 0, 3.2]")),
     ["lights[0]: the light (center [0.0, 0.0, 3.0], radius 0.5) intersects receivers[0] "
      '(plane "plane0"']),
    ("light-hits-sphere", scene_text(receivers=_replace(SPHERE, "[0, 0, 0]", "[0, 0, 2.4]")),
     ["lights[0]: the light (center [0.0, 0.0, 3.0], radius 0.5) intersects receivers[0] "
      '(sphere "sphere0"']),
    ("specular-without-exponent", plane("material = { specular = [0.1, 0, 0] }\n"),
     ["receivers[0].material.exponent: required key missing"]),
    ("exponent-below-one", plane("material = { specular = [0.1, 0, 0], exponent = 0.5 }\n"),
     ["receivers[0].material.exponent: must be >= 1, got 0.5"]),
    ("albedo-plus-specular-above-one",
     plane("material = { albedo = [0.8, 0.5, 0.5], specular = [0.3, 0, 0], exponent = 8 }\n"),
     ["receivers[0].material: albedo + specular must be <= 1 in every channel",
      "[0.8, 0.5, 0.5] + [0.3, 0.0, 0.0]"]),
    ("albedo-above-one", plane("material = { albedo = [1.2, 0.5, 0.5] }\n"),
     ["receivers[0].material.albedo: must have every component in [0, 1], got [1.2, 0.5, 0.5]"]),
    ("material-unknown-key", plane("material = { roughness = 0.5 }\n"),
     ["receivers[0].material.roughness: unknown key"]),
    ("unknown-receiver-type", scene_text(receivers=_replace(PLANE, '"plane"', '"cube"')),
     ['receivers[0].type: must be "plane", "sphere" or "mesh", got "cube"']),
    ("missing-receiver-type", scene_text(receivers=_replace(PLANE, 'type = "plane"\n', "")),
     ["receivers[0].type: required key missing"]),
    ("plane-with-sphere-key", plane("radius = 2\n"),
     ["receivers[0].radius: unknown key (not a key of a plane receiver"]),
    ("sphere-with-plane-key", scene_text(receivers=SPHERE + "normal = [0, 0, 1]\n"),
     ["receivers[0].normal: unknown key (not a key of a sphere receiver"]),
    ("plane-normal-zero", scene_text(receivers=_replace(PLANE, "[0, 0, 1]", "[0, 0, 0]")),
     ["receivers[0].normal: must be non-zero, got [0.0, 0.0, 0.0]"]),
    ("duplicate-receiver-name", scene_text(receivers=PLANE + 'name = "a"\n' + SPHERE
                                           + 'name = "a"\n'),
     ['receivers[1].name: duplicate receiver name "a"']),
    ("irradiance-normal-zero",
     scene_text(extra="[[outputs.irradiance]]\nposition = [0, 0, 0]\nnormal = [0, 0, 0]\n"),
     ["scene.toml: outputs.irradiance[0].normal: must be non-zero, got [0.0, 0.0, 0.0]"]),
    ("irradiance-unknown-key",
     scene_text(extra="[[outputs.irradiance]]\nposition = [0, 0, 0]\nnormals = [0, 0, 1]\n"),
     ["outputs.irradiance[0].normals: unknown key (did you mean 'normal'?)"]),
    ("int-for-bool", scene_text(extra="[outputs]\nimage = 1\n"),
     ["outputs.image: must be true or false, got 1"]),
    ("name-not-string", scene_text(top="name = 3\n"),
     ["scene.toml: name: must be a non-empty string, got 3"]),
    ("array-count-zero", array(count="[2, 0, 1]"),
     ["light_arrays[0].count: must be a list of 3 integers >= 1, got [2, 0, 1]"]),
    ("array-count-product", array(count="[100, 100, 1]"),
     ["light_arrays[0].count: the product of the counts must be <= 4096", "= 10000"]),
    ("array-count-on-flat-axis", array(count="[2, 2, 2]"),
     ["light_arrays[0].count: axis z has min == max, so its count must be 1, got [2, 2, 2]"]),
    ("array-min-above-max", array(max="[1, -2, 3]"),
     ["light_arrays[0].max: must be >= min on every axis (axis y"]),
    ("array-radiance-surplus",
     array(radiance="[[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1], [2, 2, 2]]"),
     ["light_arrays[0].radiance: lists 5 radiances for only 4 lights"]),
    ("array-radiance-item-bad", array(radiance="[[1, 1, 1], [1, 1]]"),
     ["light_arrays[0].radiance[1]: must be a list of 3 finite numbers, got [1, 1]"]),
    ("array-radiance-empty", array(radiance="[]"), ["light_arrays[0].radiance", "got []"]),
    ("scatter-not-array", scene_text(top="light_scatter = 3\n"),
     ["light_scatter: must be an array of tables ([[light_scatter]]), got 3"]),
    ("scatter-unknown-key", scatter(zzz="1"),
     ["light_scatter[0].zzz: unknown key (expected one of: around, count, radius, distance, seed, radiance)"]),
    ("scatter-around-missing", scatter(around=None),
     ["light_scatter[0].around: required key missing (expected a non-empty string)"]),
    ("scatter-around-unknown", scatter(around='"table"'),
     ['light_scatter[0].around: must name a receiver ("plane0"), got "table"']),
    ("scatter-count-zero", scatter(count="0"), ["light_scatter[0].count: must be an integer in 1..4096, got 0"]),
    ("scatter-count-float", scatter(count="2.0"), ["light_scatter[0].count: must be an integer in 1..4096, got 2.0"]),
    ("scatter-radius-negative", scatter(radius="-0.1"), ["light_scatter[0].radius: must be > 0, got -0.1"]),
    ("scatter-distance-missing", scatter(distance=None),
     ["light_scatter[0].distance: required key missing (expected a list [min, max] of 2 finite numbers "
      "with 0 < min <= max)"]),
    ("scatter-distance-number", scatter(distance="0.3"),
     ["light_scatter[0].distance: must be a list [min, max] of 2 finite numbers with 0 < min <= max, got 0.3"]),
    ("scatter-distance-three", scatter(distance="[0.1, 0.2, 0.3]"),
     ["light_scatter[0].distance: must be a list [min, max]", "got [0.1, 0.2, 0.3]"]),
    ("scatter-distance-reversed", scatter(distance="[0.5, 0.2]"),
     ["light_scatter[0].distance: must be a list [min, max]", "got [0.5, 0.2]"]),
    ("scatter-distance-zero", scatter(distance="[0, 0.2]"),
     ["light_scatter[0].distance: must be a list [min, max]", "got [0, 0.2]"]),
    ("scatter-distance-bool", scatter(distance="[true, 0.2]"),
     ["light_scatter[0].distance: must be a list [min, max]", "got [true, 0.2]"]),
    ("scatter-distance-inside-the-light", scatter(radius="0.2", distance="[0.1, 0.25]"),
     ["light_scatter[0].distance: max must be >= 1.5 * radius = 0.3, got [0.1, 0.25]"]),
    ("scatter-seed-negative", scatter(seed="-1"), ["light_scatter[0].seed: must be an integer >= 0, got -1"]),
    ("scatter-seed-bool", scatter(seed="true"), ["light_scatter[0].seed: must be an integer >= 0, got true"]),
    ("scatter-radiance-surplus", scatter(count="2", radiance="[[1, 1, 1], [1, 1, 1], [2, 2, 2]]"),
     ["light_scatter[0].radiance: lists 3 radiances for only 2 lights (count 2); the surplus would be unused"]),
    ("scatter-dark", scatter(radiance="[0, 0, 0]"), ["light_scatter[0].radiance: must have at least one component > 0"]),
    ("scatter-too-many-lights", scatter(count="4096"),
     ["scene.toml: lights: at most 4096 lights are allowed in total, got 4097 "
      "(1 in lights + 0 from light_arrays + 4096 from light_scatter)"]),
    ("scatter-around-a-plane-outside-the-grid", scatter(receivers=PLANE),
     ['light_scatter[0].around: receivers[0] (plane "plane0" through [0.0, 0.0, -2.0] with normal '
      '[0.0, 0.0, 1.0]) has no surface inside the grid box to place lights around']),
    ("scatter-gives-up", scatter(receivers=_replace(PLANE, "[0, 0, -2]", "[0, 0, 0.9]")),
     ["scene.toml: light_scatter[0]: placed only 0 of 4 lights after 200 candidates (200 outside the grid box, "
      "0 closer than 0.2 to a receiver)"]),
    ("scatter-crowded-by-another-receiver",
     scatter(receivers=INNER_PLANE + _replace(INNER_PLANE, "[0, 0, -0.5]", "[0, 0, -0.3]"), distance="[0.1, 0.15]"),
     ["light_scatter[0]: placed only 0 of 4 lights after 200 candidates (0 outside the grid box, "
      "200 closer than 0.1 to a receiver)"]),
    ("light-touches-a-sphere-from-inside", scene_text(
        lights=LIGHT.replace("[0, 0, 3]", "[0, 0, 0.3]").replace("0.5", "0.1", 1),
        receivers=_replace(SPHERE, "radius = 0.5", "radius = 0.35")),
     ['lights[0]: the light (center [0.0, 0.0, 0.3], radius 0.1) intersects receivers[0] (sphere "sphere0", '
      "center [0.0, 0.0, 0.0], radius 0.35; distance 0.05 <= radius); lights must not touch receivers"]),
]


@pytest.mark.parametrize("text, fragments", [case[1:] for case in BAD_SCENES],
                         ids=[case[0] for case in BAD_SCENES])
def test_bad_scene_is_rejected_with_path_and_value(text, fragments):
    with pytest.raises(SceneError) as info:
        parse(text)
    message = str(info.value)
    assert message.startswith("scene.toml: ")
    for fragment in fragments:
        assert fragment in message


def test_bad_scene_ids_are_unique():
    ids = [case[0] for case in BAD_SCENES]
    assert len(ids) == len(set(ids))


# --------------------------------------------------------------------------
# Loading files and packaged scenes

def test_load_scene_from_path_uses_the_file_stem_as_name(tmp_path: Path):
    path = tmp_path / "my_scene.toml"
    path.write_text(scene_text(), encoding="utf-8")
    for spec in (path, str(path)):
        scene = load_scene(spec)
        assert scene.name == "my_scene" and scene.source == str(path)


def test_load_scene_errors_name_the_file(tmp_path: Path):
    path = tmp_path / "broken.toml"
    path.write_text(scene_text(lights=""), encoding="utf-8")
    with pytest.raises(SceneError, match=r"broken\.toml: lights: "):
        load_scene(path)


def test_missing_file_names_path_and_packaged_scenes(tmp_path: Path, monkeypatch):
    (tmp_path / "alpha.toml").write_text(scene_text(), encoding="utf-8")
    (tmp_path / "beta.toml").write_text(scene_text(), encoding="utf-8")
    monkeypatch.setattr(schema, "SCENES_DIR", tmp_path)
    missing = tmp_path / "nowhere" / "gone.toml"
    with pytest.raises(SceneError) as info:
        load_scene(missing)
    assert str(info.value).startswith(f"{missing}: no such scene file")
    assert "alpha, beta" in str(info.value)
    with pytest.raises(SceneError, match=r"^gamma: no such scene file; packaged scenes: alpha"):
        load_scene("gamma")


def test_packaged_scene_names_resolve(tmp_path: Path, monkeypatch):
    (tmp_path / "default.toml").write_text(scene_text(top='name = "dflt"\n'), encoding="utf-8")
    (tmp_path / "other.toml").write_text(scene_text(), encoding="utf-8")
    (tmp_path / "notes.md").write_text("not a scene", encoding="utf-8")
    monkeypatch.setattr(schema, "SCENES_DIR", tmp_path)
    assert packaged_scenes() == ["default", "other"]
    assert load_scene(None).name == "dflt"
    assert load_scene("other").source == str(tmp_path / "other.toml")
    # With ".toml" the string is a path relative to the working directory.
    monkeypatch.chdir(tmp_path / "..")
    with pytest.raises(SceneError, match=r"^other\.toml: no such scene file"):
        load_scene("other.toml")


def test_non_utf8_file_is_a_scene_error(tmp_path: Path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(SceneError, match=r"latin1\.toml: not UTF-8 text"):
        load_scene(path)


@pytest.mark.parametrize("center", ["[0, 0, 0.5]", "[0, 0, 1.4]", "[0, 0, 1.5]"],
                         ids=["inside", "reaching-in", "touching"])
def test_lights_may_lie_in_the_grid_domain(center: str):
    scene = parse(light("[0, 0, 3]", center))
    assert scene.lights[0].center[2] == float(center.split(",")[2].rstrip("]"))


@pytest.mark.parametrize("name", packaged_scenes())
def test_packaged_scenes_are_valid(name: str):
    scene = load_scene(name)
    assert scene.lights and scene.receivers
    assert all(math.isfinite(c) for light in scene.lights for c in light.center)


def _reference_example(section: str) -> str:
    reference = (Path(schema.__file__).parent / "scenes" / "schema.md").read_text(encoding="utf-8")
    return reference.split(f"## {section}", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]


def test_schema_reference_example_parses():
    scene = parse(_reference_example("Minimal example"))
    assert len(scene.lights) == 1 and isinstance(scene.receivers[0], Plane)


def test_schema_reference_light_scatter_example_parses():
    scene = parse(_reference_example("`[[light_scatter]]`"))
    assert len(scene.lights) == 2500 and {light.radius for light in scene.lights} == {0.01}
    assert [r.name for r in scene.receivers] == ["floor", "ring"]


def test_a_light_inside_a_sphere_receiver_may_stay_clear_of_its_surface():
    # the rule is the distance to the surface, as for a closed mesh
    scene = parse(scene_text(lights=LIGHT.replace("[0, 0, 3]", "[0, 0, 0.1]").replace("0.5", "0.1", 1),
                             receivers=SPHERE))
    assert scene.lights[0].center == (0.0, 0.0, 0.1)

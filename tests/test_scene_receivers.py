"""Receivers (derive/scene/model/receivers.py) and the cells they occupy (derive/scene/geometry/occupancy.py).

Every registered type implements the Receiver protocol; rays hit where the ray-plane and
ray-sphere formulas of the renderer before the protocol said, and where Embree says for meshes;
distances equal brute force over every triangle; the cells kept on the packaged scenes are
those the rules before occupancies kept (a plane's infinite slab, a sphere's nearest and
farthest points, every triangle of a mesh); surface samples are uniform by area with the right
normals; and [[light_scatter]] places its lights deterministically in the distance band, clear
of every receiver."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from scipy import stats

from derive.scene.grid import lighting
from derive.scene.geometry import meshes, occupancy
from derive.scene.render import render
from derive.scene.grid.grid import GridBuilder, GridDomain
from derive.scene.geometry.occupancy import Occupancy, cells_meeting
from derive.scene.model.receivers import RECEIVER_TYPES, Mesh, Plane, Receiver, Sphere
from derive.scene.model.schema import Material, load_scene, packaged_scenes, parse_scene
from test_scene_schema import scene_text

MATTE = Material((0.8, 0.8, 0.8), (0.0, 0.0, 0.0), None)

RECEIVER_TABLES = {
    "plane": '[[receivers]]\ntype = "plane"\nname = "floor"\npoint = [0, 0, -0.5]\nnormal = [0, 0, 1]\n',
    "sphere": '[[receivers]]\ntype = "sphere"\nname = "ball"\ncenter = [0.1, 0, 0]\nradius = 0.5\n',
    "mesh": '[[receivers]]\ntype = "mesh"\nname = "ico"\nshape = "icosphere"\nsubdivisions = 2\nscale = 0.5\n',
}


def _parse(text: str):
    return parse_scene(text, "scene.toml")


def _rays(n: int, seed: int = 0):
    """Rays from the scene's camera [0, -6, 1] towards the unit box; the last tenth turned away."""
    rng = np.random.default_rng(seed)
    eye = np.array([0.0, -6.0, 1.0])
    dirs = rng.uniform(-0.9, 0.9, (n, 3)) - eye
    dirs[-(n // 10):] *= -1
    return eye, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def _brute_distance(tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(trimesh.triangles.closest_point(tri, np.broadcast_to(p, (len(tri), 3))) - p,
                                    axis=1).min() for p in points])


def _soup(tri: np.ndarray) -> meshes.TriangleSoup:
    """A soup of separate triangles (no shared vertices) with face normals as vertex normals."""
    tri = np.asarray(tri, float)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return meshes.TriangleSoup(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), np.repeat(n, 3, axis=0))


# ------------------------------------------------------------------ the protocol

@pytest.mark.parametrize("kind", list(RECEIVER_TYPES))
def test_each_registered_type_reads_its_table_and_implements_the_protocol(kind):
    cls = RECEIVER_TYPES[kind]
    assert cls.kind == kind and dataclasses.is_dataclass(cls)
    receiver = _parse(scene_text(receivers=RECEIVER_TABLES[kind])).receivers[0]
    assert type(receiver) is cls and isinstance(receiver, Receiver)
    with pytest.raises(dataclasses.FrozenInstanceError):
        receiver.name = "other"  # type: ignore[misc]
    assert receiver.describe().startswith(f'{kind} "{receiver.name}"') and receiver.material == MATTE

    eye, dirs = _rays(400)
    t, normal = receiver.intersect(eye, dirs)
    assert t.shape == (400,) and normal.shape == (400, 3)
    hit = np.isfinite(t)
    assert 20 < hit.sum() < 400 and np.all(t[hit] > 1e-9)
    np.testing.assert_allclose(np.linalg.norm(normal[hit], axis=1), 1.0, rtol=1e-12)
    assert np.all(normal[~hit] == 0)
    # a hit point is on the surface
    np.testing.assert_allclose(receiver.clearance(eye + t[hit, None] * dirs[hit]), 0.0, atol=1e-12)

    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    occupied = receiver.occupancy(lo, hi)
    assert isinstance(occupied, Occupancy) and len(occupied) > 0
    assert occupied.triangles.shape[1:] == (3, 3) and occupied.spheres.shape[1:] == (4,)

    rng = np.random.default_rng(1)
    points, normals = receiver.sample_surface(50, rng, lo, hi)
    assert points.shape == normals.shape == (50, 3)
    np.testing.assert_allclose(receiver.clearance(points), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-12)
    assert receiver.clearance(points + 0.1 * normals).shape == (50,)


def test_the_registry_lists_each_type_once_under_its_kind():
    assert list(RECEIVER_TYPES) == ["plane", "sphere", "mesh"]
    assert [cls.kind for cls in RECEIVER_TYPES.values()] == list(RECEIVER_TYPES)


# ------------------------------------------------------------------ rays

def _plane_hit_before(eye, dirs, point, normal):
    """render._plane_hit before the Receiver protocol."""
    n = np.asarray(normal, float)
    denom = dirs @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((np.asarray(point, float) - eye) @ n) / denom
    return np.where((np.abs(denom) > 1e-12) & (t > 1e-9), t, np.inf)


def _sphere_hit_before(eye, dirs, center, radius):
    """render._sphere_hit before the Receiver protocol."""
    oc = eye - np.asarray(center, float)
    b = dirs @ oc
    c = oc @ oc - radius * radius
    disc = b * b - c
    ok = disc >= 0
    root = np.sqrt(np.where(ok, disc, 0))
    near, far = -b - root, -b + root
    return np.where(ok & (near > 1e-9), near, np.where(ok & (far > 1e-9), far, np.inf))


@pytest.mark.parametrize("eye", [[0.0, -6.0, 1.0], [0.1, 0.2, 0.1]], ids=["outside", "inside-the-sphere"])
def test_analytic_rays_hit_where_the_formulas_before_the_protocol_did(eye):
    eye = np.array(eye)
    rng = np.random.default_rng(4)
    dirs = rng.normal(size=(300, 3))
    plane = Plane("floor", (0.0, 0.0, -0.5), (0.0, 0.6, 0.8), MATTE)
    dirs[:5] = np.cross(plane.normal, dirs[:5])                   # parallel to the plane
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ball = Sphere("ball", (0.1, 0.0, 0.0), 0.5, MATTE)
    t, normal = plane.intersect(eye, dirs)
    np.testing.assert_array_equal(t, _plane_hit_before(eye, dirs, plane.point, plane.normal))
    assert np.all(np.isinf(t[:5]))
    np.testing.assert_array_equal(normal[np.isfinite(t)], np.tile(plane.normal, (np.isfinite(t).sum(), 1)))
    t, normal = ball.intersect(eye, dirs)
    np.testing.assert_array_equal(t, _sphere_hit_before(eye, dirs, ball.center, ball.radius))
    hit = np.isfinite(t)
    outward = eye + t[hit, None] * dirs[hit] - np.asarray(ball.center)
    np.testing.assert_array_equal(normal[hit], outward / np.linalg.norm(outward, axis=1, keepdims=True))


def test_mesh_rays_are_embrees_first_hits_with_interpolated_normals():
    soup = meshes.procedural("torus", 0, 0.3, 24, 0.7, (0.05, 0.0, 0.1))
    ring = Mesh("ring", "torus", soup, MATTE)
    eye, dirs = _rays(500, seed=2)
    t, normal = ring.intersect(eye, dirs)
    t_ref, _, _, normal_ref = meshes.first_hits([soup], eye, dirs)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(normal, normal_ref)
    assert 50 < np.isfinite(t).sum() < 500


def test_trace_shades_the_nearest_receiver_with_its_normal_facing_the_camera():
    scene = _parse(scene_text(receivers="".join(RECEIVER_TABLES.values())).replace(
        'name = "ico"', 'name = "ico"\ntranslate = [0.6, 0.3, 0.2]'))
    hits = render.trace(scene)
    from derive.scene.render.render import camera_rays
    eye, dirs = camera_rays(scene.camera)
    each = np.stack([rec.intersect(eye, dirs)[0] for rec in scene.receivers])       # (receivers, pixels)
    nearest = each.argmin(axis=0)
    assert set(hits.receiver.tolist()) == {0, 1, 2}
    np.testing.assert_array_equal(hits.receiver, nearest[hits.shaded])
    t = each.min(axis=0)[hits.shaded]
    np.testing.assert_allclose(hits.position, eye + t[:, None] * dirs[hits.shaded], atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", hits.normal, dirs[hits.shaded]) <= 0)


# ------------------------------------------------------------------ distances

MIXED = np.concatenate([
    np.array([[[-3, -3, 0], [3, -3, 0], [3, 3, 0]], [[-3, -3, 0], [3, 3, 0], [-3, 3, 0]]], float),
    meshes.procedural("icosphere", 2, 0.25, 64, 0.3, (0.2, 0.1, 0.5)).triangles,
])                                      # two huge triangles under 320 small ones: two size groups


@pytest.mark.parametrize("soup", [
    meshes.procedural("icosphere", 2, 0.25, 64, 0.6, (0.0, 0.0, 0.0)),
    meshes.procedural("torus", 0, 0.3, 16, 0.8, (0.1, 0.0, 0.0)),
    _soup(MIXED),
], ids=["icosphere", "torus", "floor-and-ball"])
def test_mesh_clearance_is_the_brute_force_distance_to_every_triangle(soup, monkeypatch):
    rng = np.random.default_rng(9)
    points = np.concatenate([rng.normal(size=(150, 3)) * 0.8, rng.normal(size=(30, 3)) * 6,
                             soup.triangles[:20].mean(axis=1)])          # near, far, and on the surface
    mesh = Mesh("m", "test", soup, MATTE)
    exact = _brute_distance(soup.triangles, points)
    np.testing.assert_allclose(mesh.clearance(points), exact, rtol=1e-12, atol=1e-15)
    with monkeypatch.context() as few:
        few.setattr(meshes.Proximity, "PAIRS_PER_BATCH", 500)            # many small batches of candidates
        np.testing.assert_allclose(mesh.clearance(points), exact, rtol=1e-12, atol=1e-15)
    within = mesh.clearance(points, within=0.2)
    close = exact <= 0.2
    assert 10 < close.sum() < len(points) - 10
    np.testing.assert_allclose(within[close], exact[close], rtol=1e-12, atol=1e-15)
    assert np.all(np.isinf(within[~close]))


def test_plane_and_sphere_clearance_are_the_distances_to_their_surfaces():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(200, 3))
    plane = Plane("p", (0.0, 0.0, 0.2), (0.6, 0.0, 0.8), MATTE)
    ball = Sphere("b", (0.1, 0.0, 0.0), 0.5, MATTE)
    np.testing.assert_allclose(plane.clearance(points), np.abs((points - [0, 0, 0.2]) @ [0.6, 0, 0.8]), rtol=1e-14)
    radial = np.linalg.norm(points - [0.1, 0, 0], axis=1)
    np.testing.assert_allclose(ball.clearance(points), np.abs(radial - 0.5), rtol=1e-14)
    assert (radial < 0.5).any()                                     # inside the ball too


# ------------------------------------------------------------------ occupancy and the cells the grid keeps

def _slab_keep(plane, lo, hi):
    """The plane rule before occupancies: the box's centre within its half-extent of the plane."""
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    n = np.asarray(plane.normal, float)
    return np.abs((centre - np.asarray(plane.point)) @ n) <= np.abs(half) @ np.abs(n) + 1e-9 * np.linalg.norm(half, axis=1)


def _sphere_keep(sphere, lo, hi):
    c, slack = np.asarray(sphere.center, float), 1e-9 * np.linalg.norm((hi - lo) / 2, axis=1)
    nearest = np.linalg.norm(np.clip(c, lo, hi) - c, axis=1)
    farthest = np.linalg.norm(np.maximum(np.abs(lo - c), np.abs(hi - c)), axis=1)
    return (nearest <= sphere.radius + slack) & (farthest >= sphere.radius - slack)


# each receiver type's cell rule before occupancies (derive/scene/render/render.py, cells_meeting_receivers)
RULES_BEFORE = {"plane": _slab_keep, "sphere": _sphere_keep,
                "mesh": lambda mesh, lo, hi: meshes.cells_meeting(mesh.soup, lo, hi)}


def _keep_before(receivers):
    def keep(lo, hi):
        out = np.zeros(len(lo), bool)
        for rec in receivers:
            out |= RULES_BEFORE[rec.kind](rec, lo, hi)
        return out
    return keep


def _lattice(lo0, hi0, root, depth):
    n = np.array(root) * 2**depth
    h = (hi0 - lo0) / n
    ijk = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    return lo0 + ijk * h, lo0 + ijk * h + h


# the paper-class scenes' 0.5-1M triangles take the NumPy walks below minutes; the C++ builder's
# cells are proved against the same NumPy tests on small scenes (tests/test_grid_builder.py)
LARGE_SCENES = {"paper_object", "paper_room", "paper_regime_object", "paper_regime_room"}


@pytest.mark.parametrize("name", [n for n in packaged_scenes() if n not in LARGE_SCENES])
def test_the_grid_keeps_the_cells_it_kept_before_occupancies_on_the_packaged_scenes(name):
    scene = load_scene(name)
    domain = GridDomain(np.array(scene.grid.min), np.array(scene.grid.max), tuple(scene.grid.root), 4)
    walks = []
    for keep in (render.cells_meeting_receivers(scene.receivers), _keep_before(scene.receivers)):
        # the builder's own walk: root cells, then the children of kept cells
        builder = GridBuilder(domain, lighting.KernelCalls(), lighting.Lights.from_scene(scene.lights), 1,
                              np.ones((3, 1)), keep, None)
        cells = [builder.root_cells()]
        for level in range(4):
            cells.append(builder.children(level, cells[-1]))
        walks.append(cells)
    for depth, (now, before) in enumerate(zip(*walks)):
        assert len(now) > 0
        np.testing.assert_array_equal(now, before, err_msg=f"{name} depth {depth}")
    # and on every cell of a lattice, not only on the children of kept cells
    lo, hi = _lattice(domain.lo, domain.hi, domain.root, 3)
    np.testing.assert_array_equal(render.cells_meeting_receivers(scene.receivers)(lo, hi),
                                  _keep_before(scene.receivers)(lo, hi), err_msg=f"{name}, every cell at depth 3")


@pytest.mark.parametrize("offset", [0.0, 1e-13, -1e-13, 5e-4])
def test_a_floor_on_cell_faces_keeps_the_cells_on_both_sides_as_its_slab_did(offset):
    # grid min at z = -0.05, floor at z = 0: from depth 1 on, z = 0 is a face between two layers
    floor = Plane("floor", (0.3, -0.2, offset), (0.0, 0.0, 1.0), MATTE)
    keep = render.cells_meeting_receivers([floor])
    for depth in range(5):
        lo, hi = _lattice(np.array([-2.0, -2.0, -0.05]), np.array([2.0, 2.0, 0.05]), (4, 4, 1), depth)
        kept, slab = keep(lo, hi), _slab_keep(floor, lo, hi)
        np.testing.assert_array_equal(kept, slab)
        layers = np.unique(lo[kept, 2]).size
        assert layers == (1 if depth == 0 or offset == 5e-4 else 2)


def test_a_tilted_plane_keeps_the_cells_its_slab_meets_also_when_few_cells_are_asked_about():
    rng = np.random.default_rng(12)
    lo0, hi0 = np.array([-1.0, -0.5, -0.25]), np.array([1.0, 1.5, 0.75])
    lo, hi = _lattice(lo0, hi0, (2, 2, 2), 3)
    for _ in range(12):
        normal = rng.normal(size=3)
        plane = Plane("p", tuple(rng.uniform(lo0, hi0)), tuple(normal / np.linalg.norm(normal)), MATTE)
        occupied = plane.occupancy(lo0, hi0)
        slab = _slab_keep(plane, lo, hi)
        np.testing.assert_array_equal(cells_meeting(occupied, lo, hi), slab)
        np.testing.assert_array_equal(cells_meeting(occupied, lo, hi, chunk=64), slab)
        few = rng.choice(len(lo), 40, replace=False)                 # the polygon spans more cells than asked
        np.testing.assert_array_equal(cells_meeting(occupied, lo[few], hi[few]), slab[few])


def test_a_planes_occupancy_is_its_polygon_in_the_grown_box():
    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    margin = 1e-6 * np.linalg.norm(hi - lo)
    floor = Plane("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), MATTE)
    tri = floor.occupancy(lo, hi).triangles
    assert np.all(tri[..., 2] == 0.0)                               # the floor's height is kept exactly
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert area == pytest.approx((2 + 2 * margin) ** 2, rel=1e-12)
    diagonal = Plane("d", (0.0, 0.0, 0.0), (math.sqrt(0.5), math.sqrt(0.5), 0.0), MATTE)
    tri = diagonal.occupancy(lo, hi).triangles
    assert np.all(tri >= lo - margin * (1 + 1e-9)) and np.all(tri <= hi + margin * (1 + 1e-9))
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert area == pytest.approx(2 * math.sqrt(2) * 2, rel=1e-5)     # a 2 sqrt(2) x 2 rectangle
    assert len(Plane("far", (0.0, 0.0, 3.0), (0.0, 0.0, 1.0), MATTE).occupancy(lo, hi)) == 0


def test_occupancies_merge_and_hold_what_meets_the_box():
    soup = meshes.procedural("icosphere", 2, 0.25, 64, 1.0, (0.0, 0.0, 0.0))
    lo, hi = np.array([0.2, -1.0, -1.0]), np.array([2.0, 1.0, 1.0])
    part = Mesh("m", "test", soup, MATTE).occupancy(lo, hi)
    tri, margin = soup.triangles, 1e-6 * np.linalg.norm(hi - lo)
    expected = np.all((tri.max(axis=1) >= lo - margin) & (tri.min(axis=1) <= hi + margin), axis=1)
    assert 0 < len(part.triangles) == expected.sum() < len(tri)
    ball = Sphere("b", (0.0, 0.0, 3.0), 0.5, MATTE).occupancy(lo, hi)
    np.testing.assert_array_equal(ball.spheres, [[0.0, 0.0, 3.0, 0.5]])
    merged = Occupancy.merge([part, ball, Plane("f", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), MATTE).occupancy(lo, hi)])
    assert len(merged.triangles) == len(part.triangles) + 2 and len(merged.spheres) == 1
    assert len(Occupancy.merge([])) == 0
    with pytest.raises(ValueError, match="not on one lattice"):
        cells_meeting(merged, np.array([[0.0, 0, 0], [0.3, 0, 0]]), np.array([[1.0, 1, 1], [1.5, 1, 1]]))
    assert occupancy.SLACK == 1e-9


# ------------------------------------------------------------------ surface samples

def test_sphere_samples_are_uniform_on_the_sphere_with_outward_normals():
    ball = Sphere("b", (0.1, -0.2, 0.3), 0.5, MATTE)
    points, normals = ball.sample_surface(4000, np.random.default_rng(0), None, None)
    np.testing.assert_allclose(normals, (points - ball.center) / 0.5, atol=1e-14)
    # on a sphere each coordinate of a uniform point is uniform on [-r, r] (Archimedes)
    for axis in range(3):
        assert stats.kstest(normals[:, axis], stats.uniform(-1, 2).cdf).pvalue > 1e-3


def test_plane_samples_are_uniform_over_its_polygon_in_the_box():
    lo, hi = np.array([-2.0, -1.0, -0.05]), np.array([2.0, 1.0, 0.3])
    floor = Plane("floor", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), MATTE)
    points, normals = floor.sample_surface(4000, np.random.default_rng(1), lo, hi)
    assert np.all(points[:, 2] == 0.0) and np.all(normals == [0.0, 0.0, 1.0])
    for axis in range(2):
        assert stats.kstest(points[:, axis], stats.uniform(lo[axis], hi[axis] - lo[axis]).cdf).pvalue > 1e-3
    tilted = Plane("t", (0.0, 0.0, 0.1), (0.0, 0.6, 0.8), MATTE)
    points, _ = tilted.sample_surface(500, np.random.default_rng(2), lo, hi)
    assert np.all((points >= lo - 1e-12) & (points <= hi + 1e-12))
    np.testing.assert_allclose(tilted.clearance(points), 0.0, atol=1e-14)
    with pytest.raises(ValueError, match="does not cross the box"):
        Plane("above", (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), MATTE).sample_surface(5, np.random.default_rng(), lo, hi)


def test_mesh_samples_are_uniform_by_area_with_interpolated_normals():
    # a right triangle of area 1/2 and one of area 3/2: a quarter of the samples on the first
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[2, 0, 0], [5, 0, 0], [2, 1, 0]]], float)
    flat = Mesh("flat", "test", _soup(tri), MATTE)
    points, normals = flat.sample_surface(20000, np.random.default_rng(3), None, None)
    first = points[:, 0] < 1.5
    assert first.mean() == pytest.approx(0.25, abs=0.015)
    # uniform on the unit right triangle: P(x <= a) = 1 - (1 - a)^2
    assert stats.kstest(points[first, 0], lambda a: 1 - (1 - np.clip(a, 0, 1)) ** 2).pvalue > 1e-3
    np.testing.assert_array_equal(normals, np.tile([0.0, 0.0, 1.0], (len(points), 1)))
    ball = Mesh("ico", "test", meshes.procedural("icosphere", 3, 0.25, 64, 0.5, (0.0, 0.0, 0.0)), MATTE)
    points, normals = ball.sample_surface(2000, np.random.default_rng(4), None, None)
    np.testing.assert_allclose(ball.clearance(points), 0.0, atol=1e-12)
    radial = points / np.linalg.norm(points, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, normals).min() > 0.999      # outward, near the sphere's normal


# ------------------------------------------------------------------ [[light_scatter]]

SCATTER_SCENE = """
[camera]
position = [0, -4, 2]
target = [0, 0, 0.3]
fov = 40
width = 32
height = 24
[grid]
min = [-1, -1, -0.05]
max = [1, 1, 1.2]
[[lights]]
center = [0, 0, 3]
radius = 0.5
radiance = [1, 1, 1]
[[light_scatter]]
around = "{around}"
count = {count}
radius = 0.01
distance = [0.03, 0.2]
seed = {seed}
radiance = [[1, 0, 0], [0, 0, 1]]
[[receivers]]
type = "plane"
name = "floor"
point = [0, 0, 0]
normal = [0, 0, 1]
[[receivers]]
type = "mesh"
name = "ico"
shape = "icosphere"
subdivisions = 3
scale = 0.35
translate = [0.1, 0, 0.5]
[[receivers]]
type = "sphere"
name = "ball"
center = [-0.6, 0.5, 0.3]
radius = 0.2
"""


def _scatter(around="ico", count=300, seed=5):
    return _parse(SCATTER_SCENE.format(around=around, count=count, seed=seed))


@pytest.mark.parametrize("around", ["ico", "floor", "ball"])
def test_scattered_lights_lie_in_the_distance_band_clear_of_every_receiver(around):
    scene = _scatter(around)
    assert len(scene.lights) == 1 + 300 and scene.lights[0].center == (0.0, 0.0, 3.0)   # explicit lights first
    scattered = scene.lights[1:]
    centres = np.array([light.center for light in scattered])
    assert all(light.radius == 0.01 for light in scattered)
    assert [light.radiance for light in scattered] == [((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))[j % 2] for j in range(300)]
    assert np.all((centres >= scene.grid.min) & (centres <= scene.grid.max))
    target = next(r for r in scene.receivers if r.name == around)
    band = target.clearance(centres)
    assert band.min() >= 0.03 - 1e-12 and band.max() <= 0.2 + 1e-12
    assert band.max() - band.min() > 0.1                                # the band is filled, not one shell
    for receiver in scene.receivers:
        assert receiver.clearance(centres).min() >= 0.03 - 1e-12        # >= min and >= 1.5 radius = 0.015


def test_scattered_lights_depend_only_on_the_seed():
    a, b, c = _scatter(seed=5), _scatter(seed=5), _scatter(seed=6)
    assert a.lights == b.lights and a.lights != c.lights
    assert len(_scatter(count=2).lights) == 3


def test_the_documented_scene_of_2500_lights_around_a_mesh_places_them_all():
    from pathlib import Path
    from derive.scene.model import schema
    reference = (Path(schema.__file__).parent / "scenes" / "schema.md").read_text(encoding="utf-8")
    section = reference.split("## `[[light_scatter]]`", 1)[1]
    scene = _parse(section.split("```toml\n", 1)[1].split("```", 1)[0])
    ring = scene.receivers[1]
    assert len(scene.lights) == 2500 and ring.kind == "mesh"
    band = ring.clearance(np.array([light.center for light in scene.lights]))
    assert band.min() >= 0.03 - 1e-12 and band.max() <= 0.45 + 1e-12

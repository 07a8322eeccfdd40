"""Mesh receivers (derive.scene.geometry.meshes): files and procedural shapes in the schema, with their
errors; Embree's first hits against a brute-force double-precision ray-triangle reference; the
cells a mesh meets (conservative: no cell holding a surface point is dropped, no cell far from
the surface is kept); the light-to-mesh distance; and a mesh that is a plane renders the
plane's image."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from derive.scene.geometry import meshes
from derive.scene.render import render
from derive.scene.run import simulate
from derive.scene.model.schema import Mesh, SceneError, parse_scene
from test_scene_schema import CAMERA, GRID, LIGHT, scene_text

ICOSPHERE = """\
[[receivers]]
type = "mesh"
name = "ball"
shape = "icosphere"
subdivisions = {subdivisions}
scale = 0.5
translate = [0.1, 0.0, 0.0]
"""


def parse(text, base_dir=None):
    return parse_scene(text, "scene.toml", base_dir=base_dir)


def _mesh_scene(receiver: str, lights: str = LIGHT) -> str:
    return scene_text(lights=lights, receivers=receiver)


def _samples_on(soup, n, rng):
    """Uniform points on random triangles of the mesh."""
    tri = soup.triangles[rng.integers(len(soup.faces), size=n)]
    a, b = rng.random((2, n))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    return tri[:, 0] + a[:, None] * (tri[:, 1] - tri[:, 0]) + b[:, None] * (tri[:, 2] - tri[:, 0])


def _brute_force_hits(eye, dirs, vertices, faces):
    """Nearest ray-triangle hit over every triangle (Moller-Trumbore, double): (t, face)."""
    tri = vertices[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    best_t, best_f = np.full(len(dirs), np.inf), np.full(len(dirs), -1)
    for i, d in enumerate(dirs):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        s = eye - tri[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.einsum("ij,ij->i", s, p) / det
            q = np.cross(s, e1)
            v = (q @ d) / det
            t = np.einsum("ij,ij->i", e2, q) / det
        ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if ok.any():
            k = np.flatnonzero(ok)[np.argmin(t[ok])]
            best_t[i], best_f[i] = t[k], k
    return best_t, best_f


# ------------------------------------------------------------------ the schema

@pytest.mark.parametrize("subdivisions", [0, 2, 3])
def test_an_icosphere_has_20_times_4_to_the_subdivisions_triangles(subdivisions):
    scene = parse(_mesh_scene(ICOSPHERE.format(subdivisions=subdivisions)))
    mesh = scene.receivers[0]
    assert isinstance(mesh, Mesh) and mesh.name == "ball" and mesh.triangles == 20 * 4 ** subdivisions
    assert "icosphere(subdivisions=%d)" % subdivisions in mesh.source
    radius = np.linalg.norm(mesh.soup.vertices - [0.1, 0.0, 0.0], axis=1)
    np.testing.assert_allclose(radius, 0.5, rtol=1e-12)        # scaled, then translated
    np.testing.assert_allclose(np.linalg.norm(mesh.soup.vertex_normals, axis=1), 1.0, rtol=1e-12)
    assert not mesh.soup.vertices.flags.writeable


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb", ".stl"])
def test_a_mesh_file_is_found_next_to_the_scene_file(tmp_path: Path, suffix):
    sub = tmp_path / "meshes"
    sub.mkdir()
    source = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    source.export(sub / f"ball{suffix}")
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(_mesh_scene(f'[[receivers]]\ntype = "mesh"\nfile = "meshes/ball{suffix}"\nscale = 0.5\n'))
    from derive.scene.model.schema import load_scene
    mesh = load_scene(scene_file).receivers[0]
    assert mesh.name == "mesh0" and mesh.triangles == len(source.faces)
    assert mesh.source == str(tmp_path / "meshes" / f"ball{suffix}")
    np.testing.assert_allclose(np.linalg.norm(mesh.soup.vertices, axis=1), 0.5, rtol=1e-6)


def test_a_scene_of_several_meshes_in_one_file_is_concatenated(tmp_path: Path):
    both = trimesh.Scene([trimesh.creation.icosphere(subdivisions=1, radius=0.3),
                          trimesh.creation.box(extents=(0.2, 0.2, 0.2))])
    both.export(tmp_path / "two.glb")
    mesh = parse(_mesh_scene('[[receivers]]\ntype = "mesh"\nfile = "two.glb"\n'), tmp_path).receivers[0]
    assert mesh.triangles == 80 + 12


BAD_MESHES = [
    ("neither", '[[receivers]]\ntype = "mesh"\n', 'receivers[0]: a mesh needs exactly one of "file"'),
    ("both", '[[receivers]]\ntype = "mesh"\nfile = "a.obj"\nshape = "torus"\n', "got both"),
    ("missing-file", '[[receivers]]\ntype = "mesh"\nfile = "nowhere.obj"\n',
     "receivers[0].file: no such mesh file"),
    ("not-a-mesh-suffix", '[[receivers]]\ntype = "mesh"\nfile = "scene.toml"\n',
     'receivers[0].file: must name a mesh file (.obj, .ply, .stl, .off, .gltf, .glb), got "scene.toml"'),
    ("unknown-shape", '[[receivers]]\ntype = "mesh"\nshape = "teapot"\n',
     'receivers[0].shape: must be "icosphere" or "torus", got "teapot"'),
    ("parameter-of-another-shape", '[[receivers]]\ntype = "mesh"\nshape = "icosphere"\nsections = 8\n',
     "receivers[0].sections: not a parameter of the icosphere (it takes subdivisions)"),
    ("shape-parameter-on-a-file", '[[receivers]]\ntype = "mesh"\nfile = "a.obj"\nsubdivisions = 2\n',
     'receivers[0].subdivisions: a parameter of procedural shapes'),
    ("too-many-subdivisions", '[[receivers]]\ntype = "mesh"\nshape = "icosphere"\nsubdivisions = 9\n',
     "receivers[0].subdivisions: must be an integer in 0..7, got 9"),
    ("tube-wider-than-the-ring", '[[receivers]]\ntype = "mesh"\nshape = "torus"\nminor_radius = 1.0\n',
     "receivers[0].minor_radius: must be"),
    ("negative-scale", '[[receivers]]\ntype = "mesh"\nshape = "torus"\nscale = -1\n',
     "receivers[0].scale: must be > 0, got -1"),
    ("sphere-key-on-a-mesh", '[[receivers]]\ntype = "mesh"\nshape = "torus"\nradius = 1\n',
     "receivers[0].radius: unknown key (not a key of a mesh receiver; it belongs to sphere receivers)"),
    ("mesh-key-on-a-plane", '[[receivers]]\ntype = "plane"\npoint = [0, 0, -2]\nnormal = [0, 0, 1]\nfile = "a.obj"\n',
     "receivers[0].file: unknown key (not a key of a plane receiver; it belongs to mesh receivers)"),
    ("light-touches-the-mesh", ICOSPHERE.format(subdivisions=2).replace("scale = 0.5", "scale = 2.8"),
     "lights[0]: the light (center [0.0, 0.0, 3.0], radius 0.5) intersects receivers[0] (mesh \"ball\""),
]


@pytest.mark.parametrize("receiver, message", [b[1:] for b in BAD_MESHES], ids=[b[0] for b in BAD_MESHES])
def test_bad_mesh_receivers_name_the_key(tmp_path: Path, receiver, message):
    (tmp_path / "scene.toml").write_text("not a mesh")
    with pytest.raises(SceneError) as err:
        parse(_mesh_scene(receiver), tmp_path)
    assert str(err.value).startswith("scene.toml: ") and message in str(err.value), str(err.value)


@pytest.mark.parametrize("content, message", [
    ("", "holds no triangles"),
    ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "only degenerate (zero-area) triangles"),
    ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "non-finite vertex coordinates"),
])
def test_a_mesh_file_without_usable_triangles_is_refused(tmp_path: Path, content, message):
    (tmp_path / "bad.obj").write_text(content)
    with pytest.raises(SceneError) as err:
        parse(_mesh_scene('[[receivers]]\ntype = "mesh"\nfile = "bad.obj"\n'), tmp_path)
    assert "receivers[0].file: " in str(err.value) and message in str(err.value), str(err.value)


def test_degenerate_triangles_are_dropped_and_the_rest_kept(tmp_path: Path):
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")
    mesh = parse(_mesh_scene('[[receivers]]\ntype = "mesh"\nfile = "quad.obj"\ntranslate = [0, 0, -2]\n'),
                 tmp_path).receivers[0]
    assert mesh.triangles == 1


# ------------------------------------------------------------------ geometry

def test_first_hits_are_the_nearest_triangle_in_double_precision():
    rng = np.random.default_rng(7)
    ball = meshes.procedural("icosphere", 2, 0.25, 64, 0.6, (0.0, 0.0, 0.0))
    ring = meshes.procedural("torus", 0, 0.3, 16, 1.0, (0.2, 0.1, 0.0))
    eye = np.array([0.3, -4.0, 0.7])
    dirs = np.array([0.0, 4.0, -0.7]) + rng.normal(scale=0.45, size=(400, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t, which, position, normal = meshes.first_hits([ball, ring], eye, dirs)
    vertices = np.concatenate([ball.vertices, ring.vertices])
    faces = np.concatenate([ball.faces, ring.faces + len(ball.vertices)])
    t_ref, face = _brute_force_hits(eye, dirs, vertices, faces)
    hit = np.isfinite(t_ref)
    assert 100 < hit.sum() < 390                                # rays that hit and rays that miss
    np.testing.assert_array_equal(np.isfinite(t), hit)
    np.testing.assert_allclose(t[hit], t_ref[hit], rtol=1e-12)
    np.testing.assert_array_equal(which[hit], np.where(face[hit] < len(ball.faces), 0, 1))
    np.testing.assert_allclose(position[hit], eye + t_ref[hit, None] * dirs[hit], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normal[hit], axis=1), 1.0, rtol=1e-12)
    assert np.all(which[~hit] == -1) and np.all(normal[~hit] == 0)
    # on the ball the interpolated vertex normal is close to the sphere's
    on_ball = hit & (which == 0)
    radial = position[on_ball] / np.linalg.norm(position[on_ball], axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", radial, normal[on_ball]).min() > 0.99


def test_without_embree_the_trimesh_rays_give_the_same_hits(monkeypatch):
    pytest.importorskip("rtree")                                  # trimesh's ray-triangle code needs it
    ball = meshes.procedural("icosphere", 2, 0.25, 64, 0.6, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    eye = np.array([0.0, -3.0, 0.2])
    dirs = np.array([0.0, 3.0, -0.2]) + rng.normal(scale=0.2, size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    with_embree = meshes.first_hits([ball], eye, dirs)
    import builtins
    real_import = builtins.__import__

    def no_embreex(name, *args, **kwargs):
        if name == "embreex":
            raise ImportError("no embreex here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_embreex)
    with pytest.warns(RuntimeWarning, match="embreex is not installed"):
        without = meshes.first_hits([ball], eye, dirs)
    np.testing.assert_array_equal(np.isfinite(with_embree[0]), np.isfinite(without[0]))
    for a, b in zip(with_embree, without):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("shape", ["icosphere", "torus"])
def test_the_cells_a_mesh_meets_hold_every_surface_point_and_only_those_near_it(shape):
    soup = meshes.procedural(shape, 3, 0.3, 24, 0.7, (0.05, -0.02, 0.01))
    rng = np.random.default_rng(11)
    n = 16
    h = 2.0 / n
    ijk = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    lo = -1.0 + ijk * h
    kept = meshes.cells_meeting(soup, lo, lo + h)
    points = _samples_on(soup, 100_000, rng)
    cell = np.floor((points + 1.0) / h).astype(int)
    holding = np.unique(cell[:, 0] * n * n + cell[:, 1] * n + cell[:, 2])
    assert kept[holding].all(), "a cell holding a surface point was dropped"
    # every kept cell's centre is within the cell's half-diagonal of the surface
    centres = lo[kept] + h / 2
    near = meshes.distance_within(soup, centres, np.full(len(centres), h * np.sqrt(3) / 2 * (1 + 1e-9)))
    assert np.isfinite(near).all()
    assert kept.sum() <= 1.05 * len(holding)                     # the rest only graze the surface
    # the chunked candidate walk gives the same answer
    np.testing.assert_array_equal(meshes.cells_meeting(soup, lo, lo + h, chunk=97), kept)


def test_a_box_beyond_a_triangles_edge_is_not_kept_though_it_meets_its_plane_and_bounding_box():
    (tri,) = np.array([[[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0]]])
    soup = meshes.TriangleSoup(tri, np.array([[0, 1, 2]]), np.tile([0.0, 0.0, 1.0], (3, 1)))
    lo = np.array([[2.5, 2.5, -0.5], [0.5, 0.5, -0.5], [1.5, 1.5, 0.5], [3.5, -0.5, -0.5]])
    kept = meshes.cells_meeting(soup, lo, lo + 1.0)
    # beyond the hypotenuse; inside; above the plane; holding the corner (4, 0, 0)
    np.testing.assert_array_equal(kept, [False, True, False, True])
    with pytest.raises(ValueError, match="not on one lattice"):
        meshes.cells_meeting(soup, lo + [[0.0, 0.0, 0.0], [0.25, 0, 0], [0, 0, 0], [0, 0, 0]], lo + 1.0)


def test_distance_within_is_the_distance_to_the_surface_where_it_is_small():
    soup = meshes.procedural("icosphere", 4, 0.25, 64, 1.0, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(5)
    centres = rng.normal(size=(300, 3)) * 1.2
    radius = np.full(300, 0.2)
    d = meshes.distance_within(soup, centres, radius)
    tri = soup.triangles
    exact = np.array([np.linalg.norm(trimesh.triangles.closest_point(tri, np.broadcast_to(c, (len(tri), 3))) - c,
                                     axis=1).min() for c in centres])
    close = exact <= 0.2
    assert 10 < close.sum() < 290
    np.testing.assert_array_equal(np.isfinite(d), close)
    np.testing.assert_allclose(d[close], exact[close], rtol=1e-12)


# ------------------------------------------------------------------ a mesh that is a plane

PLANE_SCENE = """
name = "flat"
[camera]
position = [0.0, -2.5, 1.6]
target = [0.0, 0.0, 0.0]
fov = 50
width = 24
height = 18
[sh]
bands = 3
[grid]
min = [-1.0, -1.0, -0.05]
max = [1.0, 1.0, 0.05]
root = [2, 2, 1]
mode = "uniform"
uniform_depth = 2
max_depth = 3
[[lights]]
center = [0.3, 0.2, 1.2]
radius = 0.3
radiance = [2.0, 1.5, 1.0]
{receiver}
"""


def test_a_mesh_that_is_the_plane_renders_the_planes_image(tmp_path: Path):
    # two triangles covering the plane z = 0 inside the grid box and beyond
    (tmp_path / "floor.obj").write_text("v -3 -3 0\nv 3 -3 0\nv 3 3 0\nv -3 3 0\nf 1 2 3\nf 1 3 4\n")
    plane = parse_scene(PLANE_SCENE.format(receiver='[[receivers]]\ntype = "plane"\nname = "floor"\n'
                                           'point = [0, 0, 0]\nnormal = [0, 0, 1]\n'), "flat.toml")
    mesh = parse_scene(PLANE_SCENE.format(receiver='[[receivers]]\ntype = "mesh"\nname = "floor"\n'
                                          'file = "floor.obj"\n'), "flat.toml", base_dir=tmp_path)
    a, b = render.trace(plane), render.trace(mesh)
    np.testing.assert_array_equal(a.shaded, b.shaded)
    np.testing.assert_allclose(b.position, a.position, atol=1e-12)
    np.testing.assert_allclose(b.normal, a.normal, atol=1e-15)
    h = 0.5
    ijk = np.stack(np.meshgrid(np.arange(4), np.arange(4), np.arange(-1, 2), indexing="ij"), -1).reshape(-1, 3)
    lo = np.array([-1.0, -1.0, -0.05]) + ijk * h * np.array([1, 1, 0.2])
    hi = lo + h * np.array([1, 1, 0.2])
    np.testing.assert_array_equal(render.cells_meeting_receivers(mesh.receivers)(lo, hi),
                                  render.cells_meeting_receivers(plane.receivers)(lo, hi))
    with warnings.catch_warnings():
        warnings.simplefilter("error")                          # Embree is there: no fallback
        ra, rb = simulate.run(plane), simulate.run(mesh)
    assert ra.uniform.statistics.vertices == rb.uniform.statistics.vertices > 0
    assert rb.uniform.error.rmse_linear == pytest.approx(ra.uniform.error.rmse_linear, rel=1e-9)
    assert rb.uniform.error.rmse_linear > 0

"""Triangle-mesh receivers: loading (trimesh), primary visibility (Embree through embreex),
the cells a mesh meets, and the distance from a light to a mesh.

A mesh comes from a file that trimesh reads (OBJ, PLY, STL, glTF/GLB, OFF; a file holding a
scene of several meshes is concatenated), or from one of trimesh's procedural shapes, scaled
and translated.  Vertices are merged on load (trimesh's ``process``), so that the smoothed
vertex normals see shared edges.

Ray casting: Embree finds the first triangle along each camera ray (single precision); the
hit point and its barycentric coordinates are then recomputed in double precision on that
triangle (Moller-Trumbore), so that shading positions carry no float32 error into the
lighting.  Without embreex (a platform it has no wheels for), trimesh's own ray-triangle
code is used, with a warning: the same hits, more slowly.

Distances: :class:`Proximity` gives the exact distance from points to the mesh, measuring only
the triangles that a k-d tree of their centroids (scipy) and three lower bounds leave in
question; :func:`distance_within` asks it only about the surface within a radius (does a light
touch the mesh?), which is faster still.
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import occupancy

SHAPES = ("icosphere", "torus")
SUFFIXES = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")


class MeshLoadError(ValueError):
    """The file is missing, unreadable, or holds no triangles (the schema adds the key path)."""


@dataclass(frozen=True)
class TriangleSoup:
    """Vertices (V, 3) float64, faces (F, 3) int64 and unit vertex normals (V, 3), read-only."""
    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray

    @property
    def triangles(self) -> np.ndarray:
        return self.vertices[self.faces]                     # (F, 3 corners, 3)

    @functools.cached_property
    def proximity(self) -> Proximity:
        """Exact point-to-surface distances (built on first use, then kept with the soup)."""
        return Proximity(self.triangles)


def _trimesh():
    import trimesh
    return trimesh


def _freeze(mesh) -> TriangleSoup:
    vertices = np.array(mesh.vertices, np.float64)
    faces = np.array(mesh.faces, np.int64)
    normals = np.array(mesh.vertex_normals, np.float64)
    for a in (vertices, faces, normals):
        a.setflags(write=False)
    return TriangleSoup(vertices, faces, normals)


def _checked(mesh, what: str) -> TriangleSoup:
    if len(mesh.faces) == 0:
        raise MeshLoadError(f"{what} holds no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshLoadError(f"{what} has non-finite vertex coordinates")
    keep = mesh.nondegenerate_faces()
    if not keep.any():
        raise MeshLoadError(f"{what} has only degenerate (zero-area) triangles")
    if not keep.all():
        mesh.update_faces(keep)                               # zero-area faces have no normal
        mesh.remove_unreferenced_vertices()
    return _freeze(mesh)


def load_file(path, scale: float, translate) -> TriangleSoup:
    trimesh = _trimesh()
    if not Path(path).is_file():
        raise MeshLoadError(f"no such mesh file {str(path)!r}")
    try:
        # unprocessed first: processing would drop non-finite vertices and their faces unseen
        mesh = trimesh.load_mesh(str(path), process=False)
    except Exception as exc:  # trimesh raises many kinds for a malformed file
        raise MeshLoadError(f"cannot read the mesh file {str(path)!r} ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise MeshLoadError(f"{str(path)!r} is not a triangle mesh (trimesh read a {type(mesh).__name__})")
    what = f"the mesh file {str(path)!r}"
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshLoadError(f"{what} has non-finite vertex coordinates")
    mesh.process()                                           # merge vertices (smooth normals see shared edges)
    mesh.apply_scale(scale)
    mesh.apply_translation(translate)
    return _checked(mesh, what)


def procedural(shape: str, subdivisions: int, minor_radius: float, sections: int,
               scale: float, translate) -> TriangleSoup:
    """``icosphere``: unit sphere, 20 * 4^subdivisions triangles; ``torus``: major radius 1 about
    z, tube radius ``minor_radius``, 2 * sections * sections/2 triangles."""
    trimesh = _trimesh()
    if shape == "icosphere":
        mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    elif shape == "torus":
        mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=minor_radius,
                                      major_sections=sections, minor_sections=max(sections // 2, 3))
    else:
        raise MeshLoadError(f"unknown shape {shape!r} (expected one of {', '.join(SHAPES)})")
    mesh.apply_scale(scale)
    mesh.apply_translation(translate)
    return _checked(mesh, f"the {shape}")


# ------------------------------------------------------------------ ray casting

def _intersector(vertices, faces):
    trimesh = _trimesh()
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    try:
        import embreex  # noqa: F401  (trimesh's Embree intersector needs it)
        from trimesh.ray import ray_pyembree
        return ray_pyembree.RayMeshIntersector(mesh)
    except ImportError:
        pass
    warnings.warn("embreex is not installed: mesh rays use trimesh's ray-triangle code (slower)",
                  RuntimeWarning, stacklevel=3)
    from trimesh.ray import ray_triangle
    return ray_triangle.RayMeshIntersector(mesh)


def _exact_hits(eye, dirs, tri):
    """Moller-Trumbore in double precision: (t, u, v) of rays (n, 3) on their triangles (n, 3, 3)."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(dirs, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    inv = 1.0 / det                                   # embree hit it: not parallel
    s = eye - tri[:, 0]
    u = np.einsum("ij,ij->i", s, pvec) * inv
    qvec = np.cross(s, e1)
    v = np.einsum("ij,ij->i", dirs, qvec) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    return t, u, v


def first_hits(meshes, eye, dirs):
    """Nearest hit of each ray (origin ``eye``, unit ``dirs`` (n, 3)) over ``meshes``
    (TriangleSoup each): (t (n,) with inf for a miss, mesh index (n,), position (n, 3),
    interpolated unit normal (n, 3); normals of misses are 0)."""
    n = len(dirs)
    t = np.full(n, np.inf)
    which = np.full(n, -1)
    position = np.zeros((n, 3))
    normal = np.zeros((n, 3))
    if not meshes:
        return t, which, position, normal
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    owner = np.concatenate([np.full(len(m.faces), k) for k, m in enumerate(meshes)])
    smooth = np.concatenate([m.vertex_normals for m in meshes])
    origins = np.broadcast_to(np.asarray(eye, float), dirs.shape)
    tri_id, ray_id, _ = _intersector(vertices, faces).intersects_id(
        origins, dirs, multiple_hits=False, return_locations=True)
    if not len(ray_id):
        return t, which, position, normal
    tri = vertices[faces[tri_id]]
    tt, u, v = _exact_hits(np.asarray(eye, float), dirs[ray_id], tri)
    t[ray_id] = tt
    which[ray_id] = owner[tri_id]
    position[ray_id] = eye + tt[:, None] * dirs[ray_id]
    w = np.stack([1 - u - v, u, v], axis=1)
    normal[ray_id] = smooth_normals(tri, smooth[faces[tri_id]], w)
    return t, which, position, normal


def smooth_normals(tri: np.ndarray, corner_normals: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Unit normals (n, 3) at the points of triangles ``tri`` (n, 3, 3) with barycentric
    ``weights`` (n, 3): the interpolation of the vertex normals ``corner_normals`` (n, 3, 3)."""
    nrm = np.einsum("ic,icj->ij", weights, corner_normals)
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    flat = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flat /= np.linalg.norm(flat, axis=1, keepdims=True)
    # smoothed normals cancel only on a knife edge; there the face normal is the defined answer
    return np.where(length > 1e-12, nrm / np.maximum(length, 1e-300), flat)


# ------------------------------------------------------------------ cells and lights

def cells_meeting(soup: TriangleSoup, lo: np.ndarray, hi: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """bool (n,): the boxes lo..hi (all of one size, on one lattice) that meet a triangle (closed
    sets, with a relative slack of 1e-9): :func:`derive.scene.geometry.occupancy.cells_meeting`."""
    return occupancy.cells_meeting(occupancy.Occupancy.of_triangles(soup.triangles), lo, hi, chunk)


def distance_within(soup: TriangleSoup, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(n,): the distance from each centre to the mesh where it is at most the radius, and inf
    where the mesh stays farther away.  Only the triangles that may come within the radius are
    measured (:class:`Proximity`), which is what makes "does any light touch the mesh?" fast."""
    return soup.proximity.distance(centres, within=radii)


class Proximity:
    """Exact distances from points to triangles (n, 3, 3) (trimesh's point-triangle closest point),
    without measuring every triangle.  An upper bound first: the nearest of the triangles whose
    centroids are nearest.  Then only the triangles that may come closer are measured: those
    whose centroid lies within the bound plus their size (a k-d tree query, scipy) and whose
    bounding sphere, bounding box and plane all come within the bound.  Triangles are grouped by
    size (bounding-sphere radii within a factor of 2), one tree each, so that a few large
    triangles do not widen every query."""

    NEAREST = 8                       # triangles measured for the upper bound, per size group
    PAIRS_PER_BATCH = 1 << 21         # (point, triangle) candidates held at once

    def __init__(self, triangles: np.ndarray):
        from scipy.spatial import cKDTree
        self.triangles = tri = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
        self.centroid = tri.mean(axis=1)
        self.reach = np.linalg.norm(tri - self.centroid[:, None], axis=2).max(axis=1)
        self.low, self.high = tri.min(axis=1), tri.max(axis=1)
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.normal = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        size = np.frexp(self.reach)[1]
        self.groups = []
        for s in np.unique(size):
            members = np.flatnonzero(size == s)
            tree = cKDTree(self.centroid[members], balanced_tree=False, compact_nodes=False)
            self.groups.append((members, tree, float(self.reach[members].max())))

    def distance(self, points: np.ndarray, within=None) -> np.ndarray:
        """(n,): the distance from each point (n, 3) to the nearest triangle; with ``within`` (a
        number or (n,)), only where it is at most that, and inf elsewhere."""
        points = np.asarray(points, np.float64).reshape(-1, 3)
        n = len(points)
        within = np.broadcast_to(np.inf if within is None else np.asarray(within, np.float64), n)
        best = np.full(n, np.inf)
        for members, tree, _ in self.groups:
            k = min(self.NEAREST, len(members))
            _, near = tree.query(points, k=k)
            faces = members[np.asarray(near).reshape(n, k)]
            best = np.minimum(best, self._measure(faces.ravel(), np.repeat(points, k, axis=0)).reshape(n, k).min(axis=1))
        upper = np.minimum(best, within)
        for members, tree, widest in self.groups:
            radius = upper + widest
            counts = tree.query_ball_point(points, radius, return_length=True)
            # consecutive runs of points with about PAIRS_PER_BATCH candidates between them
            ends = np.searchsorted(np.cumsum(counts), np.arange(1, counts.sum() // self.PAIRS_PER_BATCH + 1)
                                   * self.PAIRS_PER_BATCH)
            for rows in np.split(np.arange(n), np.unique(np.minimum(ends + 1, n))):
                if len(rows) and counts[rows].sum():
                    found = tree.query_ball_point(points[rows], radius[rows])
                    self._measure_near(members[np.concatenate(found).astype(np.int64)],
                                       np.repeat(rows, counts[rows]), points, upper, best)
        return np.where(best <= within, best, np.inf)

    def _measure(self, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
        trimesh = _trimesh()
        return np.linalg.norm(trimesh.triangles.closest_point(self.triangles[faces], points) - points, axis=1)

    def _measure_near(self, faces, owner, points, upper, best) -> None:
        """Lower ``best`` by the candidate triangles whose lower bounds come within ``upper``."""
        q = points[owner]
        lower = np.maximum.reduce([
            np.linalg.norm(q - self.centroid[faces], axis=1) - self.reach[faces],
            np.linalg.norm(np.maximum(np.maximum(self.low[faces] - q, q - self.high[faces]), 0), axis=1),
            np.abs(np.einsum("ij,ij->i", q - self.triangles[faces, 0], self.normal[faces])),
        ])
        close = lower <= upper[owner]
        np.minimum.at(best, owner[close], self._measure(faces[close], q[close]))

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
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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
    nrm = np.einsum("ic,icj->ij", w, smooth[faces[tri_id]])
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    flat = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flat /= np.linalg.norm(flat, axis=1, keepdims=True)
    # smoothed normals cancel only on a knife edge; there the face normal is the defined answer
    normal[ray_id] = np.where(length > 1e-12, nrm / np.maximum(length, 1e-300), flat)
    return t, which, position, normal


# ------------------------------------------------------------------ cells and lights

def _box_meets_triangle(centre, half, tri, normal, slack):
    """Separating-axis test of boxes (centre (n, 3), half extents (3,)) against triangles
    (n, 3, 3) whose bounding boxes they already meet: the triangle's normal and the nine cross
    products of box axes and triangle edges (Akenine-Moller), each with ``slack``."""
    v = tri - centre[:, None, :]
    reach = lambda axis: np.abs(axis) @ half + slack * np.linalg.norm(axis, axis=1)
    meets = np.abs(np.einsum("ij,ij->i", v[:, 0], normal)) <= reach(normal)
    for j in range(3):
        edge = v[:, (j + 1) % 3] - v[:, j]
        for i in range(3):
            axis = np.zeros_like(edge)                      # e_i x edge
            axis[:, (i + 1) % 3] = -edge[:, (i + 2) % 3]
            axis[:, (i + 2) % 3] = edge[:, (i + 1) % 3]
            p = np.einsum("ikj,ij->ik", v, axis)
            r = reach(axis)
            meets &= (p.min(axis=1) <= r) & (p.max(axis=1) >= -r)
    return meets


def cells_meeting(soup: TriangleSoup, lo: np.ndarray, hi: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """bool (n,): the boxes lo..hi (all of one size, on one lattice) that meet a triangle (closed
    sets, with a relative slack of 1e-9): candidate pairs from the triangles' bounding boxes,
    then the separating-axis test."""
    out = np.zeros(len(lo), bool)
    if not len(lo):
        return out
    h = hi[0] - lo[0]
    origin = lo.min(axis=0)
    box = np.rint((lo - origin) / h).astype(np.int64)           # integer lattice coordinates
    if not np.allclose(origin + box * h, lo, rtol=0, atol=1e-9 * np.abs(h).max()) \
            or not np.allclose(hi - lo, h, rtol=1e-9, atol=0):
        raise ValueError("cells_meeting: the boxes are not on one lattice of one cell size")
    bmin, bmax = box.min(axis=0), box.max(axis=0)
    span = bmax - bmin + 1
    box_key = ((box - bmin) * np.array([span[1] * span[2], span[2], 1])).sum(axis=1)
    order = np.argsort(box_key)
    sorted_keys = box_key[order]
    tri = soup.triangles
    slack = 1e-9 * np.linalg.norm(h)
    tmin = np.floor((tri.min(axis=1) - slack - origin) / h).astype(np.int64)
    tmax = np.floor((tri.max(axis=1) + slack - origin) / h).astype(np.int64)
    tmin, tmax = np.maximum(tmin, bmin), np.minimum(tmax, bmax)
    live = np.flatnonzero(np.all(tmin <= tmax, axis=1))
    if not len(live):
        return out
    counts = np.prod(tmax[live] - tmin[live] + 1, axis=1)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    starts = np.concatenate([[0], np.cumsum(counts)])
    # candidate (triangle, cell) pairs, a bounded number at a time
    first = 0
    while first < len(live):
        last = int(np.searchsorted(starts, starts[first] + chunk, side="right")) - 1
        last = max(last, first + 1)
        sel, cnt = live[first:last], counts[first:last]
        tri_of = np.repeat(sel, cnt)
        local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        size = tmax[sel] - tmin[sel] + 1
        s = np.repeat(size, cnt, axis=0)
        cell = np.repeat(tmin[sel], cnt, axis=0) + np.stack(
            [local // (s[:, 1] * s[:, 2]), (local // s[:, 2]) % s[:, 1], local % s[:, 2]], axis=1)
        key = ((cell - bmin) * np.array([span[1] * span[2], span[2], 1])).sum(axis=1)
        pos = np.minimum(np.searchsorted(sorted_keys, key), len(sorted_keys) - 1)
        hit = sorted_keys[pos] == key
        tri_of, cell, pos = tri_of[hit], cell[hit], pos[hit]
        meets = _box_meets_triangle(origin + (cell + 0.5) * h, h / 2, tri[tri_of], normal[tri_of], slack)
        out[order[pos[meets]]] = True
        first = last
    return out


def distance_within(soup: TriangleSoup, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(n,): the distance from each centre to the mesh where it is at most the radius, and inf
    where the mesh stays farther away.  Only the triangles whose bounding box meets the ball's
    are measured (trimesh's exact point-triangle closest point); they are found in the slab of
    triangles sorted by their lowest x."""
    trimesh = _trimesh()
    centres, radii = np.asarray(centres, float).reshape(-1, 3), np.asarray(radii, float).reshape(-1)
    tri = soup.triangles
    tmin, tmax = tri.min(axis=1), tri.max(axis=1)
    order = np.argsort(tmin[:, 0], kind="stable")
    tri, tmin, tmax = tri[order], tmin[order], tmax[order]
    widest = float((tmax[:, 0] - tmin[:, 0]).max())
    out = np.full(len(centres), np.inf)
    for k, (c, r) in enumerate(zip(centres, radii)):
        a, b = np.searchsorted(tmin[:, 0], [c[0] - r - widest, c[0] + r], side="left")
        near = a + np.flatnonzero(np.all((tmin[a:b] <= c + r) & (tmax[a:b] >= c - r), axis=1))
        if len(near):
            d = np.linalg.norm(trimesh.triangles.closest_point(tri[near], np.broadcast_to(c, (len(near), 3))) - c,
                               axis=1).min()
            if d <= r:
                out[k] = d
    return out

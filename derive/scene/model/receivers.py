"""Receivers: the surfaces a scene shades, one class per ``type`` of ``[[receivers]]`` table.

Every receiver is a frozen dataclass (``name``, its geometry, ``material``) that implements the
:class:`Receiver` protocol, the way pbrt's shapes do: it intersects camera rays, says what of
its surface lies in a box (:class:`~derive.scene.geometry.occupancy.Occupancy`, which the grid keeps its
cells by), how far points are from it, samples its surface by area, and declares and reads its own
table of the scene file (``Table``, a :class:`ReceiverTable` tagged with its ``kind``, read through
:mod:`.tables`; pbrt's shapes pull their parameters the same way).  :data:`RECEIVER_TYPES`
registers each class once under its ``kind``; the loader (:mod:`derive.scene.model.schema`) reads
``[[receivers]]`` as the union of their tables, and it, the renderer and the grid loop over
receivers without asking which kind they are.

* :class:`Plane`: infinite, two-sided; in a box, the polygon the box cuts from it.
* :class:`Sphere`: an analytic sphere.
* :class:`Mesh`: a triangle soup (:mod:`derive.scene.geometry.meshes`): Embree rays, interpolated
  vertex normals.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, Final, Protocol, runtime_checkable

import msgspec
import numpy as np
from msgspec import UNSET, Meta, UnsetType

from ..geometry import meshes
from ..geometry.occupancy import Occupancy
from . import rules, tables
from .materials import Material, MaterialTable
from .tables import Vec3

__all__ = ["Receiver", "ReceiverTable", "Plane", "Sphere", "Mesh", "RECEIVER_TYPES", "ray_sphere_distance"]

# rays hit a surface only this far along them: a ray leaving a surface must not hit it again
RAY_EPSILON: Final = 1e-9
# a receiver's occupancy of a box covers the box grown by this fraction of its diagonal, so that
# a cell test with its own (far smaller) slack never misses surface just outside the box
BOX_MARGIN: Final = 1e-6


@runtime_checkable
class Receiver(Protocol):
    """What the renderer, the grid and the loader ask of a receiver."""

    kind: ClassVar[str]                      # the scene file's ``type``
    Table: ClassVar[type[ReceiverTable]]     # its ``[[receivers]]`` table
    name: str
    material: Material

    def intersect(self, eye: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t (n,), normal (n, 3)): the distance along each unit ray from ``eye`` to its first hit
        beyond ``RAY_EPSILON`` (inf for a miss) and the unit surface normal there (0 for a miss)."""
        ...

    def occupancy(self, lo: np.ndarray, hi: np.ndarray) -> Occupancy:
        """The surface inside the box lo..hi (grown by ``BOX_MARGIN``) as triangles and spheres."""
        ...

    def clearance(self, points: np.ndarray, within: Any = None) -> np.ndarray:
        """(n,): the distance from each point (n, 3) to the surface.  Where ``within`` (a number
        or (n,)) is given, a distance beyond it may come back as inf: only nearby surface is
        measured."""
        ...

    def sample_surface(self, n: int, rng: np.random.Generator, lo: np.ndarray,
                       hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points (n, 3), unit normals (n, 3)): points uniform by area on the surface, with the
        outward normal; the box lo..hi bounds a surface that is unbounded (a plane)."""
        ...

    def describe(self) -> str:
        """The receiver as error messages name it, e.g. ``sphere "ball", center [...], radius 0.5``."""
        ...

    @classmethod
    def of(cls, table: Any, name: str, where: tables.Where, base_dir: Path) -> Receiver:
        """The receiver of its validated table (a ``cls.Table``) at ``where``, named ``name``
        (the table's, or the default); files are found relative to ``base_dir``."""
        ...


class ReceiverTable(tables.Section, tag_field="type"):
    """The keys every receiver's table has; each type's table adds its own."""
    name: Annotated[tables.NON_EMPTY_STRING, Meta(
        description="unique among receivers",
        extra={"default": 'type + index in `[[receivers]]` (`"plane0"`, `"sphere1"`, `"mesh2"`)'})] | UnsetType = UNSET
    material: MaterialTable = msgspec.field(default_factory=MaterialTable)


# --------------------------------------------------------------------------
# Geometry shared by the receivers

def ray_sphere_distance(eye: np.ndarray, dirs: np.ndarray, center, radius: float) -> np.ndarray:
    """(n,): distance along unit rays from ``eye`` to a sphere, inf where they miss it."""
    oc = eye - np.asarray(center, float)
    b = dirs @ oc
    c = oc @ oc - radius * radius
    disc = b * b - c
    ok = disc >= 0
    root = np.sqrt(np.where(ok, disc, 0))
    near, far = -b - root, -b + root
    return np.where(ok & (near > RAY_EPSILON), near, np.where(ok & (far > RAY_EPSILON), far, np.inf))


def _grown(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    margin = BOX_MARGIN * np.linalg.norm(hi - lo)
    return lo - margin, hi + margin


def _in_plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that span the plane; exact (0 and +-1) for an axis-aligned normal, so that
    the polygon of a floor keeps its height exactly."""
    other = np.zeros(3)
    other[np.argmin(np.abs(normal))] = 1.0
    u = np.cross(normal, other)
    u /= np.linalg.norm(u)
    return u, np.cross(normal, u)


def _clip_to_box(polygon: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A convex polygon (k, 3) clipped to the box lo..hi (Sutherland-Hodgman, one face at a time).
    A vertex made on a face lies exactly on it, and coordinates that are equal at both ends of an
    edge stay exact."""
    for axis in range(3):
        for bound, side in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(polygon) == 0:
                return polygon
            inside = side * (polygon[:, axis] - bound)
            kept = []
            for i in range(len(polygon)):
                j = (i + 1) % len(polygon)
                if inside[i] >= 0:
                    kept.append(polygon[i])
                if (inside[i] > 0 > inside[j]) or (inside[i] < 0 < inside[j]):
                    crossing = polygon[i] + inside[i] / (inside[i] - inside[j]) * (polygon[j] - polygon[i])
                    crossing[axis] = bound
                    kept.append(crossing)
            polygon = np.array(kept).reshape(-1, 3)
    return polygon


def _fan(polygon: np.ndarray) -> np.ndarray:
    """Triangles (k - 2, 3, 3) of a convex polygon (k, 3), repeated vertices dropped first."""
    distinct = polygon[np.any(polygon != np.roll(polygon, 1, axis=0), axis=1)] if len(polygon) > 1 else polygon
    if len(distinct) < 3:
        return np.zeros((0, 3, 3))
    return np.stack([np.broadcast_to(distinct[0], (len(distinct) - 2, 3)), distinct[1:-1], distinct[2:]], axis=1)


def _areas(tri: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def _sample_triangles(tri: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(face (n,), barycentric weights (n, 3), points (n, 3)): points uniform by area on the
    triangles (a triangle drawn by area, then the square-root warp of the unit square)."""
    area = _areas(tri)
    face = rng.choice(len(tri), size=n, p=area / area.sum())
    r1, r2 = rng.random((2, n))
    s = np.sqrt(r1)
    weights = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return face, weights, np.einsum("ic,icj->ij", weights, tri[face])


# --------------------------------------------------------------------------
# The receivers

@dataclass(frozen=True)
class Plane:
    """An infinite two-sided plane through ``point`` with unit ``normal``."""
    name: str
    point: Vec3
    normal: Vec3
    material: Material

    kind: ClassVar[str] = "plane"

    class Table(ReceiverTable, tag="plane", kw_only=True):
        point: tables.VEC3
        normal: Annotated[tables.VEC3, Meta(description="non-zero; normalised")]

    def intersect(self, eye, dirs):
        n = np.asarray(self.normal, float)
        denom = dirs @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((np.asarray(self.point, float) - eye) @ n) / denom
        t = np.where((np.abs(denom) > 1e-12) & (t > RAY_EPSILON), t, np.inf)
        return t, np.where(np.isfinite(t)[:, None], n, 0.0)

    def polygon(self, lo, hi) -> np.ndarray:
        """(k, 3): the convex polygon the box lo..hi cuts from the plane (k = 0 if none)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        n, point = np.asarray(self.normal, float), np.asarray(self.point, float)
        u, v = _in_plane_basis(n)
        offset = (lo + hi) / 2 - point
        # a square in the plane, centred under the box's centre, wider than the box
        centre = point + (offset @ u) * u + (offset @ v) * v
        r = np.linalg.norm(hi - lo)
        square = centre + r * np.array([u + v, v - u, -u - v, u - v])
        return _clip_to_box(square, lo, hi)

    def occupancy(self, lo, hi):
        return Occupancy.of_triangles(_fan(self.polygon(*_grown(lo, hi))))

    def clearance(self, points, within=None):
        points = np.asarray(points, float).reshape(-1, 3)
        return np.abs((points - np.asarray(self.point, float)) @ np.asarray(self.normal, float))

    def sample_surface(self, n, rng, lo, hi):
        tri = _fan(self.polygon(lo, hi))
        if not len(tri) or not _areas(tri).sum() > 0:
            raise ValueError(f"the plane {self.name!r} does not cross the box "
                             f"{np.asarray(lo).tolist()}..{np.asarray(hi).tolist()}")
        points = _sample_triangles(tri, n, rng)[2]
        return points, np.tile(np.asarray(self.normal, float), (n, 1))

    def describe(self):
        return (f"plane {tables.show(self.name)} through {tables.show(list(self.point))} with normal "
                f"{tables.show(list(self.normal))}")

    @classmethod
    def of(cls, table, name, where, base_dir):
        return cls(name=name, point=table.point, normal=rules.unit(table.normal, where.key("normal")),
                   material=Material.of(table.material, where.key("material")))


@dataclass(frozen=True)
class Sphere:
    name: str
    center: Vec3
    radius: float
    material: Material

    kind: ClassVar[str] = "sphere"

    class Table(ReceiverTable, tag="sphere", kw_only=True):
        center: tables.VEC3
        radius: tables.POSITIVE

    def intersect(self, eye, dirs):
        t = ray_sphere_distance(eye, dirs, self.center, self.radius)
        hit = np.isfinite(t)
        normal = np.zeros((len(dirs), 3))
        outward = eye + t[hit, None] * dirs[hit] - np.asarray(self.center)
        normal[hit] = outward / np.linalg.norm(outward, axis=1, keepdims=True)
        return t, normal

    def occupancy(self, lo, hi):
        return Occupancy.of_spheres([[*self.center, self.radius]])

    def clearance(self, points, within=None):
        points = np.asarray(points, float).reshape(-1, 3)
        return np.abs(np.linalg.norm(points - np.asarray(self.center, float), axis=1) - self.radius)

    def sample_surface(self, n, rng, lo, hi):
        direction = rng.standard_normal((n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        return np.asarray(self.center, float) + self.radius * direction, direction

    def describe(self):
        return f"sphere {tables.show(self.name)}, center {tables.show(list(self.center))}, radius {tables.show(self.radius)}"

    @classmethod
    def of(cls, table, name, where, base_dir):
        return cls(name=name, center=table.center, radius=table.radius,
                   material=Material.of(table.material, where.key("material")))


# the keys each procedural shape takes, and their defaults
SHAPE_PARAMETERS: Final = {"icosphere": ("subdivisions",), "torus": ("minor_radius", "sections")}
SHAPE_DEFAULTS: Final = {"subdivisions": 3, "minor_radius": 0.25, "sections": 64}
MESH_FILE_DOC: Final = (f"a mesh file: {', '.join(f'`{s}`' for s in meshes.SUFFIXES)}, relative to the scene file's "
                        "folder (or absolute); a file holding several meshes is concatenated")


def _shape_parameter(t: Any, key: str, doc: str) -> Any:
    """A shape's parameter: unset unless written, so that a parameter of another shape is refused."""
    return Annotated[t, Meta(description=doc, extra={"default": f"`{SHAPE_DEFAULTS[key]!r}`"})] | UnsetType


SUBDIVISIONS: Final = _shape_parameter(tables.integer(0, 7), "subdivisions", "icosphere only")
MINOR_RADIUS: Final = _shape_parameter(tables.number(gt=0.0, lt=1.0), "minor_radius", "the tube's radius; torus only")
SECTIONS: Final = _shape_parameter(tables.integer(3, 1024), "sections",
                                   "around the ring (half as many around the tube); torus only")


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh (:mod:`derive.scene.geometry.meshes`): ``source`` says where it came from (the
    resolved file path, or the shape and its parameters); ``soup`` holds the triangles."""
    name: str
    source: str
    soup: Any = field(compare=False, repr=False)
    material: Material

    kind: ClassVar[str] = "mesh"

    class Table(ReceiverTable, tag="mesh", kw_only=True):
        file: Annotated[tables.NON_EMPTY_STRING, Meta(
            description=MESH_FILE_DOC,
            extra={"default": "—"})] | UnsetType = UNSET
        shape: Annotated[tables.choice(meshes.SHAPES), Meta(
            description="the unit icosphere (20·4^subdivisions triangles) or the torus of major radius 1 about z "
                        "(2·sections·(sections/2) triangles)", extra={"default": "—"})] | UnsetType = UNSET
        subdivisions: SUBDIVISIONS = UNSET
        minor_radius: MINOR_RADIUS = UNSET
        sections: SECTIONS = UNSET
        scale: Annotated[tables.POSITIVE, Meta(
            description="the mesh is scaled about the origin, then translated")] = 1.0
        translate: tables.VEC3 = (0.0, 0.0, 0.0)

    @property
    def triangles(self) -> int:
        return len(self.soup.faces)

    def intersect(self, eye, dirs):
        t, _, _, normal = meshes.first_hits([self.soup], eye, dirs)
        behind = ~(t > RAY_EPSILON)
        t[behind], normal[behind] = np.inf, 0.0
        return t, normal

    def occupancy(self, lo, hi):
        lo, hi = _grown(lo, hi)
        tri = self.soup.triangles
        meets = np.all((tri.min(axis=1) <= hi) & (tri.max(axis=1) >= lo), axis=1)
        return Occupancy.of_triangles(tri[meets])

    def clearance(self, points, within=None):
        points = np.asarray(points, float).reshape(-1, 3)
        if within is None:
            return self.soup.proximity.distance(points)
        return meshes.distance_within(self.soup, points, np.broadcast_to(np.asarray(within, float), len(points)))

    def sample_surface(self, n, rng, lo, hi):
        tri = self.soup.triangles
        face, weights, points = _sample_triangles(tri, n, rng)
        corner_normals = self.soup.vertex_normals[self.soup.faces[face]]
        return points, meshes.smooth_normals(tri[face], corner_normals, weights)

    def describe(self):
        return f"mesh {tables.show(self.name)}, {self.source}"

    @classmethod
    def of(cls, table, name, where, base_dir):
        given = [key for keys in SHAPE_PARAMETERS.values() for key in keys if getattr(table, key) is not UNSET]
        has_file, shape = table.file is not UNSET, None if table.shape is UNSET else table.shape
        rules.mesh_source(has_file, shape, given, SHAPE_PARAMETERS, meshes.SHAPES, where)
        scale, translate = table.scale, table.translate
        if has_file:
            path = Path(table.file) if Path(table.file).is_absolute() else base_dir / table.file
            if path.suffix.lower() not in meshes.SUFFIXES:
                raise where.key("file").error(f"must name a mesh file ({', '.join(meshes.SUFFIXES)}), got "
                                              f"{tables.show(table.file)}")
            try:
                soup = meshes.load_file(path, scale, translate)
            except meshes.MeshLoadError as exc:
                raise where.key("file").error(str(exc)) from None
            source = str(path)
        else:
            subdivisions, minor, sections = (SHAPE_DEFAULTS[key] if getattr(table, key) is UNSET else getattr(table, key)
                                             for key in ("subdivisions", "minor_radius", "sections"))
            soup = meshes.procedural(shape, subdivisions, minor, sections, scale, translate)
            params = f"subdivisions={subdivisions}" if shape == "icosphere" else \
                f"minor_radius={minor!r}, sections={sections}"
            source = f"{shape}({params}), scale {scale!r}, translate {tables.show(list(translate))}"
        return cls(name=name, source=source, soup=soup, material=Material.of(table.material, where.key("material")))


RECEIVER_TYPES: Final[dict[str, type[Receiver]]] = {cls.kind: cls for cls in (Plane, Sphere, Mesh)}

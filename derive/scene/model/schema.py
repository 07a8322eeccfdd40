"""Load and validate TOML scene files into frozen dataclasses.

A scene file has a ``[camera]``, an optional ``[sh]`` (SH band selection),
a ``[grid]`` (the adaptive interpolation grid's box and refinement
settings), optional ``[outputs]``, spherical lights given one by one in
``[[lights]]``, as lattices in ``[[light_arrays]]`` and/or scattered around a receiver in
``[[light_scatter]]``, and receivers (planes, spheres and triangle meshes with a Phong
material, :mod:`derive.scene.model.receivers`; each reads its own table) in ``[[receivers]]``.
Every key, type, default and constraint is listed in ``scenes/schema.md``.

Validation is strict: unknown keys are errors (with a spelling suggestion),
booleans are never numbers, vectors are exactly 3 finite numbers, and
nothing is dropped or clamped.  Every problem raises :class:`SceneError`
whose message starts with the source name and the dotted key path, e.g.
``scene.toml: lights[2].radius: must be > 0, got -1.0``.  Lights may lie
inside the grid box (grid vertices near them are treated as
:func:`derive.scene.grid.lighting.evaluate` documents) but must not touch any receiver.

Entry points: :func:`parse_scene` (text), :func:`load_scene` (a file or a
packaged scene name) and :func:`packaged_scenes`.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Final

import numpy as np

from ...conventions import MAX_BANDS
from ..grid import strategies
from . import tables
from .materials import Material
from .receivers import RECEIVER_TYPES, Mesh, Plane, Receiver, Sphere  # the receivers are part of the scene model
from .tables import Int3, SceneError, Vec3

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "SceneError", "Light", "Material", "Plane", "Sphere", "Mesh", "Receiver", "Camera",
    "SHSettings", "GridSettings", "IrradiancePoint", "Outputs", "Scene",
    "parse_scene", "load_scene", "packaged_scenes", "SCENES_DIR",
    "MAX_LIGHTS", "MAX_BANDS", "MAX_DEPTH", "MAX_IMAGE_SIZE",
]

SCENES_DIR: Final = Path(__file__).parent / "scenes"
MAX_LIGHTS: Final = 4096
MAX_DEPTH: Final = 10
MAX_IMAGE_SIZE: Final = 4096
GRID_MODES: Final = ("adaptive", "uniform", "none")
METRICS: Final = tuple(strategies.METRICS)
# sin of the angle below which camera.up counts as parallel to the view
# direction: the camera basis (up x forward) would be numerically meaningless.
PARALLEL_SIN_TOLERANCE: Final = 1e-6


# --------------------------------------------------------------------------
# The scene model

@dataclass(frozen=True)
class Light:
    """A uniform spherical light of constant RGB radiance."""
    center: Vec3
    radius: float
    radiance: Vec3


@dataclass(frozen=True)
class Camera:
    """Pinhole camera; ``fov`` is the vertical field of view in degrees and
    ``up`` is kept as written (not normalised)."""
    position: Vec3
    target: Vec3
    up: Vec3
    fov: float
    width: int
    height: int
    exposure: float


@dataclass(frozen=True)
class SHSettings:
    bands: int | None  # None: choose automatically from band_tolerance
    band_tolerance: float


@dataclass(frozen=True)
class GridSettings:
    min: Vec3
    max: Vec3
    root: Int3
    mode: str
    uniform_depth: int
    max_depth: int
    tolerance: float
    max_vertices: int
    cull_tolerance: float
    interpolation: str = "taylor_blend"
    metric: str = "diagonal"
    # the uniform grid's cells: "occupied" (those that meet a receiver: an occupancy grid) or
    # "all" (every cell of the box: the paper's dense grid)
    uniform_cells: str = "occupied"
    # which cells a grid keeps where it refines or fills: "pixels" (those holding a shaded pixel's
    # first hit from the scene's camera: the paper's occupancy) or "surfaces" (those meeting a
    # receiver's surface: view-independent)
    occupancy: str = "pixels"


@dataclass(frozen=True)
class IrradiancePoint:
    position: Vec3
    normal: Vec3  # unit length


@dataclass(frozen=True)
class Outputs:
    image: bool
    grid_stats: bool
    irradiance: tuple[IrradiancePoint, ...]


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    source: str
    camera: Camera
    sh: SHSettings
    grid: GridSettings
    outputs: Outputs
    lights: tuple[Light, ...]  # explicit lights first, then light_arrays, then light_scatter
    receivers: tuple[Receiver, ...]


# --------------------------------------------------------------------------
# Sections

CAMERA_KEYS: Final = ("position", "target", "up", "fov", "width", "height", "exposure")
SH_KEYS: Final = ("bands", "band_tolerance")
GRID_KEYS: Final = ("min", "max", "root", "mode", "uniform_depth", "max_depth",
                    "tolerance", "max_vertices", "cull_tolerance", "interpolation", "metric", "uniform_cells",
                    "occupancy")
UNIFORM_CELLS: Final = ("occupied", "all")
OCCUPANCY: Final = ("pixels", "surfaces")
OUTPUT_KEYS: Final = ("image", "grid_stats", "irradiance")
IRRADIANCE_KEYS: Final = ("position", "normal")
LIGHT_KEYS: Final = ("center", "radius", "radiance")
LIGHT_ARRAY_KEYS: Final = ("min", "max", "count", "radius", "radiance")
LIGHT_SCATTER_KEYS: Final = ("around", "count", "radius", "distance", "seed", "radiance")
TOP_KEYS: Final = ("name", "description", "camera", "sh", "grid", "outputs",
                   "lights", "light_arrays", "light_scatter", "receivers")
# [[light_scatter]]: candidates drawn per light asked for before giving up, and how many of its
# radii a scattered light keeps clear of every receiver
SCATTER_CANDIDATES_PER_LIGHT: Final = 50
SCATTER_CLEARANCE_RADII: Final = 1.5


def _read_camera(top: tables.Table) -> Camera:
    t = tables.subtable(top, "camera", CAMERA_KEYS, required=True)
    position = tables.vec3(t, "position")
    target = tables.vec3(t, "target")
    up = tables.vec3(t, "up", (0.0, 0.0, 1.0))
    view = tables.sub(target, position)
    if view == (0.0, 0.0, 0.0):
        raise t.at("target").error(
            f"must differ from camera.position, got {tables.show(list(target))}")
    up_unit = tables.unit(up, t.at("up"))
    if tables.norm(tables.cross(up_unit, tables.unit(view, t.at("target")))) <= PARALLEL_SIN_TOLERANCE:
        raise t.at("up").error(
            f"must not be parallel to the view direction target - position = "
            f"{tables.show(list(view))}, got {tables.show(list(up))}")
    return Camera(
        position=position, target=target, up=up,
        fov=tables.number(t, "fov", tables.Range(0.0, 180.0, unit="degrees")),
        width=tables.integer(t, "width", 1, MAX_IMAGE_SIZE),
        height=tables.integer(t, "height", 1, MAX_IMAGE_SIZE),
        exposure=tables.number(t, "exposure", tables.POSITIVE, 1.0),
    )


def _read_sh(top: tables.Table) -> SHSettings:
    t = tables.subtable(top, "sh", SH_KEYS, required=False)
    bands: int | None = None
    if "bands" in t and t.data["bands"] != "auto":
        value = t.data["bands"]
        if not tables.is_int(value) or not 1 <= value <= MAX_BANDS:
            raise t.at("bands").error(
                f'must be "auto" or an integer in 1..{MAX_BANDS}, got {tables.show(value)}')
        bands = int(value)
    return SHSettings(bands=bands,
                      band_tolerance=tables.number(t, "band_tolerance", tables.Range(0.0, 1.0), 0.05))


def _read_grid(top: tables.Table) -> GridSettings:
    t = tables.subtable(top, "grid", GRID_KEYS, required=True)
    lo, hi = tables.vec3(t, "min"), tables.vec3(t, "max")
    for axis, a, b in zip("xyz", lo, hi):
        if not a < b:
            raise t.at("max").error(
                f"must exceed grid.min on every axis (axis {axis}: {tables.show(b)} <= {tables.show(a)}), "
                f"got min {tables.show(list(lo))}, max {tables.show(list(hi))}")
    uniform_depth = tables.integer(t, "uniform_depth", 0, MAX_DEPTH, 2)
    interpolation = tables.choice(t, "interpolation", tuple(strategies.SCHEMES), strategies.DEFAULT_SCHEME)
    max_depth = tables.integer(t, "max_depth", 0, MAX_DEPTH, 6)
    if max_depth < uniform_depth:
        raise t.at("max_depth").error(
            f"must be >= grid.uniform_depth ({uniform_depth}), got {max_depth}")
    return GridSettings(
        min=lo, max=hi,
        root=tables.int3(t, "root", 1, (4, 4, 4)),
        mode=tables.choice(t, "mode", GRID_MODES, "adaptive"),
        uniform_depth=uniform_depth, max_depth=max_depth,
        tolerance=tables.number(t, "tolerance", tables.POSITIVE, 0.01),
        max_vertices=tables.integer(t, "max_vertices", 8, None, 200000),
        cull_tolerance=tables.number(t, "cull_tolerance", tables.NON_NEGATIVE, 1e-3),
        interpolation=interpolation,
        metric=tables.choice(t, "metric", METRICS, strategies.default_metric(interpolation)),
        uniform_cells=tables.choice(t, "uniform_cells", UNIFORM_CELLS, "occupied"),
        occupancy=tables.choice(t, "occupancy", OCCUPANCY, "pixels"),
    )


def _read_outputs(top: tables.Table) -> Outputs:
    t = tables.subtable(top, "outputs", OUTPUT_KEYS, required=False)
    points = []
    for entry, where in tables.table_array(t, "irradiance"):
        p = tables.read_table(entry, where, IRRADIANCE_KEYS)
        points.append(IrradiancePoint(position=tables.vec3(p, "position"),
                                      normal=tables.unit(tables.vec3(p, "normal"), p.at("normal"))))
    return Outputs(image=tables.boolean(t, "image", True),
                   grid_stats=tables.boolean(t, "grid_stats", True),
                   irradiance=tuple(points))


def _read_light(entry: Any, where: tables.Where) -> Light:
    t = tables.read_table(entry, where, LIGHT_KEYS)
    return Light(center=tables.vec3(t, "center"), radius=tables.number(t, "radius", tables.POSITIVE),
                 radiance=tables.radiance(t, "radiance"))


@dataclass(frozen=True)
class _LightArray:
    """A validated [[light_arrays]] entry, expanded by :meth:`lights`."""
    where: tables.Where
    lo: Vec3
    hi: Vec3
    count: Int3
    radius: float
    radiances: tuple[Vec3, ...]

    @property
    def size(self) -> int:
        return self.count[0] * self.count[1] * self.count[2]

    def _coordinate(self, axis: int, index: int) -> float:
        lo, hi = self.lo[axis], self.hi[axis]
        return lo + (hi - lo) * (index + 0.5) / self.count[axis]

    def lights(self) -> list[Light]:
        """Lattice lights, x fastest, then y, then z; cell-centred points
        min + (max - min) (i + 1/2) / n, radiance cycled in the same order."""
        nx, ny, nz = self.count
        out = []
        for k in range(nz):
            for j in range(ny):
                for i in range(nx):
                    center = (self._coordinate(0, i), self._coordinate(1, j),
                              self._coordinate(2, k))
                    radiance = self.radiances[len(out) % len(self.radiances)]
                    out.append(Light(center=center, radius=self.radius, radiance=radiance))
        return out


def _read_radiances(t: tables.Table, size: int, count: str) -> tuple[Vec3, ...]:
    """One radiance for all ``size`` lights, or a list cycled over them (``count`` is how the
    section asked for them, for the message)."""
    expected = f"{tables.VEC3_EXPECTED} or a non-empty list of such lists"
    if "radiance" not in t:
        t.default("radiance", tables.REQUIRED, expected)
    value, where = t.data["radiance"], t.at("radiance")
    if value == []:
        raise where.error(f"must be {expected}, got []")
    if not (isinstance(value, list) and any(isinstance(v, list) for v in value)):
        return (tables.as_radiance(value, where),)
    if len(value) > size:
        # Cycling would leave the surplus unused: refuse rather than drop it.
        raise where.error(f"lists {len(value)} radiances for only {size} lights "
                          f"(count {count}); the surplus would be unused")
    return tuple(tables.as_radiance(v, where.item(i)) for i, v in enumerate(value))


def _read_light_array(entry: Any, where: tables.Where) -> _LightArray:
    t = tables.read_table(entry, where, LIGHT_ARRAY_KEYS)
    lo, hi = tables.vec3(t, "min"), tables.vec3(t, "max")
    for axis, a, b in zip("xyz", lo, hi):
        if not a <= b:
            raise t.at("max").error(
                f"must be >= min on every axis (axis {axis}: {tables.show(b)} < {tables.show(a)}), "
                f"got min {tables.show(list(lo))}, max {tables.show(list(hi))}")
    count = tables.int3(t, "count", 1)
    for axis, a, b, n in zip("xyz", lo, hi, count):
        if a == b and n > 1:
            # Every light on that axis would sit at the same place.
            raise t.at("count").error(
                f"axis {axis} has min == max, so its count must be 1, got {tables.show(list(count))}")
    size = count[0] * count[1] * count[2]
    if size > MAX_LIGHTS:
        raise t.at("count").error(
            f"the product of the counts must be <= {MAX_LIGHTS}, got {tables.show(list(count))} = {size}")
    radius = tables.number(t, "radius", tables.POSITIVE)
    return _LightArray(where, lo, hi, count, radius, _read_radiances(t, size, tables.show(list(count))))


@dataclass(frozen=True)
class _LightScatter:
    """A validated [[light_scatter]] entry, placed by :meth:`lights` once the receivers are read."""
    where: tables.Where
    around: str
    size: int
    radius: float
    distance: tuple[float, float]
    seed: int
    radiances: tuple[Vec3, ...]

    def _around(self, receivers: tuple[Receiver, ...]) -> tuple[int, Receiver]:
        names = [r.name for r in receivers]
        if self.around not in names:
            raise self.where.key("around").error(
                f"must name a receiver ({', '.join(tables.show(n) for n in names)}), got {tables.show(self.around)}")
        return names.index(self.around), receivers[names.index(self.around)]

    def lights(self, receivers: tuple[Receiver, ...], grid: GridSettings) -> list[Light]:
        """Points drawn on ``around``'s surface (inside the grid box for a plane), each moved along
        its normal by a distance uniform in ``distance``; a candidate is kept where it lies in the
        grid box and every receiver is at least min and 1.5 radii away.  Deterministic: one
        ``numpy.random.default_rng(seed)`` draws every candidate, in batches of ``count``."""
        index, around = self._around(receivers)
        lo, hi = np.array(grid.min), np.array(grid.max)
        clear = max(self.distance[0], SCATTER_CLEARANCE_RADII * self.radius)
        rng = np.random.default_rng(self.seed)
        placed: list[np.ndarray] = []
        outside = too_close = 0
        for _ in range(SCATTER_CANDIDATES_PER_LIGHT):
            try:
                points, normals = around.sample_surface(self.size, rng, lo, hi)
            except ValueError:                       # a plane that misses the grid box
                raise self.where.key("around").error(
                    f"receivers[{index}] ({around.describe()}) has no surface inside the grid box "
                    f"to place lights around") from None
            centres = points + rng.uniform(*self.distance, self.size)[:, None] * normals
            inside = np.all((centres >= lo) & (centres <= hi), axis=1)
            kept = inside.copy()
            for receiver in receivers:
                rows = np.flatnonzero(kept)
                kept[rows] = receiver.clearance(centres[rows], within=clear) >= clear
            outside += int((~inside).sum())
            too_close += int((inside & ~kept).sum())
            placed.extend(centres[kept][:self.size - len(placed)])
            if len(placed) == self.size:
                break
        else:
            raise self.where.error(
                f"placed only {len(placed)} of {self.size} lights after "
                f"{SCATTER_CANDIDATES_PER_LIGHT * self.size} candidates ({outside} outside the grid box, "
                f"{too_close} closer than {clear:.6g} to a receiver); widen distance, make radius or "
                f"count smaller, or enlarge the grid box")
        return [Light(center=(float(c[0]), float(c[1]), float(c[2])), radius=self.radius,
                      radiance=self.radiances[j % len(self.radiances)]) for j, c in enumerate(placed)]


def _read_distance_band(t: tables.Table, radius: float) -> tuple[float, float]:
    expected = "a list [min, max] of 2 finite numbers with 0 < min <= max"
    if "distance" not in t:
        return t.default("distance", tables.REQUIRED, expected)
    value, where = t.data["distance"], t.at("distance")
    if (not isinstance(value, list) or len(value) != 2
            or not all(tables.is_number(v) and math.isfinite(v) for v in value)
            or not 0 < value[0] <= value[1]):
        raise where.error(f"must be {expected}, got {tables.show(value)}")
    band = (float(value[0]), float(value[1]))
    if band[1] < SCATTER_CLEARANCE_RADII * radius:
        # every light must stay 1.5 radii clear of the surface: none could be placed
        raise where.error(f"max must be >= {SCATTER_CLEARANCE_RADII} * radius = "
                          f"{SCATTER_CLEARANCE_RADII * radius:.6g}, got {tables.show(value)}")
    return band


def _read_light_scatter(entry: Any, where: tables.Where) -> _LightScatter:
    t = tables.read_table(entry, where, LIGHT_SCATTER_KEYS)
    around = tables.string(t, "around", non_empty=True)
    count = tables.integer(t, "count", 1, MAX_LIGHTS)
    radius = tables.number(t, "radius", tables.POSITIVE)
    distance = _read_distance_band(t, radius)
    seed = tables.integer(t, "seed", 0, None, 0)
    return _LightScatter(where, around, count, radius, distance, seed, _read_radiances(t, count, tables.show(count)))


def _alternatives(choices) -> str:
    quoted = [json.dumps(c) for c in choices]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1] if len(quoted) > 1 else quoted[0]


RECEIVER_TYPES_EXPECTED: Final = _alternatives(RECEIVER_TYPES)


def _receiver_keys(kind: str) -> tuple[str, ...]:
    return ("type", "name", *RECEIVER_TYPES[kind].table_keys, "material")


def _other_kinds_hints(kind: str) -> dict[str, str]:
    """For each key of another receiver type: which types it belongs to."""
    owners: dict[str, list[str]] = {}
    for other in RECEIVER_TYPES:
        if other != kind:
            for k in _receiver_keys(other):
                if k not in _receiver_keys(kind):
                    owners.setdefault(k, []).append(other)
    return {k: f"not a key of a {kind} receiver; it belongs to {' and '.join(o)} receivers"
            for k, o in owners.items()}


def _read_receiver(entry: Any, where: tables.Where, index: int, base_dir: Path) -> Receiver:
    if not isinstance(entry, dict):
        raise where.error(f"must be a table, got {tables.show(entry)}")
    if "type" not in entry:
        raise where.key("type").error(f"required key missing (expected {RECEIVER_TYPES_EXPECTED})")
    kind = entry["type"]
    if not isinstance(kind, str) or kind not in RECEIVER_TYPES:
        raise where.key("type").error(f"must be {RECEIVER_TYPES_EXPECTED}, got {tables.show(kind)}")
    t = tables.Table(entry, where, _receiver_keys(kind), _other_kinds_hints(kind))
    name = tables.string(t, "name", f"{kind}{index}", non_empty=True)
    return RECEIVER_TYPES[kind].read(t, name, base_dir)


def _read_receivers(top: tables.Table, base_dir: Path) -> tuple[Receiver, ...]:
    receivers: list[Receiver] = []
    seen: dict[str, int] = {}
    for i, (entry, where) in enumerate(tables.table_array(top, "receivers")):
        receiver = _read_receiver(entry, where, i, base_dir)
        if receiver.name in seen:
            raise where.key("name").error(
                f"duplicate receiver name {tables.show(receiver.name)} "
                f"(already used by receivers[{seen[receiver.name]}])")
        seen[receiver.name] = i
        receivers.append(receiver)
    if not receivers:
        raise top.at("receivers").error(
            "the scene needs at least one receiver ([[receivers]]), got none")
    return tuple(receivers)


# --------------------------------------------------------------------------
# Lights as a whole and geometry

def _read_all_lights(top: tables.Table) -> tuple[list[tuple[Light, tables.Where]], list[_LightScatter]]:
    """Explicit lights, then array lights, each with the label that names it in errors
    (``lights[3]`` or ``light_arrays[1] light 5``); and the [[light_scatter]] sections, whose
    lights follow once the receivers they are placed around are read."""
    explicit = [(_read_light(e, w), w) for e, w in tables.table_array(top, "lights")]
    arrays = [_read_light_array(e, w) for e, w in tables.table_array(top, "light_arrays")]
    scatters = [_read_light_scatter(e, w) for e, w in tables.table_array(top, "light_scatter")]
    from_arrays, scattered = sum(a.size for a in arrays), sum(s.size for s in scatters)
    total = len(explicit) + from_arrays + scattered
    if total == 0:
        raise top.at("lights").error(
            "the scene needs at least one light ([[lights]], [[light_arrays]] or [[light_scatter]]), "
            "got none")
    if total > MAX_LIGHTS:
        parts = f"{len(explicit)} in lights + {from_arrays} from light_arrays" + \
            (f" + {scattered} from light_scatter" if scatters else "")
        raise top.at("lights").error(f"at most {MAX_LIGHTS} lights are allowed in total, got {total} ({parts})")
    labelled = list(explicit)
    for array in arrays:
        labelled.extend(_labelled(array.where, array.lights()))
    return labelled, scatters


def _labelled(section: tables.Where, lights: list[Light]) -> list[tuple[Light, tables.Where]]:
    return [(light, tables.Where(section.source, f"{section.path} light {j}")) for j, light in enumerate(lights)]


def _describe_light(light: Light) -> str:
    return f"the light (center {tables.show(list(light.center))}, radius {tables.show(light.radius)})"


def _check_lights_clear_of_receivers(lights: list[tuple[Light, tables.Where]],
                                     receivers: tuple[Receiver, ...]) -> None:
    """Every light farther from every receiver's surface than its radius; the first light (then
    receiver) that is not is named.  Only surface within a light's radius is measured."""
    centres = np.array([light.center for light, _ in lights])
    radii = np.array([light.radius for light, _ in lights])
    distance = np.stack([receiver.clearance(centres, within=radii) for receiver in receivers], axis=1)
    touching = np.argwhere(~(distance > radii[:, None]))
    if len(touching):
        i, k = touching[0]
        light, where = lights[i]
        raise where.error(
            f"{_describe_light(light)} intersects receivers[{k}] ({receivers[k].describe()}; "
            f"distance {distance[i, k]:.6g} <= radius); lights must not touch receivers")


# --------------------------------------------------------------------------
# Entry points

def _default_name(source: str) -> str:
    # "<string>" and the like are not file names: no stem to take.
    return "scene" if source.startswith("<") else PurePath(source).stem


def parse_scene(text: str, source: str = "<string>", base_dir: str | os.PathLike[str] | None = None) -> Scene:
    """Parse and validate TOML scene text; ``source`` prefixes every error.  Mesh files are
    found relative to ``base_dir`` (default: the folder of ``source`` when it names a file,
    else the working directory)."""
    if base_dir is None:
        base_dir = "." if source.startswith("<") else PurePath(source).parent
    base_dir = Path(base_dir)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{source}: invalid TOML: {exc}") from None
    top = tables.Table(data, tables.Where(source), TOP_KEYS)
    name = tables.string(top, "name", _default_name(source), non_empty=True)
    description = tables.string(top, "description", "")
    camera = _read_camera(top)
    sh = _read_sh(top)
    grid = _read_grid(top)
    outputs = _read_outputs(top)
    lights, scatters = _read_all_lights(top)
    receivers = _read_receivers(top, base_dir)
    for scatter in scatters:
        lights.extend(_labelled(scatter.where, scatter.lights(receivers, grid)))
    _check_lights_clear_of_receivers(lights, receivers)
    return Scene(name=name, description=description, source=source, camera=camera,
                 sh=sh, grid=grid, outputs=outputs,
                 lights=tuple(light for light, _ in lights), receivers=receivers)


def packaged_scenes() -> list[str]:
    """Names (file stems) of the scenes shipped in derive/scene/model/scenes/."""
    if not SCENES_DIR.is_dir():
        return []
    return sorted(p.stem for p in SCENES_DIR.glob("*.toml") if p.is_file())


def _names_packaged_scene(spec: str) -> bool:
    looks_like_name = ("/" not in spec and os.sep not in spec and not spec.endswith(".toml"))
    return looks_like_name and spec in packaged_scenes()


def _resolve(spec: str | os.PathLike[str] | None) -> Path:
    if spec is None:
        return SCENES_DIR / "default.toml"
    if isinstance(spec, str) and _names_packaged_scene(spec):
        return SCENES_DIR / f"{spec}.toml"
    return Path(spec)


def load_scene(spec: str | os.PathLike[str] | None = None) -> Scene:
    """Load a scene: None is the packaged scene "default"; a string without
    "/" and not ending in ".toml" that names a packaged scene is that scene;
    anything else is a file path."""
    path = _resolve(spec)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        known = ", ".join(packaged_scenes()) or "(none)"
        raise SceneError(f"{source}: no such scene file; packaged scenes: {known}") from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise SceneError(f"{source}: cannot read the scene file ({exc.strerror})") from None
    return parse_scene(text, source)

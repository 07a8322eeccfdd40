"""Load and validate TOML scene files into frozen dataclasses.

A scene file has a ``[camera]``, an optional ``[sh]`` (SH band selection),
a ``[grid]`` (the adaptive interpolation grid's box and refinement
settings), optional ``[outputs]``, spherical lights given one by one in
``[[lights]]``, as lattices in ``[[light_arrays]]`` and/or scattered around a receiver in
``[[light_scatter]]``, and receivers (planes, spheres and triangle meshes with a Phong
material, :mod:`derive.scene.model.receivers`; each declares and reads its own table) in
``[[receivers]]``.

Each table is declared once, as a msgspec Struct (:class:`SceneTable` and the tables it holds;
why msgspec: :mod:`.tables`): its keys, types, defaults, ranges and choices, which msgspec
checks and from which the tables of ``scenes/schema.md`` are rendered
(:mod:`.reference`).  What relates several keys, or the geometry, is a rule of
:mod:`.rules`, applied here as the scene is built from its tables.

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

import os
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Annotated, Any, Final, Literal, Union

import msgspec
import numpy as np
from msgspec import UNSET, Meta, UnsetType

from ...conventions import MAX_BANDS
from ..grid import strategies
from . import rules, tables
from .materials import Material
from .receivers import RECEIVER_TYPES, Mesh, Plane, Receiver, Sphere  # the receivers are part of the scene model
from .rules import MAX_LIGHTS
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
MAX_DEPTH: Final = 10
MAX_IMAGE_SIZE: Final = 4096
GRID_MODES: Final = ("adaptive", "uniform", "none")
METRICS: Final = tuple(strategies.METRICS)
UNIFORM_CELLS: Final = ("occupied", "all")
OCCUPANCY: Final = ("pixels", "surfaces")
# [[light_scatter]]: candidates drawn per light asked for before giving up
SCATTER_CANDIDATES_PER_LIGHT: Final = 50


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
# The tables of a scene file (their docs are the reference's: scenes/schema.md is rendered from them)

RADIANCE: Final = Annotated[tables.vector(tables.NON_NEGATIVE), Meta(description="at least one > 0 (RGB)")]
RADIANCES_EXPECTED: Final = "a list of 3 finite numbers or a non-empty list of such lists"
# one radiance or a list cycled over the lights: msgspec takes no union of two kinds of list, so the
# list is read as it stands and its radiances one by one (_radiances)
RADIANCES: Final = Annotated[list[Any], Meta(extra={"expected": RADIANCES_EXPECTED, "doc_type": "vec3 or list of vec3"})]
DEPTH: Final = tables.integer(0, MAX_DEPTH)
# the metric of each scheme whose default is not the usual one, for the reference
METRIC_DEFAULT: Final = ", ".join(
    f'`"{strategies.default_metric(s)}"` with `"{s}"`' for s in strategies.SCHEMES
    if strategies.default_metric(s) != strategies.default_metric(strategies.DEFAULT_SCHEME)
) + f', else `"{strategies.default_metric(strategies.DEFAULT_SCHEME)}"`'
FOV: Final = Annotated[tables.number(gt=0.0, lt=180.0, unit="degrees"), Meta(description="the **vertical** field of view")]
IMAGE_SIZE: Final = Annotated[tables.integer(1, MAX_IMAGE_SIZE), Meta(extra={"unit": "pixels"})]


class CameraTable(tables.Section, kw_only=True):
    position: tables.VEC3
    target: Annotated[tables.VEC3, Meta(description="differs from `position`")]
    up: Annotated[tables.VEC3, Meta(
        description=f"non-zero, not parallel to `target - position` (sine of the angle > "
                    f"{rules.PARALLEL_SIN_TOLERANCE:g}); kept as written, not normalised")] = (0.0, 0.0, 1.0)
    fov: FOV
    width: IMAGE_SIZE
    height: IMAGE_SIZE
    exposure: tables.POSITIVE = 1.0


class SHTable(tables.Section):
    bands: Annotated[Union[Literal["auto"], tables.integer(1, MAX_BANDS)], Meta(
        description='`"auto"` is stored as `None`')] = "auto"
    band_tolerance: Annotated[tables.number(gt=0.0, lt=1.0), Meta(
        description='used to choose the bands when `bands = "auto"`')] = 0.05


class GridTable(tables.Section):
    min: tables.VEC3
    max: Annotated[tables.VEC3, Meta(description="`min < max` on every axis")]
    root: Annotated[tables.integers3(1), Meta(description="root cells per axis")] = (4, 4, 4)
    mode: tables.choice(GRID_MODES) = "adaptive"
    uniform_depth: DEPTH = 2
    max_depth: Annotated[DEPTH, Meta(description=">= `uniform_depth`")] = 6
    tolerance: tables.POSITIVE = 0.01
    max_vertices: tables.integer(8) = 200000
    cull_tolerance: Annotated[tables.NON_NEGATIVE, Meta(description="`0` means never skip a light")] = 1e-3
    interpolation: tables.choice(tuple(strategies.SCHEMES)) = strategies.DEFAULT_SCHEME
    metric: Annotated[tables.choice(METRICS), Meta(extra={"default": METRIC_DEFAULT})] | UnsetType = UNSET
    uniform_cells: tables.choice(UNIFORM_CELLS) = "occupied"
    occupancy: tables.choice(OCCUPANCY) = "pixels"


class IrradianceTable(tables.Section):
    position: tables.VEC3
    normal: Annotated[tables.VEC3, Meta(description="non-zero; normalised")]


class OutputsTable(tables.Section):
    image: bool = True
    grid_stats: bool = True
    irradiance: tuple[IrradianceTable, ...] = ()


class LightTable(tables.Section):
    center: tables.VEC3
    radius: tables.POSITIVE
    radiance: RADIANCE


class LightArrayTable(tables.Section):
    min: tables.VEC3
    max: Annotated[tables.VEC3, Meta(description="`min <= max` on every axis")]
    count: Annotated[tables.integers3(1), Meta(
        description=f"product <= {rules.MAX_LIGHTS}; an axis with `min == max` must have count 1")]
    radius: tables.POSITIVE
    radiance: Annotated[RADIANCES, Meta(description="each as for `[[lights]]`; a list is cycled over the lattice "
                                                    "and may not be longer than the lattice")]


class LightScatterTable(tables.Section, kw_only=True):
    around: Annotated[tables.NON_EMPTY_STRING, Meta(description="the `name` of a receiver")]
    count: Annotated[tables.integer(1, rules.MAX_LIGHTS), Meta(extra={"unit": "lights"})]
    radius: Annotated[tables.POSITIVE, Meta(description="every light's radius")]
    distance: Annotated[tuple[tables.POSITIVE, tables.POSITIVE], Meta(
        description=f"`[min, max]` with 0 < min <= max, and max >= {rules.SCATTER_CLEARANCE_RADII} * radius: the "
                    "distance from each light's centre to the surface of `around`",
        extra={"expected": rules.DISTANCE_EXPECTED, "doc_type": "list of 2 numbers"})]
    seed: tables.integer(0) = 0
    radiance: Annotated[RADIANCES, Meta(description="as for `[[light_arrays]]`: a list is cycled over the lights "
                                                    "and may not be longer than `count`")]


# [[receivers]]: the union of every receiver type's table, told apart by ``type``
RECEIVER_TABLE: Final = Annotated[Union[tuple(cls.Table for cls in RECEIVER_TYPES.values())],
                                  Meta(extra={"noun": "receiver"})]


class SceneTable(tables.Section, kw_only=True):
    name: Annotated[tables.NON_EMPTY_STRING, Meta(extra={
        "default": 'the file\'s stem (`"scene"` for text parsed without a file name)'})] | UnsetType = UNSET
    description: str = ""
    camera: CameraTable
    sh: SHTable = msgspec.field(default_factory=SHTable)
    grid: GridTable
    outputs: OutputsTable = msgspec.field(default_factory=OutputsTable)
    lights: tuple[LightTable, ...] = ()
    light_arrays: tuple[LightArrayTable, ...] = ()
    light_scatter: tuple[LightScatterTable, ...] = ()
    receivers: Annotated[tuple[RECEIVER_TABLE, ...], Meta(description="at least one")] = ()


# --------------------------------------------------------------------------
# From the tables to the scene, through the rules

def _camera(t: CameraTable, where: tables.Where) -> Camera:
    rules.camera(t.position, t.target, t.up, where)
    return Camera(**msgspec.structs.asdict(t))


def _sh(t: SHTable) -> SHSettings:
    return SHSettings(bands=None if t.bands == "auto" else t.bands, band_tolerance=t.band_tolerance)


def _grid(t: GridTable, where: tables.Where) -> GridSettings:
    rules.grid_box(t.min, t.max, where)
    rules.grid_depths(t.uniform_depth, t.max_depth, where)
    fields = msgspec.structs.asdict(t)
    if t.metric is UNSET:
        fields["metric"] = strategies.default_metric(t.interpolation)
    return GridSettings(**fields)


def _outputs(t: OutputsTable, where: tables.Where) -> Outputs:
    points = where.key("irradiance")
    return Outputs(image=t.image, grid_stats=t.grid_stats, irradiance=tuple(
        IrradiancePoint(position=p.position, normal=rules.unit(p.normal, points.item(i).key("normal")))
        for i, p in enumerate(t.irradiance)))


def _radiances(value: list, size: int, count: str, where: tables.Where) -> tuple[Vec3, ...]:
    """One radiance for all ``size`` lights, or a list cycled over them (``count`` is how the
    section asked for them, for the message)."""
    if value == []:
        raise where.error(f"must be {RADIANCES_EXPECTED}, got []")
    if not any(isinstance(v, list) for v in value):
        return (rules.emits(tables.read(value, RADIANCE, where), where),)
    rules.radiance_list(len(value), size, count, where)
    return tuple(rules.emits(tables.read(v, RADIANCE, where.item(i)), where.item(i)) for i, v in enumerate(value))


def _lattice(t: LightArrayTable, where: tables.Where) -> list[Light]:
    """Lattice lights, x fastest, then y, then z; cell-centred points
    min + (max - min) (i + 1/2) / n, radiance cycled in the same order."""
    rules.light_array(t.min, t.max, t.count, where)
    nx, ny, nz = t.count
    radiances = _radiances(t.radiance, nx * ny * nz, tables.show(list(t.count)), where.key("radiance"))

    def coordinate(axis: int, index: int) -> float:
        lo, hi = t.min[axis], t.max[axis]
        return lo + (hi - lo) * (index + 0.5) / t.count[axis]

    return [Light(center=(coordinate(0, i), coordinate(1, j), coordinate(2, k)), radius=t.radius,
                  radiance=radiances[(i + nx * (j + ny * k)) % len(radiances)])
            for k in range(nz) for j in range(ny) for i in range(nx)]


def _scatter_radiances(t: LightScatterTable, where: tables.Where) -> tuple[Vec3, ...]:
    rules.distance_band(t.distance, t.radius, where.key("distance"))
    return _radiances(t.radiance, t.count, tables.show(t.count), where.key("radiance"))


def _scattered(t: LightScatterTable, radiances: tuple[Vec3, ...], where: tables.Where,
               receivers: tuple[Receiver, ...], grid: GridSettings) -> list[Light]:
    """Points drawn on ``around``'s surface (inside the grid box for a plane), each moved along
    its normal by a distance uniform in ``distance``; a candidate is kept where it lies in the
    grid box and every receiver is at least min and 1.5 radii away.  Deterministic: one
    ``numpy.random.default_rng(seed)`` draws every candidate, in batches of ``count``."""
    names = [r.name for r in receivers]
    if t.around not in names:
        raise where.key("around").error(
            f"must name a receiver ({', '.join(tables.show(n) for n in names)}), got {tables.show(t.around)}")
    index = names.index(t.around)
    around = receivers[index]
    lo, hi = np.array(grid.min), np.array(grid.max)
    clear = max(t.distance[0], rules.SCATTER_CLEARANCE_RADII * t.radius)
    rng = np.random.default_rng(t.seed)
    placed: list[np.ndarray] = []
    outside = too_close = 0
    for _ in range(SCATTER_CANDIDATES_PER_LIGHT):
        try:
            points, normals = around.sample_surface(t.count, rng, lo, hi)
        except ValueError:                       # a plane that misses the grid box
            raise where.key("around").error(
                f"receivers[{index}] ({around.describe()}) has no surface inside the grid box "
                f"to place lights around") from None
        centres = points + rng.uniform(*t.distance, t.count)[:, None] * normals
        inside = np.all((centres >= lo) & (centres <= hi), axis=1)
        kept = inside.copy()
        for receiver in receivers:
            rows = np.flatnonzero(kept)
            kept[rows] = receiver.clearance(centres[rows], within=clear) >= clear
        outside += int((~inside).sum())
        too_close += int((inside & ~kept).sum())
        placed.extend(centres[kept][:t.count - len(placed)])
        if len(placed) == t.count:
            break
    else:
        raise where.error(
            f"placed only {len(placed)} of {t.count} lights after "
            f"{SCATTER_CANDIDATES_PER_LIGHT * t.count} candidates ({outside} outside the grid box, "
            f"{too_close} closer than {clear:.6g} to a receiver); widen distance, make radius or "
            f"count smaller, or enlarge the grid box")
    return [Light(center=(float(c[0]), float(c[1]), float(c[2])), radius=t.radius,
                  radiance=radiances[j % len(radiances)]) for j, c in enumerate(placed)]


def _labelled(section: tables.Where, lights: list[Light]) -> list[tuple[Light, tables.Where]]:
    return [(light, tables.Where(section.source, f"{section.path} light {j}")) for j, light in enumerate(lights)]


def _receivers(t: SceneTable, where: tables.Where, base_dir: Path) -> tuple[Receiver, ...]:
    kinds = {cls.Table: cls for cls in RECEIVER_TYPES.values()}
    receivers = []
    for i, table in enumerate(t.receivers):
        cls = kinds[type(table)]
        name = f"{cls.kind}{i}" if table.name is UNSET else table.name
        receivers.append(cls.of(table, name, where.item(i), base_dir))
    rules.receiver_names([r.name for r in receivers], where)
    return tuple(receivers)


def _scene(t: SceneTable, where: tables.Where, base_dir: Path) -> Scene:
    """The scene of a validated scene table, section by section through the rules; lights are
    explicit, then arrays, then scattered (placed once the receivers are read), and none may touch
    a receiver."""
    camera = _camera(t.camera, where.key("camera"))
    grid = _grid(t.grid, where.key("grid"))
    outputs = _outputs(t.outputs, where.key("outputs"))
    explicit = [(Light(center=light.center, radius=light.radius,
                       radiance=rules.emits(light.radiance, where.key("lights").item(i).key("radiance"))),
                 where.key("lights").item(i)) for i, light in enumerate(t.lights)]
    from_arrays: list[tuple[Light, tables.Where]] = []
    for k, array in enumerate(t.light_arrays):
        section = where.key("light_arrays").item(k)
        from_arrays.extend(_labelled(section, _lattice(array, section)))
    scatters = [(scatter, where.key("light_scatter").item(k)) for k, scatter in enumerate(t.light_scatter)]
    scatter_radiances = [_scatter_radiances(scatter, section) for scatter, section in scatters]
    rules.light_count(len(explicit), len(from_arrays),
                      sum(scatter.count for scatter, _ in scatters) if scatters else None, where.key("lights"))
    receivers = _receivers(t, where.key("receivers"), base_dir)
    lights = explicit + from_arrays
    for (scatter, section), radiances in zip(scatters, scatter_radiances):
        lights.extend(_labelled(section, _scattered(scatter, radiances, section, receivers, grid)))
    rules.lights_clear_of_receivers(lights, receivers)
    return Scene(name=_default_name(where.source) if t.name is UNSET else t.name, description=t.description,
                 source=where.source, camera=camera, sh=_sh(t.sh), grid=grid, outputs=outputs,
                 lights=tuple(light for light, _ in lights), receivers=receivers)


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
    where = tables.Where(source)
    return _scene(tables.read(data, SceneTable, where), where, base_dir)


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

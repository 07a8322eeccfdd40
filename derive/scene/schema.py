"""Load and validate TOML scene files into frozen dataclasses.

A scene file has a ``[camera]``, an optional ``[sh]`` (SH band selection),
a ``[grid]`` (the adaptive interpolation grid's box and refinement
settings), optional ``[outputs]``, spherical lights given one by one in
``[[lights]]``, as lattices in ``[[light_arrays]]`` and/or scattered around a receiver in
``[[light_scatter]]``, and receivers (planes, spheres and triangle meshes with a Phong
material, :mod:`derive.scene.receivers`; each reads its own table) in ``[[receivers]]``.
Every key, type, default and constraint is listed in ``scenes/schema.md``.

Validation is strict: unknown keys are errors (with a spelling suggestion),
booleans are never numbers, vectors are exactly 3 finite numbers, and
nothing is dropped or clamped.  Every problem raises :class:`SceneError`
whose message starts with the source name and the dotted key path, e.g.
``scene.toml: lights[2].radius: must be > 0, got -1.0``.  Lights may lie
inside the grid box (grid vertices near them are treated as
:func:`derive.scene.lighting.evaluate` documents) but must not touch any receiver.

Entry points: :func:`parse_scene` (text), :func:`load_scene` (a file or a
packaged scene name) and :func:`packaged_scenes`.
"""
from __future__ import annotations

import difflib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Final

import numpy as np

from ..conventions import MAX_BANDS
from . import strategies
from .receivers import RECEIVER_TYPES, Mesh, Plane, Receiver, Sphere  # the receivers are part of the scene model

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

Vec3 = tuple[float, float, float]
Int3 = tuple[int, int, int]

SCENES_DIR: Final = Path(__file__).parent / "scenes"
MAX_LIGHTS: Final = 4096
MAX_DEPTH: Final = 10
MAX_IMAGE_SIZE: Final = 4096
GRID_MODES: Final = ("adaptive", "uniform", "none")
METRICS: Final = tuple(strategies.METRICS)
# sin of the angle below which camera.up counts as parallel to the view
# direction: the camera basis (up x forward) would be numerically meaningless.
PARALLEL_SIN_TOLERANCE: Final = 1e-6
# albedo + specular <= 1 is checked with this slack so that values meant to
# sum to exactly 1 (0.7 + 0.3 = 1 - 1 ulp, 0.35 + 0.65 = 1 + 1 ulp) pass.
ENERGY_TOLERANCE: Final = 1e-12


class SceneError(ValueError):
    """An invalid scene: ``"<source>: <key path>: <what is wrong>"``."""


# --------------------------------------------------------------------------
# The scene model

@dataclass(frozen=True)
class Light:
    """A uniform spherical light of constant RGB radiance."""
    center: Vec3
    radius: float
    radiance: Vec3


@dataclass(frozen=True)
class Material:
    """Phong material: diffuse albedo plus a specular lobe of the given
    exponent (None when the material has no specular part)."""
    albedo: Vec3
    specular: Vec3
    exponent: float | None

    @property
    def glossy(self) -> bool:
        return any(s > 0 for s in self.specular)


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
# Locations, messages and the table reader

REQUIRED: Final = object()  # sentinel default: the key must be present


def _show(value: Any) -> str:
    """A value as it would be written in TOML, for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        return text if len(text) <= 80 else text[:77] + '..."'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_show(v)}" for k, v in value.items()) + "}"
    return str(value)


def _key(key: str) -> str:
    """A key for a dotted path: bare when TOML allows it, quoted otherwise."""
    bare = key and all(c.isascii() and (c.isalnum() or c in "-_") for c in key)
    return key if bare else json.dumps(key, ensure_ascii=False)


def _bound(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(x)


@dataclass(frozen=True)
class _Where:
    """Where a value sits: the source name and its dotted key path."""
    source: str
    path: str = ""

    def key(self, key: str) -> _Where:
        return _Where(self.source, f"{self.path}.{_key(key)}" if self.path else _key(key))

    def item(self, index: int) -> _Where:
        return _Where(self.source, f"{self.path}[{index}]")

    def error(self, message: str) -> SceneError:
        return SceneError(f"{self.source}: {self.path}: {message}" if self.path
                          else f"{self.source}: {message}")


class _Table:
    """A TOML table being read; rejects keys outside ``allowed`` at once so
    that a misspelt key is reported as such, not as a missing one."""

    def __init__(self, data: dict[str, Any], where: _Where, allowed: tuple[str, ...],
                 unknown_hint: dict[str, str] | None = None) -> None:
        self.data = data
        self.where = where
        for key in data:
            if key not in allowed:
                hint = (unknown_hint or {}).get(key) or _suggestion(key, allowed)
                raise where.key(key).error(f"unknown key ({hint})")

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def at(self, key: str) -> _Where:
        return self.where.key(key)

    def default(self, key: str, default: Any, expected: str) -> Any:
        if default is REQUIRED:
            raise self.at(key).error(f"required key missing (expected {expected})")
        return default


def _suggestion(key: str, allowed: tuple[str, ...]) -> str:
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f"did you mean {close[0]!r}?"
    return "expected one of: " + ", ".join(allowed)


def _table(value: Any, where: _Where, allowed: tuple[str, ...],
           unknown_hint: dict[str, str] | None = None) -> _Table:
    if not isinstance(value, dict):
        raise where.error(f"must be a table, got {_show(value)}")
    return _Table(value, where, allowed, unknown_hint)


def _subtable(parent: _Table, key: str, allowed: tuple[str, ...], required: bool) -> _Table:
    if key not in parent:
        if required:
            raise parent.at(key).error("required table missing")
        return _Table({}, parent.at(key), allowed)
    return _table(parent.data[key], parent.at(key), allowed)


def _table_array(parent: _Table, key: str) -> list[tuple[Any, _Where]]:
    """The entries of an array of tables (``[[key]]``), each with its path;
    the entries are checked to be tables by whoever reads them."""
    if key not in parent:
        return []
    value, where = parent.data[key], parent.at(key)
    if not isinstance(value, list):
        raise where.error(f"must be an array of tables ([[{where.path}]]), got {_show(value)}")
    return [(entry, where.item(i)) for i, entry in enumerate(value)]


# --------------------------------------------------------------------------
# Scalars

def _is_number(value: Any) -> bool:
    # bool is a subclass of int: true/false must never pass as 1/0.
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class _Range:
    """An interval of admissible numbers (always finite)."""
    lo: float | None = None
    hi: float | None = None
    lo_closed: bool = False
    hi_closed: bool = False
    unit: str = ""

    def __contains__(self, x: float) -> bool:
        if not math.isfinite(x):
            return False
        if self.lo is not None and not (x >= self.lo if self.lo_closed else x > self.lo):
            return False
        return self.hi is None or (x <= self.hi if self.hi_closed else x < self.hi)

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.hi is None:
            assert self.lo is not None
            return f"{'>=' if self.lo_closed else '>'} {_bound(self.lo)}{unit}"
        if self.lo is None:
            return f"{'<=' if self.hi_closed else '<'} {_bound(self.hi)}{unit}"
        return (f"in {'[' if self.lo_closed else '('}{_bound(self.lo)}, "
                f"{_bound(self.hi)}{']' if self.hi_closed else ')'}{unit}")


POSITIVE: Final = _Range(lo=0.0)
NON_NEGATIVE: Final = _Range(lo=0.0, lo_closed=True)


def _as_number(value: Any, where: _Where, allowed: _Range) -> float:
    if not _is_number(value):
        raise where.error(f"must be a number {allowed}, got {_show(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise where.error(f"must be a finite number {allowed}, got {_show(value)}")
    if x not in allowed:
        raise where.error(f"must be {allowed}, got {_show(value)}")
    return x


def _number(table: _Table, key: str, allowed: _Range, default: Any = REQUIRED) -> float:
    if key not in table:
        return table.default(key, default, f"a number {allowed}")
    return _as_number(table.data[key], table.at(key), allowed)


def _int_range(lo: int, hi: int | None) -> str:
    return f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"


def _integer(table: _Table, key: str, lo: int, hi: int | None = None,
             default: Any = REQUIRED) -> int:
    expected = _int_range(lo, hi)
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if not _is_int(value) or value < lo or (hi is not None and value > hi):
        raise table.at(key).error(f"must be {expected}, got {_show(value)}")
    return int(value)


def _boolean(table: _Table, key: str, default: bool) -> bool:
    if key not in table:
        return default
    value = table.data[key]
    if not isinstance(value, bool):
        raise table.at(key).error(f"must be true or false, got {_show(value)}")
    return value


def _string(table: _Table, key: str, default: Any = REQUIRED, *,
            non_empty: bool = False) -> str:
    expected = "a non-empty string" if non_empty else "a string"
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if not isinstance(value, str) or (non_empty and not value):
        raise table.at(key).error(f"must be {expected}, got {_show(value)}")
    return value


def _choice(table: _Table, key: str, choices: tuple[str, ...], default: Any = REQUIRED) -> str:
    expected = " or ".join(json.dumps(c) for c in choices)
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if value not in choices or not isinstance(value, str):
        raise table.at(key).error(f"must be {expected}, got {_show(value)}")
    return value


# --------------------------------------------------------------------------
# Vectors

VEC3_EXPECTED: Final = "a list of 3 finite numbers"


def _as_vec3(value: Any, where: _Where) -> Vec3:
    if (not isinstance(value, list) or len(value) != 3
            or not all(_is_number(v) and math.isfinite(v) for v in value)):
        raise where.error(f"must be {VEC3_EXPECTED}, got {_show(value)}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _vec3(table: _Table, key: str, default: Any = REQUIRED) -> Vec3:
    if key not in table:
        return table.default(key, default, VEC3_EXPECTED)
    return _as_vec3(table.data[key], table.at(key))


def _int3(table: _Table, key: str, lo: int, default: Any = REQUIRED) -> Int3:
    expected = f"a list of 3 integers >= {lo}"
    if key not in table:
        return table.default(key, default, expected)
    value = table.data[key]
    if (not isinstance(value, list) or len(value) != 3
            or not all(_is_int(v) and v >= lo for v in value)):
        raise table.at(key).error(f"must be {expected}, got {_show(value)}")
    return (int(value[0]), int(value[1]), int(value[2]))


def _norm(v: Vec3) -> float:
    return math.hypot(*v)


def _unit(v: Vec3, where: _Where) -> Vec3:
    """v / |v|; scaled by its largest component first so that neither huge
    nor subnormal components overflow or underflow the norm."""
    scale = max(abs(c) for c in v)
    if scale == 0:
        raise where.error(f"must be non-zero, got {_show(list(v))}")
    scaled = (v[0] / scale, v[1] / scale, v[2] / scale)
    n = _norm(scaled)
    return (scaled[0] / n, scaled[1] / n, scaled[2] / n)


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _check_components(v: Vec3, where: _Where, allowed: _Range) -> None:
    if not all(c in allowed for c in v):
        raise where.error(f"must have every component {allowed}, got {_show(list(v))}")


def _as_radiance(value: Any, where: _Where) -> Vec3:
    radiance = _as_vec3(value, where)
    _check_components(radiance, where, NON_NEGATIVE)
    if not any(c > 0 for c in radiance):
        raise where.error(f"must have at least one component > 0 (a light that emits), "
                          f"got {_show(list(radiance))}")
    return radiance


def _radiance(table: _Table, key: str) -> Vec3:
    if key not in table:
        return table.default(key, REQUIRED, f"{VEC3_EXPECTED} >= 0, not all 0")
    return _as_radiance(table.data[key], table.at(key))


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
MATERIAL_KEYS: Final = ("albedo", "specular", "exponent")
TOP_KEYS: Final = ("name", "description", "camera", "sh", "grid", "outputs",
                   "lights", "light_arrays", "light_scatter", "receivers")
# [[light_scatter]]: candidates drawn per light asked for before giving up, and how many of its
# radii a scattered light keeps clear of every receiver
SCATTER_CANDIDATES_PER_LIGHT: Final = 50
SCATTER_CLEARANCE_RADII: Final = 1.5


def _read_camera(top: _Table) -> Camera:
    t = _subtable(top, "camera", CAMERA_KEYS, required=True)
    position = _vec3(t, "position")
    target = _vec3(t, "target")
    up = _vec3(t, "up", (0.0, 0.0, 1.0))
    view = _sub(target, position)
    if view == (0.0, 0.0, 0.0):
        raise t.at("target").error(
            f"must differ from camera.position, got {_show(list(target))}")
    up_unit = _unit(up, t.at("up"))
    if _norm(_cross(up_unit, _unit(view, t.at("target")))) <= PARALLEL_SIN_TOLERANCE:
        raise t.at("up").error(
            f"must not be parallel to the view direction target - position = "
            f"{_show(list(view))}, got {_show(list(up))}")
    return Camera(
        position=position, target=target, up=up,
        fov=_number(t, "fov", _Range(0.0, 180.0, unit="degrees")),
        width=_integer(t, "width", 1, MAX_IMAGE_SIZE),
        height=_integer(t, "height", 1, MAX_IMAGE_SIZE),
        exposure=_number(t, "exposure", POSITIVE, 1.0),
    )


def _read_sh(top: _Table) -> SHSettings:
    t = _subtable(top, "sh", SH_KEYS, required=False)
    bands: int | None = None
    if "bands" in t and t.data["bands"] != "auto":
        value = t.data["bands"]
        if not _is_int(value) or not 1 <= value <= MAX_BANDS:
            raise t.at("bands").error(
                f'must be "auto" or an integer in 1..{MAX_BANDS}, got {_show(value)}')
        bands = int(value)
    return SHSettings(bands=bands,
                      band_tolerance=_number(t, "band_tolerance", _Range(0.0, 1.0), 0.05))


def _read_grid(top: _Table) -> GridSettings:
    t = _subtable(top, "grid", GRID_KEYS, required=True)
    lo, hi = _vec3(t, "min"), _vec3(t, "max")
    for axis, a, b in zip("xyz", lo, hi):
        if not a < b:
            raise t.at("max").error(
                f"must exceed grid.min on every axis (axis {axis}: {_show(b)} <= {_show(a)}), "
                f"got min {_show(list(lo))}, max {_show(list(hi))}")
    uniform_depth = _integer(t, "uniform_depth", 0, MAX_DEPTH, 2)
    interpolation = _choice(t, "interpolation", tuple(strategies.SCHEMES), strategies.DEFAULT_SCHEME)
    max_depth = _integer(t, "max_depth", 0, MAX_DEPTH, 6)
    if max_depth < uniform_depth:
        raise t.at("max_depth").error(
            f"must be >= grid.uniform_depth ({uniform_depth}), got {max_depth}")
    return GridSettings(
        min=lo, max=hi,
        root=_int3(t, "root", 1, (4, 4, 4)),
        mode=_choice(t, "mode", GRID_MODES, "adaptive"),
        uniform_depth=uniform_depth, max_depth=max_depth,
        tolerance=_number(t, "tolerance", POSITIVE, 0.01),
        max_vertices=_integer(t, "max_vertices", 8, None, 200000),
        cull_tolerance=_number(t, "cull_tolerance", NON_NEGATIVE, 1e-3),
        interpolation=interpolation,
        metric=_choice(t, "metric", METRICS, strategies.default_metric(interpolation)),
        uniform_cells=_choice(t, "uniform_cells", UNIFORM_CELLS, "occupied"),
        occupancy=_choice(t, "occupancy", OCCUPANCY, "pixels"),
    )


def _read_outputs(top: _Table) -> Outputs:
    t = _subtable(top, "outputs", OUTPUT_KEYS, required=False)
    points = []
    for entry, where in _table_array(t, "irradiance"):
        p = _table(entry, where, IRRADIANCE_KEYS)
        points.append(IrradiancePoint(position=_vec3(p, "position"),
                                      normal=_unit(_vec3(p, "normal"), p.at("normal"))))
    return Outputs(image=_boolean(t, "image", True),
                   grid_stats=_boolean(t, "grid_stats", True),
                   irradiance=tuple(points))


def _read_light(entry: Any, where: _Where) -> Light:
    t = _table(entry, where, LIGHT_KEYS)
    return Light(center=_vec3(t, "center"), radius=_number(t, "radius", POSITIVE),
                 radiance=_radiance(t, "radiance"))


@dataclass(frozen=True)
class _LightArray:
    """A validated [[light_arrays]] entry, expanded by :meth:`lights`."""
    where: _Where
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


def _read_radiances(t: _Table, size: int, count: str) -> tuple[Vec3, ...]:
    """One radiance for all ``size`` lights, or a list cycled over them (``count`` is how the
    section asked for them, for the message)."""
    expected = f"{VEC3_EXPECTED} or a non-empty list of such lists"
    if "radiance" not in t:
        t.default("radiance", REQUIRED, expected)
    value, where = t.data["radiance"], t.at("radiance")
    if value == []:
        raise where.error(f"must be {expected}, got []")
    if not (isinstance(value, list) and any(isinstance(v, list) for v in value)):
        return (_as_radiance(value, where),)
    if len(value) > size:
        # Cycling would leave the surplus unused: refuse rather than drop it.
        raise where.error(f"lists {len(value)} radiances for only {size} lights "
                          f"(count {count}); the surplus would be unused")
    return tuple(_as_radiance(v, where.item(i)) for i, v in enumerate(value))


def _read_light_array(entry: Any, where: _Where) -> _LightArray:
    t = _table(entry, where, LIGHT_ARRAY_KEYS)
    lo, hi = _vec3(t, "min"), _vec3(t, "max")
    for axis, a, b in zip("xyz", lo, hi):
        if not a <= b:
            raise t.at("max").error(
                f"must be >= min on every axis (axis {axis}: {_show(b)} < {_show(a)}), "
                f"got min {_show(list(lo))}, max {_show(list(hi))}")
    count = _int3(t, "count", 1)
    for axis, a, b, n in zip("xyz", lo, hi, count):
        if a == b and n > 1:
            # Every light on that axis would sit at the same place.
            raise t.at("count").error(
                f"axis {axis} has min == max, so its count must be 1, got {_show(list(count))}")
    size = count[0] * count[1] * count[2]
    if size > MAX_LIGHTS:
        raise t.at("count").error(
            f"the product of the counts must be <= {MAX_LIGHTS}, got {_show(list(count))} = {size}")
    radius = _number(t, "radius", POSITIVE)
    return _LightArray(where, lo, hi, count, radius, _read_radiances(t, size, _show(list(count))))


@dataclass(frozen=True)
class _LightScatter:
    """A validated [[light_scatter]] entry, placed by :meth:`lights` once the receivers are read."""
    where: _Where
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
                f"must name a receiver ({', '.join(_show(n) for n in names)}), got {_show(self.around)}")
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


def _read_distance_band(t: _Table, radius: float) -> tuple[float, float]:
    expected = "a list [min, max] of 2 finite numbers with 0 < min <= max"
    if "distance" not in t:
        return t.default("distance", REQUIRED, expected)
    value, where = t.data["distance"], t.at("distance")
    if (not isinstance(value, list) or len(value) != 2
            or not all(_is_number(v) and math.isfinite(v) for v in value)
            or not 0 < value[0] <= value[1]):
        raise where.error(f"must be {expected}, got {_show(value)}")
    band = (float(value[0]), float(value[1]))
    if band[1] < SCATTER_CLEARANCE_RADII * radius:
        # every light must stay 1.5 radii clear of the surface: none could be placed
        raise where.error(f"max must be >= {SCATTER_CLEARANCE_RADII} * radius = "
                          f"{SCATTER_CLEARANCE_RADII * radius:.6g}, got {_show(value)}")
    return band


def _read_light_scatter(entry: Any, where: _Where) -> _LightScatter:
    t = _table(entry, where, LIGHT_SCATTER_KEYS)
    around = _string(t, "around", non_empty=True)
    count = _integer(t, "count", 1, MAX_LIGHTS)
    radius = _number(t, "radius", POSITIVE)
    distance = _read_distance_band(t, radius)
    seed = _integer(t, "seed", 0, None, 0)
    return _LightScatter(where, around, count, radius, distance, seed, _read_radiances(t, count, _show(count)))


def _read_material(receiver: _Table) -> Material:
    t = _subtable(receiver, "material", MATERIAL_KEYS, required=False)
    unit_interval = _Range(0.0, 1.0, lo_closed=True, hi_closed=True)
    albedo = _vec3(t, "albedo", (0.8, 0.8, 0.8))
    _check_components(albedo, t.at("albedo"), unit_interval)
    specular = _vec3(t, "specular", (0.0, 0.0, 0.0))
    _check_components(specular, t.at("specular"), unit_interval)
    total = tuple(a + s for a, s in zip(albedo, specular))
    if any(x > 1 + ENERGY_TOLERANCE for x in total):
        raise t.where.error(
            f"albedo + specular must be <= 1 in every channel (energy conservation), got "
            f"{_show(list(albedo))} + {_show(list(specular))} = {_show(list(total))}")
    glossy = any(s > 0 for s in specular)
    exponent = _number(t, "exponent", _Range(lo=1.0, lo_closed=True),
                       REQUIRED if glossy else None)
    # The exponent of a material without specular part is checked but unused.
    return Material(albedo=albedo, specular=specular, exponent=exponent if glossy else None)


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


def _read_receiver(entry: Any, where: _Where, index: int, base_dir: Path) -> Receiver:
    if not isinstance(entry, dict):
        raise where.error(f"must be a table, got {_show(entry)}")
    if "type" not in entry:
        raise where.key("type").error(f"required key missing (expected {RECEIVER_TYPES_EXPECTED})")
    kind = entry["type"]
    if not isinstance(kind, str) or kind not in RECEIVER_TYPES:
        raise where.key("type").error(f"must be {RECEIVER_TYPES_EXPECTED}, got {_show(kind)}")
    t = _Table(entry, where, _receiver_keys(kind), _other_kinds_hints(kind))
    name = _string(t, "name", f"{kind}{index}", non_empty=True)
    return RECEIVER_TYPES[kind].read(t, name, base_dir)


def _read_receivers(top: _Table, base_dir: Path) -> tuple[Receiver, ...]:
    receivers: list[Receiver] = []
    seen: dict[str, int] = {}
    for i, (entry, where) in enumerate(_table_array(top, "receivers")):
        receiver = _read_receiver(entry, where, i, base_dir)
        if receiver.name in seen:
            raise where.key("name").error(
                f"duplicate receiver name {_show(receiver.name)} "
                f"(already used by receivers[{seen[receiver.name]}])")
        seen[receiver.name] = i
        receivers.append(receiver)
    if not receivers:
        raise top.at("receivers").error(
            "the scene needs at least one receiver ([[receivers]]), got none")
    return tuple(receivers)


# --------------------------------------------------------------------------
# Lights as a whole and geometry

def _read_all_lights(top: _Table) -> tuple[list[tuple[Light, _Where]], list[_LightScatter]]:
    """Explicit lights, then array lights, each with the label that names it in errors
    (``lights[3]`` or ``light_arrays[1] light 5``); and the [[light_scatter]] sections, whose
    lights follow once the receivers they are placed around are read."""
    explicit = [(_read_light(e, w), w) for e, w in _table_array(top, "lights")]
    arrays = [_read_light_array(e, w) for e, w in _table_array(top, "light_arrays")]
    scatters = [_read_light_scatter(e, w) for e, w in _table_array(top, "light_scatter")]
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


def _labelled(section: _Where, lights: list[Light]) -> list[tuple[Light, _Where]]:
    return [(light, _Where(section.source, f"{section.path} light {j}")) for j, light in enumerate(lights)]


def _describe_light(light: Light) -> str:
    return f"the light (center {_show(list(light.center))}, radius {_show(light.radius)})"


def _check_lights_clear_of_receivers(lights: list[tuple[Light, _Where]],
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
    top = _Table(data, _Where(source), TOP_KEYS)
    name = _string(top, "name", _default_name(source), non_empty=True)
    description = _string(top, "description", "")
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
    """Names (file stems) of the scenes shipped in derive/scene/scenes/."""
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

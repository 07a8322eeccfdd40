"""The scene's domain rules, in one place: what the typed tables (:mod:`.tables`) cannot say,
because it relates several keys or the scene's geometry.  Each rule takes values already read
and where they sit, and raises :class:`~.tables.SceneError` naming the key path.

The camera (target apart from position, up not parallel to the view), the grid box (min below
max) and depths (max_depth >= uniform_depth), a normal or up vector non-zero, a light that
emits, light arrays (min <= max, one light on a flat axis, at most :data:`MAX_LIGHTS`), a list of
radiances no longer than the lights it colours, a scatter's distance band, the total number of
lights, materials (albedo + specular <= 1, an exponent where there is a specular part), a mesh's
source (a file or a shape, with that shape's parameters), receivers (at least one, names unique),
and no light touching a receiver.
"""
from __future__ import annotations

import json
import math
from typing import Any, Final, Sequence

import numpy as np

from .tables import Int3, Vec3, Where, show

MAX_LIGHTS: Final = 4096
# sin of the angle below which camera.up counts as parallel to the view direction: the camera
# basis (up x forward) would be numerically meaningless.
PARALLEL_SIN_TOLERANCE: Final = 1e-6
# albedo + specular <= 1 is checked with this slack so that values meant to sum to exactly 1
# (0.7 + 0.3 = 1 - 1 ulp, 0.35 + 0.65 = 1 + 1 ulp) pass.
ENERGY_TOLERANCE: Final = 1e-12
# [[light_scatter]]: how many of its radii a scattered light keeps clear of every receiver
SCATTER_CLEARANCE_RADII: Final = 1.5
DISTANCE_EXPECTED: Final = "a list [min, max] of 2 finite numbers with 0 < min <= max"


# --------------------------------------------------------------------------
# Vectors

def unit(v: Vec3, where: Where) -> Vec3:
    """v / |v|, refused when zero; scaled by its largest component first so that neither huge
    nor subnormal components overflow or underflow the norm."""
    scale = max(abs(c) for c in v)
    if scale == 0:
        raise where.error(f"must be non-zero, got {show(list(v))}")
    scaled = (v[0] / scale, v[1] / scale, v[2] / scale)
    n = math.hypot(*scaled)
    return (scaled[0] / n, scaled[1] / n, scaled[2] / n)


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


# --------------------------------------------------------------------------
# Camera and grid

def camera(position: Vec3, target: Vec3, up: Vec3, where: Where) -> None:
    view = (target[0] - position[0], target[1] - position[1], target[2] - position[2])
    if view == (0.0, 0.0, 0.0):
        raise where.key("target").error(f"must differ from camera.position, got {show(list(target))}")
    up_unit = unit(up, where.key("up"))
    if math.hypot(*_cross(up_unit, unit(view, where.key("target")))) <= PARALLEL_SIN_TOLERANCE:
        raise where.key("up").error(
            f"must not be parallel to the view direction target - position = "
            f"{show(list(view))}, got {show(list(up))}")


def grid_box(lo: Vec3, hi: Vec3, where: Where) -> None:
    for axis, a, b in zip("xyz", lo, hi):
        if not a < b:
            raise where.key("max").error(
                f"must exceed grid.min on every axis (axis {axis}: {show(b)} <= {show(a)}), "
                f"got min {show(list(lo))}, max {show(list(hi))}")


def grid_depths(uniform_depth: int, max_depth: int, where: Where) -> None:
    if max_depth < uniform_depth:
        raise where.key("max_depth").error(f"must be >= grid.uniform_depth ({uniform_depth}), got {max_depth}")


# --------------------------------------------------------------------------
# Lights

def emits(radiance: Vec3, where: Where) -> Vec3:
    if not any(c > 0 for c in radiance):
        raise where.error(f"must have at least one component > 0 (a light that emits), "
                          f"got {show(list(radiance))}")
    return radiance


def light_array(lo: Vec3, hi: Vec3, count: Int3, where: Where) -> None:
    for axis, a, b in zip("xyz", lo, hi):
        if not a <= b:
            raise where.key("max").error(
                f"must be >= min on every axis (axis {axis}: {show(b)} < {show(a)}), "
                f"got min {show(list(lo))}, max {show(list(hi))}")
    for axis, a, b, n in zip("xyz", lo, hi, count):
        if a == b and n > 1:
            # Every light on that axis would sit at the same place.
            raise where.key("count").error(
                f"axis {axis} has min == max, so its count must be 1, got {show(list(count))}")
    size = count[0] * count[1] * count[2]
    if size > MAX_LIGHTS:
        raise where.key("count").error(
            f"the product of the counts must be <= {MAX_LIGHTS}, got {show(list(count))} = {size}")


def radiance_list(listed: int, size: int, count: str, where: Where) -> None:
    """A list of radiances cycled over ``size`` lights (asked for as ``count``)."""
    if listed > size:
        # Cycling would leave the surplus unused: refuse rather than drop it.
        raise where.error(f"lists {listed} radiances for only {size} lights "
                          f"(count {count}); the surplus would be unused")


def distance_band(band: tuple[float, float], radius: float, where: Where) -> None:
    if not band[0] <= band[1]:
        raise where.error(f"must be {DISTANCE_EXPECTED}, got {show(list(band))}")
    if band[1] < SCATTER_CLEARANCE_RADII * radius:
        # every light must stay 1.5 radii clear of the surface: none could be placed
        raise where.error(f"max must be >= {SCATTER_CLEARANCE_RADII} * radius = "
                          f"{SCATTER_CLEARANCE_RADII * radius:.6g}, got {show(list(band))}")


def light_count(explicit: int, from_arrays: int, scattered: int | None, where: Where) -> None:
    """At least one light and at most MAX_LIGHTS (``scattered`` None: no [[light_scatter]])."""
    total = explicit + from_arrays + (scattered or 0)
    if total == 0:
        raise where.error("the scene needs at least one light ([[lights]], [[light_arrays]] or [[light_scatter]]), "
                          "got none")
    if total > MAX_LIGHTS:
        parts = f"{explicit} in lights + {from_arrays} from light_arrays" + \
            (f" + {scattered} from light_scatter" if scattered is not None else "")
        raise where.error(f"at most {MAX_LIGHTS} lights are allowed in total, got {total} ({parts})")


# --------------------------------------------------------------------------
# Materials and receivers

def energy(albedo: Vec3, specular: Vec3, where: Where) -> None:
    total = tuple(a + s for a, s in zip(albedo, specular))
    if any(x > 1 + ENERGY_TOLERANCE for x in total):
        raise where.error(
            f"albedo + specular must be <= 1 in every channel (energy conservation), got "
            f"{show(list(albedo))} + {show(list(specular))} = {show(list(total))}")


def mesh_source(has_file: bool, shape: str | None, given: Sequence[str], parameters: dict[str, tuple[str, ...]],
                shapes: Sequence[str], where: Where) -> None:
    """A mesh has exactly one of a file and a shape, and of the shapes' ``parameters`` only its
    own shape's (``given``: the parameters the table sets)."""
    if has_file == (shape is not None):
        raise where.error('a mesh needs exactly one of "file" (a mesh file) and "shape" '
                          f'({" or ".join(json.dumps(s) for s in shapes)}), got '
                          + ("both" if has_file else "neither"))
    for key in given:
        if has_file:
            raise where.key(key).error('a parameter of procedural shapes; a mesh from a "file" takes '
                                       'only "scale" and "translate"')
        if key not in parameters[shape]:
            raise where.key(key).error(f"not a parameter of the {shape} (it takes {', '.join(parameters[shape])})")


def receiver_names(names: Sequence[str], where: Where) -> None:
    """At least one receiver, no two of the same name (``where``: the receivers)."""
    if not names:
        raise where.error("the scene needs at least one receiver ([[receivers]]), got none")
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            raise where.item(i).key("name").error(
                f"duplicate receiver name {show(name)} (already used by receivers[{seen[name]}])")
        seen[name] = i


def lights_clear_of_receivers(lights: Sequence[tuple[Any, Where]], receivers: Sequence[Any]) -> None:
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
            f"the light (center {show(list(light.center))}, radius {show(light.radius)}) intersects "
            f"receivers[{k}] ({receivers[k].describe()}; distance {distance[i, k]:.6g} <= radius); "
            f"lights must not touch receivers")


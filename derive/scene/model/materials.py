"""Phong materials of the receivers: the model (:class:`Material`) and its ``material`` table,
read through :mod:`.tables` (albedo and specular in [0, 1] with their sum at most 1, the exponent
required where there is a specular part)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from . import tables
from .tables import Vec3

MATERIAL_KEYS: Final = ("albedo", "specular", "exponent")
# albedo + specular <= 1 is checked with this slack so that values meant to
# sum to exactly 1 (0.7 + 0.3 = 1 - 1 ulp, 0.35 + 0.65 = 1 + 1 ulp) pass.
ENERGY_TOLERANCE: Final = 1e-12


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


def read_material(receiver: tables.Table) -> Material:
    t = tables.subtable(receiver, "material", MATERIAL_KEYS, required=False)
    unit_interval = tables.Range(0.0, 1.0, lo_closed=True, hi_closed=True)
    albedo = tables.vec3(t, "albedo", (0.8, 0.8, 0.8))
    tables.check_components(albedo, t.at("albedo"), unit_interval)
    specular = tables.vec3(t, "specular", (0.0, 0.0, 0.0))
    tables.check_components(specular, t.at("specular"), unit_interval)
    total = tuple(a + s for a, s in zip(albedo, specular))
    if any(x > 1 + ENERGY_TOLERANCE for x in total):
        raise t.where.error(
            f"albedo + specular must be <= 1 in every channel (energy conservation), got "
            f"{tables.show(list(albedo))} + {tables.show(list(specular))} = {tables.show(list(total))}")
    glossy = any(s > 0 for s in specular)
    exponent = tables.number(t, "exponent", tables.Range(lo=1.0, lo_closed=True),
                       tables.REQUIRED if glossy else None)
    # The exponent of a material without specular part is checked but unused.
    return Material(albedo=albedo, specular=specular, exponent=exponent if glossy else None)

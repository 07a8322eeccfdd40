"""Phong materials of the receivers: the model (:class:`Material`) and its ``material`` table
(:class:`MaterialTable`: albedo and specular in [0, 1]; the rules, :mod:`.rules`: their sum at
most 1, the exponent required where there is a specular part)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Final

from msgspec import UNSET, Meta, UnsetType

from . import rules, tables
from .tables import Vec3

REFLECTANCE: Final = tables.vector(tables.number(ge=0.0, le=1.0))
# required where there is a specular part (a rule: the table cannot say it)
EXPONENT: Final = Annotated[tables.number(ge=1.0), Meta(
    description="the Phong exponent; required if any `specular` component > 0, else optional, still checked, "
                "and stored as `None`", extra={"default": "required if glossy"})] | UnsetType


class MaterialTable(tables.Section):
    albedo: REFLECTANCE = (0.8, 0.8, 0.8)
    specular: REFLECTANCE = (0.0, 0.0, 0.0)
    exponent: EXPONENT = UNSET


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

    @classmethod
    def of(cls, table: MaterialTable, where: tables.Where) -> Material:
        """The material of a validated ``material`` table at ``where``."""
        rules.energy(table.albedo, table.specular, where)
        material = cls(albedo=table.albedo, specular=table.specular, exponent=None)
        if material.glossy and table.exponent is UNSET:
            raise tables.missing(MaterialTable, "exponent", where)
        # The exponent of a material without specular part is checked but unused.
        return cls(table.albedo, table.specular, table.exponent if material.glossy else None)

"""Exact rational points on the unit sphere, for checks that hold only there.

Each point is built from two Pythagorean triples: cos(theta), sin(theta) from
one, cos(phi), sin(phi) from the other, so x, y, z, sin(theta) and the
azimuthal factors are all rational and every check is exact arithmetic.
The angles are chosen unrelated (no x = y, no axis) so that a wrong formula
cannot hide behind a symmetry; the list order is fixed (smallest first).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

R = sp.Rational


@dataclass(frozen=True)
class UnitPoint:
    cos_theta: sp.Rational
    sin_theta: sp.Rational
    cos_phi: sp.Rational
    sin_phi: sp.Rational

    @property
    def xyz(self) -> tuple[sp.Rational, sp.Rational, sp.Rational]:
        return (self.sin_theta * self.cos_phi, self.sin_theta * self.sin_phi, self.cos_theta)

    def __str__(self) -> str:
        return "(" + ", ".join(str(c) for c in self.xyz) + ")"


# (cos theta, sin theta) and (cos phi, sin phi) pairs, signs mixed on purpose.
_POLAR = [(R(4, 5), R(3, 5)), (R(-5, 13), R(12, 13)), (R(8, 17), R(15, 17))]
_AZIMUTH = [(R(3, 5), R(4, 5)), (R(-12, 13), R(5, 13)), (R(-7, 25), R(-24, 25))]

UNIT_POINTS: tuple[UnitPoint, ...] = tuple(
    UnitPoint(ct, st, cp, spp) for (ct, st), (cp, spp) in zip(_POLAR, _AZIMUTH)
)


def unit_points(count: int | None = None) -> tuple[UnitPoint, ...]:
    return UNIT_POINTS if count is None else UNIT_POINTS[:count]


# Points off the sphere (r != 1), for identities that must hold in all of R^3.
OFF_SPHERE_POINTS: tuple[tuple[sp.Rational, ...], ...] = (
    (R(2), R(3), R(6)),      # r = 7
    (R(-1, 3), R(4, 3), R(8, 3)),  # r = 3
    (R(6, 5), R(-2, 5), R(9, 5)),  # r = 11/5
)

"""The scene's ``[grid]`` settings as a grid builder takes them, read in one place: the simulation's
builders (:mod:`derive.scene.run.simulate`, through them the C++ builder's one ``Settings``,
``generated/cpp/shh_grid_settings.hpp``) and the planner's explanation of which cells are built
(:mod:`derive.scene.run.planner`) read the same :class:`GridOptions`, so that the two cannot disagree."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..render import render


@dataclass(frozen=True)
class GridOptions:
    """What a grid builder takes of a scene besides its domain, lights and plan."""
    scheme: str        # grid.interpolation
    metric: str        # grid.metric
    dense: bool        # grid.uniform_cells = "all": a uniform grid keeps every cell of the box
    occupancy: str     # grid.occupancy: "pixels" (cells holding a shading point) or "surfaces" (meeting a receiver)
    display: tuple     # (exposure, gamma) of the display-referred metrics

    @classmethod
    def of(cls, scene) -> "GridOptions":
        """The one reading of the scene's grid settings (derive.scene.model.schema.GridSettings)."""
        g = scene.grid
        return cls(scheme=g.interpolation, metric=g.metric, dense=g.uniform_cells == "all", occupancy=g.occupancy,
                   display=(scene.camera.exposure, render.GAMMA))

    def keywords(self, points: Optional[np.ndarray]) -> dict:
        """The builders' keywords (native_grid.NativeGridBuilder, grid.GridBuilder); ``points``: the shading
        points of occupancy "pixels" (None under "surfaces")."""
        return dict(scheme=self.scheme, metric=self.metric, points=points, display=self.display,
                    **({"dense": True} if self.dense else {}))

    def kept_cells(self) -> str:
        """Which cells a refined or filled grid keeps, in words (the planner's "cells" decision)."""
        return ("only cells that hold a camera pixel's first hit or an irradiance point" if self.occupancy == "pixels"
                else "only cells that meet a receiver surface")

    def cells(self, grids: tuple) -> tuple[str, str]:
        """(choice, reason) of the planner's "cells" decision for ``grids`` ("uniform", "adaptive")."""
        why = 'no other cell is ever shaded'
        if not (self.dense and "uniform" in grids):
            return self.kept_cells(), why
        if grids == ("uniform",):
            return ("every cell of the box (a dense uniform grid)",
                    'grid.uniform_cells = "all": the paper\'s dense grid, occupied or not')
        return (f"uniform grid: every cell of the box (a dense grid); adaptive grid: {self.kept_cells()}",
                f'grid.uniform_cells = "all" makes the uniform grid dense; for the adaptive grid {why}')

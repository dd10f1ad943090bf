"""The pybullet world calibrated to real pushes (evaluation.real_pushes `fit=cv`, model
`pybullet`, params `identified`): pusher-object friction, object-table friction and the
support's l (SimConfig.pressure_l_scale: the feet spread about the COM) chosen per object x
surface from a grid (`pybullet.grid`) by the trajectory loss of evaluation.real_fit on
the training folds. Each push is simulated once per grid point (cached), so the k-fold
choice costs no more simulation than one fit on all pushes."""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import product

import numpy as np

from evaluation.real_fit import mark_loss
from evaluation.real_models import Case, Params
from evaluation.real_sim import SimModel


@dataclass(frozen=True)
class SimPoint:
    mu_pusher: float
    mu_surface: float
    l_scale: float  # SimConfig.pressure_l_scale

    @property
    def params(self) -> Params:
        """As the rows of pushes.csv show it (mu, l_scale; the COM at the centroid)."""
        return Params(self.mu_pusher, self.l_scale)


class SimGrid:
    """One SimWorld per support l scale of the grid; predictions cached per push and point."""

    def __init__(self, sim_cfg, masses: dict[str, float], grid):
        self.points = [SimPoint(float(a), float(b), float(c)) for a, b, c in product(
            grid.mu_pusher, grid.mu_surface, grid.l_scale)]
        self.worlds = {float(c): SimModel(replace(sim_cfg, pressure_l_scale=float(c)), 0.3,
                                          masses) for c in grid.l_scale}
        self._cache: dict[tuple[int, SimPoint], np.ndarray] = {}

    def predict(self, case: Case, point: SimPoint) -> np.ndarray:
        key = (id(case), point)
        if key not in self._cache:
            world = self.worlds[point.l_scale]
            world.mu_surface = point.mu_surface
            self._cache[key] = world(case, Params(point.mu_pusher))
        return self._cache[key]

    def fit(self, cases: list[Case], start=None) -> SimPoint:
        """The grid point of least mean trajectory loss over `cases`."""
        marks = sum(len(c.marks) for c in cases)
        loss = [sum(mark_loss(c, self.predict(c, p)) for c in cases) / marks
                for p in self.points]
        return self.points[int(np.argmin(loss))]

    def close(self) -> None:
        for w in self.worlds.values():
            w.close()

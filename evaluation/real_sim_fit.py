"""The pybullet world calibrated to real pushes (evaluation.real_pushes `fit=cv`, model
`pybullet`, params `identified`): pusher-object friction, object-table friction and the
support's l (SimConfig.pressure_l_scale: the feet spread about the COM) chosen per object x
surface on a grid (`pybullet.grid`) by the trajectory loss of evaluation.real_fit on the
training folds, one coordinate at a time. Each push is simulated once per grid point it
visits (cached): the folds' searches mostly visit the same points."""

from __future__ import annotations

from dataclasses import astuple, dataclass, replace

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
    """The grid (`pybullet.grid`: values of mu_pusher, mu_surface, l_scale) searched one
    coordinate at a time; one SimWorld per support l scale used; predictions cached per
    push and point."""

    def __init__(self, sim_cfg, masses: dict[str, float], grid, passes: int = 3):
        self.values = [tuple(float(v) for v in grid[k])
                       for k in ("mu_pusher", "mu_surface", "l_scale")]
        self.passes = passes
        self.sim_cfg, self.masses = sim_cfg, masses
        self.worlds: dict[float, SimModel] = {}  # made on first use
        self._cache: dict[tuple[int, SimPoint], np.ndarray] = {}

    def predict(self, case: Case, point: SimPoint) -> np.ndarray:
        key = (id(case), point)
        if key not in self._cache:
            if point.l_scale not in self.worlds:
                self.worlds[point.l_scale] = SimModel(replace(
                    self.sim_cfg, pressure_l_scale=point.l_scale), 0.3, self.masses)
            world = self.worlds[point.l_scale]
            world.mu_surface = point.mu_surface
            self._cache[key] = world(case, Params(point.mu_pusher))
        return self._cache[key]

    def snap(self, point: SimPoint) -> SimPoint:
        """The grid point nearest `point` in each coordinate."""
        x = (point.mu_pusher, point.mu_surface, point.l_scale)
        return SimPoint(*(min(v, key=lambda g, a=a: abs(g - a)) for v, a in zip(self.values, x)))

    def loss(self, cases: list[Case], point: SimPoint) -> float:
        return sum(mark_loss(c, self.predict(c, point)) for c in cases) / sum(
            len(c.marks) for c in cases)

    def fit(self, cases: list[Case], start: SimPoint) -> SimPoint:
        """Coordinate search from the grid point nearest `start`: each coordinate in turn
        moved to its best grid value, until a pass changes nothing (at most `passes`); a
        full product of the grid would cost its size in simulations per push."""
        x = list(astuple(self.snap(start)))
        for _ in range(self.passes):
            before = tuple(x)
            for k, values in enumerate(self.values):
                cand = [SimPoint(*(x[:k] + [v] + x[k + 1:])) for v in values]
                x[k] = values[int(np.argmin([self.loss(cases, p) for p in cand]))]
            if tuple(x) == before:
                break
        return SimPoint(*x)

    def close(self) -> None:
        for w in self.worlds.values():
            w.close()

"""The pybullet world (pushaff.sim) re-simulating a real push: the fidelity of the
training data's world on real pushes (evaluation.real_pushes, model `pybullet`)."""

from __future__ import annotations

import numpy as np

from evaluation.real_models import Case, Params, contact_at_rest
from pushaff.core.geometry import dot, to_object
from pushaff.data.mitpush import TIP_RADIUS
from pushaff.objects.params import ObjectParams

BACK_OFF = 0.0005  # m of gap the simulated tip starts with (pybullet refuses an overlap)


class SimModel:
    """One SimWorld (the datagen settings `sim_cfg`); the object is rebuilt only when the
    shape or its parameters change. The scene is moved so that the tip starts near the
    world origin (the rig's workspace); the push runs along the measured tip line."""

    def __init__(self, sim_cfg, mu_surface: float, masses: dict[str, float]):
        from pushaff.sim.world import SimWorld

        self.world = SimWorld(sim_cfg)
        self.mu_surface = mu_surface
        self.masses = masses
        self._loaded = None

    def close(self) -> None:
        self.world.close()

    def _load(self, case: Case, params: Params) -> None:
        shape = case.shape
        key = (shape.name, params, self.mu_surface)
        if key != self._loaded:
            self.world.load_object(shape, ObjectParams(
                params.com_of(shape), self.masses.get(shape.name, 0.5), self.mu_surface,
                params.mu))
            self._loaded = key

    def __call__(self, case: Case, params: Params) -> np.ndarray:
        self._load(case, params)
        shape = case.shape
        d = case.u / np.linalg.norm(case.u)
        _, normal, direction = contact_at_rest(case)
        gap = float(shape.signed_distance(to_object(case.pose0, case.tip0)[None])[0]
                    ) - TIP_RADIUS
        # back along the push line until the tip clears the outline by BACK_OFF
        back = max(0.0, BACK_OFF - gap) / max(float(dot(normal, direction)), 0.1)
        origin = np.r_[case.tip0, 0.0]
        self.world.set_object_pose(case.pose0 - origin)
        res = self.world.push(-back * d, case.u + back * d,
                              record_at=tuple(case.marks + back))
        out = res.poses_at + origin
        out[-1] = res.pose + origin
        return out

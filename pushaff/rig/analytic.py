"""A rig that advances the object with the analytical rollout model itself.

Fast and deterministic: closed-loop planner runs without a simulator. The world rolls
out in finer substeps (default 1 mm) than the planner's 5 mm, with the object's true
centre of mass and limit surface (of a rigid object on an elastic table, as in
pybullet), so the planner still plans with an approximate model.
"""

from __future__ import annotations

import numpy as np

from pushaff.physics import rollout
from pushaff.rig.base import ObjectParams, Observation, PushResult, Rig
from pushaff.shapes import Shape


class AnalyticRig(Rig):
    def __init__(self, substep: float = 0.001, clearance: float = 0.0,
                 pusher_radius: float = 0.0047, push_speed: float = 0.02):
        self.substep, self.clearance = substep, clearance
        self.pusher_radius, self.push_speed = pusher_radius, push_speed
        self.shape: Shape | None = None
        self.time = 0.0

    def reset(self, shape: Shape, pose, params: ObjectParams) -> Observation:
        self.shape, self.params = shape, params
        self.pose = np.asarray(pose, float).copy()
        # the pressure of a rigid object on an elastic table, as pybullet simulates it, so
        # both rigs push an off-centre COM alike
        self.l = shape.limit_surface_ratio(params.com, pressure="elastic")
        self.pusher = None
        self.time = 0.0
        return self.observe()

    def limit_surface_ratio(self) -> float:
        return self.l

    def observe(self) -> Observation:
        if self.shape is None:
            raise RuntimeError("AnalyticRig.observe() before reset()")
        return Observation(self.time, self.pose.copy(), self.pusher)

    def push(self, contact, normal, u) -> PushResult:
        start = np.asarray(contact, float) - (self.pusher_radius + self.clearance) * np.asarray(
            normal, float)
        u = np.asarray(u, float)
        ro = rollout(self.shape, self.pose, self.params.com, self.l, self.params.mu_pusher,
                     start[None], u[None], substep=self.substep, radius=self.pusher_radius)
        self.pose = ro.poses[0, -1].copy()
        self.pusher = ro.pusher[0, -1].copy()
        duration = float(np.linalg.norm(u)) / self.push_speed
        self.time += duration
        return PushResult(start, self.pusher.copy(), duration, bool(ro.lost[0, -1]),
                          ro.pusher[0])

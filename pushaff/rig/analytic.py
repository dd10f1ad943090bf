"""A rig that advances the object with the analytical rollout model itself.

Fast and deterministic: closed-loop planner runs without a simulator. The world rolls
out in finer substeps (default 1 mm) than the planner's 5 mm, with the object's true
centre of mass and limit surface (of a rigid object on an elastic table, as in
pybullet), so the planner still plans with an approximate model. Pushes start as every
rig starts them (pushaff.dynamics.push_path).
"""

from __future__ import annotations

import numpy as np

from pushaff.core.errors import require
from pushaff.dynamics.push_path import approach, back_off, gap_clear
from pushaff.dynamics.quasistatic import rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.rig.base import Observation, Placement, PoseSensor, PushResult, Rig, Truth


class AnalyticRig(Rig):
    """`min_gap`: the least pusher-object gap a push may start with; the model needs no
    margin, so only a start that overlaps the object (a wrong pose estimate) backs off;
    `name`: the rig config's label (None: a rig made in code)."""

    def __init__(self, substep: float = 0.001, clearance: float = 0.0,
                 pusher_radius: float = PUSHER_RADIUS, push_speed: float = 0.02,
                 min_gap: float = -1e-4, hide_truth: bool = False, pose_sensor=None,
                 name: str | None = None):
        self.name = name
        self.substep, self.clearance, self.min_gap = substep, clearance, min_gap
        self.pusher_radius, self.push_speed = pusher_radius, push_speed
        require(self, "rig", positive=("substep", "pusher_radius", "push_speed"),
                non_negative=("clearance",))
        self.hide_truth = bool(hide_truth)
        self.pose_sensor = PoseSensor(**dict(pose_sensor or {}))
        self.shape = None
        self.time = 0.0

    def reset(self, placement: Placement | None) -> Observation:
        if placement is None:
            raise ValueError("the analytic rig needs a Placement (shape, pose, params)")
        self.shape, self.params = placement.shape, placement.params
        self.sensor_rng = placement.sensor_rng
        self.pose = np.asarray(placement.pose, float).copy()
        # the pressure of a rigid object on an elastic table, as pybullet simulates it, so
        # both rigs push an off-centre COM alike
        self.l = self.shape.limit_surface_ratio(self.params.com, pressure="elastic")
        self.pusher = None
        self.time = 0.0
        return self.observe()

    def truth(self) -> Truth:
        return Truth(self.pose.copy(), self.params, self.l)

    def observe(self) -> Observation:
        if self.shape is None:
            raise RuntimeError("AnalyticRig.observe() before reset()")
        return self.shown(Observation(self.time, self.pose.copy(), self.pusher))

    def push(self, contact, normal, u) -> PushResult:
        start, move, d = approach(np.asarray(contact, float), normal, u, self.pusher_radius,
                                  self.clearance)
        clear = gap_clear(self.shape, self.pose, self.pusher_radius, self.min_gap)
        start, move, _ = back_off(start, move, d, clear)
        ro = rollout(self.shape, self.pose, self.params.com, self.l, self.params.mu_pusher,
                     start[None], move[None], substep=self.substep, radius=self.pusher_radius)
        self.pose = ro.poses[0, -1].copy()
        self.pusher = ro.pusher[0, -1].copy()
        duration = float(np.linalg.norm(move)) / self.push_speed
        self.time += duration
        return PushResult(start, self.pusher.copy(), duration, bool(ro.lost[0, -1]),
                          ro.pusher[0])

"""One closed-loop pushing episode: observe, estimate, plan, push, until the goal."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pushaff.affordance import AnalyticalAffordance, State
from pushaff.planning import Planner, PlannerConfig, wrap
from pushaff.rig.base import ObjectParams, Rig
from pushaff.shapes import Shape


@dataclass
class EpisodeResult:
    success: bool
    steps: int
    end_pos_err_mm: float  # of the true end pose
    end_rot_err_deg: float
    mean_plan_ms: float
    rig_s: float  # wall time spent in the rig (simulating)
    contacts_lost: int


def pose_error(pose, goal) -> tuple[float, float]:
    """(position error in m, absolute rotation error in degrees)."""
    return (float(np.linalg.norm(np.asarray(goal[:2]) - pose[:2])),
            float(abs(np.degrees(wrap(goal[2] - pose[2])))))


def reached(pose, goal, region) -> bool:
    pos, rot = pose_error(pose, goal)
    return pos < region.pos and rot < region.rot_deg


def run_episode(rig: Rig, shape: Shape, start, goal, params: ObjectParams, planner: Planner,
                region, max_steps: int, recorder=None) -> EpisodeResult:
    """Push until the goal region is reached (checked before each step) or max_steps."""
    obs = rig.reset(shape, start, params)
    l_true = shape.limit_surface_ratio(params.com)
    plan_ms, rig_s, lost, steps = [], 0.0, 0, 0
    while True:
        if recorder is not None:
            recorder.observation(obs)
        # Ground-truth estimation: the planner sees the true state.
        state = State(obs.pose, params.com, l_true, params.mu_pusher)
        if reached(state.pose, goal, region) or steps >= max_steps:
            break
        plan = planner.plan(state, goal)
        plan_ms.append(plan.plan_ms)
        if recorder is not None:
            recorder.plan(obs.time, plan.as_dict())
        t0 = time.perf_counter()
        result = rig.push(plan.contact, plan.normal, plan.push)
        obs = rig.observe()
        rig_s += time.perf_counter() - t0
        lost += result.contact_lost
        steps += 1
        if recorder is not None:
            recorder.action(obs.time, result)
            pos, rot = pose_error(obs.pose, goal)
            recorder.metrics(obs.time, {"pos_err_mm": pos * 1e3, "rot_err_deg": rot,
                                        "plan_ms": plan.plan_ms})
    pos, rot = pose_error(obs.pose, goal)
    return EpisodeResult(reached(obs.pose, goal, region), steps, pos * 1e3, rot,
                         float(np.mean(plan_ms)) if plan_ms else 0.0, rig_s, lost)


def make_planner(cfg, shape: Shape, rng: np.random.Generator) -> Planner:
    pcfg = PlannerConfig(method=cfg.planner.method, contacts=int(cfg.contacts),
                         **dict(cfg.planning))
    return Planner(pcfg, shape, AnalyticalAffordance(shape, pcfg.pusher_radius), rng)

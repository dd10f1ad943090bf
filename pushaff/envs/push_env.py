"""`PushEnv`, registered as `pushaff/Push-v0`: one harness trial per episode, pushed by the
caller's actions instead of a built-in planner.

An episode is `evaluation.run.trial_episode` of the chosen object and trial: the same
start pose, goal, object parameters, sensor noise and estimator as `python -m evaluation`
(docs/design.md §9). Reward: the decrease of eq. 1's goal cost of the true pose (mm +
lam * degrees, planning.lam; the rotation term dropped for a position-only task).
`terminated`: the controller's estimate is inside the goal region (the harness's stopping
rule and its `success`), or a frame perception could not read ended the episode;
`truncated`: task.max_steps pushes made. At the episode's end `info["trial_row"]` is its
trials.csv row.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded
from omegaconf import DictConfig, open_dict

from evaluation.run import (
    check_config,
    check_truth,
    loop_perception,
    result_row,
    row_key,
    select_shapes,
    trial_episode,
)
from pushaff.agent import build_estimator
from pushaff.agent.build import make_rig
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import pose_error
from pushaff.envs import actions, observations
from pushaff.envs.config import compose_eval, env_overrides
from pushaff.envs.rendering import EpisodeFrames

if TYPE_CHECKING:
    from pushaff.agent.controller import Controller
    from pushaff.planning.planner import Plan
    from pushaff.rig.base import PushResult


class PushEnv(gym.Env):
    """Options: `rig` (analytic, sim, sim_real), `objects` (an object set of conf/objects)
    and `only` (some of its objects), `task`, `goal` (the region), `com`, `estimation`
    (the controller's estimator: ground_truth, ekf, ...), `max_steps` (default: the
    task's), `obs_mode` (state, pixels, mask: pushaff.envs.observations), `privileged`
    (observations from the true pose instead of the estimate), `overrides` (further Hydra
    overrides of conf/eval.yaml), or `cfg`: a composed evaluation config instead of all
    of these. `reset(options={"object": name, "trial": i})` runs that harness trial;
    without them both are drawn from the seeded generator."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, rig: str = "analytic", objects: str = "test",
                 only: str | Iterable[str] | None = None,
                 task: str = "translation", goal: str = "small", com: str = "centred",
                 estimation: str = "ground_truth", max_steps: int | None = None,
                 obs_mode: str = "state", privileged: bool = False,
                 render_mode: str | None = None, render_size: int = 256,
                 overrides: Iterable[str] = (), cfg: DictConfig | None = None) -> None:
        if obs_mode not in observations.MODES:
            raise ConfigError(f"obs_mode '{obs_mode}' unknown; one of {observations.MODES}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode '{render_mode}' unknown; one of None, rgb_array")
        if cfg is None:
            cfg = compose_eval(env_overrides(rig, objects, only, task, goal, com, estimation,
                                             extra=overrides))
        self.cfg = copy.deepcopy(cfg)
        self.obs_mode, self.privileged = obs_mode, bool(privileged)
        self.render_mode, self.render_size = render_mode, int(render_size)
        with open_dict(self.cfg):
            if max_steps is not None:
                self.cfg.task.max_steps = max_steps
            if obs_mode == "pixels":
                if "render" not in self.cfg.rig:
                    raise ConfigError(f"obs_mode=pixels needs camera frames: rig="
                                      f"{self.cfg.rig.name} has no camera (use rig=sim)")
                self.cfg.rig.render = True
        check_config(self.cfg)
        self.shapes = select_shapes(self.cfg)
        self.perception = loop_perception(self.cfg)
        self._check_estimator(bool(self.cfg.rig.get("hide_truth", False)))
        self.rig = make_rig(self.cfg.rig)
        if hasattr(self.rig, "reload"):  # a seed's episode is the same whatever ran before
            self.rig.reload = True
        check_truth(self.cfg, self.rig, self.perception)
        self.action_space = actions.action_space(self.cfg.planning)
        world = getattr(self.rig, "cfg", None)  # a sim rig's SimConfig: its image size
        self.observation_space = observations.observation_space(
            obs_mode, *((int(world.image_height), int(world.image_width)) if world is not None
                        else (0, 0)))
        self.trial = None  # evaluation.run.TrialEpisode of the episode
        self._plan = None  # (action, plan) a PlannerPolicy handed out
        self._ended = False

    # ---- the controller's choice of planner (PlannerPolicy) -----------------------------
    def configure(self, planner: str, contacts: int = 1, estimation: str | None = None,
                  overrides: Iterable[str] = ()) -> None:
        """Use conf/planner/<planner> with `contacts` (and conf/estimation/<estimation>)
        from the next reset on; `overrides`: of those groups' keys (planner.temperature=1)."""
        groups = [f"planner={planner}", f"contacts={int(contacts)}", *overrides]
        if estimation is not None:
            groups.append(f"estimation={estimation}")
        other = compose_eval(groups)
        with open_dict(self.cfg):
            self.cfg.planner, self.cfg.contacts = other.planner, other.contacts
            self.cfg.estimation = other.estimation
        self.perception = loop_perception(self.cfg)
        if self.perception is not None:
            self.rig.render = True
        self._check_estimator(self.rig.hide_truth)
        check_truth(self.cfg, self.rig, self.perception)
        self.trial = None

    def _check_estimator(self, hide_truth: bool) -> None:
        """The controller's estimator can run on this rig (refused now, not at reset)."""
        build_estimator(self.cfg.estimation, next(iter(self.shapes.values())),
                        float(self.cfg.planning.pusher_radius), self.perception,
                        truth=lambda: None, hide_truth=hide_truth)

    @property
    def controller(self) -> Controller:
        """The controller of the running episode (estimator, planner, goal region)."""
        if self.trial is None:
            raise ResetNeeded("call reset() before asking for the controller")
        return self.trial.episode.controller

    def hand_out(self, plan: Plan) -> np.ndarray:
        """The action describing `plan`; stepping with it executes `plan` itself, its
        floats unchanged (what PlannerPolicy returns)."""
        est = self.controller.estimator
        action = actions.action_of(plan, est.shape, est.state.pose, self.action_space)
        self._plan = (action.copy(), plan)
        return action

    # ---- gymnasium ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[Any, dict]:
        super().reset(seed=seed)
        opts = dict(options or {})
        if set(opts) - {"object", "trial"}:
            raise ConfigError(f"reset options {sorted(set(opts) - {'object', 'trial'})} "
                              "unknown; it takes object (a name) and trial (an index)")
        names = list(self.shapes)
        name = opts.get("object")
        if name is None:
            name = names[int(self.np_random.integers(len(names)))]
        if name not in self.shapes:
            raise ConfigError(f"object '{name}' is not in the object set (has {names})")
        trial = opts.get("trial")
        if trial is None:
            trial = int(self.np_random.integers(int(self.cfg.trials)))
        if not (isinstance(trial, (int, np.integer)) and trial >= 0):
            raise ConfigError(f"trial={trial!r}: a trial index >= 0 (as in trials.csv)")
        self.trial = trial_episode(self.cfg, self.rig, self.shapes[name], int(trial),
                                   self.perception)
        obs = self.trial.episode.start()
        self._key = row_key(self.cfg, self.shapes[name], int(trial))
        self._plan, self._ended, self._pusher = None, False, None
        self._cost = self._true_cost()
        self.frames = EpisodeFrames(self.trial, self.render_size,
                                    dict(self._key, rig=self.cfg.rig.name))
        self.frames.add(obs, None)
        return self._observation(), self._info(None, False)

    def step(self, action: object) -> tuple[Any, float, bool, bool, dict]:
        if self.trial is None or self._ended:
            raise ResetNeeded("the episode has ended (or never started): call reset()")
        plan, clipped = self._plan_of(action)
        ep = self.trial.episode
        result = ep.step(plan)
        self._pusher = np.asarray(result.end, float)
        before, self._cost = self._cost, self._true_cost()
        c = ep.controller
        terminated = bool(ep.log.error) or c.region.reached(c.state.pose, c.goal,
                                                           c.stop_margin())
        truncated = not terminated and ep.done
        self.frames.add(ep.obs, result)
        info = self._info(result, clipped)
        if terminated or truncated:
            info["trial_row"] = self._finish()
            info["is_success"] = bool(info["trial_row"]["success"])
        return self._observation(), float(before - self._cost), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.trial is None:
            return None
        return self.frames.image()

    def close(self) -> None:
        if getattr(self, "rig", None) is not None:
            self.rig.close()
            self.rig = None

    # ---- parts --------------------------------------------------------------------------
    def _plan_of(self, action: object) -> tuple[Plan, bool]:
        if (self._plan is not None and isinstance(action, np.ndarray)
                and np.array_equal(action, self._plan[0])):
            plan, self._plan = self._plan[1], None
            return plan, False
        self._plan = None
        a, clipped = actions.checked(action, self.action_space)
        est = self.controller.estimator
        return actions.plan_of(a, est.shape, est.state.pose), clipped

    def _finish(self) -> dict:
        ep = self.trial.episode
        log = ep.finish()
        self._ended = True
        res = self.trial.metrics.result(ep.controller, log)
        return result_row(self.cfg, self._key, res, self.trial.params, self.trial.seed,
                          self.perception, log.error)

    def _true_cost(self) -> float:
        pos, rot = pose_error(self.rig.truth().pose, self.trial.goal.pose)
        rot_term = rot if self.controller.region.rotation else 0.0
        return pos * 1e3 + float(self.cfg.planning.lam) * rot_term

    def _pose(self) -> np.ndarray:
        """The pose observations show: the estimate, or the truth in the controller's
        frame."""
        if self.privileged:
            return self.trial.goal.true_in_frame(self.rig.truth().pose)
        return np.asarray(self.controller.state.pose, float)

    def _observation(self) -> Any:
        pose, goal = self._pose(), np.asarray(self.controller.goal, float)
        if self.obs_mode == "state":
            return observations.state_observation(pose, goal)
        if self.obs_mode == "mask":
            return observations.mask_observation(self.controller.estimator.shape, pose, goal)
        obs = self.trial.episode.obs
        pusher = self._pusher if self._pusher is not None else np.zeros(2)
        return observations.pixels_observation(obs, pusher, goal)

    def _info(self, result: PushResult | None, clipped: bool) -> dict:
        c, truth = self.controller, self.rig.truth()
        pos, rot = pose_error(truth.pose, self.trial.goal.pose)
        est_pos, est_rot = pose_error(c.state.pose, c.goal)
        true_pose = self.trial.goal.true_in_frame(truth.pose)
        return {"object": self._key["object"], "trial": self._key["trial"],
                "steps": self.trial.episode.log.steps,
                "pos_err_mm": pos * 1e3, "rot_err_deg": rot,
                "est_goal_pos_err_mm": est_pos * 1e3, "est_goal_rot_err_deg": est_rot,
                "est_pos_err_mm": float(np.hypot(*(c.state.pose[:2] - true_pose[:2]))) * 1e3,
                "contact_lost": bool(result is not None and result.contact_lost),
                "action_clipped": bool(clipped)}

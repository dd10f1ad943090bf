"""The environment's observation modes (pushaff.envs.PushEnv `obs_mode`).

- `state`: float32 (x, y, theta, goal x, goal y, goal theta) of the controller's frame in
  the world (m, rad in [-pi, pi]): the estimate, or with `privileged` the true pose.
- `pixels`: the rig's camera frame, {"rgb": (H, W, 3) uint8, "depth": (H, W, 1) float32
  metres, "pusher": (2,) where the pusher last stopped (0, 0 before the first
  push; the rig parks it out of view between pushes, unless overrides=["+rig.retract=false"]),
  "goal": as in state}.
- `mask`: Push-Net's top-down frame (pushaff.planning.pushnet.images: 106 x 128, re-centred on the
  object's centroid, ~7.1 mm per pixel), {"mask": the object, "goal": the object moved to
  the goal}, uint8 0/1, from the estimate (or the true pose with `privileged`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from pushaff.core.geometry import wrap
from pushaff.planning.pushnet import images

if TYPE_CHECKING:
    from pushaff.objects.shape import Shape
    from pushaff.rig.base import Observation

MODES = ("state", "pixels", "mask")


def _pose_box(n: int) -> spaces.Box:
    high = np.tile(np.array([np.inf, np.inf, np.pi], np.float32), n // 3)
    return spaces.Box(-high, high, dtype=np.float32)


def observation_space(mode: str, height: int = 0, width: int = 0) -> spaces.Space:
    if mode == "state":
        return _pose_box(6)
    if mode == "pixels":
        return spaces.Dict({
            "rgb": spaces.Box(0, 255, (height, width, 3), np.uint8),
            "depth": spaces.Box(0.0, np.inf, (height, width, 1), np.float32),
            "pusher": spaces.Box(-np.inf, np.inf, (2,), np.float32),
            "goal": _pose_box(3)})
    mask = spaces.Box(0, 1, (images.H, images.W), np.uint8)
    return spaces.Dict({"mask": mask, "goal": mask})


def pose_vector(*poses: np.ndarray) -> np.ndarray:
    """Poses concatenated, angles wrapped to [-pi, pi], float32."""
    return np.concatenate([np.r_[p[:2], wrap(p[2])] for p in map(np.asarray, poses)]
                          ).astype(np.float32)


def state_observation(pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
    return pose_vector(pose, goal)


def pixels_observation(obs: Observation, pusher: np.ndarray, goal: np.ndarray) -> dict:
    depth = np.nan_to_num(np.asarray(obs.depth, np.float32), nan=0.0, posinf=0.0)
    return {"rgb": np.asarray(obs.rgb, np.uint8), "depth": np.clip(depth, 0, None)[..., None],
            "pusher": np.asarray(pusher, np.float32), "goal": pose_vector(goal)}


def mask_observation(shape: Shape, pose: np.ndarray, goal: np.ndarray) -> dict:
    mask, _ = images.mask_of(shape, pose)
    pose, goal = np.asarray(pose, float), np.asarray(goal, float)
    shift = images.centroid_world(shape, goal) - images.centroid_world(shape, pose)
    target = images.goal_image(mask, float(wrap(goal[2] - pose[2])), shift)
    return {"mask": mask.astype(np.uint8), "goal": target.astype(np.uint8)}

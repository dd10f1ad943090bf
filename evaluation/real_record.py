"""`record=true` of evaluation.real_pushes: one MCAP per push (pushaff.logs, opens in
Foxglove) with the measured object (`object`, /tf and /scene), the tip (`pusher`), the
force on the object (`force`, 1 cm per N), each model's predicted outline
(`<model>_<params>`, its poses at every 1 cm of travel interpolated by the tip's
travel), the measured end pose (`goal`) and, in /pushaff/metrics, the force and each
prediction's position and rotation error over time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evaluation.real_models import Case
from pushaff.core.geometry import dot, wrap
from pushaff.logs import EpisodeRecorder
from pushaff.rig.base import Observation

RATE = 50.0  # Hz of the logged frames (the clock runs at 250)
FORCE_SCALE = 0.01  # m of arrow per N
COLORS = {"rollout": (1.0, 0.6, 0.0), "onestep": (0.8, 0.2, 0.9), "lrn": (0.0, 0.8, 0.8),
          "lrn_rollout": (0.0, 0.5, 1.0), "pybullet": (1.0, 0.2, 0.2), "static": (0.5, 0.5, 0.5),
          "follow": (0.6, 0.6, 0.2)}
FORCE_COLOR = (1.0, 0.0, 0.3)


def travel_along(case: Case) -> np.ndarray:
    """(N,) the tip's travel along the push line at each clock sample (never backing up),
    as evaluation.real_models.make_case measures it."""
    d = case.u / np.linalg.norm(case.u)
    along = dot(case.push.tip - case.tip0, np.broadcast_to(d, case.push.tip.shape))
    return np.maximum.accumulate(np.maximum(along, 0.0))


def poses_over_time(case: Case, pred: np.ndarray, travel: np.ndarray) -> np.ndarray:
    """(N, 3) a prediction at the marks as poses at each clock sample, by travel."""
    at = np.r_[0.0, case.marks]
    poses = np.vstack([case.pose0, pred])
    return np.stack([np.interp(travel, at, poses[:, j]) for j in range(3)], axis=1)


def record_push(path: Path, case: Case, predictions: dict[str, np.ndarray],
                metadata: dict) -> Path:
    """Write `path` (.mcap); `predictions`: name (model_params) -> poses at the marks."""
    push = case.push
    travel = travel_along(case)
    over_time = {k: poses_over_time(case, v, travel) for k, v in predictions.items()}
    step = max(1, int(round(1.0 / (RATE * np.median(np.diff(push.t))))))
    with EpisodeRecorder(path, metadata, push.shape, goal=case.measured[-1]) as rec:
        for i in range(0, len(push.t), step):
            t = float(push.t[i] - push.t[0])
            pose, tip = push.object_pose[i], push.tip[i]
            rec.observation(Observation(t, pose=pose, pusher=tip))
            on_object = -push.force[i]  # the file's force is the object's on the tip
            rec.overlay(t, {k: (v[i], COLORS.get(k.rsplit("_", 1)[0], (1, 1, 1)))
                            for k, v in over_time.items()},
                        {"force": (tip, on_object * FORCE_SCALE, FORCE_COLOR)})
            values = {"travel_mm": travel[i] * 1000, "force_x_N": on_object[0],
                      "force_y_N": on_object[1], "force_N": float(np.hypot(*on_object))}
            for k, v in over_time.items():
                values[f"{k}_pos_err_mm"] = float(np.linalg.norm(v[i, :2] - pose[:2]) * 1000)
                values[f"{k}_rot_err_deg"] = float(np.degrees(abs(wrap(v[i, 2] - pose[2]))))
            rec.metrics(t, values)
        rec.close({k: {"end_pos_err_mm": float(np.linalg.norm(v[-1, :2] - case.measured[-1, :2])
                                               * 1000),
                       "end_rot_err_deg": float(np.degrees(abs(wrap(v[-1, 2] -
                                                                    case.measured[-1, 2]))))}
                   for k, v in predictions.items()})
    return path

"""No-progress detection and recovery for the controller.

Three rules, each with its own switch:
- `replan` (on): a plan predicted to gain less than `min_gain` of the goal error is drawn
  again with `replan_contacts` candidates (about every feasible outline point), and the
  better of the two is executed (near the goal the k sampled candidates can all predict
  no gain where a push from another contact would close the gap: docs/results/robustness.md);
- `avoid` (on): a push whose outcome misses its prediction (the model cannot explain it:
  a contact that slips, a push that loses contact) marks its contact; where `strikes`
  misses lie within `avoid_radius`, the planner leaves those outline points out (a
  limit cycle of the same mispredicted push otherwise: docs/results/robustness.md);
- `enabled` (off): a stall seen in the outcome (goal error not down by `min_gain` over
  `patience` pushes, or `lost_in_row` contact losses in a row) plans with k x `boost`
  candidates until progress resumes.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pushaff.core.config import conf_defaults
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import to_object, wrap

if TYPE_CHECKING:
    from pushaff.planning.planner import Plan


@dataclass(kw_only=True)
class ProgressConfig:
    """The three rules' settings, written in one place: conf/eval.yaml's `stall` node
    (`from_conf`: its values, for code outside a composed config)."""

    enabled: bool  # the outcome-based stall boost (off: the paper's controller)
    patience: int  # pushes over which the goal error must fall ...
    min_gain: float  # ... by at least this fraction (also the predicted gain of replan)
    lost_in_row: int  # this many pushes in a row losing contact is a stall too
    boost: int  # contact candidates multiplied by this while stalled or replanning
    replan: bool  # redraw a plan predicted to gain less than min_gain ...
    replan_contacts: int  # ... with this many candidates (the maps have ~240 points)
    avoid: bool  # leave out contacts whose pushes missed their prediction
    miss_frac: float  # a miss: outcome off the prediction by more than this fraction
    miss_floor: float  # of the predicted motion and this much (mm + lam * degrees)
    strikes: int  # misses within avoid_radius (m, object frame) that rule points out
    avoid_radius: float

    @classmethod
    def from_conf(cls, **overrides: Any) -> ProgressConfig:
        """conf/eval.yaml's `stall` settings, with `overrides`."""
        return cls(**{**conf_defaults("eval.yaml", "stall"), **overrides})

    def __post_init__(self) -> None:
        if min(self.patience, self.lost_in_row, self.boost, self.strikes,
               self.replan_contacts) < 1:
            raise ConfigError(f"stall: patience={self.patience}, lost_in_row="
                              f"{self.lost_in_row}, boost={self.boost}, strikes="
                              f"{self.strikes}, replan_contacts={self.replan_contacts} "
                              "must be >= 1")
        if not 0 <= self.min_gain < 1:
            raise ConfigError(f"stall.min_gain={self.min_gain}: a fraction in [0, 1)")
        if not (self.miss_frac > 0 and self.miss_floor >= 0 and self.avoid_radius > 0):
            raise ConfigError(f"stall: miss_frac={self.miss_frac} must be > 0, miss_floor="
                              f"{self.miss_floor} >= 0, avoid_radius={self.avoid_radius} > 0")


class ProgressMonitor:
    """The goal error after each push, whether it lost contact, and the contacts (object
    frame) of pushes that missed their prediction."""

    def __init__(self, cfg: ProgressConfig) -> None:
        self.cfg = cfg
        self.costs: list[float] = []
        self.lost: list[bool] = []
        self.misses: list[np.ndarray] = []
        self.recoveries = 0  # plans made with boosted candidates
        self.replans = 0  # plans redrawn for a small predicted gain

    def record(self, cost: float, lost: bool) -> None:
        self.costs.append(float(cost))
        self.lost.append(bool(lost))

    @property
    def stalled(self) -> bool:
        c, n = self.costs, self.cfg.patience
        if len(c) > n and c[-1] > (1 - self.cfg.min_gain) * c[-1 - n]:
            return True
        k = self.cfg.lost_in_row
        return len(self.lost) >= k and all(self.lost[-k:])

    @contextmanager
    def boosted(self, planner: Any, contacts: int | None = None) -> Iterator[None]:
        """The planner with k x boost contact candidates while stalled (with `enabled`),
        or with `contacts` candidates where given; only where it has a k."""
        cfg = getattr(planner, "cfg", None)
        k = getattr(cfg, "contacts", None)
        if k is None or not (contacts or (self.cfg.enabled and self.stalled)):
            yield
            return
        self.recoveries += not contacts
        cfg.contacts = contacts or k * self.cfg.boost
        try:
            yield
        finally:
            cfg.contacts = k

    def weak(self, plan: Plan | None, idle_score: float | None) -> bool:
        """Whether `plan` is predicted to gain less than min_gain of the score of not
        pushing (`idle_score`, the planner's units; None: unknown)."""
        if not self.cfg.replan or plan is None or idle_score is None:
            return False
        return plan.score > (1 - self.cfg.min_gain) * idle_score

    def check_miss(self, plan: Plan | None, before: np.ndarray, after: np.ndarray,
                   lam: float) -> bool:
        """Record the plan's contact (in the frame of the poses) where the observed motion
        `before` -> `after` misses the plan's predicted motion (world dx, dy, dtheta)."""
        if not self.cfg.avoid or plan is None:
            return False
        before, after = np.asarray(before, float), np.asarray(after, float)
        pred = np.asarray(plan.predicted, float)
        seen = np.r_[after[:2] - before[:2], wrap(after[2] - before[2])]
        err = np.hypot(*(seen[:2] - pred[:2])) * 1e3 + lam * abs(np.degrees(wrap(seen[2]
                                                                                 - pred[2])))
        size = np.hypot(*pred[:2]) * 1e3 + lam * abs(np.degrees(pred[2]))
        miss = err > max(self.cfg.miss_floor, self.cfg.miss_frac * size)
        if miss:
            self.misses.append(to_object(before, np.asarray(plan.contact, float)))
        return bool(miss)

    def avoided(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: outline points (object frame) with `strikes` misses within reach."""
        points = np.asarray(points, float)
        if len(self.misses) < self.cfg.strikes:
            return np.zeros(len(points), bool)
        d = np.linalg.norm(points[:, None] - np.array(self.misses)[None], axis=-1)
        return (d < self.cfg.avoid_radius).sum(axis=1) >= self.cfg.strikes

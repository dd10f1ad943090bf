"""No-progress detection for the controller (issue 15): a limit cycle (the same pushes
again and again while the goal error stays), pushes that bring no gain, repeated contact
loss. While stalled the planner draws more contact candidates (k x `boost`), so a push
from another contact gets a chance; progress resets it."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

from pushaff.errors import ConfigError


@dataclass
class ProgressConfig:
    enabled: bool = False  # off: the paper's controller
    patience: int = 3  # pushes over which the goal error must fall ...
    min_gain: float = 0.1  # ... by at least this fraction
    lost_in_row: int = 2  # this many pushes in a row losing contact is a stall too
    boost: int = 3  # contact candidates multiplied by this while stalled

    def __post_init__(self):
        if self.patience < 1 or self.lost_in_row < 1 or self.boost < 1:
            raise ConfigError(f"progress: patience={self.patience}, lost_in_row="
                              f"{self.lost_in_row}, boost={self.boost} must be >= 1")
        if not 0 <= self.min_gain < 1:
            raise ConfigError(f"progress.min_gain={self.min_gain}: a fraction in [0, 1)")


class ProgressMonitor:
    """The goal error after each push and whether the push lost contact."""

    def __init__(self, cfg: ProgressConfig):
        self.cfg = cfg
        self.costs: list[float] = []
        self.lost: list[bool] = []
        self.recoveries = 0  # plans made with boosted candidates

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
    def boosted(self, planner):
        """The planner with k x boost contact candidates, where it has a k."""
        cfg = getattr(planner, "cfg", None)
        k = getattr(cfg, "contacts", None)
        if not self.cfg.enabled or k is None or not self.stalled:
            yield
            return
        self.recoveries += 1
        cfg.contacts = k * self.cfg.boost
        try:
            yield
        finally:
            cfg.contacts = k

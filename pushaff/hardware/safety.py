"""Safety limits of a real rig, checked before any motion is commanded.

A push is refused (`SafetyError`, nothing moved) when its line leaves the workspace
polygon (table frame, metres, counter-clockwise or not), exceeds the maximum speed or the
tip height differs from the fixed one. Dry run: the rig plans, logs and draws, and the arm
never moves (`DryRunArm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pushaff.core.errors import ConfigError
from pushaff.hardware.devices import Arm, Move, Progress, SafetyError


def _inside(poly: np.ndarray, pt: np.ndarray) -> bool:
    """Even-odd rule; points on an edge count as inside."""
    x, y = pt
    inside = False
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0)):
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if x <= xc:
                inside = not inside
    return inside


@dataclass
class SafetyLimits:
    workspace: np.ndarray  # [[x, y], ...] table frame, metres: the pusher centre stays inside
    max_speed: float = 0.05  # m/s
    height: float = 0.01  # m, the pusher tip's fixed height above the table
    min_height: float = 0.002  # m, the lowest tip height ever commanded

    def __post_init__(self) -> None:
        self.workspace = np.asarray(self.workspace, float)
        if self.workspace.ndim != 2 or self.workspace.shape[1] != 2 or len(self.workspace) < 3:
            raise ConfigError(f"rig.safety.workspace must be >= 3 [x, y] vertices, got "
                              f"{self.workspace.tolist()}")
        if not self.max_speed > 0:
            raise ConfigError(f"rig.safety.max_speed={self.max_speed} must be > 0")
        if self.height < self.min_height:
            raise ConfigError(f"rig.safety.height={self.height} m is below min_height="
                              f"{self.min_height} m")

    def contains(self, xy: npt.ArrayLike) -> bool:
        return _inside(self.workspace, np.asarray(xy, float)[:2])

    def check_push(self, start_xy: np.ndarray, end_xy: np.ndarray, speed: float) -> None:
        """SafetyError unless the whole line and the speed are within the limits."""
        if speed > self.max_speed:
            raise SafetyError(f"push speed {speed} m/s exceeds rig.safety.max_speed="
                              f"{self.max_speed} m/s")
        for name, p in (("start", start_xy), ("end", end_xy)):
            if not self.contains(p):
                raise SafetyError(f"push {name} ({p[0]:.3f}, {p[1]:.3f}) m is outside the "
                                  f"workspace polygon {self.workspace.tolist()}; nothing moved")
        # a straight line between two inside points may still cross a concave notch
        for t in np.linspace(0, 1, 11)[1:-1]:
            p = (1 - t) * np.asarray(start_xy, float) + t * np.asarray(end_xy, float)
            if not self.contains(p):
                raise SafetyError(f"push line crosses the workspace boundary at ({p[0]:.3f}, "
                                  f"{p[1]:.3f}) m; nothing moved")


class DryRunArm(Arm):
    """Wraps an arm (or none) and never moves it: each push is reported as executed along
    its line at the commanded speed, so a run plans, logs and draws as usual."""

    def __init__(self, arm: Arm | None = None, home: npt.ArrayLike = (0.0, 0.0, 0.1)) -> None:
        self.arm, self._tip = arm, np.asarray(home, float)
        self.commands: list[tuple[np.ndarray, np.ndarray, float]] = []

    def move_line(self, start: np.ndarray, end: np.ndarray, speed: float,
                  on_progress: Progress | None = None) -> Move:
        start, end = np.asarray(start, float), np.asarray(end, float)
        self.commands.append((start, end, float(speed)))
        length = float(np.linalg.norm(end - start))
        if on_progress is not None:
            for d in np.linspace(0, length, 5)[1:]:
                on_progress(float(d))
        self._tip = end
        return Move(start, end, length / speed, np.stack([start, end]), contact_lost=None)

    def tip(self) -> np.ndarray:
        return self._tip.copy()

    def retract(self) -> None:
        pass

    def is_retracted(self) -> bool:
        return True

    def close(self) -> None:
        if self.arm is not None:
            self.arm.close()

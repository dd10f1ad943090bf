"""The rig interface: what the planner loop drives, whether simulated, replayed or real.

A rig holds one object on a table. The loop resets it, observes, pushes and closes it,
and never knows which backend it drives.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from pushaff.shapes import Shape


@dataclass
class ObjectParams:
    """Physical properties of the object on the rig (SI units)."""

    com: np.ndarray  # (2,) centre of mass in the object (outline) frame, metres
    mass: float = 0.5  # kg
    mu_surface: float = 0.3  # object-table friction coefficient
    mu_pusher: float = 0.5  # pusher-object friction coefficient


@dataclass
class Observation:
    """One frame from the rig. Image fields are None on rigs without a camera."""

    time: float  # rig time, seconds since the episode started
    pose: np.ndarray | None  # (3,) ground-truth object pose (x, y, theta) if known
    pusher: np.ndarray | None = None  # (2,) pusher centre on the table, world frame
    rgb: np.ndarray | None = None  # (H, W, 3) uint8
    depth: np.ndarray | None = None  # (H, W) float32, metres
    mask: np.ndarray | None = None  # (H, W) bool, ground-truth segmentation if known
    camera_K: np.ndarray | None = None  # (3, 3) intrinsics
    camera_T_world: np.ndarray | None = None  # (4, 4) pose of the camera in the world
    # frames taken during a push (PushResult.frames) by a simulator that runs the push in a
    # rotated frame show the scene turned by -yaw_offset: add it to measured orientations
    yaw_offset: float = 0.0


@dataclass
class PushResult:
    """What a rig reports after executing one push."""

    start: np.ndarray  # (2,) pusher centre where the push began, world frame
    end: np.ndarray  # (2,) pusher centre where it ended, world frame
    duration: float  # seconds of rig time the push took
    contact_lost: bool  # the pusher lost contact (slid off or separated) during the push
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # pusher centres
    frames: list = field(default_factory=list)  # Observations during the push (frames_every)


class Rig(ABC):
    """Backends: `analytic` (rollout model), `sim` (pybullet), `replay` (MCAP logs)."""

    pusher_radius: float = 0.0047
    push_speed: float = 0.02  # m/s
    frames_every: float = 0.0  # m of pusher travel between camera frames during a push
    # (PushResult.frames; 0: none). Perception sets it to track symmetric objects.

    @abstractmethod
    def reset(self, shape: Shape, pose: np.ndarray, params: ObjectParams) -> Observation:
        """Place `shape` at `pose` (x, y, theta of the outline frame) and observe."""

    @abstractmethod
    def observe(self) -> Observation:
        """The current frame."""

    @abstractmethod
    def push(self, contact: np.ndarray, normal: np.ndarray, u: np.ndarray) -> PushResult:
        """Execute a push at world-frame contact point `contact` (on the outline) with inward
        unit normal `normal`: the pusher is placed just outside the contact (its radius along
        the normal, plus a small clearance) and moved by the displacement `u` (metres)."""

    def limit_surface_ratio(self) -> float | None:
        """The object's true limit-surface ratio l (m), where the rig knows it."""
        return None

    def close(self) -> None:  # noqa: B027 (optional hook, most rigs hold nothing)
        """Release resources; idempotent."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

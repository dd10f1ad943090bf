"""The two device interfaces a real rig is made of, and what an episode start needs.

A `Camera` gives timestamped RGB-D frames with their intrinsics and depth scale; an `Arm`
moves the pusher tip along a straight line at a set speed and height and reports where it
went. `pushaff.hardware.rig.HardwareRig` composes one of each with a calibration, safety
limits, an `Operator` (who places the object) and optionally a `Tracker` (motion capture,
ground truth for evaluation only). Vendor adapters (`realsense`, `ur`) and the pybullet
devices (`sim_devices`) implement these; another arm implements `Arm` the same way
(docs/guide/hardware.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np

from pushaff.core.errors import UserError

if TYPE_CHECKING:
    from pushaff.objects.params import ObjectParams
    from pushaff.rig.base import Placement


class DeviceError(UserError):
    """A device failed or refused (protective stop, lost connection, no frame): the episode
    is aborted cleanly, the arm stopped; the message names the device."""


class SafetyError(UserError):
    """A commanded motion outside the safety limits (workspace, speed, height); nothing
    was moved."""


@dataclass
class Frame:
    """One RGB-D frame. `depth` is raw sensor units: metres = depth * depth_scale."""

    time: float  # seconds, the device's clock (monotonic within an episode)
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) uint16 (depth units) or float32
    K: np.ndarray  # (3, 3) intrinsics of the (depth-aligned) colour image
    depth_scale: float = 0.001  # metres per depth unit
    # a simulator that runs a push in a rotated frame renders the scene turned by
    # -yaw_offset (pushaff.rig.base.Observation.yaw_offset); 0 on a real camera
    yaw_offset: float = 0.0

    def depth_m(self) -> np.ndarray:
        d = np.asarray(self.depth)
        if d.dtype == np.float32 and self.depth_scale == 1.0:
            return d
        return (d.astype(np.float32) * np.float32(self.depth_scale)).astype(np.float32)


class Camera(ABC):
    """An RGB-D camera streaming in the background; `frame()` returns the newest frame."""

    @abstractmethod
    def frame(self) -> Frame:
        """The newest frame (waits for one if none has arrived yet)."""

    def close(self) -> None:  # noqa: B027 (optional)
        """Stop streaming; idempotent."""


@dataclass
class Move:
    """What an arm reports after a straight-line move (arm base frame, metres)."""

    start: np.ndarray  # (3,) tip where the move began
    end: np.ndarray  # (3,) tip where it ended
    duration: float  # seconds
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # tip samples
    contact_lost: bool | None = None  # where the device can tell (a simulator); else None


Progress = Callable[[float], None]  # called with the distance travelled so far (m)


class Arm(ABC):
    """A robot arm holding the pusher, commanded in its base frame (metres).

    `move_line` moves the tip from `start` to `end` (3-vectors) in a straight line at
    `speed` (m/s): the tip is first brought above `start` and lowered to it, then moved,
    then held. `on_progress(travel)` is called as the move goes (a camera takes frames
    on it). A protective stop or any device fault raises `DeviceError`."""

    @abstractmethod
    def move_line(self, start: np.ndarray, end: np.ndarray, speed: float,
                  on_progress: Progress | None = None) -> Move:
        """Execute the push line; see the class docstring."""

    @abstractmethod
    def tip(self) -> np.ndarray:
        """(3,) the tip position now."""

    @abstractmethod
    def retract(self) -> None:
        """Lift the tip and park it out of the camera's view."""

    def is_retracted(self) -> bool:
        return False

    def stop(self) -> None:  # noqa: B027 (optional)
        """Stop any motion now (called on every abort)."""

    def close(self) -> None:  # noqa: B027 (optional)
        """Release the connection; idempotent."""


class Operator(ABC):
    """Who sets up an episode: places the object on the table."""

    @abstractmethod
    def place(self, shape_name: str, placement: Placement | None) -> None:
        """Place the object (`placement`: the pose a protocol asks for, or None)."""


class ConsolePrompt(Operator):
    """Asks the person at the rig on the console and waits for Enter."""

    def __init__(self, ask: Callable[[str], str] = input) -> None:
        self.ask = ask

    def place(self, shape_name: str, placement: Placement | None) -> None:
        where = ""
        if placement is not None:
            x, y, th = np.asarray(placement.pose, float)
            where = f" near x={x:.3f} m, y={y:.3f} m, turned {np.degrees(th):.0f} deg"
        self.ask(f"Place the '{shape_name}'{where} in the workspace, clear of the pusher, "
                 "and press Enter ")


class Tracker(ABC):
    """An external pose tracker (motion capture): ground truth for evaluation only; the
    controller never sees it."""

    @abstractmethod
    def pose(self) -> np.ndarray | None:
        """(3,) the object's outline-frame pose (x, y, theta) on the table, or None."""

    def params(self) -> ObjectParams | None:
        """The object's physical parameters where known (pushaff.objects.params.ObjectParams)."""
        return None

    def limit_surface_ratio(self) -> float | None:
        return None

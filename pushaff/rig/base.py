"""The rig interface: what the episode loop drives, whether simulated, replayed or real.

A rig holds one object on a table. The loop resets it, observes, pushes and closes it,
and never knows which backend it drives (docs/design.md §2). What the controller sees is
the `Observation`; what really happened (pose, mask, object parameters) is the rig's
`truth()`, which evaluation reads for metrics and which a rig with `hide_truth` keeps out
of the observations. How the scene is set up is the `Placement` a simulator is given; a
real rig's reset asks an operator instead.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pushaff.core.errors import require
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.objects.shape import Shape


@dataclass
class Placement:
    """The scene a simulated rig sets up at reset: `shape` at `pose` (x, y, theta of the
    outline frame) with `params`. `sensor_rng` feeds the rig's pose sensor (noise on the
    true pose, `Observation.measured_pose`); None: the rig reports no measured pose."""

    shape: Shape
    pose: np.ndarray
    params: ObjectParams
    sensor_rng: np.random.Generator | None = None
    seed: int | None = None  # of the rig's own per-trial draws (sim_real's realism)


@dataclass
class Truth:
    """What really is on the rig, for evaluation only (never given to the controller)."""

    pose: np.ndarray | None  # (3,) outline-frame pose, None where nothing tracks it
    params: ObjectParams | None = None
    l: float | None = None  # the object's limit-surface ratio (m), where the rig knows it
    mask: np.ndarray | None = None  # segmentation of the latest camera frame


@dataclass
class PoseSensor:
    """A noisy pose sensor (a marker tracker, say): the true pose plus Gaussian noise."""

    pos_std: float = 0.002  # m
    rot_std_deg: float = 1.0

    def __post_init__(self):
        require(self, "rig.pose_sensor", non_negative=("pos_std", "rot_std_deg"))

    def read(self, pose: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, [self.pos_std, self.pos_std, np.radians(self.rot_std_deg)])
        return pose + noise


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
    measured_pose: np.ndarray | None = None  # (3,) the rig's pose sensor, where it has one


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
    """Backends: `analytic` (rollout model), `sim` (pybullet).

    `hide_truth`: observations carry no pose, mask or object parameters (a real rig never
    has them); `truth()` still does. `pose_sensor`: the noise model of `measured_pose`.
    """

    pusher_radius: float = PUSHER_RADIUS
    push_speed: float = 0.02  # m/s
    frames_every: float = 0.0  # m of pusher travel between camera frames during a push
    # (PushResult.frames; 0: none). Perception sets it to track symmetric objects.
    # Called with each of those frames as it is taken (the controller's on_frame: it reads
    # the frame while the pusher moves); None: they are read after the push.
    frame_sink: Callable[[Observation], None] | None = None
    hide_truth: bool = False
    pose_sensor: PoseSensor = PoseSensor()
    sensor_rng: np.random.Generator | None = None

    @abstractmethod
    def reset(self, placement: Placement | None) -> Observation:
        """Set up the episode's scene and observe. A simulator requires the `placement`;
        a real rig asks its operator to place the object."""

    @abstractmethod
    def observe(self) -> Observation:
        """The current frame (`shown` of the rig's full frame)."""

    @abstractmethod
    def truth(self) -> Truth:
        """The true state now, for evaluation (pose None where nothing tracks it)."""

    def shown(self, obs: Observation) -> Observation:
        """What the controller may see of a full frame: the pose sensor's reading added,
        the truth withheld when `hide_truth`."""
        if self.sensor_rng is not None and obs.pose is not None:
            obs.measured_pose = self.pose_sensor.read(obs.pose, self.sensor_rng)
        if self.hide_truth:
            obs.pose = obs.mask = None
        return obs

    @abstractmethod
    def push(self, contact: np.ndarray, normal: np.ndarray, u: np.ndarray) -> PushResult:
        """Execute a push at world-frame contact point `contact` (on the outline) with inward
        unit normal `normal`: the pusher is placed just outside the contact (its radius along
        the normal, plus a small clearance) and moved by the displacement `u` (metres)."""

    def close(self) -> None:  # noqa: B027 (optional hook, most rigs hold nothing)
        """Release resources; idempotent."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

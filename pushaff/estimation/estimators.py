"""Estimators: what the controller believes about the object (docs/design.md §1).

An estimator tracks the object in its own frame: the outline frame of a known shape
(`frame = "outline"`), or the frame perception defines at the first image
(`frame = "perceived"`: origin at the top face's centroid, axes the world's). It reads
only what an Observation offers a controller: images, the pusher and `measured_pose`.
`GroundTruth` is the one exception, an oracle for the paper's experiments 2 and 3 that
is handed the rig's truth accessor; it is refused where the rig hides the truth.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import replace
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from pushaff.core.errors import ConfigError
from pushaff.dynamics.affordance import State
from pushaff.estimation.ekf import EKFConfig, PushEKF
from pushaff.objects.shape import Shape
from pushaff.perception.config import PerceptionError


class Filter(Protocol):
    """What the estimators ask of a filter over (pose, c, l, mu): PushEKF, PushMHE."""

    def predict(self, start: np.ndarray, u: np.ndarray) -> None: ...

    def update(self, pose: np.ndarray) -> None: ...

    @property
    def x(self) -> np.ndarray: ...

    @property
    def P(self) -> np.ndarray: ...

    @property
    def state(self) -> State: ...


class Estimator(ABC):
    """What the controller asks of an estimator: `start` on the first observation, `step`
    after each push, the `state` it believes."""

    shape: Shape  # the outline it knows, in its own frame
    frame = "outline"
    first_pose: np.ndarray | None = None  # its first estimate (defines a perceived frame)
    measurement: np.ndarray | None = None  # the pose it measured from the latest frame
    frames_every = 0.0  # m of pusher travel between camera frames it wants during a push
    perception: Any = None  # the perception it reads, where it has one

    @abstractmethod
    def start(self, obs: Any) -> None:
        """Take the episode's first observation."""

    @abstractmethod
    def step(self, result: Any, obs: Any) -> None:
        """Take an executed push (`result`: a PushResult) and the observation after it."""

    def on_frame(self, frame: Any) -> None:  # noqa: B027 (optional: most read none)
        """A camera frame of the push under way, handed over as the rig takes it
        (`Rig.frame_sink`), so that reading it overlaps the pusher's motion; `step`'s
        result.frames holds it again."""

    @property
    @abstractmethod
    def state(self) -> State:
        """The state it believes now, in its frame."""

    @property
    def covariance(self) -> np.ndarray | None:
        """The state's covariance (7, 7), where it keeps one."""
        return None

    @property
    def rot_observable(self) -> bool:
        """False where perception cannot see the orientation (continuous symmetry)."""
        return self.perception is None or self.perception.rot_observable


def measured(obs: Any) -> np.ndarray:
    """The rig's pose-sensor reading of `obs` (refused where the rig has no sensor)."""
    if obs.measured_pose is None:
        raise ConfigError("estimation=ekf without perception observes the rig's pose "
                         "sensor, and this observation has no measured_pose (a camera "
                         "rig needs perception=cnn)")
    return obs.measured_pose


class GroundTruth(Estimator):
    """The true state (an oracle for the paper's experiments 2 and 3): pose, COM, l and mu
    read from `truth`, the rig's truth accessor (`Rig.truth`), never from observations."""

    def __init__(self, shape: Shape, truth: Callable[[], Any]):
        self.shape, self.truth = shape, truth

    def start(self, obs: Any) -> None:
        t = self.truth()
        self.com, self.mu = t.params.com, t.params.mu_pusher
        self.l = t.l if t.l is not None else self.shape.limit_surface_ratio(self.com)
        self.pose = self.first_pose = t.pose

    def step(self, result: Any, obs: Any) -> None:
        self.pose = self.truth().pose

    @property
    def state(self) -> State:
        return State(self.pose, self.com, self.l, self.mu)


class Tracker(Estimator):
    """An external tracker's state, as on the paper's real rig: the pose is the rig's pose
    sensor (`measured_pose`: the true pose plus the tracker's noise, `rig.pose_sensor`),
    the object is known (COM from its mass data, `Shape.mass_properties`), and l and mu
    are the model's: uniform pressure about that COM and the nominal `mu`. Nothing is
    read from the rig's truth, so it runs where the rig hides it."""

    def __init__(self, shape: Shape, mu: float):
        self.shape, self.mu = shape, float(mu)
        self.com = shape.mass_properties()[1] if shape.is_weighted else shape.centroid
        self.l = shape.limit_surface_ratio(self.com)

    def start(self, obs: Any) -> None:
        self.pose = self.measurement = self.first_pose = measured(obs)

    def step(self, result: Any, obs: Any) -> None:
        self.pose = self.measurement = measured(obs)

    @property
    def state(self) -> State:
        return State(self.pose, self.com, self.l, self.mu)


class FilterEstimator(Estimator):
    """An estimator whose state is a Filter's (`self.filter`, built at `start` by
    `make_filter`, which the EKF and MHE estimators define), fed by the executed pushes."""

    filter: Filter

    def __init__(self, radius: float):
        self.radius = radius

    @abstractmethod
    def make_filter(self, pose0: np.ndarray) -> Filter:
        """The filter of an episode whose first observed pose is `pose0`."""

    @property
    def state(self) -> State:
        return self.filter.state

    @property
    def covariance(self) -> np.ndarray:
        return self.filter.P


class PoseSensorEstimator(FilterEstimator):
    """A filter fed by the executed pushes and the rig's pose sensor (no camera)."""

    def __init__(self, shape: Shape, radius: float):
        super().__init__(radius)
        self.shape = shape

    def start(self, obs: Any) -> None:
        self.measurement = self.first_pose = measured(obs)
        self.filter = self.make_filter(self.measurement)

    def step(self, result: Any, obs: Any) -> None:
        self.filter.predict(result.start, result.end - result.start)
        self.measurement = measured(obs)
        self.filter.update(self.measurement)


class PerceivedEstimator(FilterEstimator):
    """Perception in the loop (the paper's full system). The object is unknown: the shape
    comes from perception's first frame, in the perceived frame, and the filter tracks
    that frame from the perceived poses; its observation noise is perception's accuracy
    (`perception.cfg.pos_std`, `rot_std_deg`)."""

    frame = "perceived"

    def __init__(self, perception: Any, radius: float):
        super().__init__(radius)
        self.perception = perception
        self.follower = FrameFollower(perception)

    def start(self, obs: Any) -> None:
        self.follower = FrameFollower(self.perception)
        p = self.perception.reset(obs)
        self.shape = self.perception.shape
        # a symmetric object is followed through frames during each push (its orientation
        # would otherwise rest on the model's prediction to pick among equivalent ones)
        self.frames_every = self.perception.frames_every
        self.measurement = self.first_pose = p.pose
        self.filter = self.make_filter(p.pose)

    def step(self, result: Any, obs: Any) -> None:
        self.filter.predict(result.start, result.end - result.start)
        pred = np.asarray(self.filter.state.pose, float)
        p = self.perception.observe(obs, prior_theta=self._symmetric_prior(result, pred[2]),
                                    near=pred[:2])
        self.measurement = p.pose
        self.filter.update(self.measurement)

    def on_frame(self, frame: Any) -> None:
        self.follower.take(frame)

    def _symmetric_prior(self, result: Any, pred: float) -> float:
        """The orientation that picks among a symmetric object's equivalent ones: the
        frames taken during the push, followed from the last one seen; the model's
        prediction when there are none or none could be read (not the orientation before
        the push, 60 deg off after a push that turned a hexagon by more than 30 deg)."""
        prior, seen = self.follower.through(result.frames)
        return prior if seen else pred


class PoseSensorEKF(PoseSensorEstimator):
    """The EKF fed by the executed pushes and the rig's pose sensor (no camera)."""

    def __init__(self, shape: Shape, ekf: EKFConfig, radius: float):
        super().__init__(shape, radius)
        self.ekf_cfg = ekf

    def make_filter(self, pose0: np.ndarray) -> PushEKF:
        return PushEKF(self.shape, self.ekf_cfg, pose0, self.radius)


class PerceivedEKF(PerceivedEstimator):
    """The EKF on perceived poses, its observation noise perception's accuracy."""

    def __init__(self, perception: Any, ekf: EKFConfig, radius: float):
        super().__init__(perception, radius)
        pc = perception.cfg
        self.ekf_cfg = replace(ekf, r_pos=pc.pos_std, r_rot_deg=pc.rot_std_deg)

    def make_filter(self, pose0: np.ndarray) -> PushEKF:
        return PushEKF(self.shape, self.ekf_cfg, pose0, self.radius)


def follow_frames(perception: Any, frames: Sequence[Any], prior: float | None = None,
                  seen: int = 0) -> tuple[float, int]:
    """A symmetric object's orientation followed through the frames taken during a push
    from the last one seen (`prior`, `seen`: where an earlier part of the push left it;
    else perception's last orientation), and how many frames could be read (a frame the
    pusher hides too much is skipped)."""
    prior = perception.last_theta if prior is None else prior
    for f in frames:
        try:
            q = perception.observe(f, prior_theta=prior - f.yaw_offset, copies=False)
        except PerceptionError:
            continue
        prior, seen = math.remainder(q.theta + f.yaw_offset, 2 * math.pi), seen + 1
    return prior, seen


class FrameFollower:
    """`follow_frames` over a push's frames, split in time: each frame followed as the rig
    takes it (`take`, while the pusher moves), the ones it did not hand over followed after
    the push (`through`). The same perception calls in the same order as one
    `follow_frames` over them all, so the result does not depend on the split."""

    def __init__(self, perception: Any) -> None:
        self.perception = perception
        self._taken: list[Any] = []  # this push's frames followed so far
        self._prior: float | None = None
        self._seen = 0

    def take(self, frame: Any) -> None:
        self._prior, self._seen = follow_frames(self.perception, [frame], self._prior,
                                                self._seen)
        self._taken.append(frame)

    def through(self, frames: Sequence[Any]) -> tuple[float, int]:
        """(orientation, frames read) at the end of the push whose frames are `frames`;
        the next push starts afresh."""
        rest = [f for f in frames if not any(f is t for t in self._taken)]
        out = follow_frames(self.perception, rest, self._prior, self._seen)
        self._taken, self._prior, self._seen = [], None, 0
        return out

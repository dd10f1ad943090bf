"""`estimation=perceived`: perception's pose of each frame, no filter.

What an image-based planner such as Push-Net works from: the pose perception gives for the
latest frame (position from the mask's top-face centroid, orientation from registering the
top-down view against the first frame's) and the perceived outline; the COM, l and mu are
nominal (the outline's centroid, its uniform-pressure l, `mu`). Nothing is estimated across
frames and nothing is read from the rig's truth. The state also carries the frame's own
top-down mask (perception's view of the table around the centroid), which Push-Net takes
as its input image (docs/results/goal_sizes.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushaff.dynamics.affordance import State
from pushaff.estimation.estimators import Estimator, FrameFollower


@dataclass
class PerceivedState(State):
    """A State with the latest frame's top-down mask: `view` (perception's soft (size, size)
    view, row 0 the largest world y, columns along world x), `view_extent` (m it covers)
    and `view_centre` (world xy of its centre: the perceived centroid)."""

    view: np.ndarray | None = None
    view_extent: float = 0.0
    view_centre: np.ndarray | None = None


class PerceivedPose(Estimator):
    """Each frame's perceived pose and the frame's top-down mask; COM, l, mu nominal."""

    frame = "perceived"

    def __init__(self, perception, mu: float):
        self.perception, self.mu = perception, float(mu)
        self.follower = FrameFollower(perception)

    def start(self, obs) -> None:
        self.follower = FrameFollower(self.perception)
        p = self.perception.reset(obs)
        self.shape = self.perception.shape
        self.com = np.asarray(self.shape.centroid, float)
        self.l = self.shape.limit_surface_ratio(self.com)
        # a symmetric object is followed through frames during each push, so its
        # orientation does not jump between equivalent ones (as estimation=ekf does)
        self.frames_every = self.perception.frames_every
        self.first_pose = p.pose
        self._take(p)

    def step(self, result, obs) -> None:
        prior, _ = self.follower.through(result.frames)  # else the last one
        self._take(self.perception.observe(obs, prior_theta=prior))

    def on_frame(self, frame) -> None:
        self.follower.take(frame)

    def _take(self, p) -> None:
        self.measurement = self.pose = np.asarray(p.pose, float)
        self.view, self.view_centre = p.view, np.asarray(p.centre, float)

    @property
    def state(self) -> PerceivedState:
        return PerceivedState(self.pose.copy(), self.com.copy(), self.l, self.mu, self.view,
                              float(self.perception.cfg.extent), self.view_centre.copy())

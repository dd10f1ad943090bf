"""`PushEnv.render()`: the episode so far drawn by the video renderer (pushaff.logs.render_draw), as
an episode log would be: the true outline, the goal, the estimate and the last push."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pushaff.core.geometry import to_world
from pushaff.logs.render_draw import Renderer
from pushaff.logs.render_log import LoggedEpisode, LogStep
from pushaff.logs.render_view import FrameSpec, WorldView, transform

if TYPE_CHECKING:
    from evaluation.run import TrialEpisode
    from pushaff.rig.base import Observation, PushResult


class EpisodeFrames:
    """The steps of one environment episode, in the video renderer's form."""

    def __init__(self, trial: TrialEpisode, size: int, metadata: dict) -> None:
        ep = trial.episode
        shape = ep.placement.shape
        self.trial, self.size = trial, int(size)
        self.ep = LoggedEpisode(path=Path("<env>"), metadata=dict(metadata),
                                object_name=shape.name, outline=shape.outline,
                                thickness=float(shape.thickness),
                                goal=np.asarray(trial.goal.pose, float), steps=[])
        # a view fixed for the episode: the start and the goal, with room for the pushes
        pts = np.vstack([transform(shape.outline, ep.placement.pose),
                         transform(shape.outline, self.ep.goal)])
        self.view = WorldView.fit(pts, self.size, margin=0.25)

    def add(self, obs: Observation, result: PushResult | None) -> None:
        """The observation after `result` (the rig's PushResult; None: the first)."""
        ep, steps = self.trial.episode, self.ep.steps
        est = ep.controller.estimator
        if result is not None and steps:
            steps[-1].action = {"start": np.asarray(result.start, float),
                                "end": np.asarray(result.end, float),
                                "path": np.asarray(result.path, float).reshape(-1, 2)}
        pose = np.asarray(est.state.pose, float)
        steps.append(LogStep(time=float(obs.time), pose=ep.rig.truth().pose,
                             pusher=None if obs.pusher is None else np.asarray(obs.pusher),
                             est_mean=est.state.vector(),
                             est_outline=to_world(pose, est.shape.outline)))

    def image(self) -> np.ndarray:
        """The latest observation as one RGB frame (size + caption band) x size."""
        r = Renderer(self.ep, self.view, camera=False)
        return r.tile(FrameSpec(len(self.ep.steps) - 1))

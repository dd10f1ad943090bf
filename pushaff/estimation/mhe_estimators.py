"""The moving-horizon estimator in the controller (estimation=mhe; pushaff.estimation.mhe):
the same observations as the EKF's estimators, each holding a `PushMHE` as its filter."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from pushaff.estimation.estimators import PerceivedEstimator, PoseSensorEstimator
from pushaff.estimation.mhe import MHEConfig, PushMHE
from pushaff.objects.shape import Shape


class PoseSensorMHE(PoseSensorEstimator):
    """c, l, mu re-fitted to all pushes so far; poses from the rig's pose sensor."""

    def __init__(self, shape: Shape, mhe: MHEConfig, radius: float):
        super().__init__(shape, radius)
        self.mhe_cfg = mhe

    def make_filter(self, pose0: np.ndarray) -> PushMHE:
        return PushMHE(self.shape, self.mhe_cfg, pose0, self.radius)


class PerceivedMHE(PerceivedEstimator):
    """Perception in the loop, c, l, mu re-fitted to all perceived pushes; the
    observation noise is perception's accuracy."""

    def __init__(self, perception: Any, mhe: MHEConfig, radius: float):
        super().__init__(perception, radius)
        pc = perception.cfg
        self.mhe_cfg = replace(mhe, r_pos=pc.pos_std, r_rot_deg=pc.rot_std_deg)

    def make_filter(self, pose0: np.ndarray) -> PushMHE:
        return PushMHE(self.shape, self.mhe_cfg, pose0, self.radius)

"""The moving-horizon estimator in the controller (estimation=mhe; pushaff.estimation.mhe): the
same observations as the EKF's estimators, its filter replaced by `PushMHE`."""

from __future__ import annotations

from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import PerceivedEKF, PoseSensorEKF
from pushaff.estimation.mhe import MHEConfig, PushMHE


class PoseSensorMHE(PoseSensorEKF):
    """c, l, mu re-fitted to all pushes so far; poses from the rig's pose sensor."""

    def __init__(self, shape, mhe: MHEConfig, radius: float):
        self.shape, self.mhe_cfg, self.radius = shape, mhe, radius

    def start(self, obs) -> None:
        self.measurement = self.first_pose = self._measure(obs)
        self.ekf = PushMHE(self.shape, self.mhe_cfg, self.measurement, self.radius)


class PerceivedMHE(PerceivedEKF):
    """Perception in the loop, c, l, mu re-fitted to all perceived pushes; the
    observation noise is perception's accuracy."""

    def __init__(self, perception, mhe: MHEConfig, radius: float):
        self.perception, self.radius = perception, radius
        self.ekf_cfg = EKFConfig()  # PerceivedEKF.start builds one; replaced below
        pc = perception.cfg
        self.mhe_cfg = MHEConfig(**{**mhe.__dict__, "r_pos": pc.pos_std,
                                    "r_rot_deg": pc.rot_std_deg})

    def start(self, obs) -> None:
        super().start(obs)  # perception's first frame, the shape, frames during pushes
        self.ekf = PushMHE(self.shape, self.mhe_cfg, self.first_pose, self.radius)

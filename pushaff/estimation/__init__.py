"""State estimation: the EKF over pose and latent properties (`ekf`), the moving-horizon
fit (`mhe`), and the estimators the controller runs, built on them (`estimators`,
`mhe_estimators`, `perceived`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    ekf: EKFConfig PushEKF
    estimators: Estimator Filter FilterEstimator GroundTruth PerceivedEKF PoseSensorEKF Tracker
    mhe: MHEConfig PushMHE
    mhe_estimators: PerceivedMHE PoseSensorMHE
    perceived: PerceivedPose PerceivedState
""")

"""State estimation: the EKF over pose and latent properties (`ekf`), the moving-horizon
fit (`mhe`), and the estimators the controller runs, built on them (`estimators`,
`mhe_estimators`, `perceived`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "EKFConfig": "ekf",
    "PushEKF": "ekf",
    "Estimator": "estimators",
    "Filter": "estimators",
    "FilterEstimator": "estimators",
    "GroundTruth": "estimators",
    "PerceivedEKF": "estimators",
    "PoseSensorEKF": "estimators",
    "Tracker": "estimators",
    "MHEConfig": "mhe",
    "PushMHE": "mhe",
    "PerceivedMHE": "mhe_estimators",
    "PoseSensorMHE": "mhe_estimators",
    "PerceivedPose": "perceived",
    "PerceivedState": "perceived",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)

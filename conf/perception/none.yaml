# No perception: the estimator sees the rig's poses (ground truth, or plus noise for the EKF)
_target_: pushaff.perception.pipeline.build_perception
name: none

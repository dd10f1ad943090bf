# No perception: the estimator sees the rig's poses (ground truth, or plus noise for the EKF)
name: none

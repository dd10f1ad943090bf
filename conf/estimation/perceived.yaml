# Perception's pose of each frame and the perceived outline, no filter (pushaff.estimation.perceived):
# what Push-Net plans from (experiment=goal_sizes). COM, l and mu are nominal (the
# outline's centroid, its uniform-pressure l, mu below); nothing is estimated across frames.
# Needs perception in the loop (rig=sim, perception=auto|cnn|oracle). Success is judged on
# the perceived pose, as the EKF's runs are on the estimate.
_target_: pushaff.agent.build.perceived_estimator
name: perceived
mu: 0.4               # nominal pusher-object friction (the EKF's mu0)

# The planner sees the true state at every step (paper, experiments 2 and 3)
_target_: pushaff.agent.build.ground_truth_estimator
name: ground_truth

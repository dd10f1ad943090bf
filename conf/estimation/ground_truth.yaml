# The planner sees the true state at every step (paper, experiments 2 and 3)
name: ground_truth

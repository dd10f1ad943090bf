# A policy as the planner (pushaff.envs.harness): target is module:Name of a callable
# observation -> action on the environment's state observation and action
# (pushaff.envs.policy); without a target only pushaff.envs.PushEnv's actions drive it.
#   python -m evaluation planner=policy planner.target=my_pkg.my_module:MyPolicy
_target_: pushaff.envs.harness.policy_planner
method: policy   # the name in trials.csv and reports: planner.method=my_policy
target: null
kwargs: {}       # keyword arguments of target's class

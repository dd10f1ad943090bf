# A policy as the planner (pushaff.envs.harness): `policy` is a `_target_` node naming a
# class (built with the node's other keys) or, with `_partial_: true`, a function
# observation -> action, on the
# environment's state observation and action (pushaff.envs.policy); without one only
# pushaff.envs.PushEnv's actions drive it.
#   python -m evaluation planner=policy +planner.policy._target_=my_pkg.my_module.MyPolicy
_target_: pushaff.envs.harness.policy_planner
method: policy   # the name in trials.csv and reports: planner.method=my_policy
policy: {}       # the policy node: _target_ and its keys

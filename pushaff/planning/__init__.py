"""Planning: contact reasoning and push optimisation over an affordance map, and what a
planner is to the controller (`planner`); the learned affordance (`learned`); the Push-Net
baseline (`pushnet`, built by conf/planner/pushnet.yaml's `_target_`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    planner: ContactPlanner OPTIMISERS PROPOSALS Plan Planner PlannerConfig Scorer
    learned: LearnedAffordance
""")

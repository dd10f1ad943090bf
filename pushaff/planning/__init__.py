"""Planning: contact reasoning and push optimisation over an affordance map, and what a
planner is to the controller (`planner`); the learned affordance (`learned`); the Push-Net
baseline (`pushnet`, built by conf/planner/pushnet.yaml's `_target_`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "ContactPlanner": "planner",
    "LearnedAffordance": "learned",
    "OPTIMISERS": "planner",
    "PROPOSALS": "planner",
    "Plan": "planner",
    "Planner": "planner",
    "PlannerConfig": "planner",
    "Scorer": "planner",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)

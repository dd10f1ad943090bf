"""Planning: contact reasoning and push optimisation over an affordance map, and the planner
registry (`planner`); the learned affordance (`learned`); the Push-Net baseline
(`pushnet`, registered as `planner=pushnet` on first use)."""

from pushaff.core.lazy import exports

_WHERE = {
    "LearnedAffordance": "learned",
    "PLANNERS": "planner",
    "Plan": "planner",
    "Planner": "planner",
    "PlannerConfig": "planner",
    "Scorer": "planner",
    "register_planner": "planner",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)

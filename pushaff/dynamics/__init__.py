"""The analytical quasi-static push model (`quasistatic`: one push's motion and the substep
rollout, with its numba twin in `rollout_numba`), the path a pusher takes to a contact
(`push_path`) and the analytical push affordances (`affordance`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "ANGLES_DEG": "affordance",
    "AffordanceMap": "affordance",
    "AnalyticalAffordance": "affordance",
    "LENGTHS": "affordance",
    "N_PUSHES": "affordance",
    "State": "affordance",
    "approach_start": "push_path",
    "push_motion": "quasistatic",
    "rollout": "quasistatic",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)

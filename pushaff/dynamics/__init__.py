"""The analytical quasi-static push model (`quasistatic`: one push's motion and the substep
rollout, with its numba twin in `rollout_numba`), the path a pusher takes to a contact
(`push_path`) and the analytical push affordances (`affordance`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    affordance: ANGLES_DEG AffordanceMap AnalyticalAffordance LENGTHS N_PUSHES State
    push_path: approach_start
    quasistatic: push_motion rollout
""")

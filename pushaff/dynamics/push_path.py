"""How a push is executed: where the pusher starts and how far it moves (docs/design.md
§3).

Every rig, the planner's rollouts and datagen place the pusher with these functions, so a
planned push, a simulated one and an annotated one start at the same point.

A push is a contact point on the outline, its inward unit normal n and the pusher
displacement u. For a push into the surface (u . n > 0) the pusher (radius r) starts at
`contact - r n - clearance d` (d = u / |u|): it touches the contact point's tangent line
after `clearance` of travel along the push line and then moves exactly u, so the start is
`clearance` behind the contact along the push, not along the normal (backing off along the
normal would shift the touching point sideways by clearance tan(angle) and shorten slanted
pushes). A push that does not head into the surface starts at `contact - (r + clearance) n`
and moves by u. Where that start overlaps the object (a wrong pose estimate, a narrow
notch) the start backs off further along the push line and the push lengthens to the same
end point, as a robot approaching along the push line would.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from pushaff.core.geometry import to_object
from pushaff.objects.shape import Shape

BACK_OFF_STEP = 0.001  # m per back-off step
BACK_OFF_STEPS = 40

# a start (..., 2) -> whether the pusher there is clear of the object (...)
ClearFn = Callable[[np.ndarray], np.ndarray]


def approach_start(contact: np.ndarray, normal: np.ndarray, d: np.ndarray, radius: float,
                   clearance: float) -> np.ndarray:
    """Start (..., 2) of pushes into the surface along unit directions d (..., 2)."""
    return contact - radius * normal - clearance * d


def approach(contact: np.ndarray, normal: npt.ArrayLike, u: npt.ArrayLike, radius: float,
             clearance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start, move, direction) of one push (2-vectors) before any back-off."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.asarray(u, float)
    length = float(np.linalg.norm(u))
    if length < 1e-12:
        return contact - (radius + clearance) * n, np.zeros(2), np.zeros(2)
    d = u / length
    if d @ n > 0:
        return approach_start(contact, n, d, radius, clearance), u + clearance * d, d
    return contact - (radius + clearance) * n, u, d


def back_off(start: npt.ArrayLike, move: npt.ArrayLike, d: np.ndarray, clear: ClearFn,
             step: float = BACK_OFF_STEP, steps: int = BACK_OFF_STEPS
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Back starts off along d while `clear(start)` (bool, per start) is false; the push
    lengthens to the same end point. One push (2-vectors) or a batch (..., 2); a push
    without a direction (d = 0) stays. Returns (start, move, distance backed off (...))."""
    start, move = np.asarray(start, float), np.asarray(move, float)
    back = np.zeros(start.shape[:-1])
    if not np.any(d):
        return start, move, back
    for _ in range(steps):
        bad = ~np.asarray(clear(start), bool)
        if not bad.any():
            break
        b = bad[..., None]
        start = np.where(b, start - step * d, start)
        move = np.where(b, move + step * d, move)
        back = np.where(bad, back + step, back)
    return start, move, back


def gap_clear(shape: Shape, pose: npt.ArrayLike, radius: float, min_gap: float) -> ClearFn:
    """`clear` for back_off: the pusher at a world start keeps `min_gap` from `shape` at
    `pose` (the object as the rig knows it)."""
    pose = np.asarray(pose, float)

    def clear(start: np.ndarray) -> np.ndarray:
        return shape.signed_distance(to_object(pose, start)) - radius >= min_gap

    return clear

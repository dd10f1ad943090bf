"""The environment's action: a push in the object's frame, the paper's parameterisation.

`(fraction, angle, length)`: the contact at `fraction` of the outline's perimeter from its
first vertex, counter-clockwise (0 and 1 are the same point); the push direction `angle`
radians from the inward normal there, counter-clockwise positive, within the span of the
representative pushes (+-60 degrees, pushaff.dynamics.affordance.ANGLES_DEG); the pusher travel
`length` metres within planning.min_length..max_length. The outline and pose are those
the controller knows (its estimate), as for the built-in planners.

A finite action outside the bounds is clipped to them (info["action_clipped"]); a NaN,
an infinity or a wrong shape is an `ActionError` naming the action space, raised before
the rig moves.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from pushaff.core.errors import UserError
from pushaff.core.geometry import rotate, to_object, to_world
from pushaff.dynamics.affordance import ANGLES_DEG
from pushaff.objects.shape import Shape
from pushaff.planning.planner import Plan, PlannerConfig

if TYPE_CHECKING:
    from omegaconf import DictConfig

MAX_ANGLE = math.radians(max(abs(a) for a in ANGLES_DEG))


class ActionError(UserError):
    """An action the environment cannot execute (not a 3-vector of finite numbers)."""


def action_space(planning: PlannerConfig | DictConfig) -> spaces.Box:
    """(fraction, angle, length) bounded as the module says; `planning` gives the lengths."""
    low = np.array([0.0, -MAX_ANGLE, float(planning.min_length)], np.float32)
    high = np.array([1.0, MAX_ANGLE, float(planning.max_length)], np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def checked(action: object, space: spaces.Box) -> tuple[np.ndarray, bool]:
    """(the action as float64 inside `space`, whether it was clipped)."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ActionError(f"action {action!r} is not numeric; the action space is {space} "
                          "(contact fraction, angle from the inward normal (rad), length (m))"
                          ) from e
    if a.shape != space.shape:
        raise ActionError(f"action of shape {a.shape}, the action space {space} takes "
                          f"shape {space.shape}: (contact fraction, angle (rad), length (m))")
    if not np.isfinite(a).all():
        raise ActionError(f"action {a.tolist()} is not finite; the action space is {space} "
                          "(out-of-bounds finite values are clipped)")
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    clipped = np.clip(a, low, high)
    return clipped, bool((clipped != a).any())


def perimeter(shape: Shape) -> tuple[np.ndarray, float]:
    """(arc length at each vertex, total perimeter) of the outline, from vertex 0."""
    edges = np.linalg.norm(np.roll(shape.outline, -1, axis=0) - shape.outline, axis=1)
    return np.r_[0.0, np.cumsum(edges)[:-1]], float(edges.sum())


def contact_at(shape: Shape, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, inward normal) at `fraction` of the perimeter, in the object frame."""
    starts, total = perimeter(shape)
    s = (float(fraction) % 1.0) * total
    edge = int(np.searchsorted(starts, s, side="right") - 1)
    v = len(shape.outline)
    a, b = shape.outline[edge], shape.outline[(edge + 1) % v]
    t = (s - starts[edge]) / np.linalg.norm(b - a)
    return a + t * (b - a), shape.normal_at(np.array(edge), np.array(t))


def fraction_of(shape: Shape, point: np.ndarray) -> float:
    """The perimeter fraction of the outline point closest to `point` (object frame)."""
    starts, total = perimeter(shape)
    a, b = shape.outline, np.roll(shape.outline, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    d = np.linalg.norm(a + t[:, None] * ab - point, axis=1)
    i = int(np.argmin(d))
    return float(((starts[i] + t[i] * np.linalg.norm(ab[i])) / total) % 1.0)


def plan_of(action: np.ndarray, shape: Shape, pose: np.ndarray) -> Plan:
    """The world-frame push of an action (already `checked`) for the object at `pose`."""
    point, normal = contact_at(shape, action[0])
    contact = to_world(pose, point[None])[0]
    n_w = rotate(normal, float(pose[2]))
    push = rotate(n_w, float(action[1])) * float(action[2])
    return Plan(contact, n_w, push, score=float("nan"), predicted=np.full(3, np.nan),
                candidates=contact[None], candidate_scores=np.array([np.nan]))


def action_of(plan: Plan, shape: Shape, pose: np.ndarray, space: spaces.Box) -> np.ndarray:
    """The action (inside `space`) that describes a planner's plan for the object at
    `pose`."""
    point = to_object(pose, np.asarray(plan.contact, float)[None])[0]
    normal = rotate(np.asarray(plan.normal, float), -float(pose[2]))
    push = rotate(np.asarray(plan.push, float), -float(pose[2]))
    angle = math.atan2(normal[0] * push[1] - normal[1] * push[0], float(normal @ push))
    a = np.array([fraction_of(shape, point), angle, np.linalg.norm(push)])
    return np.clip(a, space.low, space.high).astype(np.float32)

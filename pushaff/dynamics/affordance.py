"""Push affordances: the object motion of 10 representative pushes at every outline point.

Motions are the displacement (dx, dy) of the object-frame origin and the rotation dtheta,
all in the object frame at the start of the push, so they compare directly with the
desired change of the tracked pose (eq. 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pushaff.core.geometry import rotate
from pushaff.dynamics.quasistatic import push_motion
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape

ANGLES_DEG = (-60.0, -30.0, 0.0, 30.0, 60.0)  # push direction relative to the inward normal
LENGTHS = (0.01, 0.05)  # metres
N_PUSHES = len(ANGLES_DEG) * len(LENGTHS)  # push index = direction index * 2 + length index


@dataclass
class State:
    """Object state x = (p, theta, c, l, mu) of docs/design.md §3."""

    pose: np.ndarray  # (3,) x, y, theta of the outline frame
    com: np.ndarray  # (2,) centre of mass, object frame
    l: float  # limit-surface ratio m_max / f_max, metres
    mu: float  # pusher-object friction coefficient

    def vector(self) -> np.ndarray:
        return np.concatenate([self.pose, self.com, [self.l, self.mu]])

    @classmethod
    def from_vector(cls, x: npt.ArrayLike) -> State:
        x = np.asarray(x, float)
        return cls(x[:3].copy(), x[3:5].copy(), float(x[5]), float(x[6]))


@dataclass
class AffordanceMap:
    points: np.ndarray  # (M, 2) outline points, object frame
    normals: np.ndarray  # (M, 2) inward unit normals
    pushes: np.ndarray  # (M, 10, 2) representative pushes, object frame
    motion: np.ndarray  # (M, 10, 3) predicted dx, dy, dtheta (object frame)
    feasible: np.ndarray  # (M,) bool: the pusher fits outside the contact


def representative_pushes(normals: np.ndarray) -> np.ndarray:
    """(M, 2) inward normals -> (M, 10, 2) pushes: 5 directions x (1 cm, 5 cm)."""
    ang = np.radians(np.repeat(ANGLES_DEG, len(LENGTHS)))
    length = np.tile(LENGTHS, len(ANGLES_DEG))
    dirs = rotate(np.broadcast_to(normals[:, None, :], (len(normals), len(ang), 2)), ang)
    return dirs * length[:, None]


def origin_motion(dxy_com: np.ndarray, dtheta: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Convert a COM displacement + rotation into the displacement of the frame origin."""
    return np.concatenate([dxy_com + com - rotate(np.broadcast_to(com, dxy_com.shape),
                                                   dtheta), dtheta[..., None]], axis=-1)


def pusher_fits(shape: Shape, radius: float, clearance: float = 0.001) -> np.ndarray:
    """Outline samples where a pusher of `radius` placed outside along the normal does not
    overlap the object (false inside narrow notches of concave shapes). Computed once per
    shape and radius (50-100 ms on a many-vertex outline); read-only."""
    key = ("pusher_fits", float(radius), float(clearance))
    if key not in shape.memo:
        centre = shape.points - (radius + clearance) * shape.normals
        fits = shape.signed_distance(centre) > radius - 1e-4
        fits.flags.writeable = False
        shape.memo[key] = fits
    return shape.memo[key]


class AnalyticalAffordance:
    """One-step analytical model (push_motion) at every outline point, vectorised.

    The map is in the object frame, so it depends on the state's com, l and mu only, not
    on its pose: the last one is kept and returned again (read-only) while those three
    are the same bits, as they are every step of a trial whose state is known."""

    name = "ana"

    def __init__(self, shape: Shape, pusher_radius: float = PUSHER_RADIUS) -> None:
        self.shape = shape
        self.pushes = representative_pushes(shape.normals)
        self.pushes.flags.writeable = False  # the kept maps share it
        self.feasible = pusher_fits(shape, pusher_radius)
        self._last: tuple[bytes, AffordanceMap] | None = None

    def predict(self, state: State) -> AffordanceMap:
        com = np.asarray(state.com, float)
        key = b"".join(np.asarray(v, float).tobytes() for v in (com, state.l, state.mu))
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        amap = self.compute(state)
        amap.motion.flags.writeable = False
        self._last = (key, amap)
        return amap

    def compute(self, state: State) -> AffordanceMap:
        """The map for `state`, computed (predict without the kept map)."""
        pts, nrm = self.shape.points, self.shape.normals
        r = (pts - state.com)[:, None, :]
        dxy, dth = push_motion(r, nrm[:, None, :], self.pushes, state.l, state.mu)
        motion = origin_motion(dxy, dth, np.asarray(state.com, float))
        return AffordanceMap(pts, nrm, self.pushes, motion, self.feasible)

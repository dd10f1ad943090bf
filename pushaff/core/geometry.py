"""Geometry shared by every module: angles, 2-D vectors, SE(2) poses and frames.

Conventions (docs/design.md §3): a pose is (x, y, theta) in metres and radians; vectors
are
arrays whose last axis holds (x, y); every function broadcasts over leading axes. The
helpers avoid np.stack and np.einsum: the rollout calls them per substep, where that
overhead was a sixth of its time.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def wrap(a: npt.ArrayLike) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of the 2-D cross product a x b."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def turn(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """z of (b - a) x (c - b): > 0 for a left (convex, counter-clockwise) turn at b."""
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - b[..., 1]) - (
        b[..., 1] - a[..., 1]) * (c[..., 0] - b[..., 0])


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def pair(x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
    """Stack two (...) arrays into (..., 2) (np.stack's overhead matters in rollouts)."""
    sx, sy = np.shape(x), np.shape(y)
    out = np.empty((sx if sx == sy else np.broadcast_shapes(sx, sy)) + (2,),
                   np.result_type(x, y))
    out[..., 0], out[..., 1] = x, y
    return out


def rotate(v: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Vectors v (..., 2) turned counter-clockwise by `angle` (broadcast)."""
    return rotate_cs(v, np.cos(angle), np.sin(angle))


def rotate_cs(v: np.ndarray, c: float | np.ndarray, s: float | np.ndarray) -> np.ndarray:
    """`rotate` by the angle of cosine c and sine s (reused for several vectors)."""
    return pair(c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1])


def to_world(pose: npt.ArrayLike, pts: npt.ArrayLike) -> np.ndarray:
    """Points given in the frame of `pose` (..., 3), in the world."""
    pose = np.asarray(pose, float)
    return rotate(np.asarray(pts, float), pose[..., 2]) + pose[..., :2]


def to_object(pose: npt.ArrayLike, pts: npt.ArrayLike) -> np.ndarray:
    """World points in the frame of `pose`."""
    pose = np.asarray(pose, float)
    return rotate(np.asarray(pts, float) - pose[..., :2], -pose[..., 2])


def pose_mul(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """Pose b (given in the frame of pose a) in the world: a * b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([*to_world(a, b[:2]), a[2] + b[2]])


def pose_between(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """Pose b in the frame of pose a: a^-1 * b, the angle wrapped."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([*to_object(a, b[:2]), float(wrap(b[2] - a[2]))])


def pose_error(pose: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """(position error in m, absolute rotation error in degrees) of `pose` from `goal`."""
    return (float(np.linalg.norm(np.asarray(goal[:2]) - pose[:2])),
            float(abs(np.degrees(wrap(goal[2] - pose[2])))))


def interpolate_pose(a, b, f: float) -> np.ndarray:
    """The pose at fraction f of the way from pose a to pose b (the angle along the
    shorter way round)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]),
                     a[2] + f * float(wrap(b[2] - a[2]))])


class Frame:
    """A planar frame (origin, angle) in the world: poses and points in and out of it.

    Points turn by a matrix product, not `rotate`: BLAS fuses its multiply-adds,
    so the two differ in the last bit, and the recorded pushes came from this one."""

    def __init__(self, origin: np.ndarray, angle: float):
        self.o, self.a = np.asarray(origin, float), float(angle)
        c, s = math.cos(angle), math.sin(angle)
        self.rot = np.array([[c, -s], [s, c]])  # local -> world

    def point_to_world(self, pts) -> np.ndarray:
        return np.asarray(pts, float) @ self.rot.T + self.o

    def point_to_local(self, pts) -> np.ndarray:
        return (np.asarray(pts, float) - self.o) @ self.rot

    def dir_to_local(self, v) -> np.ndarray:
        return np.asarray(v, float) @ self.rot

    def to_world(self, pose) -> np.ndarray:
        return np.r_[self.point_to_world(pose[:2]), wrap(pose[2] + self.a)]

    def to_local(self, pose) -> np.ndarray:
        return np.r_[self.point_to_local(pose[:2]), wrap(pose[2] - self.a)]


def rotvec_matrix(rotvec) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis x angle, rad; Rodrigues)."""
    r = np.asarray(rotvec, float)
    a = float(np.linalg.norm(r))
    if a < 1e-15:
        return np.eye(3)
    k = r / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx

"""What a rendered frame shows of a log: the world-to-pixel view (`WorldView`), the frames
of an episode (`FrameSpec`, `frame_specs`), and where logged things are (outlines at a
pose, a point along a pusher path, world points in the logged camera image)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pushaff.core.camera import project_in_front
from pushaff.core.geometry import Frame
from pushaff.logs.render_log import LoggedEpisode


def transform(outline: np.ndarray, pose) -> np.ndarray:
    """Object-frame points (n >= 2, as outlines) in the world at `pose` (as
    `Shape.transformed`)."""
    return Frame(pose[:2], pose[2]).point_to_world(outline)


def along(path: np.ndarray, f: float) -> tuple[np.ndarray, np.ndarray]:
    """The point at fraction f of a polyline's length, and the polyline up to it."""
    if len(path) < 2:
        return path[-1], path
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0:
        return path[-1], path
    d = f * cum[-1]
    i = int(np.clip(np.searchsorted(cum, d, side="right") - 1, 0, len(seg) - 1))
    t = 0.0 if seg[i] == 0 else (d - cum[i]) / seg[i]
    p = path[i] + t * (path[i + 1] - path[i])
    return p, np.vstack([path[:i + 1], p])


@dataclass(frozen=True)
class WorldView:
    """world (m) -> pixel: u = c + (x - x0) s, v = c - (y - y0) s with c = (size - 1) / 2;
    integer pixel coordinates are pixel centres."""

    centre: tuple[float, float]
    scale: float  # px per m
    size: int

    def to_px(self, xy) -> np.ndarray:
        xy = np.asarray(xy, float)
        c = (self.size - 1) / 2
        return np.stack([c + (xy[..., 0] - self.centre[0]) * self.scale,
                         c - (xy[..., 1] - self.centre[1]) * self.scale], axis=-1)

    def pixel(self, xy) -> tuple[int, int]:
        """(row, col) of the pixel at a world point, for indexing an image."""
        u, v = np.rint(self.to_px(xy)).astype(int)
        return int(v), int(u)

    @classmethod
    def fit(cls, points: np.ndarray, size: int, margin: float = 0.12,
            min_span: float = 0.06) -> WorldView:
        """The view that shows `points` (n, 2) with `margin` of the span on every side."""
        pts = np.asarray(points, float).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if not len(pts):
            pts = np.zeros((1, 2))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        span = max(float((hi - lo).max()), min_span) * (1 + 2 * margin)
        ctr = (lo + hi) / 2
        return cls((float(ctr[0]), float(ctr[1])), (size - 1) / span, int(size))


def extent_points(ep: LoggedEpisode) -> np.ndarray:
    """The goal, every outline (true and estimated), the plans and the pusher paths."""
    pts = [transform(ep.outline, ep.goal)]
    for s in ep.steps:
        if s.pose is not None and np.isfinite(s.pose).all():
            pts.append(transform(ep.outline, s.pose))
        if s.est_outline is not None:
            pts.append(s.est_outline)
        elif s.est_pose is not None:
            pts.append(transform(ep.outline, s.est_pose))
        if s.action is not None and s.action["path"] is not None and len(s.action["path"]):
            pts.append(s.action["path"])
        p = s.plan
        if p is not None and p.contact is not None and p.push is not None:
            pts += [p.contact[None], (p.contact + p.push)[None]]
    return np.vstack(pts)


@dataclass(frozen=True)
class FrameSpec:
    step: int
    fraction: float | None = None  # None: the observation; else along the push of `step`


def frame_specs(ep: LoggedEpisode, push_frames: int = 6, hold_frames: int = 0
                ) -> list[FrameSpec]:
    """The frames of an episode: each observation, then `push_frames` along its push."""
    specs: list[FrameSpec] = []
    for i, s in enumerate(ep.steps):
        specs.append(FrameSpec(i))
        if s.action is not None and s.action["path"] is not None and push_frames > 0:
            specs += [FrameSpec(i, k / push_frames) for k in range(1, push_frames + 1)]
    if specs:
        specs += [specs[-1]] * max(0, hold_frames)
    return specs


def project(pts: np.ndarray, z: float, K: np.ndarray, camera_T_world: np.ndarray
            ) -> np.ndarray | None:
    """Image coordinates of world points (n, 2) at height z; None if any is behind."""
    return project_in_front(np.c_[pts, np.full(len(pts), z)], K, camera_T_world)

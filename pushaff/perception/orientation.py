"""The object's orientation from top-down views: a view matched against the first one over
rotations (coarse to fine), and the rotational symmetry order of a view."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pushaff.core.geometry import wrap
from pushaff.perception.config import PerceptionConfig


def rotate_view(view: np.ndarray, angle: float, out: np.ndarray | None = None) -> np.ndarray:
    """The view rotated counter-clockwise (world frame, row 0 = largest y) by `angle` rad
    about its centre; into `out` (an array of the view's shape and type) where given."""
    size = view.shape[0]
    c = (size - 1) / 2.0
    m = cv2.getRotationMatrix2D((c, c), math.degrees(angle), 1.0)
    return cv2.warpAffine(view, m, (size, size), dst=out, flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


class RotatedViews:
    """`rotate_view(ref, a)` for a fixed reference view, kept for up to `limit` angles: the
    coarse search's angles are the same every frame (~90 of a frame's 120 warps for an
    asymmetric object), and so are the first fine step's around each coarse angle. The
    later fine steps' angles follow the frame, so `_scores` warps them straight into its
    buffer and keeps none."""

    def __init__(self, ref: np.ndarray, limit: int = 512, stacks: int = 32) -> None:
        self.ref, self.limit, self.max_stacks = ref, limit, stacks
        self.views: dict[float, np.ndarray] = {}
        # the coarse search's angles, stacked, and the first fine step's around the coarse
        # angles it picked (up to `stacks` of them)
        self.stacks: dict[bytes, np.ndarray] = {}

    def __call__(self, angle: float) -> np.ndarray:
        v = self.views.get(angle)
        if v is None:
            v = rotate_view(self.ref, angle)
            if len(self.views) < self.limit:
                self.views[angle] = v
        return v

    def stack(self, angles: np.ndarray, keep: bool = False) -> np.ndarray:
        """(len(angles), size, size): the views at `angles`; with `keep`, the stack is
        kept for the next call with the same angles (the coarse search's)."""
        key = np.asarray(angles, float).tobytes()
        out = self.stacks.get(key)
        if out is None:
            out = np.stack([self(float(a)) for a in angles])
            if keep and len(self.stacks) < self.max_stacks:
                self.stacks[key] = out
        return out


BLOCK = 8  # views per array operation: their differences stay in a core's cache


def _scores(ref: np.ndarray, cur: np.ndarray, angles: np.ndarray,
            views: RotatedViews | None = None, keep: bool = False) -> np.ndarray:
    """Squared mismatch of the rotated reference and the current view, as a fraction of
    the current view's area (0: identical; ~0.01 from pixelisation; a wrong pose: 0.3+).
    `views`: `ref`'s RotatedViews (`keep`: its stack of these angles kept). `BLOCK`
    angles per array operation, into one reused buffer; each row's sum is numpy's pairwise
    sum over that view's pixels, so every score has the bits of summing that view's
    squared differences alone."""
    area = max(float(cur.sum()), 1e-9)
    n = len(angles)
    out = np.empty(n)
    buf = np.empty((min(BLOCK, n), *cur.shape), np.result_type(ref, cur))
    kept = views.stack(angles, keep) if views is not None and keep else None
    for i in range(0, n, BLOCK):
        b = buf[:min(BLOCK, n - i)]
        if kept is not None:
            np.subtract(kept[i:i + len(b)], cur, out=b)
        else:  # warped into the buffer (the same values as a stack of the warps)
            for j in range(len(b)):
                _warp_into(ref, float(angles[i + j]), b[j], views)
            np.subtract(b, cur, out=b)
        np.multiply(b, b, out=b)
        out[i:i + len(b)] = b.reshape(len(b), -1).sum(axis=1)
    return out / area


def _warp_into(ref: np.ndarray, angle: float, row: np.ndarray,
               views: RotatedViews | None) -> None:
    """row[:] = rotate_view(ref, angle), from `views` where it holds that angle."""
    held = views.views.get(angle) if views is not None else None
    if held is not None:
        row[...] = held
    elif row.dtype == ref.dtype:
        rotate_view(ref, angle, row)
    else:
        row[...] = rotate_view(ref, angle)


def match_rotation(ref: np.ndarray, cur: np.ndarray, prior: float | None = None,
                   cfg: PerceptionConfig | None = None, views: RotatedViews | None = None
                   ) -> tuple[float, float, int]:
    """Rotation (rad, in (-pi, pi]) that maps the view `ref` onto `cur`, its score and the
    number of near-equal (symmetric) minima found by the coarse search (`views`: `ref`'s
    RotatedViews, if kept)."""
    cfg = cfg or PerceptionConfig()
    step = math.radians(cfg.coarse_step_deg)
    angles = np.arange(-math.pi, math.pi, step)
    s = _scores(ref, cur, angles, views, keep=True)
    # local minima of the circular score curve, and those as good as the best
    is_min = (s <= np.roll(s, 1)) & (s <= np.roll(s, -1))
    cand = np.flatnonzero(is_min)
    best = s[cand].min()
    near = cand[s[cand] <= best + cfg.symmetry_tol]
    if prior is None:
        pick = near[np.argmin(s[near])]
    else:
        pick = near[np.argmin(np.abs(wrap(angles[near] - prior)))]
    a = refine_rotation(ref, cur, float(angles[pick]), step, cfg, views, keep_first=True)
    return float(wrap(a)), float(_scores(ref, cur, np.array([a]), views)[0]), int(len(near))


def refine_rotation(ref: np.ndarray, cur: np.ndarray, a: float, width: float,
                    cfg: PerceptionConfig, views: RotatedViews | None = None,
                    keep_first: bool = False) -> float:
    """The score minimum within `width` rad of `a`, by the finer steps of `fine_steps_deg`
    (each with a parabola through the minimum and its neighbours); `keep_first`: `a` is a
    coarse angle, so the first step's angles recur in later frames and their views are
    kept in `views`."""
    for level, fine in enumerate(cfg.fine_steps_deg):
        f = math.radians(fine)
        trial = a + np.arange(-width, width + f / 2, f)
        ts = _scores(ref, cur, trial, views, keep=keep_first and level == 0)
        i = int(np.argmin(ts))
        if 0 < i < len(ts) - 1:
            den = ts[i - 1] - 2 * ts[i] + ts[i + 1]
            off = 0.5 * (ts[i - 1] - ts[i + 1]) / den if den > 0 else 0.0
            a = float(trial[i] + np.clip(off, -0.5, 0.5) * f)
        else:
            a = float(trial[i])
        width = f
    return a


def symmetry_order(view: np.ndarray, cfg: PerceptionConfig | None = None) -> int:
    """Rotational symmetry of a top-down view: 0 for continuous symmetry (a disc: its
    orientation cannot be seen in a mask), else the largest order n <= max_order whose
    rotations by 2 pi k / n all map the view onto itself within `symmetry_tol` (hexagon
    6, equilateral triangle 3, rectangle 2, no symmetry 1)."""
    cfg = cfg or PerceptionConfig()
    every = np.radians(np.arange(cfg.coarse_step_deg, 360.0, cfg.coarse_step_deg))
    if _scores(view, view, every).max() <= cfg.continuous_tol:
        return 0
    for n in range(cfg.max_order, 1, -1):
        if _scores(view, view, 2 * np.pi * np.arange(1, n) / n).max() <= cfg.symmetry_tol:
            return n
    return 1

"""The object's orientation from top-down views: a view matched against the first one over
rotations (coarse to fine), and the rotational symmetry order of a view."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pushaff.core.geometry import wrap
from pushaff.perception.config import PerceptionConfig


def rotate_view(view: np.ndarray, angle: float, out: np.ndarray | None = None,
                corner: tuple[int, int] = (0, 0),
                shape: tuple[int, ...] | None = None) -> np.ndarray:
    """The view rotated counter-clockwise (world frame, row 0 = largest y) by `angle` rad
    about its centre; into `out` (an array of the view's type) where given; `corner`
    (row, col) and `shape` (`out`'s, by default the view's): that part of it only."""
    size = view.shape[0]
    c = (size - 1) / 2.0
    m = cv2.getRotationMatrix2D((c, c), math.degrees(angle), 1.0)
    m[0, 2] -= corner[1]  # m maps the view onto the output: its pixel (x, y) is the
    m[1, 2] -= corner[0]  # full output's (x + col, y + row)
    h, w = (out.shape if out is not None else shape or view.shape)[:2]
    return cv2.warpAffine(view, m, (w, h), dst=out, flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


class RotatedViews:
    """`rotate_view(ref, a)` for a fixed reference view, kept for up to `limit` angles: the
    coarse search's angles are the same every frame (~90 of a frame's 120 warps for an
    asymmetric object), and so are the first fine step's around each coarse angle and,
    for a symmetric object's copies, around whole multiples of that step
    (`refine_rotation`'s `on_grid`). The later fine steps' angles follow the frame, so
    `_scores` warps them straight into its buffer and keeps none."""

    def __init__(self, ref: np.ndarray, limit: int = 512, stacks: int = 32) -> None:
        self.ref, self.limit, self.max_stacks = ref, limit, stacks
        self.reach = reach(ref)  # the rotations' support (`support`)
        self.views: dict[float, np.ndarray] = {}
        # the coarse search's angles, stacked, and the first fine step's around the coarse
        # angles it picked (up to `stacks` of them)
        self.stacks: dict[bytes, np.ndarray] = {}
        self.last_support: tuple[np.ndarray, tuple[slice, slice]] | None = None

    def __call__(self, angle: float) -> np.ndarray:
        v = self.views.get(angle)
        if v is None:
            v = rotate_view(self.ref, angle)
            if len(self.views) < self.limit:
                self.views[angle] = v
        return v

    def stack(self, angles: np.ndarray) -> np.ndarray | None:
        """(len(angles), size, size): the views at `angles`, kept for the next call with
        the same angles; None where no stack of them is kept and there is no room for one
        (`_scores` then takes the views one by one, each kept)."""
        key = np.asarray(angles, float).tobytes()
        out = self.stacks.get(key)
        if out is None and len(self.stacks) < self.max_stacks:
            out = self.stacks[key] = np.stack([self(float(a)) for a in angles])
        return out


BLOCK = 8  # views per array operation: their differences stay in a core's cache


def reach(view: np.ndarray) -> int:
    """Pixels from the view's centre that hold its rotations at any angle: its farthest
    non-zero pixel's distance, and the bilinear spread (sqrt 2) rounded up."""
    rows, cols = np.nonzero(view)
    if not len(rows):
        return 0
    c = (view.shape[0] - 1) / 2.0
    return int(math.ceil(math.sqrt(float(np.max((rows - c) ** 2 + (cols - c) ** 2))) + 1.5))


def support(ref: np.ndarray, cur: np.ndarray, views: RotatedViews | None) -> tuple[slice, slice]:
    """Rows and columns outside which `cur` and every rotation of `ref` are zero: a
    score need only sum over them (about half of a 100 x 100 view for the hexagon).
    `views` keeps the last one: a frame's searches score the same `cur` many times."""
    if views is not None and views.last_support is not None and views.last_support[0] is cur:
        return views.last_support[1]
    size = cur.shape[0]
    r = views.reach if views is not None else reach(ref)
    c = (size - 1) / 2.0
    lo, hi = max(int(math.floor(c - r)), 0), min(int(math.ceil(c + r)) + 1, size)
    rows, cols = np.flatnonzero(cur.any(1)), np.flatnonzero(cur.any(0))
    box = (slice(lo, hi), slice(lo, hi))
    if len(rows):
        box = (slice(min(lo, int(rows[0])), max(hi, int(rows[-1]) + 1)),
               slice(min(lo, int(cols[0])), max(hi, int(cols[-1]) + 1)))
    if views is not None:
        views.last_support = (cur, box)
    return box


def _scores(ref: np.ndarray, cur: np.ndarray, angles: np.ndarray,
            views: RotatedViews | None = None, keep: bool = False) -> np.ndarray:
    """Squared mismatch of the rotated reference and the current view, as a fraction of
    the current view's area (0: identical; ~0.01 from pixelisation; a wrong pose: 0.3+),
    summed over the pixels where either can be non-zero (`support`). `views`: `ref`'s
    RotatedViews (`keep`: these angles' views kept there, as a stack while there is room).
    `BLOCK` angles per array operation, into one reused buffer."""
    area = max(float(cur.sum()), 1e-9)
    n = len(angles)
    out = np.empty(n)
    rs, cs = support(ref, cur, views)
    part = cur[rs, cs]
    buf = np.empty((min(BLOCK, n), *part.shape), np.result_type(ref, cur))
    kept = views.stack(angles) if views is not None and keep else None
    store = views if keep and kept is None else None
    for i in range(0, n, BLOCK):
        b = buf[:min(BLOCK, n - i)]
        if kept is not None:
            np.subtract(kept[i:i + len(b), rs, cs], part, out=b)
        else:  # warped into the buffer (the same values as a stack of the warps)
            for j in range(len(b)):
                _warp_into(ref, float(angles[i + j]), b[j], views, rs, cs, store)
            np.subtract(b, part, out=b)
        np.multiply(b, b, out=b)
        out[i:i + len(b)] = b.reshape(len(b), -1).sum(axis=1)
    return out / area


def _warp_into(ref: np.ndarray, angle: float, row: np.ndarray, views: RotatedViews | None,
               rs: slice, cs: slice, store: RotatedViews | None = None) -> None:
    """row[:] = rotate_view(ref, angle)[rs, cs], from `views` where it holds that angle;
    `store`: the RotatedViews that keeps it (the whole view) where it does not and has
    room."""
    held = views.views.get(angle) if views is not None else None
    if held is None and store is not None and len(store.views) < store.limit:
        held = store(angle)
    if held is not None:
        row[...] = held[rs, cs]
    elif row.dtype == ref.dtype:
        rotate_view(ref, angle, row, (rs.start, cs.start))
    else:
        row[...] = rotate_view(ref, angle, None, (rs.start, cs.start), row.shape)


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
                    keep_first: bool = False, on_grid: int = 0) -> float:
    """The score minimum within `width` rad of `a`, by the finer steps of `fine_steps_deg`
    (each with a parabola through the minimum and its neighbours); `keep_first`: `a` is a
    coarse angle, so the first step's angles recur in later frames and their views are
    kept in `views`; `on_grid`: the first that many steps' angles are whole multiples of
    the step around `a` (the nearest one in the middle, so within the width less half a
    step of `a`), which recur in later frames too and are kept."""
    for level, fine in enumerate(cfg.fine_steps_deg):
        f = math.radians(fine)
        grid = level < on_grid
        if grid:
            n = int(round(width / f))
            trial = (round(a / f) + np.arange(-n, n + 1)) * f
        else:
            trial = a + np.arange(-width, width + f / 2, f)
        ts = _scores(ref, cur, trial, views, keep=grid or (keep_first and level == 0))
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

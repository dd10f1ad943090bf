"""The part of a frame the segmentation net runs on: a window around where the object
was (or is predicted), and whether the object lies well inside it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pushaff.perception.config import PerceptionConfig

Window = tuple[int, int, int, int]  # (row0, row1, col0, col1) of a part of a frame

# px beyond the margins of a segmentation window: the object moves and turns between frames
# (a frame during a push comes with no prediction of where). Measured over 30 trials
# (rig=sim, ana, EKF; tri1, butter, hex): with no slack 58 frames fell back to the whole
# frame; with 8 px and a second window (Perception._segment_cnn) none did, and 41 of 474
# needed the second window
WINDOW_SLACK = 8


def crop_window(box: Window | None, shape_hw: tuple[int, ...],
                cfg: PerceptionConfig) -> Window | None:
    """(row0, row1, col0, col1) of the square window centred on `box` that holds it,
    `cfg.crop_margin` and `WINDOW_SLACK` around it, its side a multiple of 8 and at most
    `cfg.crop` (the net's work grows with its area), its corner on a multiple of 4 (the
    segmentation U-Net's two poolings see the same pixel grid as in the whole frame),
    inside the frame; None without a box or crop, or where the box and its margin do not
    fit."""
    if box is None or not cfg.crop or cfg.crop >= min(shape_hw):
        return None
    m = int(cfg.crop_margin)
    r0, r1, c0, c1 = box
    need = max(r1 - r0, c1 - c0) + 2 * m
    size = min(-(-(need + WINDOW_SLACK) // 8) * 8, cfg.crop)
    if need > cfg.crop:
        return None
    corner = []
    for lo, hi, n in ((r0, r1, shape_hw[0]), (c0, c1, shape_hw[1])):
        start = int(round(((lo + hi) / 2 - size / 2) / 4)) * 4
        corner.append(min(max(start, 0), (n - size) // 4 * 4))
    (a, b) = corner
    return a, a + size, b, b + size


def mask_box(mask: np.ndarray) -> Window | None:
    """(row0, row1, col0, col1) of a mask's pixels; None for an empty one."""
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if not len(rows):
        return None
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def moved_box(box: Window, shift_px: np.ndarray) -> Window:
    """`box` (row0, row1, col0, col1) moved by `shift_px` (col, row), rounded."""
    r0, r1, c0, c1 = box
    dr, dc = int(round(float(shift_px[1]))), int(round(float(shift_px[0])))
    return r0 + dr, r1 + dr, c0 + dc, c1 + dc


def inside_window(mask: np.ndarray, win: Window, shape_hw: tuple[int, ...],
                  margin: int) -> bool:
    """Whether the mask keeps `margin` pixels from every window edge that is not the
    frame's own edge (an object reaching closer may go on outside the window)."""
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    if not len(rows):
        return False
    r0, r1, c0, c1 = win
    return ((r0 == 0 or rows[0] >= r0 + margin) and (r1 == shape_hw[0] or rows[-1] < r1 - margin)
            and (c0 == 0 or cols[0] >= c0 + margin)
            and (c1 == shape_hw[1] or cols[-1] < c1 - margin))

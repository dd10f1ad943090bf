"""Push-Net's candidate pushes: the end a random pixel inside the mask shrunk to 0.9x about
the image centre, the start a random pixel in the ring between the mask scaled 1.4x and
2.0x, off the object (pixels, centred frame of `pushaff.planning.pushnet.images`)."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from pushaff.planning.pushnet.images import CENTRE, H, W


def _scaled(mask: np.ndarray, s: float) -> np.ndarray:
    m = cv2.getRotationMatrix2D((float(CENTRE[0]), float(CENTRE[1])), 0.0, s)
    return cv2.warpAffine(mask.astype(np.uint8), m, (W, H), flags=cv2.INTER_NEAREST) > 0


def regions(mask: np.ndarray, inner: float = 0.9, ring: tuple[float, float] = (1.4, 2.0),
            pusher_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(pixels where a push may end, pixels where it may start), each (n, 2) (col, row).
    Starts keep `pusher_px` pixels off the object (dilated mask)."""
    mask = np.asarray(mask, bool)
    ends = _scaled(mask, inner) & mask
    k = np.ones((2 * pusher_px + 1, 2 * pusher_px + 1), np.uint8)
    near = cv2.dilate(mask.astype(np.uint8), k) > 0
    starts = _scaled(mask, ring[1]) & ~_scaled(mask, ring[0]) & ~near
    if not ends.any():
        ends = mask
    to_px = lambda m: np.argwhere(m)[:, ::-1].astype(float)  # noqa: E731
    return to_px(ends), to_px(starts)


def sample_pushes(mask: np.ndarray, n: int, rng: np.random.Generator, **kw: Any
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends): n pixel pairs (n, 2) each; ValueError for a mask with no room."""
    ends, starts = regions(mask, **kw)
    if len(ends) == 0 or len(starts) == 0:
        raise ValueError(f"pushnet sampler: empty mask or no start ring ({mask.sum()} px)")
    return (starts[rng.integers(len(starts), size=n)], ends[rng.integers(len(ends), size=n)])

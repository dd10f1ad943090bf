"""Push-Net's image frame: a 106 x 128 binary top-down mask of the object, re-centred on its
centroid every frame, at 0.3 m / 42.4 px (about 7.1 mm per pixel) unless `res` (m per
pixel, `planner.px_size`) says otherwise. Image axes: column = -y_world, row = -x_world (a
true top-down view: x up, y left, counter-clockwise positive). Pixels are (column, row)
floats, the centre (W/2, H/2) is the object's area centroid.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from pushaff.core.geometry import to_world
from pushaff.objects.shape import Shape

H, W = 106, 128
RES = 0.3 / 42.4  # m per pixel
CENTRE = np.array([W / 2.0, H / 2.0])  # (column, row) of the centroid


def centroid_world(shape: Shape, pose: npt.ArrayLike) -> np.ndarray:
    """World position of the outline's area centroid at `pose`."""
    return to_world(np.asarray(pose, float), np.asarray(shape.centroid, float)[None])[0]


def world_to_px(xy: npt.ArrayLike, centre_world: npt.ArrayLike, res: float = RES
                ) -> np.ndarray:
    """World points (..., 2) -> pixels (column, row) of the image centred at `centre_world`."""
    d = np.asarray(xy, float) - np.asarray(centre_world, float)
    return np.stack([CENTRE[0] - d[..., 1] / res, CENTRE[1] - d[..., 0] / res], -1)


def px_to_world(px: npt.ArrayLike, centre_world: npt.ArrayLike, res: float = RES
                ) -> np.ndarray:
    px = np.asarray(px, float)
    return np.stack([(CENTRE[1] - px[..., 1]) * res, (CENTRE[0] - px[..., 0]) * res],
                    -1) + np.asarray(centre_world, float)


def mask_of(shape: Shape, pose: npt.ArrayLike, res: float = RES) -> tuple[np.ndarray, np.ndarray]:
    """(the centred (H, W) bool mask of `shape` at `pose`, the centroid in world metres)."""
    c = centroid_world(shape, pose)
    px = world_to_px(to_world(np.asarray(pose, float), shape.outline), c, res)
    img = np.zeros((H, W), np.uint8)
    cv2.fillPoly(img, [np.round(px * 8).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=3)
    return img.astype(bool), c


def mask_from_view(view: np.ndarray, extent: float, res: float = RES) -> np.ndarray:
    """Push-Net's centred (H, W) bool mask from a top-down view centred on the object's
    centroid (perception's: (size, size) soft mask covering `extent` m, row 0 the largest
    world y, columns along world x): the view resampled at this frame's pixels, outside it
    empty, thresholded at 0.5."""
    size = view.shape[0]
    px = extent / size
    cols, rows = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    d = px_to_world(np.stack([cols, rows], -1), np.zeros(2), res)  # world offsets (H, W, 2)
    u = ((d[..., 0] + extent / 2) / px - 0.5).astype(np.float32)  # view column (x)
    v = ((extent / 2 - d[..., 1]) / px - 0.5).astype(np.float32)  # view row (-y)
    out = cv2.remap(np.asarray(view, np.float32), u, v, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
    return out >= 0.5


def goal_image(mask: np.ndarray, dtheta: float, dxy_world: np.ndarray, res: float = RES
               ) -> np.ndarray:
    """The sub-goal image: `mask` rotated by `dtheta` (rad, counter-clockwise) about the
    image centre, then shifted by the world displacement `dxy_world` (m)."""
    m = cv2.getRotationMatrix2D((float(CENTRE[0]), float(CENTRE[1])), math.degrees(dtheta), 1.0)
    m[0, 2] -= float(dxy_world[1]) / res
    m[1, 2] -= float(dxy_world[0]) / res
    out = cv2.warpAffine(mask.astype(np.float32), m, (W, H), flags=cv2.INTER_LINEAR)
    return out > 0.5


def action_vector(start_px: npt.ArrayLike, end_px: npt.ArrayLike) -> np.ndarray:
    """The network's action input [sx/W, sy/H, ex/W, ey/H] (..., 4)."""
    s, e = np.asarray(start_px, float), np.asarray(end_px, float)
    return np.concatenate([s / (W, H), e / (W, H)], -1).astype(np.float32)


def com_label(shape: Shape, pose: npt.ArrayLike, com: npt.ArrayLike,
              centre_world: npt.ArrayLike) -> np.ndarray:
    """The COM in normalised pixels (column / W, row / H) of the image centred there."""
    cw = to_world(np.asarray(pose, float), np.asarray(com, float)[None])[0]
    return (world_to_px(cw, centre_world) / (W, H)).astype(np.float32)

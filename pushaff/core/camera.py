"""The pinhole camera model every user shares: the sim's camera, perception and the video.

A camera is its intrinsics K (3, 3) and its pose `camera_T_world` (4, 4) in the world, in
the OpenCV convention (x right, y down, z along the view); pixel (u, v) = (column, row),
with integer coordinates at pixel centres. Depth is metres along the optical axis.
"""

from __future__ import annotations

import math

import numpy as np

# OpenGL's eye axes (x right, y up, z backwards) to OpenCV's, and back: its own inverse
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
IN_FRONT = 1e-6  # m: a point nearer the camera plane than this counts as behind it


def intrinsics(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """K of focal lengths and principal point, all in pixels."""
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])


def focal_from_fov(height: int, fov_deg: float) -> float:
    """Focal length (pixels) of an image `height` pixels tall seeing `fov_deg` vertically."""
    return (height / 2) / math.tan(math.radians(fov_deg) / 2)


def linear_depth(zbuf: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metres along the optical axis of an OpenGL depth buffer in [0, 1]."""
    return far * near / (far - (far - near) * zbuf)


def pixel_rays(uv: np.ndarray, K: np.ndarray, cam_T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), directions (N, 3)) in the world of pixels (N, 2) = (col, row)."""
    uv = np.asarray(uv, float)
    d_cam = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1],
                      np.ones(len(uv))], axis=-1)
    return cam_T[:3, 3], d_cam @ cam_T[:3, :3].T


def backproject(uv: np.ndarray, z: np.ndarray, K: np.ndarray, cam_T: np.ndarray) -> np.ndarray:
    """World points (N, 3) of pixels (N, 2) at optical-axis depths z (N,)."""
    o, d = pixel_rays(uv, K, cam_T)
    return o + d * np.asarray(z, float)[:, None]


def plane_points(uv: np.ndarray, height: float, K: np.ndarray, cam_T: np.ndarray) -> np.ndarray:
    """World xy (N, 2) where the rays of pixels (N, 2) meet the plane z = height."""
    o, d = pixel_rays(uv, K, cam_T)
    t = (height - o[2]) / d[:, 2]
    return (o + d * t[:, None])[:, :2]


def camera_points(xyz: np.ndarray, cam_T: np.ndarray) -> np.ndarray:
    """World points (N, 3) in the camera frame."""
    world_T_cam = np.linalg.inv(cam_T)
    return np.asarray(xyz, float) @ world_T_cam[:3, :3].T + world_T_cam[:3, 3]


def pinhole(p: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of camera-frame points (N, 3)."""
    return np.stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2],
                     K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]], axis=-1)


def project(xyz: np.ndarray, K: np.ndarray, cam_T: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) = (col, row) of world points (N, 3)."""
    return pinhole(camera_points(xyz, cam_T), K)


def project_in_front(xyz: np.ndarray, K: np.ndarray, cam_T: np.ndarray) -> np.ndarray | None:
    """`project`, or None if any point is not in front of the camera (a drawing of it would
    wrap through infinity)."""
    p = camera_points(xyz, cam_T)
    if (p[:, 2] <= IN_FRONT).any():
        return None
    return pinhole(p, K)

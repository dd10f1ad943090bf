"""Perception's settings (`PerceptionConfig`, the perception group's fields), its error,
and what it reads of a rig's frame."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, cast

from pushaff.core.errors import ConfigError, UserError, require


class Frame(Protocol):
    """What perception reads of a rig's frame (pushaff.rig.base.Observation): arrays, each
    None on a rig without a camera (or, `mask`, without ground truth); `segment` refuses a
    frame without its colour image, and the others are needed as the frame is read."""

    rgb: Any
    depth: Any
    mask: Any
    camera_K: Any
    camera_T_world: Any


class PerceptionError(UserError):
    """A frame perception cannot use (no object, bad depth); the message says why."""


@dataclass
class PerceptionConfig:
    size: int = 100  # pixels of the top-down view (the shape-encoding size)
    extent: float = 0.2  # m covered by the top-down view
    min_pixels: int = 20  # fewer mask pixels than this: no object in the frame
    mask_threshold: float = 0.5  # segmentation probability -> mask
    depth_range: tuple[float, float] = (0.2, 5.0)  # m of plausible depths (units check)
    coarse_step_deg: float = 4.0
    fine_steps_deg: tuple[float, ...] = (1.0, 0.25, 0.05)
    symmetry_tol: float = 0.05  # minima within best + tol (area fraction) are symmetric
    continuous_tol: float = 0.035  # a first view matching itself this well at every angle
    # has continuous symmetry (a disc: 0.014 from pixelisation; an octagon 0.075, hex 0.14)
    max_order: int = 12  # highest discrete symmetry order looked for
    crop: int = 0  # px: segment a window of at most crop x crop around the last frame's
    # mask (the object and `crop_margin` around it inside; else the whole frame); 0: whole
    # frames
    crop_margin: int = 12
    simplify_px: float = 0.7  # polygon approximation tolerance of the outline, pixels
    pos_std: float = 0.0005  # m, rad: the observation noise the EKF assumes for perceived
    rot_std_deg: float = 0.5  # poses (measured: 0.2 mm, 0.2 deg median; tails larger)
    track_every: float = 0.01  # m of pusher travel between frames taken during a push of
    # a symmetric object, so the orientation is followed in steps below the symmetry
    # angle (0: off; only the frame after each push); at most this, and less where
    track_spin_deg: float = 40.0  # a spin at this rate (degrees per cm of travel; the
    # fastest measured, docs/results/robustness.md) would turn it by more than a third of its
    # symmetry angle between frames (hexagon: 5 mm)

    def __post_init__(self) -> None:
        # from the config these come as lists
        self.depth_range = cast("tuple[float, float]", tuple(float(v) for v in self.depth_range))
        self.fine_steps_deg = tuple(float(v) for v in self.fine_steps_deg)
        require(self, "perception", non_negative=("crop", "crop_margin"))
        require(self, "perception", positive=("size", "extent", "min_pixels",
                                              "coarse_step_deg", "pos_std", "rot_std_deg",
                                              "track_spin_deg"),
                non_negative=("symmetry_tol", "simplify_px", "track_every",
                                                "continuous_tol", "max_order"))
        if self.size < 16:
            raise ConfigError(f"perception.size={self.size}: at least 16 pixels")

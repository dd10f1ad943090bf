"""Perception: RGB-D frame + calibration -> object mask, position, orientation, shape.

The perceived object frame. An unknown object has no outline frame of its own, so
perception defines one at the first frame of an episode: its origin is the area centroid
of the object's top face (from the mask and depth), its axes are the world axes at that
frame. Later frames give the centroid again (position) and the rotation of the current
top-down view against the first one (orientation relative to the first frame). The
outline and normals (the shape encoding) are computed once, at the first frame, in this
frame.

Geometry. The camera is calibrated (K, camera_T_world: the model of `pushaff.core.camera`, as
`pushaff.sim.SimWorld.camera`). The object's top face is a plane z = h, h from the median
depth of the mask; the 100x100 object-centric top-down view is that plane resampled on a
grid of `extent` metres around the centroid (row 0 is the largest y, as
`pushaff.objects.shape.rasterise`): the mask is sampled bilinearly, so the view is a soft mask
with sub-pixel edges.

Orientation. The current view is compared with the first view rotated by candidate angles
(mean squared difference of the soft masks): every `coarse_step_deg` over the full circle,
then finer steps around the chosen minimum. A symmetric object (the hexagon: every 60
degrees) has several minima of almost equal score (measured on the dataset: symmetric copies
within 0.005 of the best, as a fraction of the object's area, other minima 0.28 and more);
all minima within `symmetry_tol` of the best are kept and the one nearest the prior (the
previous estimate or the EKF's prediction) wins, so the estimate follows the object
continuously instead of jumping between symmetric poses. The first view's symmetry order
is detected (`symmetry_order`); with continuous symmetry (a disc) the orientation is
unobservable and is not measured at all.
"""

from __future__ import annotations

import functools
import inspect
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import MISSING, dataclass, field, fields
from typing import TYPE_CHECKING, Any, TypeVar, cast

import cv2
import numpy as np
import numpy.typing as npt

from pushaff.core.camera import backproject, plane_points, project
from pushaff.core.geometry import wrap
from pushaff.objects.polygon import ShapeError
from pushaff.objects.shape import Shape
from pushaff.perception.config import Frame, PerceptionConfig, PerceptionError
from pushaff.perception.orientation import (
    RotatedViews,
    match_rotation,
    refine_rotation,
    symmetry_order,
)
from pushaff.perception.window import Window, crop_window, inside_window, mask_box, moved_box

if TYPE_CHECKING:
    from omegaconf import DictConfig

    from pushaff.perception.nets import VisionNet

# how many fine steps of a symmetric object's copies are searched on whole multiples of
# the step, whose views recur from frame to frame and are kept (RotatedViews): the first
# step's (1 degree) recur in about 8 of 9; the next one's (0.25 degrees) in about half,
# which gains less than keeping their whole views costs
GRID_STEPS = 1

# (rgb, depth[, window=]) -> (H, W) object probability: SegmentationNet.predict
Segmenter = Callable[..., np.ndarray]
# (size, size, 3) shape-CNN inputs -> (size, size, 3) outline, normal x, normal y
ShapeCNN = Callable[[np.ndarray], np.ndarray]


# ---- views -----------------------------------------------------------------------------
def view_grid(centre: Sequence[float] | np.ndarray, size: int,
              extent: float) -> tuple[np.ndarray, np.ndarray]:
    """World x, y (size, size) of the top-down view's pixel centres around `centre`."""
    px = extent / size
    coords = (np.arange(size) + 0.5) * px - extent / 2
    gx, gy = np.meshgrid(coords, coords[::-1])
    return gx + centre[0], gy + centre[1]


def check_rgb(rgb: npt.ArrayLike) -> np.ndarray:
    """The colour image as (H, W, 3) uint8 0..255, or PerceptionError naming its dtype and
    range: a float 0..1 image would read as almost black, and segment as one whole-image
    mask (a pose about 10 cm off) instead of failing."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PerceptionError(f"colour image of shape {rgb.shape}: perception needs (H, W, 3) "
                              "uint8 RGB")
    if rgb.dtype != np.uint8:
        lo, hi = (float(np.nanmin(rgb)), float(np.nanmax(rgb))) if rgb.size else (0.0, 0.0)
        hint = ("(rgb * 255).round().astype(np.uint8)" if hi <= 1.0 else
                "rgb.astype(np.uint8)" if lo >= 0 and hi <= 255 else "uint8 0..255 values")
        raise PerceptionError(f"colour image is {rgb.dtype} with values {lo:.3g}..{hi:.3g}; "
                              f"perception needs uint8 0..255 RGB (convert with {hint})")
    return rgb


def check_frame(depth: np.ndarray, shape_hw: tuple[int, int], cfg: PerceptionConfig) -> None:
    if depth is None:
        raise PerceptionError("no depth image: perception needs RGB-D frames")
    if depth.shape != tuple(shape_hw):
        raise PerceptionError(f"depth image of size {depth.shape} does not match the colour "
                              f"image {tuple(shape_hw)}")
    valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size == 0:
        raise PerceptionError("depth image has no valid pixels")
    med = float(np.median(valid))
    lo, hi = cfg.depth_range
    if not lo <= med <= hi:
        hint = " (millimetres? depth must be in metres)" if med > hi else ""
        raise PerceptionError(f"median depth {med:.3g} outside the plausible range "
                              f"{lo}-{hi} m{hint}")


def top_height(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, cam_T: np.ndarray) -> float:
    """World z of the object's top face: median over mask pixels with valid depth."""
    rows, cols = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    if len(rows) == 0:
        return 0.0  # no depth on the object (holes): assume a flat object on the table
    pts = backproject(np.stack([cols, rows], -1), depth[rows, cols], K, cam_T)
    return float(np.median(pts[:, 2]))


def mask_centroid(mask: np.ndarray, height: float, K: np.ndarray,
                  cam_T: np.ndarray) -> np.ndarray:
    """World xy of the mask's area centroid on the plane z = height."""
    rows, cols = np.nonzero(mask)
    return plane_points(np.stack([cols, rows], -1), height, K, cam_T).mean(axis=0)


def topdown_view(prob: np.ndarray, height: float, centre: Sequence[float] | np.ndarray,
                 K: np.ndarray, cam_T: np.ndarray, size: int = 100,
                 extent: float = 0.2) -> np.ndarray:
    """(size, size) float32 top-down view of the image-space map `prob` (mask or
    probability), resampled bilinearly on the plane z = height around `centre`."""
    gx, gy = view_grid(centre, size, extent)
    xyz = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, height)], -1)
    uv = project(xyz, K, cam_T).astype(np.float32).reshape(size, size, 2)
    return cv2.remap(np.asarray(prob, np.float32), uv[..., 0], uv[..., 1], cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


def locate(mask: np.ndarray, depth: np.ndarray, K: np.ndarray, cam_T: np.ndarray,
           size: int = 100,
           extent: float = 0.2) -> tuple[float, np.ndarray, np.ndarray]:
    """(top-face height, world xy of its centroid, top-down view around it) of a mask."""
    h = top_height(mask, depth, K, cam_T)
    centre = mask_centroid(mask, h, K, cam_T)
    return h, centre, topdown_view(mask.astype(np.float32), h, centre, K, cam_T, size, extent)


def encoding_inputs(view: np.ndarray, extent: float = 0.2, threshold: float = 0.5) -> np.ndarray:
    """(size, size, 3) float32 shape-CNN inputs mask, x, y (ENCODING_CHANNELS[:3]) of a
    top-down view, x and y in metres relative to the view centre (as rasterise)."""
    size = view.shape[0]
    gx, gy = view_grid((0.0, 0.0), size, extent)
    m = (view >= threshold).astype(np.float32)
    return np.stack([m, gx * m, gy * m], -1).astype(np.float32)


# ---- the outline from a shape encoding -------------------------------------------------
def shape_from_encoding(outline: np.ndarray, mask: np.ndarray | None = None,
                        extent: float = 0.2, name: str = "perceived", thickness: float = 0.0127,
                        simplify_px: float = 0.7) -> Shape:
    """A polygon Shape (metres, the view's frame) from the outline map of a shape encoding
    (and the view's mask, which fills the inside of an outline ring that is not closed)."""
    size = outline.shape[0]
    region = (outline >= 0.5)
    if mask is not None:
        region |= mask >= 0.5
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        raise PerceptionError("the shape encoding has no outline")
    c = max(contours, key=cv2.contourArea)
    c = cv2.approxPolyDP(c, simplify_px, True)[:, 0, :].astype(float)  # (V, 2) col, row
    if len(c) < 3:
        raise PerceptionError(f"the perceived outline is degenerate ({len(c)} vertices)")
    px = extent / size
    pts = np.stack([(c[:, 0] + 0.5) * px - extent / 2, extent / 2 - (c[:, 1] + 0.5) * px], -1)
    area = 0.5 * np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])
    if area < 0:
        pts = pts[::-1]
    try:
        return Shape(name, pts, thickness, source="perception")
    except ShapeError as e:
        raise PerceptionError(f"the perceived outline is not a simple polygon: {e}") from e


# ---- the perception object -------------------------------------------------------------
@dataclass
class Percept:
    """What one frame gives: mask, top-down view and the perceived pose."""

    mask: np.ndarray  # (H, W) bool
    view: np.ndarray  # (size, size) float32 soft top-down mask around `centre`
    centre: np.ndarray  # (2,) world xy of the top face's area centroid
    height: float  # world z of the top face
    theta: float  # rotation since the first frame, rad
    symmetric_minima: int = 1
    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (x, y, theta) world


_M = TypeVar("_M", bound=Callable[..., Any])


def timed(method: _M) -> _M:
    """Adds the method's wall time to the instance's `busy_ms` (the harness's perceive_ms
    column: pushaff.agent.episode), whether it returns or raises."""
    @functools.wraps(method)
    def run(self: Any, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return method(self, *args, **kwargs)
        finally:
            self.busy_ms = getattr(self, "busy_ms", 0.0) + (time.perf_counter() - t0) * 1e3
    return cast(_M, run)


class Perception:
    """mask -> pose of the perceived frame; the shape encoding at the first frame.

    segmenter: callable (rgb, depth) -> (H, W) object probability, or None to use the
    frame's ground-truth mask (simulation only). shape_net: callable (size, size, 3) shape-
    CNN inputs -> (size, size, 3) outline probability, normal x, normal y; or None: the
    outline is taken from the top-down mask itself.
    """

    def __init__(self, cfg: PerceptionConfig | None = None, segmenter: Segmenter | None = None,
                 shape_net: ShapeCNN | None = None) -> None:
        self.cfg = cfg or PerceptionConfig()
        self.segmenter, self.shape_net = segmenter, shape_net
        self.ref: Percept | None = None
        self.encoding: np.ndarray | None = None
        self.shape: Shape | None = None
        self.symmetries = 1  # equivalent orientations of the first view (hexagon: 6)
        self.order = 1  # its rotational symmetry order (0: continuous, symmetry_order)
        self.last_theta = 0.0  # the last orientation observed
        self.copy_angles = np.zeros(1)  # rotations mapping the first view onto itself
        self.busy_ms = 0.0  # time spent in reset() and observe(), over the object's life
        self.ref_views: RotatedViews | None = None  # the first view's, rotated
        # the last mask's rows and columns (row0, row1, col0, col1), and its pixel centroid
        # (col, row)
        self.last_box: Window | None = None
        self.last_px = np.zeros(2)

    def segment(self, obs: Frame, near: Sequence[float] | None = None) -> np.ndarray:
        """The object's mask in the frame; `near`: the world xy where the object is
        expected (an estimator's prediction), where the segmentation window goes."""
        if obs.rgb is None:
            raise PerceptionError("the frame has no colour image: is the rig rendering? "
                                  "(rig.render=true)")
        check_rgb(obs.rgb)
        check_frame(obs.depth, obs.rgb.shape[:2], self.cfg)
        if self.segmenter is None:
            if obs.mask is None:
                raise PerceptionError("no segmenter and no ground-truth mask in the frame")
            mask = np.asarray(obs.mask, bool)
        else:
            mask = self._segment_cnn(obs, near)
        n = int(mask.sum())
        if n < self.cfg.min_pixels:
            self.last_box = None
            raise PerceptionError(f"no object found: {n} mask pixels (< min_pixels="
                                  f"{self.cfg.min_pixels})")
        mask = largest_component(mask)
        self.last_box = mask_box(mask)
        rows, cols = np.nonzero(mask)
        self.last_px = np.array([cols.mean(), rows.mean()])
        return mask

    def _segment_cnn(self, obs: Frame, near: Sequence[float] | None = None) -> np.ndarray:
        """The segmenter's mask, of a window around the last frame's mask (moved to where
        `near` projects: a push moves the object by more than the window's margin) where
        the object lies well inside it; else of a window around the mask found there
        (an object that moved further than the margin); else of the whole frame."""
        segmenter = cast(Segmenter, self.segmenter)  # segment() calls this only with one
        box = self.last_box
        if box is not None and near is not None and self.ref is not None:
            to = project(np.array([[near[0], near[1], self.ref.height]]), obs.camera_K,
                         obs.camera_T_world)[0]
            box = moved_box(box, to - self.last_px)
        shape_hw, thr = obs.rgb.shape[:2], self.cfg.mask_threshold
        tried: list[Window] = []
        for _ in range(2):
            win = crop_window(box, shape_hw, self.cfg)
            if win is None or win in tried:
                break
            tried.append(win)
            mask = np.asarray(segmenter(obs.rgb, obs.depth, window=win)) >= thr
            if inside_window(mask, win, shape_hw, self.cfg.crop_margin):
                return mask
            box = mask_box(mask)
        return np.asarray(segmenter(obs.rgb, obs.depth)) >= thr

    def _percept(self, obs: Frame, near: Sequence[float] | None = None) -> Percept:
        c = self.cfg
        mask = self.segment(obs, near)
        h, centre, view = locate(mask, obs.depth, obs.camera_K, obs.camera_T_world, c.size,
                                 c.extent)
        return Percept(mask, view, centre, h, 0.0)

    @timed
    def reset(self, obs: Frame) -> Percept:
        """First frame of an episode: defines the perceived frame, computes the shape."""
        self.last_box = None  # a new episode: the whole frame first
        p = self._percept(obs)
        p.pose = np.array([*p.centre, 0.0])
        self.ref, self.last_theta = p, 0.0
        self.ref_views = RotatedViews(p.view)
        self.symmetries = match_rotation(p.view, p.view, 0.0, self.cfg, self.ref_views)[2]
        self.order = symmetry_order(p.view, self.cfg)
        self.copy_angles = self._copy_angles(p.view)
        inputs = encoding_inputs(p.view, self.cfg.extent)
        if self.shape_net is None:
            self.encoding = None
            outline = inputs[..., 0]
        else:
            self.encoding = np.asarray(self.shape_net(inputs), np.float32)
            outline = self.encoding[..., 0]
        self.shape = shape_from_encoding(outline, inputs[..., 0], self.cfg.extent,
                                         simplify_px=self.cfg.simplify_px)
        return p

    @property
    def frames_every(self) -> float:
        """m of pusher travel between frames during a push (0: none, not symmetric): the
        orientation is followed from frame to frame, which picks the right symmetric copy
        while the object turns by less than half the symmetry angle between frames."""
        c = self.cfg
        if self.symmetries <= 1 or c.track_every <= 0:
            return 0.0
        third = 360.0 / self.symmetries / 3.0
        return min(c.track_every, 0.01 * third / c.track_spin_deg)

    def _copy_angles(self, view: np.ndarray) -> np.ndarray:
        """The rotations (rad) that map the first view onto itself, one per symmetric copy
        (0 first; 2 pi k / order plus the view's own small asymmetry)."""
        n = self.order if self.order > 1 else 1
        step = math.radians(self.cfg.coarse_step_deg)
        views = self.ref_views if getattr(self.ref_views, "ref", None) is view else None
        return np.array([0.0] + [refine_rotation(view, view, 2 * math.pi * k / n, step, self.cfg,
                                                 views) for k in range(1, n)])

    def average_copies(self, view: np.ndarray, theta: float) -> float:
        """The orientation `theta` of a symmetric object averaged over its symmetric
        copies: each copy's score minimum (found near theta + its copy angle) is an
        estimate of theta from other edges of the outline, so their mean is less noisy.
        `theta`, the first copy's minimum, is its estimate. The others' minima lie up to
        3 degrees from theta + their angle (hexagon: median 1.2), so each is searched
        from the coarse step's width."""
        if self.ref is None:
            raise PerceptionError("average_copies() before reset(): call reset on the first "
                                  "frame")
        step = math.radians(self.cfg.coarse_step_deg)
        est = [theta] + [refine_rotation(self.ref.view, view, theta + c, step, self.cfg,
                                         self.ref_views, on_grid=GRID_STEPS) - c
                         for c in self.copy_angles[1:]]
        return float(wrap(theta + np.mean(wrap(np.array(est) - theta))))

    @property
    def rot_observable(self) -> bool:
        """Whether the orientation can be seen at all (not for continuous symmetry)."""
        return self.order != 0

    @timed
    def observe(self, obs: Frame, prior_theta: float | None = None, copies: bool = True,
                near: Sequence[float] | None = None) -> Percept:
        """Pose of the perceived frame in this frame; prior_theta (the predicted rotation
        since the first frame) picks among symmetric orientations, and with `copies` the
        orientation is averaged over them (`average_copies`); `near`: the predicted
        world xy of the object (`segment`). With continuous symmetry (`rot_observable`
        false) the orientation is the prior: nothing in the mask measures it."""
        if self.ref is None:
            raise PerceptionError("observe() before reset(): call reset on the first frame")
        p = self._percept(obs, near)
        prior = self.last_theta if prior_theta is None else prior_theta
        if not self.rot_observable:  # any angle matches: report the prior, not noise
            p.theta, p.symmetric_minima = float(wrap(prior)), 0
            p.pose = np.array([*p.centre, p.theta])
            self.last_theta = p.theta
            return p
        p.theta, _, p.symmetric_minima = match_rotation(self.ref.view, p.view, prior, self.cfg,
                                                        self.ref_views)
        if copies and len(self.copy_angles) > 1:
            p.theta = self.average_copies(p.view, p.theta)
        p.pose = np.array([*p.centre, p.theta])
        self.last_theta = p.theta
        return p



def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of a boolean mask (drops speckle)."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                          connectivity=8)
    if n <= 2:
        return mask.astype(bool)
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == k


def build_perception(name: str = "none", segmentation: str | None = None,
                     shape: str | None = None, runtime: str = "onnxruntime",
                     fine_tuned: Any = None, **fields: Any) -> Perception | None:
    """The `perception` group's target (conf/perception/*.yaml): name none | oracle | cnn;
    `segmentation` and `shape`: checkpoint paths (pushaff.perception.nets.save_net files) or
    null; `runtime`: what runs the nets, onnxruntime or torch (pushaff.perception.runtime);
    `fine_tuned`: the segmentation checkpoint per rig, which `segmentation` selects in
    conf/perception/cnn.yaml; the rest are PerceptionConfig fields. Its signature names
    them all, so a mistyped key fails when the config is composed (core.config)."""
    if name == "none":
        return None
    seg = _load(segmentation, "segmentation", runtime).predict if segmentation else None
    shp = _load(shape, "shape", runtime).predict if shape else None
    return Perception(PerceptionConfig(**fields), seg, shp)


def _signature_with_config_fields() -> inspect.Signature:
    """build_perception's own keywords and PerceptionConfig's fields, as keyword-only."""
    own = [q for q in inspect.signature(build_perception).parameters.values()
           if q.kind is not inspect.Parameter.VAR_KEYWORD]
    cfg_fields = [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY,
                                    default=f.default if f.default is not MISSING else None)
                  for f in fields(PerceptionConfig)]
    return inspect.Signature([*own, *cfg_fields])


build_perception.__signature__ = _signature_with_config_fields()  # type: ignore[attr-defined]


def make_perception(cfg: DictConfig | None) -> Perception | None:
    """Perception from a `perception` config node (None: none), built by its `_target_`."""
    from pushaff.core.config import build

    return None if cfg is None else build(cfg)


def _load(path: str, expected: str, runtime: str = "torch") -> VisionNet:
    from pushaff.core.paths import resolve_path
    from pushaff.perception.nets import load_net
    from pushaff.perception.runtime import use_runtime

    return use_runtime(load_net(resolve_path(str(path)), expected=expected), runtime)

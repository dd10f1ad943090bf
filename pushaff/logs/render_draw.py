"""Drawing one episode's frames (`Renderer`): the metric top-down view of the table, the
logged camera image beside it, and the caption band. Lines are drawn without
anti-aliasing at 1/16 px, so colours are exact and a pixel test finds things where the log
puts them."""

from __future__ import annotations

import math

import cv2
import numpy as np

from pushaff.core.geometry import interpolate_pose, pose_error
from pushaff.logs.render_log import LoggedEpisode, LogStep
from pushaff.logs.render_view import FrameSpec, WorldView, along, project, transform

# ---- colours (RGB), those of the log's scene --------------------------------------------
GOAL = (0, 204, 51)
TRUTH = (51, 102, 255)
TRUTH_FILL = (214, 224, 255)
ESTIMATE = (255, 153, 0)
PUSH = (255, 0, 77)
PUSHER = (128, 128, 128)
PUSHER_PATH = (150, 0, 200)
UNSCORED = (153, 153, 153)
BACKGROUND = (250, 250, 250)
GRID_MINOR, GRID_MAJOR = (234, 234, 234), (205, 205, 205)
BAND, TEXT, ALERT = (40, 40, 40), (255, 255, 255), (255, 80, 80)

PUSHER_DIAMETER = 0.0094  # m, the rigs' pusher
_SHIFT = 4  # cv2 sub-pixel bits: coordinates are drawn to 1/16 px
_ONE = 1 << _SHIFT


def _ipts(px: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(px) * _ONE).astype(np.int32).reshape(-1, 1, 2)


def _poly(img, px, color, thickness=2, closed=True):
    cv2.polylines(img, [_ipts(px)], closed, color, thickness, cv2.LINE_8, _SHIFT)


def _cross(img, p, color, r=6, thickness=2):
    p = np.asarray(p, float)
    for d in (np.array([r, 0.0]), np.array([0.0, r])):
        cv2.line(img, tuple(_ipts(p - d)[0, 0]), tuple(_ipts(p + d)[0, 0]), color,
                 thickness, cv2.LINE_8, _SHIFT)


def _disc(img, p, radius, color, border=None):
    c = tuple(_ipts(p)[0, 0])
    cv2.circle(img, c, int(round(radius * _ONE)), color, -1, cv2.LINE_8, _SHIFT)
    if border is not None:
        cv2.circle(img, c, int(round(radius * _ONE)), border, 1, cv2.LINE_8, _SHIFT)


def score_colors(scores) -> list[tuple[int, int, int]]:
    """Candidate costs (lower is better) from red (worst) to green (best), as the log."""
    s = np.asarray(scores, float).ravel()
    fin = s[np.isfinite(s)]
    lo, hi = (fin.min(), fin.max()) if fin.size else (0.0, 0.0)
    out = []
    for v in s:
        if not math.isfinite(v):
            out.append(UNSCORED)
            continue
        g = (hi - v) / (hi - lo) if hi > lo else 1.0
        out.append((int(round(255 * (1 - g))), int(round(255 * g)), 0))
    return out


class Renderer:
    """Draws the frames of one episode in a fixed view; `tile(spec)` is one RGB image of
    (size + band) x (size, or 2 size with the camera image beside the top-down view)."""

    def __init__(self, ep: LoggedEpisode, view: WorldView, camera: bool = True):
        self.ep, self.view, self.size = ep, view, view.size
        self.camera = camera and ep.has_camera
        self.band = band_height(self.size)
        self.width = self.size * (2 if self.camera else 1)
        self.font = max(0.3, 0.4 * self.size / 512)
        self.goal_px = view.to_px(transform(ep.outline, ep.goal))
        self._background = self._draw_background()
        self._band: np.ndarray | None = None

    def _draw_background(self) -> np.ndarray:
        n, v = self.size, self.view
        img = np.full((n, n, 3), BACKGROUND, np.uint8)
        span = n / v.scale
        minor = next((g for g in (0.01, 0.02, 0.05, 0.1, 0.2) if g * v.scale >= 10), 0.5)
        major = 5 * minor
        c = (n - 1) / 2
        for step, color in ((minor, GRID_MINOR), (major, GRID_MAJOR)):
            for k in range(int(math.floor((v.centre[0] - span) / step)),
                           int(math.ceil((v.centre[0] + span) / step)) + 1):
                u = int(round(c + (k * step - v.centre[0]) * v.scale))
                if 0 <= u < n:
                    img[:, u] = color
            for k in range(int(math.floor((v.centre[1] - span) / step)),
                           int(math.ceil((v.centre[1] + span) / step)) + 1):
                r = int(round(c - (k * step - v.centre[1]) * v.scale))
                if 0 <= r < n:
                    img[r, :] = color
        # scale bar: a major grid step where it fits, else a minor one
        bar = major if major * v.scale < 0.4 * n else minor
        x0, y0 = int(0.03 * n), int(0.96 * n)
        cv2.line(img, (x0, y0), (x0 + int(round(bar * v.scale)), y0), (60, 60, 60), 2)
        cv2.putText(img, f"{bar * 100:g} cm", (x0, y0 - 6), cv2.FONT_HERSHEY_SIMPLEX,
                    self.font, (60, 60, 60), 1, cv2.LINE_AA)
        return img

    # -- state at a frame --
    def _true_pose(self, spec: FrameSpec) -> np.ndarray | None:
        s = self.ep.steps[spec.step]
        if s.pose is None or not np.isfinite(s.pose).all():
            return None
        if spec.fraction is None or spec.step + 1 >= len(self.ep.steps):
            return s.pose
        nxt = self.ep.steps[spec.step + 1].pose
        if nxt is None or not np.isfinite(nxt).all():
            return s.pose
        return interpolate_pose(s.pose, nxt, spec.fraction)

    def caption(self, spec: FrameSpec) -> str:
        ep, s = self.ep, self.ep.steps[spec.step]
        done = sum(st.action is not None for st in ep.steps[:spec.step])
        n = ep.n_pushes
        if spec.fraction is None:
            parts = [f"step {done}/{n}"]
        else:
            parts = [f"push {done + 1}/{n}"]
        pose, tag = self._true_pose(spec), ""
        if pose is None:
            pose, tag = s.est_pose, "est "
        if pose is not None:
            pos, rot = pose_error(pose, ep.goal)
            parts.append(f"{tag}err {pos * 1e3:.1f} mm {rot:.1f} deg")
        if s.plan is not None and s.plan.plan_ms is not None and math.isfinite(s.plan.plan_ms):
            parts.append(f"plan {s.plan.plan_ms:.1f} ms")
        return "   ".join(parts)

    # -- drawing --
    def topdown(self, spec: FrameSpec) -> np.ndarray:
        ep, v = self.ep, self.view
        s = ep.steps[spec.step]
        img = self._background.copy()
        lw = 2 if self.size >= 256 else 1
        pose = self._true_pose(spec)
        px = None if pose is None else v.to_px(transform(ep.outline, pose))
        if px is not None:
            cv2.fillPoly(img, [_ipts(px)], TRUTH_FILL, cv2.LINE_8, _SHIFT)
        _poly(img, self.goal_px, GOAL, lw)
        _cross(img, v.to_px(ep.goal[:2]), GOAL, r=max(3, self.size / 80), thickness=lw)
        if px is not None:
            _poly(img, px, TRUTH, lw)
        est = s.est_outline
        if est is None and s.est_pose is not None:
            est = transform(ep.outline, s.est_pose)
        if est is not None:
            _poly(img, v.to_px(est), ESTIMATE, lw)
        if s.est_pose is not None:
            _cross(img, v.to_px(s.est_pose[:2]), ESTIMATE, r=max(3, self.size / 100),
                   thickness=lw)
        p = s.plan
        r_dot = max(2.5, self.size / 140)
        # the arrow under the candidates: the chosen one's dot marks the contact
        if p is not None and p.contact is not None and p.push is not None and np.isfinite(
                p.push).all() and np.hypot(*p.push) > 0:
            a, b = v.to_px(p.contact), v.to_px(p.contact + p.push)
            tip = min(0.35, 12 / max(1.0, float(np.hypot(*(b - a)))))
            cv2.arrowedLine(img, tuple(_ipts(a)[0, 0]), tuple(_ipts(b)[0, 0]), PUSH, lw,
                            cv2.LINE_8, _SHIFT, tip)
        if p is not None and p.candidates is not None and len(p.candidates):
            scores = p.candidate_scores
            if scores is None or len(scores) != len(p.candidates):
                scores = np.full(len(p.candidates), np.nan)
            for c, col in zip(v.to_px(p.candidates), score_colors(scores), strict=True):
                _disc(img, c, r_dot, col, border=(30, 30, 30))
        pusher = s.pusher
        if spec.fraction is not None and s.action is not None and len(s.action["path"]):
            pusher, done = along(s.action["path"], spec.fraction)
            _poly(img, v.to_px(done), PUSHER_PATH, lw, closed=False)
        if pusher is not None and np.isfinite(pusher).all():
            _disc(img, v.to_px(pusher[:2]), max(3.0, PUSHER_DIAMETER / 2 * v.scale), PUSHER,
                  border=(60, 60, 60))
        return img

    def _camera_step(self, spec: FrameSpec) -> LogStep | None:
        """The step whose image a frame shows: its own, else the last one before it."""
        for s in reversed(self.ep.steps[:spec.step + 1]):
            if s.rgb_msg is not None:
                return s
        return None

    def camera_affine(self, s: LogStep) -> np.ndarray:
        """(2, 3) image pixel -> panel pixel: the square of the image around the top-down
        view's region (its corners projected with the logged K and camera pose), or the
        whole image letterboxed where the image has no calibration."""
        n = self.size
        h, w = s.rgb().shape[:2]
        e0, f0, side = 0.0, 0.0, float(max(h, w))  # crop square, pixel-edge coordinates
        if s.K is not None and s.camera_T_world is not None:
            v = self.view
            half = (n - 1) / 2 / v.scale
            corners = np.array(v.centre) + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
            uv = project(corners, self.ep.thickness, s.K, s.camera_T_world)
            if uv is not None and np.isfinite(uv).all():
                lo, hi = uv.min(axis=0) + 0.5, uv.max(axis=0) + 0.5
                side = max(float((hi - lo).max()), 1.0)
                e0, f0 = (lo + hi) / 2 - side / 2
        else:  # centred
            e0, f0 = (w - side) / 2, (h - side) / 2
        k = n / side
        return np.array([[k, 0, (0.5 - e0) * k - 0.5], [0, k, (0.5 - f0) * k - 0.5]])

    def camera_panel(self, spec: FrameSpec) -> np.ndarray:
        ep, n = self.ep, self.size
        s = self._camera_step(spec)
        if s is None:
            return np.zeros((n, n, 3), np.uint8)
        M = self.camera_affine(s)
        out = cv2.warpAffine(s.rgb(), M, (n, n), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        if s.K is not None and s.camera_T_world is not None:
            lw = 2 if n >= 256 else 1
            outlines = [(transform(ep.outline, ep.goal), GOAL)]
            if s.pose is not None and np.isfinite(s.pose).all():  # the image's moment
                outlines.append((transform(ep.outline, s.pose), TRUTH))
            est = s.est_outline
            if est is None and s.est_pose is not None:
                est = transform(ep.outline, s.est_pose)
            if est is not None:
                outlines.append((est, ESTIMATE))
            for pts, col in outlines:
                uv = project(pts, ep.thickness, s.K, s.camera_T_world)
                if uv is not None:
                    _poly(out, uv @ M[:, :2].T + M[:, 2], col, lw)
        return out

    def tile(self, spec: FrameSpec) -> np.ndarray:
        n, band = self.size, self.band
        img = np.empty((n + band, self.width, 3), np.uint8)
        img[:n, :n] = self.topdown(spec)
        if self.camera:
            img[:n, n:] = self.camera_panel(spec)
        if self._band is None:
            self._band = self._draw_band()
        img[n:] = self._band
        line = band // 2
        base = int(line * 0.7)
        cv2.putText(img, self.caption(spec), (6, n + line + base), cv2.FONT_HERSHEY_SIMPLEX,
                    self.font, TEXT, 1, cv2.LINE_AA)
        if not self.ep.complete:  # top left of the view, on a dark box
            label = "UNFINISHED LOG"
            (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, self.font, 2)
            img[:th + 12, :tw + 12] = BAND
            cv2.putText(img, label, (6, th + 6), cv2.FONT_HERSHEY_SIMPLEX, self.font, ALERT, 2,
                        cv2.LINE_AA)
        return img


    LEGEND = ((GOAL, "goal"), (TRUTH, "true"), (ESTIMATE, "estimate"), (PUSH, "push"),
              (PUSHER_PATH, "pusher path"))

    def _draw_band(self) -> np.ndarray:
        """The caption band's fixed part: the title, and a legend right of it if it fits."""
        img = np.full((self.band, self.width, 3), BAND, np.uint8)
        base = int(self.band // 2 * 0.7)
        font = cv2.FONT_HERSHEY_SIMPLEX
        cv2.putText(img, self.ep.title, (6, base), font, self.font, TEXT, 1, cv2.LINE_AA)
        title_w = cv2.getTextSize(self.ep.title, font, self.font, 1)[0][0]
        swatch, gap = int(round(14 * self.font / 0.4)), int(round(10 * self.font / 0.4))
        widths = [swatch + 4 + cv2.getTextSize(t, font, self.font, 1)[0][0] for _, t in
                  self.LEGEND]
        x = self.width - 6 - sum(widths) - gap * (len(widths) - 1)
        if x > title_w + 3 * gap:
            y = base - int(round(4 * self.font / 0.4))
            for (col, label), w in zip(self.LEGEND, widths, strict=True):
                cv2.line(img, (x, y), (x + swatch, y), col, 2)
                cv2.putText(img, label, (x + swatch + 4, base), font, self.font, TEXT, 1,
                            cv2.LINE_AA)
                x += w + gap
        return img


def band_height(size: int) -> int:
    """Pixels of the caption band under a tile of `size`."""
    return max(28, 2 * int(round(size / 16)))

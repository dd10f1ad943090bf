"""Render episode logs (MCAP, `pushaff.logs`) as an MP4, a GIF or one PNG frame.

`python -m pushaff.logs render <file.mcap | dir>... --out <file.mp4 | file.gif | file.png>`
(`main` here takes the same arguments without the word `render`).

Everything comes from the log alone. A tile is a metric top-down view of the table, with
the camera image beside it where the rig logged one, and a caption band underneath:

    goal outline + cross at its position   green   (as in the log's /scene)
    true outline (where logged)            blue, pale fill
    estimate outline + cross at its pose   orange  (the estimator's own outline, /scene)
    contact candidates                     dots, red (worst cost) to green (best)
    chosen push                            crimson arrow from the contact
    pusher path during the push            purple line; the pusher a grey disc
    caption                                title (metadata), step, pose error, plan time

The top-down view maps the world to pixels by one fixed similarity per render
(`WorldView.fit`: the extent of the goal, every logged outline, the plans and the pusher
paths, with a margin; +x right, +y up; several logs share one view), so a pixel test can
find things where the log puts them. The camera panel is the square of the image around
the top-down view's region (its corners projected with the logged K and camera pose; the
whole image where it has no calibration), with the goal, true and estimated outlines
projected onto it. Lines are drawn without anti-aliasing, so colours are exact.

Frames: one per observation (the state the planner saw, with its candidates and chosen
push), then `push_frames` along each push: the pusher moves along the logged path and the
true pose is interpolated between the observations before and after it (the estimate is
held: it only changes at an observation). The last frame is held for `hold` seconds.
Several logs are tiled (one row up to three, then a grid), shorter ones padded with their
last frame, each titled by its metadata. A directory stands for every `*.mcap` under it.

A log the writer never finished (a crash) renders as far as it goes: a line on stderr and
"UNFINISHED LOG" in the caption.

MP4 through OpenCV (fourcc mp4v), GIF through Pillow (identical consecutive frames are
merged into one longer frame, as GIF players expect), PNG through Pillow.
"""

from __future__ import annotations

import argparse
import base64
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pushaff.core.errors import InputFileError, UserError
from pushaff.core.geometry import pose_error, wrap
from pushaff.logs import PlanRecord, check_head, read_records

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
SUFFIXES = (".mp4", ".gif", ".png")
_SHIFT = 4  # cv2 sub-pixel bits: coordinates are drawn to 1/16 px
_ONE = 1 << _SHIFT


# ---- the log --------------------------------------------------------------------------
@dataclass
class LogStep:
    """One observation and what followed it, as logged."""

    time: float
    pose: np.ndarray | None = None  # (3,) true pose, where logged
    pusher: np.ndarray | None = None  # (2,)
    K: np.ndarray | None = None  # (3, 3)
    camera_T_world: np.ndarray | None = None  # (4, 4) camera pose in the world (optical)
    rgb_msg: dict | None = None  # /camera/rgb, decoded on demand
    est_mean: np.ndarray | None = None  # (7,)
    est_outline: np.ndarray | None = None  # (V, 2) world, the estimate's outline in /scene
    plan: PlanRecord | None = None
    action: dict | None = None  # start (2,), end (2,), path (n, 2)
    metrics: dict = field(default_factory=dict)
    _rgb: np.ndarray | None = None

    @property
    def est_pose(self) -> np.ndarray | None:
        if self.est_mean is None or len(self.est_mean) < 3 or not np.isfinite(
                self.est_mean[:3]).all():
            return None
        return self.est_mean[:3]

    def rgb(self) -> np.ndarray | None:
        if self._rgb is None and self.rgb_msg is not None:
            self._rgb = _decode_rgb(self.rgb_msg)
        return self._rgb


@dataclass
class LoggedEpisode:
    path: Path
    metadata: dict
    object_name: str
    outline: np.ndarray  # (V, 2) object frame
    thickness: float
    goal: np.ndarray  # (3,)
    steps: list[LogStep]
    complete: bool = True
    summary: dict | None = None

    @property
    def n_pushes(self) -> int:
        return sum(s.action is not None for s in self.steps)

    @property
    def has_camera(self) -> bool:
        return any(s.rgb_msg is not None for s in self.steps)

    @property
    def title(self) -> str:
        m = self.metadata
        parts = [str(m.get("planner", "?"))]
        if "contacts" in m:
            parts[0] += f" k={m['contacts']}"
        for key in ("estimation", "perception", "rig"):
            if m.get(key) not in (None, "", "none"):
                parts.append(str(m[key]))
        parts.append(f"{m.get('object', self.object_name)} {m.get('task', '')}".strip())
        if "trial" in m:
            parts.append(f"trial {m['trial']}")
        return " | ".join(parts)


def _decode_rgb(msg: dict) -> np.ndarray:
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg["step"])
    raw = np.frombuffer(base64.b64decode(msg["data"]), np.uint8).reshape(h, step)
    if msg.get("encoding") == "rgb8":
        return raw[:, :3 * w].reshape(h, w, 3)
    if msg.get("encoding") in ("mono8", "8UC1"):
        return np.repeat(raw[:, :w, None], 3, axis=2)
    raise InputFileError(f"/camera/rgb encoding {msg.get('encoding')!r} is not rgb8 or mono8")


def _pts(v) -> np.ndarray | None:
    if v is None:
        return None
    return np.array([[p["x"], p["y"]] for p in v], dtype=float).reshape(-1, 2)


def _arr(v) -> np.ndarray | None:
    return None if v is None else np.array(v, dtype=float)


def load(path) -> LoggedEpisode:
    """An episode log read for rendering (one pass of `read_records`); a cut file is read
    as far as it goes (`complete` False)."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"no such file: {path}")
    try:
        with warnings.catch_warnings():  # the cut is reported by the caller, once
            warnings.simplefilter("ignore")
            records, complete = read_records(path)
    except Exception as e:  # noqa: BLE001 (nothing readable: say which file)
        raise InputFileError(f"{path}: not a readable MCAP episode log "
                             f"({type(e).__name__}: {e})") from e
    head, summary, steps = None, None, []
    for r in records:
        d = r.data
        if r.topic == "/pushaff/metadata":
            head = d
        elif r.topic == "/pushaff/summary":
            summary = d.get("summary")
        elif r.topic == "/pushaff/observation":
            steps.append(LogStep(
                time=float(d["time"]), pose=_arr(d.get("pose")), pusher=_arr(d.get("pusher")),
                K=None if d.get("camera_K") is None else _arr(d["camera_K"]).reshape(3, 3),
                camera_T_world=None if d.get("camera_T_world") is None else _arr(
                    d["camera_T_world"]).reshape(4, 4)))
        elif not steps:
            continue
        elif r.topic == "/camera/rgb":
            steps[-1].rgb_msg = d
        elif r.topic == "/pushaff/estimate":
            steps[-1].est_mean = _arr(d.get("mean"))
        elif r.topic == "/scene":
            for ent in d.get("entities", []):
                if ent.get("id") == "estimate" and ent.get("lines"):
                    pts = ent["lines"][0]["points"]
                    steps[-1].est_outline = np.array([[p["x"], p["y"]] for p in pts], float)
        elif r.topic == "/pushaff/plan":
            steps[-1].plan = PlanRecord.from_msg(d)
        elif r.topic == "/pushaff/action":
            steps[-1].action = {"start": _arr(d.get("start")), "end": _arr(d.get("end")),
                                "path": _pts(d.get("path"))}
        elif r.topic == "/pushaff/metrics":
            steps[-1].metrics.update(d.get("values", {}))
    obj = check_head(path, head)["object"]
    return LoggedEpisode(path=path, metadata=head.get("metadata", {}), object_name=obj["name"],
                         outline=_pts(obj["outline"]), thickness=float(obj["thickness"]),
                         goal=_arr(head["goal"]), steps=steps, complete=complete,
                         summary=summary)


def find_logs(paths) -> list[Path]:
    """Files as given; a directory stands for every *.mcap under it, sorted."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("*.mcap"))
            if not found:
                raise InputFileError(f"{p}: no .mcap files in this directory")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputFileError(f"no such file or directory: {p}")
    return out


# ---- geometry -------------------------------------------------------------------------
def transform(outline: np.ndarray, pose) -> np.ndarray:
    """Object-frame points in the world at `pose` (as `Shape.transformed`)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return outline @ np.array([[c, s], [-s, c]]) + np.asarray(pose[:2], float)


def interpolate_pose(a, b, f: float) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]),
                     a[2] + f * float(wrap(b[2] - a[2]))])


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


# ---- frames ---------------------------------------------------------------------------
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


def project(pts: np.ndarray, z: float, K: np.ndarray, camera_T_world: np.ndarray
            ) -> np.ndarray | None:
    """Image coordinates of world points (n, 2) at height z; None if any is behind."""
    P = np.c_[pts, np.full(len(pts), z), np.ones(len(pts))]
    cam = (np.linalg.inv(camera_T_world) @ P.T)[:3]
    if (cam[2] <= 1e-6).any():
        return None
    uv = (K @ cam)[:2] / cam[2]
    return uv.T


# ---- several episodes -----------------------------------------------------------------
class Composition:
    """Several episodes in one shared view, tiled; shorter ones hold their last frame."""

    def __init__(self, episodes: list[LoggedEpisode], size: int = 512, push_frames: int = 6,
                 hold_frames: int = 0, camera: bool = True):
        if not episodes:
            raise UserError("no episode to render")
        view = WorldView.fit(np.vstack([extent_points(e) for e in episodes]), size)
        self.view = view
        self.renderers = [Renderer(e, view, camera) for e in episodes]
        self.specs = [frame_specs(e, push_frames, hold_frames) for e in episodes]
        self.n_frames = max(len(s) for s in self.specs)
        n = len(episodes)
        self.cols = n if n <= 3 else math.ceil(math.sqrt(n))
        self.rows = math.ceil(n / self.cols)
        self.tile_w = max(r.width for r in self.renderers)
        self.tile_h = size + self.renderers[0].band
        self.shape = (self.rows * self.tile_h, self.cols * self.tile_w, 3)

    def frame(self, t: int) -> np.ndarray:
        if len(self.renderers) == 1:
            r, specs = self.renderers[0], self.specs[0]
            return r.tile(specs[min(t, len(specs) - 1)]) if specs else self._empty(r)
        img = np.full(self.shape, 255, np.uint8)
        for j, (r, specs) in enumerate(zip(self.renderers, self.specs, strict=True)):
            y, x = (j // self.cols) * self.tile_h, (j % self.cols) * self.tile_w
            tile = r.tile(specs[min(t, len(specs) - 1)]) if specs else self._empty(r)
            img[y:y + tile.shape[0], x:x + tile.shape[1]] = tile
        return img

    def _empty(self, r: Renderer) -> np.ndarray:
        img = np.full((self.tile_h, r.width, 3), BACKGROUND, np.uint8)
        cv2.putText(img, f"{r.ep.title}: no observation logged", (6, self.tile_h // 2),
                    cv2.FONT_HERSHEY_SIMPLEX, r.font, ALERT, 1, cv2.LINE_AA)
        return img


# ---- writers --------------------------------------------------------------------------
def _even(img: np.ndarray) -> np.ndarray:
    """Pad to even width and height (what MP4 encoders want)."""
    h, w = img.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return img
    return cv2.copyMakeBorder(img, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=(0, 0, 0))


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", desc="render", file=sys.stderr,
                disable=not enabled or total < 40, leave=False)


def write_video(comp: Composition, out: Path, fps: float = 10.0, progress: bool = True
                ) -> int:
    """All frames to `out` (.mp4 or .gif); returns the number of frames rendered."""
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    bar = _progress(comp.n_frames, progress)
    try:
        if suffix == ".mp4":
            h, w = _even(comp.frame(0)).shape[:2]
            vw = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
            if not vw.isOpened():
                raise UserError(f"OpenCV cannot write {out} (mp4v)")
            try:
                for t in range(comp.n_frames):
                    vw.write(cv2.cvtColor(_even(comp.frame(t)), cv2.COLOR_RGB2BGR))
                    bar.update()
            finally:
                vw.release()
        elif suffix == ".gif":
            from PIL import Image

            frames: list[np.ndarray] = []
            durations: list[float] = []
            ms = 1000.0 / fps
            for t in range(comp.n_frames):
                f = comp.frame(t)
                if frames and np.array_equal(f, frames[-1]):
                    durations[-1] += ms  # a held frame: one longer GIF frame
                else:
                    frames.append(f)
                    durations.append(ms)
                bar.update()
            images = [Image.fromarray(f).quantize(colors=255, method=Image.Quantize.MEDIANCUT,
                                                  dither=Image.Dither.NONE) for f in frames]
            images[0].save(out, save_all=True, append_images=images[1:], loop=0,
                           duration=[int(round(d)) for d in durations], optimize=False,
                           disposal=1)
        else:
            raise UserError(f"--out {out}: give a .mp4 or .gif file (or .png with --frame)")
    finally:
        bar.close()
    return comp.n_frames


def write_frame(comp: Composition, t: int, out: Path) -> int:
    """Frame t (negative: from the end) as a PNG; returns its index."""
    from PIL import Image

    if not -comp.n_frames <= t < comp.n_frames:
        raise UserError(f"--frame {t}: this render has {comp.n_frames} frames "
                        f"(0..{comp.n_frames - 1}, or negative from the end)")
    t %= comp.n_frames
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(comp.frame(t)).save(out)
    return t


# ---- CLI ------------------------------------------------------------------------------
def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m pushaff.logs render",
        description="Render episode logs as a video (MP4, GIF) or one frame (PNG): top-down "
                    "metric view, the camera image beside it where logged, outlines, "
                    "candidates, push and caption. Several logs are tiled side by side.")
    ap.add_argument("logs", nargs="+", type=Path, metavar="LOG",
                    help="episode log (.mcap), or a directory: every *.mcap under it, tiled "
                         "side by side")
    ap.add_argument("--out", type=Path, required=True,
                    help="output .mp4 or .gif, or .png with --frame")
    ap.add_argument("--frame", type=int, default=None, metavar="N",
                    help="write only frame N (negative: from the end) as a PNG")
    ap.add_argument("--size", type=int, default=512,
                    help="tile size in pixels: the top-down view is size x size (default 512)")
    ap.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    ap.add_argument("--push-frames", type=int, default=6,
                    help="frames interpolated along each push (default 6; 0: none)")
    ap.add_argument("--hold", type=float, default=1.0,
                    help="seconds the last frame is held (default 1)")
    ap.add_argument("--no-camera", action="store_true",
                    help="only the top-down view, even where a camera image was logged")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv: list[str] | None = None) -> int:
    """`python -m pushaff.logs render ...`; returns the exit code (2: bad input)."""
    args = parser().parse_args(argv)
    try:
        if args.size < 64:
            raise UserError(f"--size {args.size}: give at least 64 pixels")
        if args.fps <= 0 or args.push_frames < 0 or args.hold < 0:
            raise UserError("--fps must be > 0, --push-frames and --hold >= 0")
        suffix = args.out.suffix.lower()
        if suffix not in SUFFIXES:
            raise UserError(f"--out {args.out}: give a .mp4, .gif or .png file")
        if (args.frame is not None) != (suffix == ".png"):
            raise UserError("a single frame goes to a .png: give --frame N with --out f.png"
                            if suffix == ".png" else
                            f"--frame writes a .png, not {suffix}: give --out f.png")
        episodes = [load(p) for p in find_logs(args.logs)]
        for e in episodes:
            if not e.complete:
                print(f"{e.path}: unfinished log (the writer did not close it); rendering "
                      f"the {len(e.steps)} observations it holds", file=sys.stderr)
        hold = 0 if args.frame is not None else int(round(args.hold * args.fps))
        comp = Composition(episodes, args.size, args.push_frames, hold,
                           camera=not args.no_camera)
        if comp.n_frames == 0:
            raise UserError("no observation logged in " + ", ".join(
                str(e.path) for e in episodes))
        if args.frame is not None:
            t = write_frame(comp, args.frame, args.out)
            print(f"frame {t} of {comp.n_frames} -> {args.out}")
        else:
            n = write_video(comp, args.out, args.fps, progress=not args.no_progress)
            h, w = comp.shape[:2]
            print(f"{n} frames, {w}x{h}, {n / args.fps:.1f} s -> {args.out}")
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

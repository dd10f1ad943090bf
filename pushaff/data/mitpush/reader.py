"""Reader of the MIT Push Dataset's per-push files (Yu et al., IROS 2016).

One file is one straight push: three unsynchronised streams of rows `[t, a, b, c]` (`t` in
Unix seconds) named `tip_pose` (tip centre x, y in the robot base frame, m; the yaw column
is meaningless), `object_pose` (the object's marker frame x, y, yaw in the base frame, from
Vicon) and `ft_wrench` (fx, fy in N, torque z in N m: the force the object exerts on the
tip, base frame). `.h5` files hold them as datasets, `.json` files as lists of rows. The
file name carries the push's parameters (`parse_name`).

`read_push` puts the streams on one uniform clock: rows sorted by time, the yaw unwrapped,
each stream linearly interpolated. A stream gap (a Vicon dropout) during the pusher's
motion is bridged by that interpolation when the pusher travels at most
`ReaderConfig.max_gap_mm` during it; a longer one refuses the push. Every problem with a
file raises `RealPushError` naming it, which `read_pushes` records and skips.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pushaff.core.geometry import rotate, to_object
from pushaff.data.mitpush.objects import RealPushError, named_contact
from pushaff.objects.shape import Shape

STREAMS = ("tip_pose", "object_pose", "ft_wrench")
SUFFIXES = (".h5", ".hdf5", ".json")
TIP_RADIUS = 0.00475  # m: the dataset's steel tip
MIN_ROWS = 10  # fewer rows than this in a stream: truncated

_NUM = r"[-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?"
NAME_RE = re.compile(
    rf"motion_surface=(?P<surface>[A-Za-z0-9]+)_shape=(?P<object>[A-Za-z0-9]+)"
    rf"_a=(?P<a>{_NUM})_v=(?P<v>{_NUM})_i=(?P<i>{_NUM})_s=(?P<s>{_NUM})_t=(?P<t>{_NUM})$")


@dataclass(frozen=True)
class PushName:
    """The parameters a push's file name carries."""

    surface: str
    object: str
    accel: float  # the name's `a` / 1000 (0: constant speed)
    speed: float  # m/s (the name's `v` is mm/s)
    side: int  # polygon: edge from vertex i to i + 1; ellipses and butter: 0
    s: float  # position along the side (polygon) or fraction of the perimeter, 0..1
    angle: float  # rad: the push direction is the inward normal turned by this


@dataclass(frozen=True)
class ReaderConfig:
    """How `read_push` synchronises and checks a push (conf/real_pushes.yaml `reader`)."""

    rate: float = 250.0  # Hz of the common clock (the streams run at about 230-250 Hz)
    max_gap_mm: float = 10.0  # longest stream dropout bridged, in pusher travel
    margin: float = 0.05  # s of clock kept before and after the pusher moves
    still_mm: float = 0.5  # tip within this of its first/last position: not moving
    max_start_mm: float = 2.0  # tip start farther than this from the named start: refused


@dataclass
class RealPush:
    """One push on one clock, world = the robot base frame, object frame = the MIT
    shapes' frame (conf/objects/mit_push.yaml). `t` is 0 when the pusher starts moving."""

    path: Path
    name: PushName
    shape: Shape
    t: np.ndarray  # (N,) s
    tip: np.ndarray  # (N, 2) tip centre, world, m
    object_pose: np.ndarray  # (N, 3) x, y, unwrapped yaw of the object frame, world
    force: np.ndarray  # (N, 2) force of the object on the tip, world, N
    torque: np.ndarray  # (N,) N m
    contact: np.ndarray  # (2,) the contact point the name gives, object frame
    normal: np.ndarray  # (2,) inward unit normal there, object frame
    direction: np.ndarray  # (2,) unit push direction the name gives, object frame
    start_offset: float  # m: measured tip start (at rest) from the named start, object frame
    bridged: float  # m: the longest stream gap bridged, in pusher travel
    frame_turn: float = 0.0  # rad added to the measured yaw (see `match_frame`)
    unix_start: float = 0.0  # the files' time (Unix s) of t = 0

    @property
    def start(self) -> int:
        """Clock index of the start of the motion (t = 0)."""
        return int(np.searchsorted(self.t, 0.0))

    @property
    def travel(self) -> np.ndarray:
        """(N,) pusher travel from its start, along its path, m."""
        step = np.linalg.norm(np.diff(self.tip, axis=0), axis=1)
        out = np.r_[0.0, np.cumsum(step)]
        return out - out[self.start]

    def tip_in_object(self) -> np.ndarray:
        """(N, 2) the tip centre in the object frame at each instant."""
        return to_object(self.object_pose, self.tip)

    @property
    def named_start(self) -> np.ndarray:
        """(2,) where the name says the tip centre starts: the contact point plus the tip
        radius along the outward normal, object frame."""
        return self.contact - TIP_RADIUS * self.normal


def parse_name(path: str | Path) -> PushName:
    """The push parameters in a file name, or RealPushError naming the file."""
    path = Path(path)
    m = NAME_RE.match(path.stem)
    if m is None:
        raise RealPushError(f"{path}: file name is not 'motion_surface=<surface>_shape="
                            "<object>_a=<a>_v=<v>_i=<side>_s=<s>_t=<angle>'")
    side = float(m["i"])
    if side != int(side) or side < 0 or not 0.0 <= float(m["s"]) <= 1.0:
        raise RealPushError(f"{path}: side i={m['i']} must be a whole number >= 0 and "
                            f"s={m['s']} in 0..1")
    if not float(m["v"]) > 0:
        raise RealPushError(f"{path}: speed v={m['v']} must be > 0 (mm/s)")
    return PushName(m["surface"], m["object"], float(m["a"]) / 1000, float(m["v"]) / 1000,
                    int(side), float(m["s"]), float(m["t"]))


def _load_h5(path: Path) -> dict:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return {k: np.asarray(f[k][()], float) for k in STREAMS if k in f}
    except OSError as e:
        raise RealPushError(f"{path}: not a readable HDF5 file (truncated or corrupt?): "
                            f"{str(e).splitlines()[0]}") from None


def _load_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RealPushError(f"{path}: not valid JSON (truncated or corrupt?): {e}") from None
    if not isinstance(data, dict):
        raise RealPushError(f"{path}: JSON is not an object with keys {', '.join(STREAMS)}")
    out = {}
    for k in STREAMS:
        if k in data:
            try:
                out[k] = np.asarray(data[k], float)
            except (TypeError, ValueError):
                raise RealPushError(f"{path}: '{k}' is not a list of [t, a, b, c] rows of "
                                    "numbers") from None
    return out


def read_streams(path: str | Path) -> dict[str, np.ndarray]:
    """The three raw streams of a file, each (rows, 4) sorted by time (duplicate
    timestamps dropped), or RealPushError naming the file and what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise RealPushError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise RealPushError(f"{path}: empty file (0 bytes)")
    if path.suffix.lower() not in SUFFIXES:
        raise RealPushError(f"{path}: not a push file ({', '.join(SUFFIXES)})")
    raw = _load_json(path) if path.suffix.lower() == ".json" else _load_h5(path)
    out = {}
    for k in STREAMS:
        a = raw.get(k)
        if a is None:
            raise RealPushError(f"{path}: stream '{k}' is missing")
        if a.ndim != 2 or a.shape[1] != 4:
            raise RealPushError(f"{path}: stream '{k}' has shape {a.shape}, not (rows, 4)")
        if len(a) < MIN_ROWS:
            raise RealPushError(f"{path}: stream '{k}' has {len(a)} rows (< {MIN_ROWS}): "
                                "truncated?")
        if not np.isfinite(a).all():
            raise RealPushError(f"{path}: stream '{k}' has non-finite values")
        a = a[np.argsort(a[:, 0], kind="stable")]
        out[k] = a[np.r_[True, np.diff(a[:, 0]) > 0]]
    return out


def motion_window(tip: np.ndarray, still: float) -> tuple[float, float]:
    """(start, end) times of the tip's motion: the first row farther than `still` from
    its first position and the last row farther than `still` from its last."""
    d0 = np.linalg.norm(tip[:, 1:3] - tip[0, 1:3], axis=1)
    d1 = np.linalg.norm(tip[:, 1:3] - tip[-1, 1:3], axis=1)
    if not (d0 > still).any():
        raise ValueError("the tip does not move")
    return float(tip[np.argmax(d0 > still), 0]), float(tip[len(d1) - 1 - np.argmax(
        d1[::-1] > still), 0])


def longest_gap(t: np.ndarray, lo: float, hi: float) -> float:
    """Longest time in [lo, hi] with no row of the stream sampled at `t` (the window's
    edges count: a stream that starts late or ends early has a gap there)."""
    inside = t[(t > lo) & (t < hi)]
    return float(np.diff(np.r_[lo, inside, hi]).max())


def on_clock(streams: dict, clock: np.ndarray) -> dict[str, np.ndarray]:
    """Each stream's columns interpolated at the absolute times `clock`, the yaw of the
    object unwrapped first."""
    out = {}
    for k, a in streams.items():
        cols = a[:, 1:].copy()
        if k == "object_pose":
            cols[:, 2] = np.unwrap(cols[:, 2])
        out[k] = np.stack([np.interp(clock, a[:, 0], c) for c in cols.T], axis=1)
    return out


def read_push(path: str | Path, shapes: dict[str, Shape],
              cfg: ReaderConfig = ReaderConfig()) -> RealPush:
    """One push on one clock, checked against its name, or RealPushError naming the file
    and the reason (unreadable, unknown object, a dropout too long, a tip that does not
    start where the name says)."""

    path = Path(path)
    name = parse_name(path)
    if name.object not in shapes:
        raise RealPushError(f"{path}: unknown object '{name.object}' (the object set has "
                            f"{', '.join(sorted(shapes))})")
    shape = shapes[name.object]
    streams = read_streams(path)
    try:
        t0, t1 = motion_window(streams["tip_pose"], cfg.still_mm / 1000)
    except ValueError as e:
        raise RealPushError(f"{path}: {e}") from None
    for k, a in streams.items():
        gap = longest_gap(a[:, 0], t0, t1) * name.speed
        if gap > cfg.max_gap_mm / 1000:
            raise RealPushError(f"{path}: '{k}' drops out for {gap * 1000:.1f} mm of pusher "
                                f"travel (> max_gap_mm={cfg.max_gap_mm:g})")
    n = int(math.floor((t1 - t0 + 2 * cfg.margin) * cfg.rate)) + 1
    clock = t0 - cfg.margin + np.arange(n) / cfg.rate
    s = on_clock(streams, clock)
    contact, normal = named_contact(shape, name.side, name.s, path)
    push = RealPush(path, name, shape, clock - t0, s["tip_pose"][:, :2], s["object_pose"],
                    s["ft_wrench"][:, :2], s["ft_wrench"][:, 2], contact, normal,
                    rotate(normal, name.angle), 0.0, bridged_travel(streams, t0, t1, name),
                    unix_start=t0)
    match_frame(push, cfg.max_start_mm / 1000)
    if push.start_offset > cfg.max_start_mm / 1000:
        raise RealPushError(f"{path}: the tip starts {push.start_offset * 1000:.1f} mm from "
                            f"where the name says (> max_start_mm={cfg.max_start_mm:g})")
    return push


def match_frame(push: RealPush, tol: float) -> None:
    """Set `start_offset` from the tip at rest (clock index 0). Where it is over `tol`
    (m) and the object is symmetric under a turn about its frame origin that brings the
    start closer, add the turn to the yaw (`frame_turn`): the outline then covers
    the same points, so the measured placement is unchanged and only the name's side
    numbering is made to agree (the plywood rect1 files count their sides from the
    opposite corner)."""
    tip0 = push.tip[0]

    def offset(turn: float) -> float:
        pose = push.object_pose[0] + np.array([0.0, 0.0, turn])
        return float(np.linalg.norm(to_object(pose, tip0) - push.named_start))

    push.start_offset = offset(0.0)
    if push.start_offset <= tol:
        return
    off, turn = min((offset(a), a) for a in symmetry_turns(push.shape))
    push.frame_turn, push.start_offset = turn, off  # the closest match, refused if > tol
    push.object_pose[:, 2] += turn


def symmetry_turns(shape: Shape, tol: float = 1e-4) -> list[float]:
    """Turns about the frame origin (0 first) that map the outline onto itself within
    `tol` (m): multiples of 2 pi / m for m = 2, 3, 4, 6."""
    turns = [0.0]
    for m in (2, 3, 4, 6):
        for k in range(1, m):
            a = 2 * math.pi * k / m
            if a in turns:
                continue
            _, dist, _, _ = shape.closest_point(rotate(shape.outline, a))
            if dist.max() < tol:
                turns.append(a)
    return turns


def bridged_travel(streams: dict, t0: float, t1: float, name: PushName) -> float:
    """The longest gap of any stream during the motion, in pusher travel (m)."""
    return max(longest_gap(a[:, 0], t0, t1) for a in streams.values()) * name.speed


def push_files(root: str | Path) -> list[Path]:
    """The push files (.h5, .hdf5, .json) under `root` (any depth, e.g. the dataset's
    <surface>/<object>/ tree), sorted; `root` may be one file."""
    root = Path(root).expanduser()
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise RealPushError(f"{root}: no such directory")
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in SUFFIXES)


def read_pushes(root: str | Path, shapes: dict[str, Shape],
                cfg: ReaderConfig = ReaderConfig()
                ) -> tuple[list[RealPush], list[tuple[Path, str]]]:
    """Every push under `root`, and (file, reason) for each file refused."""
    pushes, failed = [], []
    for p in push_files(root):
        try:
            pushes.append(read_push(p, shapes, cfg))
        except RealPushError as e:
            failed.append((p, str(e)))
    return pushes, failed

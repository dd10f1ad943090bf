"""An episode log (MCAP, `pushaff.logs`) as the video renderer reads it: `load` gives a
`LoggedEpisode` of `LogStep`s (one per observation, with what followed it); `find_logs`
expands directories."""

from __future__ import annotations

import base64
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pushaff.core.errors import InputFileError
from pushaff.logs.reader import PlanRecord, check_head, logs_in, read_records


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
    """Files as given; a directory stands for its episode logs (`reader.logs_in`)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = logs_in(p)
            if not found:
                raise InputFileError(f"{p}: no .mcap files in this directory")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputFileError(f"no such file or directory: {p}")
    return out

"""MCAP episode logs: record one episode per file, read it back as typed steps.

Written with Foxglove's SDK (`foxglove-sdk`): images, calibration, transforms and the 3D
scene are its built-in protobuf messages, everything else JSON-schema messages under
`/pushaff/...`; read back with the `mcap` package (protobuf decoded from the schema each
file carries). The same messages can go live to the Foxglove app through the SDK's
WebSocket server (`LiveView`, `viz=live`). Log time is rig time in nanoseconds and never
decreases. The writer flushes a chunk every `flush_every` messages, and a file left by a
crash is read as far as it was written (`Episode.complete` is then False).

Topics (schema):
    /camera/rgb          foxglove.RawImage          rgb8
    /camera/depth        foxglove.RawImage          32FC1 metres, or 16UC1 millimetres
    /camera/mask         foxglove.RawImage          mono8 (0/255), ground-truth mask
    /camera/calibration  foxglove.CameraCalibration
    /camera/push/rgb, /camera/push/depth  foxglove.RawImage  frames taken during a push
    /tf                  foxglove.FrameTransforms   world -> object, goal, pusher, camera
    /scene               foxglove.SceneUpdate       object (truth), estimate, goal, pusher
    /scene/plan          foxglove.SceneUpdate       contact candidates + scores, chosen push
    /pushaff/metadata    pushaff.EpisodeMetadata    metadata dict, object outline, goal
    /pushaff/observation pushaff.Observation        ground-truth pose, pusher, exact K and T,
                                                    the pose sensor's reading
    /pushaff/push_frame  pushaff.PushFrame          time, yaw offset, K, T of a push frame
    /pushaff/estimate    pushaff.StateEstimate      mean (px,py,theta,cx,cy,l,mu), covariance
    /pushaff/plan        pushaff.Plan
    /pushaff/action      pushaff.PushResult
    /pushaff/metrics     pushaff.Metrics
    /pushaff/summary     pushaff.EpisodeSummary
    /replay/...          the re-estimates, plans and metrics of `evaluation.replay`

The /pushaff messages fit Foxglove's JSON-schema parser, which takes no arrays of arrays:
matrices are flat row-major lists (like CameraCalibration.K), point lists are [{x, y}],
and non-finite numbers are null (JSON has no NaN). Candidate scores are costs (eq. 1, lower
is better); the scene draws the best candidate green.

`camera_T_world` is the camera pose in the world in the optical convention Foxglove expects
(+x right, +y down, +z forward).

CLI: `python -m pushaff.logs <file.mcap>` prints topics, counts, duration and metadata.
"""

from __future__ import annotations

import argparse
import base64
import json
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import foxglove
import numpy as np
from foxglove import messages as fm
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from pushaff.errors import ConfigError, InputFileError, MissingFileError
from pushaff.rig.base import Observation, PushResult
from pushaff.shapes import Shape

FORMAT_VERSION = 2  # 1: Foxglove's schemas as JSON (the first log writer), still read
READABLE_VERSIONS = (1, 2)
WORLD = "world"
STATE_NAMES = ("px", "py", "theta", "cx", "cy", "l", "mu")


# ---- JSON schemas of the /pushaff messages -----------------------------------------------
def _obj(title: str | None = None, **props) -> dict:
    s: dict[str, Any] = {"type": "object", "properties": props}
    if title:
        s["title"] = title
    return s


def _arr(items: dict, n: int | None = None) -> dict:
    s: dict[str, Any] = {"type": "array", "items": items}
    if n is not None:
        s["minItems"] = s["maxItems"] = n
    return s


_NUM, _STR, _BOOL = {"type": "number"}, {"type": "string"}, {"type": "boolean"}
_UINT = {"type": "integer", "minimum": 0}

# Shaped so Foxglove's JSON-schema parser (mcap-support parseJsonSchema) accepts them: one
# type per field, no arrays of arrays, `properties` on every object. A null value
# (unknown, or a non-finite float) is fine at run time.
_XY = _obj("pushaff.Point2", x=_NUM, y=_NUM)
_VEC = _arr(_NUM)
_FREE = {**_obj(), "additionalProperties": True}  # a free dict: its keys are not declared
_PUSHAFF = {
    "pushaff.EpisodeMetadata": _obj(
        format_version=_UINT, metadata=_FREE, goal=_arr(_NUM, 3),
        object=_obj(name=_STR, thickness=_NUM, outline=_arr(_XY))),
    "pushaff.Observation": _obj(time=_NUM, pose=_arr(_NUM, 3), pusher=_arr(_NUM, 2),
                                camera_K=_arr(_NUM, 9), camera_T_world=_arr(_NUM, 16),
                                measured_pose=_arr(_NUM, 3), yaw_offset=_NUM),
    "pushaff.PushFrame": _obj(time=_NUM, yaw_offset=_NUM, camera_K=_arr(_NUM, 9),
                              camera_T_world=_arr(_NUM, 16)),
    "pushaff.StateEstimate": _obj(time=_NUM, names=_arr(_STR), mean=_VEC, std=_VEC, cov=_VEC),
    "pushaff.Plan": {**_obj(time=_NUM, contact=_VEC, normal=_VEC, push=_VEC, score=_NUM,
                            predicted=_VEC, candidates=_arr(_XY), candidate_scores=_VEC,
                            plan_ms=_NUM), "additionalProperties": True},
    "pushaff.PushResult": _obj(time=_NUM, start=_VEC, end=_VEC, duration=_NUM,
                               contact_lost=_BOOL, path=_arr(_XY)),
    "pushaff.Metrics": _obj(time=_NUM, values=_FREE),  # values declared from the first call
    "pushaff.EpisodeSummary": _obj(summary=_FREE),
}
SCHEMAS: dict[str, dict] = {name: {"title": name, **s} for name, s in _PUSHAFF.items()}

# Foxglove's protobuf messages (the SDK's own types and schemas)
FOXGLOVE = {"foxglove.RawImage": fm.RawImage, "foxglove.CameraCalibration": fm.CameraCalibration,
            "foxglove.FrameTransforms": fm.FrameTransforms,
            "foxglove.SceneUpdate": fm.SceneUpdate}

TOPICS: dict[str, str] = {
    "/camera/rgb": "foxglove.RawImage",
    "/camera/depth": "foxglove.RawImage",
    "/camera/mask": "foxglove.RawImage",
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/push/rgb": "foxglove.RawImage",
    "/camera/push/depth": "foxglove.RawImage",
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/scene/plan": "foxglove.SceneUpdate",
    "/pushaff/metadata": "pushaff.EpisodeMetadata",
    "/pushaff/observation": "pushaff.Observation",
    "/pushaff/push_frame": "pushaff.PushFrame",
    "/pushaff/estimate": "pushaff.StateEstimate",
    "/pushaff/plan": "pushaff.Plan",
    "/pushaff/action": "pushaff.PushResult",
    "/pushaff/metrics": "pushaff.Metrics",
    "/pushaff/summary": "pushaff.EpisodeSummary",
    # written by evaluation.replay beside the originals
    "/replay/estimate": "pushaff.StateEstimate",
    "/replay/plan": "pushaff.Plan",
    "/replay/scene/plan": "foxglove.SceneUpdate",
    "/replay/metrics": "pushaff.Metrics",
}


def topic_schema(topic: str, json_schema: dict | None = None) -> tuple[foxglove.Schema, str]:
    """(SDK schema, message encoding) of a topic."""
    name = TOPICS[topic]
    if name in FOXGLOVE:
        return FOXGLOVE[name].get_schema(), "protobuf"
    data = json.dumps(json_schema or SCHEMAS[name]).encode()
    return foxglove.Schema(name=name, encoding="jsonschema", data=data), "json"

# ---- JSON conversion ------------------------------------------------------------------
def _jsonable(v: Any, strict: bool = True) -> Any:
    """Plain JSON types from numpy and Python values; non-finite floats become None.

    strict: raise TypeError on anything else; otherwise fall back to str(v).
    """
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (int, np.integer)) and not isinstance(v, np.bool_):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist(), strict)
    if isinstance(v, dict):
        return {str(k): _jsonable(x, strict) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x, strict) for x in v]
    if strict:
        raise TypeError(f"not JSON-serialisable: {type(v).__name__}")
    return str(v)


def _flat(a) -> list | None:
    """A numeric array as a flat row-major list of floats (None stays None)."""
    return None if a is None else _jsonable(np.asarray(a, dtype=float).ravel())


def _xy(a) -> list[dict]:
    """(n, 2) points as [{x, y}, ...]."""
    return [{"x": x, "y": y} for x, y in _jsonable(np.asarray(a, float).reshape(-1, 2))]


def _array(v, shape: tuple | None = None) -> np.ndarray | None:
    """Back from a flat list; null entries are NaN."""
    if v is None:
        return None
    a = np.array(v, dtype=float)
    return a.reshape(shape) if shape is not None else a


def _points(v) -> np.ndarray | None:
    """Back from [{x, y}, ...] to (n, 2)."""
    return None if v is None else _array([[p["x"], p["y"]] for p in v], (-1, 2))


def _plan_value(key: str, v):
    """A plan entry in its logged form: declared keys as the schema says, extras as JSON."""
    if key == "candidates":
        return _xy(v)
    if key in ("score", "plan_ms"):
        return _jsonable(float(v))
    if key in ("contact", "normal", "push", "predicted", "candidate_scores"):
        return _flat(v)
    return _jsonable(v)


def _field_schema(v) -> dict | None:
    """Schema of a plain JSON value for a declared field, None for composite ones."""
    if isinstance(v, bool):
        return _BOOL
    if isinstance(v, str):
        return _STR
    return _NUM if v is None or isinstance(v, (int, float)) else None


# ---- Foxglove messages ------------------------------------------------------------------
def _stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _vec3(x=0.0, y=0.0, z=0.0) -> fm.Vector3:
    return fm.Vector3(x=float(x), y=float(y), z=float(z))


def _point3(x=0.0, y=0.0, z=0.0) -> fm.Point3:
    return fm.Point3(x=float(x), y=float(y), z=float(z))


def _yaw_quat(theta: float) -> fm.Quaternion:
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def _matrix_quat(R: np.ndarray) -> fm.Quaternion:
    """Unit quaternion of a rotation matrix (Shepperd's method, stable for all angles)."""
    t = np.trace(R)
    i = int(np.argmax([t, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    return fm.Quaternion(**dict(zip("xyzw", map(float, q), strict=True)))


def _pose(x=0.0, y=0.0, z=0.0, theta=0.0) -> fm.Pose:
    return fm.Pose(position=_vec3(x, y, z), orientation=_yaw_quat(theta))


def _color(r, g, b, a=1.0) -> fm.Color:
    return fm.Color(r=float(r), g=float(g), b=float(b), a=float(a))


def _transform(ns: int, child: str, translation, rotation) -> fm.FrameTransform:
    return fm.FrameTransform(timestamp=_stamp(ns), parent_frame_id=WORLD, child_frame_id=child,
                             translation=translation, rotation=rotation)


def _entity(ns: int, id: str, **prims) -> fm.SceneEntity:
    """A world-frame SceneEntity (no primitives: it replaces, so removes, an old one)."""
    return fm.SceneEntity(timestamp=_stamp(ns), frame_id=WORLD, id=id,
                          lifetime=fm.Duration(sec=0, nsec=0), frame_locked=False, **prims)


def _loop(pts: np.ndarray, z: float, color, thickness: float = 0.002) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, pose=_pose(),
                            thickness=thickness, scale_invariant=False,
                            points=[_point3(x, y, z) for x, y in pts], color=color)


def _sphere(xy, z: float, diameter: float, color) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=_pose(xy[0], xy[1], z),
                              size=_vec3(diameter, diameter, diameter), color=color)


def _text(xy, z: float, text: str, color) -> fm.TextPrimitive:
    return fm.TextPrimitive(pose=_pose(xy[0], xy[1], z), billboard=True, font_size=12.0,
                            scale_invariant=True, color=color, text=text)


def _arrow(start, vec, z: float, color) -> fm.ArrowPrimitive:
    length = float(np.hypot(*vec))
    return fm.ArrowPrimitive(pose=_pose(start[0], start[1], z, math.atan2(vec[1], vec[0])),
                             shaft_length=0.75 * length, shaft_diameter=0.003,
                             head_length=0.25 * length, head_diameter=0.008, color=color)


def _score_color(good: float):
    """Red (worst, 0) to green (best, 1); grey for unknown."""
    if not math.isfinite(good):
        return _color(0.6, 0.6, 0.6)
    good = min(max(good, 0.0), 1.0)
    return _color(1.0 - good, good, 0.0)


GT_COLOR, EST_COLOR, GOAL_COLOR = (0.2, 0.4, 1.0), (1.0, 0.6, 0.0), (0, 0.8, 0.2)
PUSHER_COLOR, PUSH_COLOR = (0.5, 0.5, 0.5), (1.0, 0.0, 0.3)
REPLAY_COLOR = (0.8, 0.2, 0.9)
PUSHER_DIAMETER = 0.0094


def _raw_image(ns: int, img: np.ndarray, encoding: str) -> fm.RawImage:
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    return fm.RawImage(timestamp=_stamp(ns), frame_id="camera", width=w, height=h,
                       encoding=encoding, step=img.nbytes // h, data=img.tobytes())


def depth_image(ns: int, depth, encoding: str) -> fm.RawImage:
    """32FC1: metres as they are (NaN holes kept); 16UC1: millimetres, holes 0."""
    if encoding == "16UC1":
        mm = np.nan_to_num(np.asarray(depth, float) * 1e3, nan=0.0, posinf=0.0)
        return _raw_image(ns, np.clip(np.round(mm), 0, 65535).astype("<u2"), "16UC1")
    return _raw_image(ns, np.asarray(depth, dtype="<f4"), "32FC1")


_IMAGE_DTYPES = {"rgb8": (np.uint8, 3), "mono8": (np.uint8, 1), "8UC1": (np.uint8, 1),
                 "32FC1": (np.dtype("<f4"), 1), "16UC1": (np.dtype("<u2"), 1)}


def image_bytes(msg: dict) -> bytes:
    """The pixel bytes of a decoded RawImage (base64 text in a decoded message)."""
    data = msg["data"]
    return data if isinstance(data, bytes) else base64.b64decode(data)


def _decode_image(msg: dict) -> np.ndarray:
    dtype, channels = _IMAGE_DTYPES[msg["encoding"]]
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg["step"])
    raw = np.frombuffer(image_bytes(msg), np.uint8).reshape(h, step)
    row_bytes = w * channels * np.dtype(dtype).itemsize  # rows may be padded to `step`
    img = raw[:, :row_bytes].copy().view(dtype).reshape(h, w, channels)  # writable, own memory
    return img[..., 0] if channels == 1 else img


def _depth_m(msg: dict) -> np.ndarray:
    depth = _decode_image(msg)
    # 16UC1 is the millimetre convention of depth sensors (0: no reading)
    if depth.dtype == np.uint16:
        return np.where(depth > 0, depth * np.float32(1e-3), np.float32(np.nan)).astype(
            np.float32)
    return depth.astype(np.float32)


# ---- live view ----------------------------------------------------------------------------
class LiveView:
    """Foxglove's WebSocket server (the SDK's): every message a recorder writes also goes to
    the Foxglove app connected to ws://host:port (`viz=live`). One per run; binds to
    loopback unless told otherwise; `port=0` picks a free one (`.port`)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "pushaff"):
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                context=self.context)
        except RuntimeError as e:  # the port taken, say
            raise ConfigError(f"viz=live: cannot serve on {host}:{port} ({e}); give another "
                              "viz.port (0: a free one)") from None
        self.host, self.port = host, self.server.port
        self._channels: dict[str, foxglove.Channel] = {}

    def log(self, topic: str, schema: foxglove.Schema, encoding: str, data: bytes,
            ns: int) -> None:
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding=encoding, context=self.context)
        ch.log(data, log_time=ns)

    def close(self) -> None:
        self.server.stop()


_LIVE: dict[tuple[str, int], LiveView] = {}  # one server per host and port, for the run


def recorder_options(cfg) -> dict:
    """EpisodeRecorder options of an eval config: `record_depth`, and `viz=live`'s server
    (started on first use, kept for the process)."""
    viz = cfg.get("viz") or {}
    live = None
    if viz.get("name") == "live":
        key = (str(viz.get("host", "127.0.0.1")), int(viz.get("port", 8765)))
        if key not in _LIVE:
            _LIVE[key] = LiveView(*key)
            print(f"Foxglove live view: open ws://{key[0]}:{_LIVE[key].port} in the Foxglove "
                  "app", file=sys.stderr)
        live = _LIVE[key]
    return {"depth_encoding": str(cfg.get("record_depth", "32FC1")), "live": live}


# ---- recorder -------------------------------------------------------------------------
class EpisodeRecorder:
    """Writes one episode to an MCAP file through Foxglove's SDK (its own context, so
    recorders never share a file); a context manager that always finishes the file.

    Messages must come in rig-time order; a time earlier than the last one is logged at the
    last log time (with a warning) so the file stays ordered, and keeps its own time in the
    message body. `live`: a `LiveView` that is sent every message too. `depth_encoding`:
    32FC1 (metres, exact) or 16UC1 (millimetres, a third of the size compressed).
    """

    def __init__(self, path, metadata: dict, shape: Shape, goal: np.ndarray,
                 flush_every: int = 20, live: LiveView | None = None,
                 depth_encoding: str = "32FC1"):
        if depth_encoding not in ("32FC1", "16UC1"):
            raise ValueError(f"depth_encoding {depth_encoding!r}: one of 32FC1, 16UC1")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.shape = shape
        self.estimate_shape: Shape | None = None  # the estimator's own (perceived) outline
        self.goal = np.asarray(goal, dtype=float)
        self.flush_every = max(1, int(flush_every))
        self.live, self.depth_encoding = live, depth_encoding
        self._z = float(shape.thickness)  # draw on the object's top face
        self._last_ns = 0
        self._unflushed = 0
        self._channels: dict[str, tuple[foxglove.Channel, foxglove.Schema, str]] = {}
        self._closed = False
        self._context = foxglove.Context()
        self._writer = foxglove.open_mcap(
            self.path, allow_overwrite=True, context=self._context,
            writer_options=MCAPWriteOptions(compression=MCAPCompression.Zstd,
                                            compression_threads=0))
        try:
            self._write_metadata(metadata)
        except BaseException:
            self._writer.close()
            raise

    # ---- low level --------------------------------------------------------------------
    def _channel(self, topic: str, json_schema: dict | None = None):
        """(channel, schema, encoding) of a topic, registered on first use."""
        if topic not in self._channels:
            schema, enc = topic_schema(topic, json_schema)
            ch = foxglove.Channel(topic, schema=schema, message_encoding=enc,
                                  context=self._context)
            self._channels[topic] = (ch, schema, enc)
        return self._channels[topic]

    def _ns(self, time: float) -> int:
        ns = max(0, int(round(float(time) * 1e9)))
        if ns < self._last_ns:
            warnings.warn(f"log time {time:.9f} s is before the last message; logged at "
                          f"{self._last_ns * 1e-9:.9f} s to keep the file in time order",
                          stacklevel=3)
            ns = self._last_ns
        self._last_ns = ns
        return ns

    def _write(self, topic: str, ns: int, msg) -> None:
        """A Foxglove message object (protobuf) or a dict (JSON)."""
        if self._closed:
            raise RuntimeError(f"episode log {self.path} is closed")
        ch, schema, enc = self._channel(topic)
        data = (msg.encode() if enc == "protobuf" else
                json.dumps(msg, allow_nan=False, separators=(",", ":")).encode())
        ch.log(data, log_time=ns)
        if self.live is not None:
            self.live.log(topic, schema, enc, data, ns)
        self._unflushed += 1
        if self._unflushed >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk and flush the file, so a crash loses nothing before here."""
        self._writer.flush()
        self._unflushed = 0

    def _write_metadata(self, metadata: dict) -> None:
        meta = _jsonable(dict(metadata or {}), strict=False)
        msg = {"format_version": FORMAT_VERSION, "metadata": meta, "goal": _flat(self.goal),
               "object": {"name": self.shape.name, "thickness": float(self.shape.thickness),
                          "outline": _xy(self.shape.outline)}}
        self._write("/pushaff/metadata", 0, msg)
        # MCAP metadata record too, for `mcap info` and Foxglove's metadata view
        self._writer.write_metadata("pushaff.episode",
                                    {k: json.dumps(v) for k, v in meta.items()})
        self.flush()

    # ---- public API -------------------------------------------------------------------
    def observation(self, obs: Observation) -> None:
        """Images (those not None), calibration, transforms, ground truth and scene."""
        ns = self._ns(obs.time)
        self._write("/pushaff/observation", ns, {
            "time": float(obs.time), "pose": _flat(obs.pose), "pusher": _flat(obs.pusher),
            "camera_K": _flat(obs.camera_K), "camera_T_world": _flat(obs.camera_T_world),
            "measured_pose": _flat(obs.measured_pose), "yaw_offset": float(obs.yaw_offset)})
        if obs.rgb is not None:
            self._write("/camera/rgb", ns, _raw_image(ns, np.asarray(obs.rgb, np.uint8), "rgb8"))
        if obs.depth is not None:
            self._write("/camera/depth", ns, depth_image(ns, obs.depth, self.depth_encoding))
        if obs.mask is not None:
            mask = np.where(np.asarray(obs.mask, bool), 255, 0).astype(np.uint8)
            self._write("/camera/mask", ns, _raw_image(ns, mask, "mono8"))
        if obs.camera_K is not None:
            self._write("/camera/calibration", ns, self._calibration(ns, obs))
        self._write("/tf", ns, fm.FrameTransforms(transforms=self._transforms(ns, obs)))
        self._write("/scene", ns, fm.SceneUpdate(entities=self._state_entities(ns, obs)))

    def _calibration(self, ns: int, obs: Observation) -> fm.CameraCalibration:
        K = np.asarray(obs.camera_K, dtype=float).reshape(3, 3)
        img = obs.rgb if obs.rgb is not None else obs.depth
        h, w = (0, 0) if img is None else np.shape(img)[:2]
        P = np.hstack([K, np.zeros((3, 1))])
        return fm.CameraCalibration(timestamp=_stamp(ns), frame_id="camera", width=int(w),
                                    height=int(h), distortion_model="plumb_bob", D=[0.0] * 5,
                                    K=_flat(K), R=_flat(np.eye(3)), P=_flat(P))

    def _transforms(self, ns: int, obs: Observation) -> list:
        g = self.goal
        tfs = [_transform(ns, "goal", _vec3(g[0], g[1]), _yaw_quat(g[2]))]
        if obs.pose is not None:
            p = np.asarray(obs.pose, float)
            tfs.append(_transform(ns, "object", _vec3(p[0], p[1]), _yaw_quat(p[2])))
        if obs.pusher is not None:
            tfs.append(_transform(ns, "pusher", _vec3(*obs.pusher[:2]), _yaw_quat(0.0)))
        if obs.camera_T_world is not None:
            T = np.asarray(obs.camera_T_world, float)
            tfs.append(_transform(ns, "camera", _vec3(*T[:3, 3]), _matrix_quat(T[:3, :3])))
        return tfs

    def _state_entities(self, ns: int, obs: Observation) -> list:
        # the goal goes out with every frame so that seeking in Foxglove always shows it
        ents = [_entity(ns, "goal", lines=[
            _loop(self.shape.transformed(self.goal), self._z, _color(*GOAL_COLOR))])]
        if obs.pose is not None:
            pts = self.shape.transformed(np.asarray(obs.pose, float))
            ents.append(_entity(ns, "object", lines=[_loop(pts, self._z, _color(*GT_COLOR))]))
        if obs.pusher is not None:
            ents.append(_entity(ns, "pusher", spheres=[
                _sphere(obs.pusher, self._z, PUSHER_DIAMETER, _color(*PUSHER_COLOR))]))
        return ents

    def estimate(self, time: float, mean: np.ndarray, cov: np.ndarray,
                 replay: bool = False) -> None:
        """State estimate: mean (px, py, theta, cx, cy, l, mu) and its covariance
        (`replay`: a replay's re-estimate, /replay/estimate, drawn as `replay_estimate`)."""
        ns = self._ns(time)
        mean = np.asarray(mean, float).ravel()
        cov = np.asarray(cov, float).reshape(len(mean), len(mean))
        self._write("/replay/estimate" if replay else "/pushaff/estimate", ns, {
            "time": float(time), "names": list(STATE_NAMES[:len(mean)]), "mean": _flat(mean),
            "std": _flat(np.sqrt(np.clip(np.diag(cov), 0, None))), "cov": _flat(cov)})
        if len(mean) >= 5 and np.isfinite(mean[:5]).all():
            shape = self.estimate_shape or self.shape
            pts = shape.transformed(mean[:3])
            com = shape.transformed(mean[:3], mean[3:5][None])[0]
            c = _color(*(REPLAY_COLOR if replay else EST_COLOR))
            self._write("/scene", ns, fm.SceneUpdate(entities=[_entity(
                ns, "replay_estimate" if replay else "estimate", lines=[_loop(pts, self._z, c)],
                spheres=[_sphere(com, self._z, 0.006, c)])]))

    def overlay(self, time: float, outlines: dict, arrows: dict | None = None) -> None:
        """More of the scene in world coordinates: the object's outline at other poses
        (name -> (pose, rgb), e.g. models' predictions beside the measured pose) and
        arrows (name -> (start, vector, rgb), e.g. a measured force)."""
        ns = self._ns(time)
        ents = [_entity(ns, name, lines=[_loop(self.shape.transformed(np.asarray(pose, float)),
                                                self._z, _color(*rgb))])
                for name, (pose, rgb) in outlines.items()]
        ents += [_entity(ns, name, arrows=[_arrow(np.asarray(a, float), np.asarray(v, float),
                                                  self._z, _color(*rgb))])
                 for name, (a, v, rgb) in (arrows or {}).items()]
        self._write("/scene", ns, fm.SceneUpdate(entities=ents))

    def plan(self, time: float, plan: dict, replay: bool = False) -> None:
        """The chosen push and its candidates, world frame (see the module docstring);
        `replay`: a replay's plan (/replay/plan, /replay/scene/plan)."""
        ns = self._ns(time)
        msg = {"time": float(time)}
        for k, v in plan.items():
            try:
                msg[str(k)] = _plan_value(k, v)
            except TypeError as e:  # extras that JSON cannot hold are dropped, not fatal
                warnings.warn(f"plan key {k!r} not logged: {e}", stacklevel=2)
        pre = "/replay" if replay else ""
        self._write(pre + "/plan" if replay else "/pushaff/plan", ns, msg)
        self._write(pre + "/scene/plan", ns,
                    fm.SceneUpdate(entities=self._plan_entities(ns, plan)))

    def _plan_entities(self, ns: int, plan: dict) -> list:
        z = self._z + 0.002
        cand = np.asarray(plan.get("candidates", np.zeros((0, 2))), float).reshape(-1, 2)
        scores = np.asarray(plan.get("candidate_scores", []), float).ravel()
        if len(scores) != len(cand):  # no (usable) scores: draw the candidates uncoloured
            scores = np.full(len(cand), np.nan)
        # scores are costs (eq. 1, lower is better): the best candidate is drawn green
        finite = scores[np.isfinite(scores)]
        lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 0.0)
        good = (hi - scores) / (hi - lo) if hi > lo else np.where(np.isfinite(scores), 1.0, np.nan)
        spheres = [_sphere(c, z, 0.006, _score_color(g))
                   for c, g in zip(cand, good, strict=True)]
        texts = [_text(c, z + 0.01, f"{s:.3g}", _color(1, 1, 1))
                 for c, s in zip(cand, scores, strict=True)]
        ents = [_entity(ns, "candidates", spheres=spheres, texts=texts)]
        push = plan.get("push")
        contact = plan.get("contact")
        if contact is not None and push is not None and np.hypot(*np.ravel(push)[:2]) > 0:
            c, u = np.ravel(contact).astype(float), np.ravel(push).astype(float)
            pc = _color(*PUSH_COLOR)
            ents.append(_entity(ns, "push", arrows=[_arrow(c, u, z, pc)],
                                spheres=[_sphere(c, z, 0.008, pc)]))
        else:  # remove a stale arrow from the previous step
            ents.append(_entity(ns, "push"))
        return ents

    def action(self, time: float, result: PushResult) -> None:
        """The executed push and the camera frames taken during it (what an estimator
        that follows the push saw: a replay feeds them again)."""
        ns = self._ns(time)
        for f in result.frames:
            self._write("/pushaff/push_frame", ns, {
                "time": float(f.time), "yaw_offset": float(f.yaw_offset),
                "camera_K": _flat(f.camera_K), "camera_T_world": _flat(f.camera_T_world)})
            if f.rgb is not None:
                self._write("/camera/push/rgb", ns,
                            _raw_image(ns, np.asarray(f.rgb, np.uint8), "rgb8"))
            if f.depth is not None:
                self._write("/camera/push/depth", ns,
                            depth_image(ns, f.depth, self.depth_encoding))
        self._write("/pushaff/action", ns, {
            "time": float(time), "start": _flat(result.start), "end": _flat(result.end),
            "duration": float(result.duration), "contact_lost": bool(result.contact_lost),
            "path": _xy(result.path)})

    def metrics(self, time: float, metrics: dict, topic: str = "/pushaff/metrics") -> None:
        ns = self._ns(time)
        values = {str(k): _jsonable(v, strict=False) for k, v in metrics.items()}
        if topic not in self._channels:  # declare the first call's keys to plot
            fields = {k: f for k, v in values.items() if (f := _field_schema(v)) is not None}
            self._channel(topic, {**SCHEMAS["pushaff.Metrics"], "properties": {
                "time": _NUM, "values": {**_FREE, "properties": fields}}})
        self._write(topic, ns, {"time": float(time), "values": values})

    def close(self, summary: dict | None = None) -> None:
        """Write the summary (if given) and finish the file; idempotent."""
        if self._closed:
            return
        try:
            if summary is not None:
                s = _jsonable(dict(summary), strict=False)
                self._write("/pushaff/summary", self._last_ns, {"summary": s})
                self._writer.write_metadata("pushaff.summary",
                                            {k: json.dumps(v) for k, v in s.items()})
        finally:
            self._closed = True
            try:
                for ch, _, _ in self._channels.values():
                    ch.close()
            finally:
                self._writer.close()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # an episode that died still gets a finished file, with the error as its summary
        self.close(None if exc is None else {"error": repr(exc)})


# ---- reader -----------------------------------------------------------------------------
class Record(NamedTuple):
    topic: str
    schema: str
    log_time: int  # nanoseconds of rig time
    data: dict


MCAP_MAGIC = b"\x89MCAP0\r\n"


class CorruptLogError(InputFileError):
    """An MCAP file damaged inside (a failed checksum, bytes that are no record, the end of
    a finished file present): not merely unfinished; the message names the file."""


def _ends_with_magic(path) -> bool:
    """Whether the file ends with MCAP's magic: the writer finished it (a file cut short by
    a crash, or a copy of one still being written, does not)."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() < 2 * len(MCAP_MAGIC):
            return False
        f.seek(-len(MCAP_MAGIC), 2)
        return f.read() == MCAP_MAGIC


def _summary_crc(path, footer: Footer) -> int:
    """The summary CRC of the file as it is, to compare with the footer's (the reader checks
    the data section's, not the summary's): CRC32 from the summary's start to the footer's
    summary_crc field; the footer's own value where it has none."""
    import zlib

    if not footer.summary_start or not footer.summary_crc:
        return footer.summary_crc
    with open(path, "rb") as f:
        f.seek(0, 2)
        end = f.tell() - len(MCAP_MAGIC) - 4  # the 4-byte crc itself, then the magic
        f.seek(footer.summary_start)
        data = f.read(max(0, end - footer.summary_start))
    return zlib.crc32(data)


def _why(e: BaseException) -> str:
    first = (str(e).strip().splitlines() or [""])[0]
    return f"{type(e).__name__}: {first[:120]}" if first else type(e).__name__


class _Decoder:
    """Messages of one schema to plain dicts: JSON as it is; protobuf through the message
    class built from the schema's own FileDescriptorSet (no generated code), then as a
    dict with the proto field names, enums as numbers, bytes as base64 text."""

    def __init__(self, schema: Schema):
        self.name, self.encoding = schema.name, schema.encoding
        self.cls = None
        if schema.encoding == "protobuf":
            from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

            pool = descriptor_pool.DescriptorPool()
            for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(f)
            self.cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))

    def __call__(self, data: bytes) -> dict:
        if self.cls is None:
            return json.loads(data)
        from google.protobuf.json_format import MessageToDict

        return MessageToDict(self.cls.FromString(data), preserving_proto_field_name=True,
                             use_integers_for_enums=True,
                             always_print_fields_with_no_presence=True)


def read_records(path) -> tuple[list[Record], bool]:
    """All messages in file order, decoded, and whether the file was finished.

    A file cut short by a crash is read sequentially up to the last complete chunk (with a
    warning). A file that is not MCAP (nothing readable) is an InputFileError, one damaged
    inside a CorruptLogError: a failed checksum, or a read error in a file that ends as a
    finished one does (flipped bytes, not a cut); both name the file.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"no such episode log: {path}")
    records: list[Record] = []
    schemas: dict[int, _Decoder] = {}
    channels: dict[int, tuple[str, _Decoder]] = {}
    complete = False
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = _Decoder(rec)
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, schemas[rec.schema_id])
                elif isinstance(rec, Message):
                    topic, dec = channels[rec.channel_id]
                    records.append(Record(topic, dec.name, rec.log_time, dec(rec.data)))
                elif isinstance(rec, Footer):
                    crc = _summary_crc(path, rec)
                    if crc != rec.summary_crc:
                        raise CRCValidationError(rec.summary_crc, crc, rec)
                    complete = True
        except Exception as e:  # an error in the tail of a file the writer never finished
            size = path.stat().st_size
            if isinstance(e, CRCValidationError) or _ends_with_magic(path):
                raise CorruptLogError(
                    f"{path}: corrupt MCAP file ({size} bytes, damaged after "
                    f"{len(records)} readable messages; {_why(e)}): re-copy or re-record "
                    f"it") from e
            if not records:
                raise InputFileError(f"{path}: not a readable MCAP episode log ({size} bytes; "
                                     f"{_why(e)}): cut before its first message, or not an "
                                     f"MCAP file") from e
            warnings.warn(f"{path}: unfinished MCAP file, read up to the cut "
                          f"({type(e).__name__}: {e})", stacklevel=2)
            complete = False
    return records, complete


@dataclass
class Estimate:
    time: float
    mean: np.ndarray  # (7,) px, py, theta, cx, cy, l, mu
    cov: np.ndarray  # (7, 7)


_PLAN_SHAPES = {"contact": (2,), "normal": (2,), "push": (2,), "predicted": (3,),
                "candidate_scores": (-1,)}


@dataclass
class Plan:
    time: float
    contact: np.ndarray | None = None  # (2,) world frame
    normal: np.ndarray | None = None  # (2,) inward unit normal
    push: np.ndarray | None = None  # (2,) pusher displacement
    score: float | None = None
    predicted: np.ndarray | None = None  # (3,) dx, dy, dtheta
    candidates: np.ndarray | None = None  # (k, 2)
    candidate_scores: np.ndarray | None = None  # (k,)
    plan_ms: float | None = None
    extra: dict = field(default_factory=dict)  # any other keys, as parsed JSON

    @classmethod
    def from_msg(cls, msg: dict) -> Plan:
        msg = dict(msg)
        kw = {k: _array(msg.pop(k, None), s) for k, s in _PLAN_SHAPES.items()}
        kw["candidates"] = _points(msg.pop("candidates", None))
        for k in ("score", "plan_ms"):  # absent: None; logged null (non-finite): NaN
            if k in msg:
                v = msg.pop(k)
                kw[k] = math.nan if v is None else float(v)
        return cls(time=msg.pop("time"), **kw, extra=msg)


@dataclass
class Step:
    """One observation and what followed it until the next one."""

    time: float
    observation: Observation
    estimate: Estimate | None = None  # the last estimate after the observation
    plan: Plan | None = None
    action: PushResult | None = None
    metrics: dict = field(default_factory=dict)
    push_frames: list = field(default_factory=list)  # Observations during the push


@dataclass
class Episode:
    metadata: dict
    summary: dict | None
    object_name: str
    outline: np.ndarray  # (V, 2) object frame
    thickness: float
    goal: np.ndarray  # (3,) x, y, theta
    steps: list[Step]
    complete: bool = True  # False for a file the writer never finished

    @property
    def shape(self) -> Shape:
        return Shape(self.object_name, self.outline, self.thickness, source="mcap log")


def _observation(msg: dict) -> Observation:
    return Observation(time=msg["time"], pose=_array(msg.get("pose")),
                       pusher=_array(msg.get("pusher")),
                       camera_K=_array(msg.get("camera_K"), (3, 3)),
                       camera_T_world=_array(msg.get("camera_T_world"), (4, 4)),
                       measured_pose=_array(msg.get("measured_pose")),
                       yaw_offset=float(msg.get("yaw_offset") or 0.0))


def _push_result(msg: dict) -> PushResult:
    return PushResult(start=_array(msg["start"]), end=_array(msg["end"]),
                      duration=msg["duration"], contact_lost=msg["contact_lost"],
                      path=_points(msg["path"]))


def _attach(step: Step, topic: str, msg: dict) -> None:
    """Put a message that followed an observation into that observation's step."""
    obs = step.observation
    if topic == "/camera/rgb":
        obs.rgb = _decode_image(msg)
    elif topic == "/camera/depth":
        obs.depth = _depth_m(msg)
    elif topic == "/camera/mask":
        obs.mask = _decode_image(msg) > 0
    elif topic == "/pushaff/estimate":
        mean = _array(msg["mean"])
        step.estimate = Estimate(msg["time"], mean, _array(msg["cov"], (len(mean), len(mean))))
    elif topic == "/pushaff/plan":
        step.plan = Plan.from_msg(msg)
    elif topic == "/pushaff/push_frame":
        step.push_frames.append(Observation(
            time=msg["time"], pose=None, camera_K=_array(msg.get("camera_K"), (3, 3)),
            camera_T_world=_array(msg.get("camera_T_world"), (4, 4)),
            yaw_offset=float(msg.get("yaw_offset") or 0.0)))
    elif topic == "/camera/push/rgb" and step.push_frames:
        step.push_frames[-1].rgb = _decode_image(msg)
    elif topic == "/camera/push/depth" and step.push_frames:
        step.push_frames[-1].depth = _depth_m(msg)
    elif topic == "/pushaff/action":
        step.action = _push_result(msg)
        step.action.frames = step.push_frames
    elif topic == "/pushaff/metrics":
        step.metrics.update({k: math.nan if v is None else v for k, v in msg["values"].items()})


def check_head(path, head: dict | None) -> dict:
    """A log's /pushaff/metadata message, if there is one and its format version is one
    this pushaff reads; else InputFileError naming the file. The one check of every reader
    (read_episode, pushaff.video.load, the status lines of `python -m pushaff.logs`)."""
    if head is None:
        raise InputFileError(f"{path}: no /pushaff/metadata message; not a pushaff episode "
                             "log (or cut before its first message)")
    version = head.get("format_version")
    if version not in READABLE_VERSIONS:
        raise InputFileError(f"{path}: log format version {version}; this pushaff reads "
                             f"versions {list(READABLE_VERSIONS)} (record it again, or use "
                             "the pushaff that wrote it)")
    return head


def read_episode(path) -> Episode:
    """The episode in a log: metadata, object, goal and one Step per observation."""
    records, complete = read_records(path)
    head, summary, steps = None, None, []
    for r in records:
        if r.topic == "/pushaff/metadata":
            head = r.data
        elif r.topic == "/pushaff/summary":
            summary = r.data["summary"]
        elif r.topic == "/pushaff/observation":
            steps.append(Step(time=r.data["time"], observation=_observation(r.data)))
        elif steps:  # messages before the first observation belong to no step
            _attach(steps[-1], r.topic, r.data)
    obj = check_head(path, head)["object"]
    return Episode(metadata=head["metadata"], summary=summary, object_name=obj["name"],
                   outline=_points(obj["outline"]), thickness=obj["thickness"],
                   goal=_array(head["goal"]), steps=steps, complete=complete)


# ---- CLI --------------------------------------------------------------------------------
def describe(path) -> str:
    """Topics, message counts, duration, metadata and summary of a log, as text."""
    records, complete = read_records(path)
    counts: dict[tuple[str, str], int] = {}
    for r in records:
        counts[(r.topic, r.schema)] = counts.get((r.topic, r.schema), 0) + 1
    times = [r.log_time for r in records]
    duration = (max(times) - min(times)) * 1e-9 if times else 0.0
    lines = [f"file:      {path}{'' if complete else '  (UNFINISHED: writer did not close)'}",
             f"messages:  {len(records)}", f"duration:  {duration:.3f} s", "topics:"]
    width = max([len(t) for t, _ in counts] + [5])
    lines += [f"  {t:<{width}}  {n:>6}  {s}" for (t, s), n in counts.items()]
    for r in records:
        if r.topic == "/pushaff/metadata":
            lines.append(f"object:    {r.data['object']['name']}   goal: {r.data['goal']}")
            lines.append("metadata:  " + json.dumps(r.data["metadata"], indent=2))
        elif r.topic == "/pushaff/summary":
            lines.append("summary:   " + json.dumps(r.data["summary"], indent=2))
    return "\n".join(lines)


def status_line(path) -> tuple[str, bool]:
    """One line about a log (OK / UNFINISHED / CORRUPT / UNREADABLE, messages, duration,
    object, summary) and whether it is usable (not corrupt nor unreadable)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an unfinished file: said in the line
            records, complete = read_records(path)
    except CorruptLogError as e:
        return f"{path}: CORRUPT  {str(e).split(': ', 1)[-1]}", False
    except InputFileError as e:
        return f"{path}: UNREADABLE  {str(e).split(': ', 1)[-1]}", False
    try:
        check_head(path, next((r.data for r in records if r.topic == "/pushaff/metadata"),
                              None))
    except InputFileError as e:
        return f"{path}: UNREADABLE  {str(e).split(': ', 1)[-1]}", False
    times = [r.log_time for r in records]
    duration = (max(times) - min(times)) * 1e-9 if times else 0.0
    parts = [f"{path}: {'OK' if complete else 'UNFINISHED'}", f"{len(records)} messages",
             f"{duration:.1f} s"]
    for r in records:
        if r.topic == "/pushaff/metadata":
            parts.append(f"object {r.data['object']['name']}")
        elif r.topic == "/pushaff/summary":
            parts.append("summary " + json.dumps(r.data["summary"], separators=(",", ":")))
    return ", ".join(parts), True


def main(argv: list[str] | None = None) -> int:
    """A file: its description (a corrupt or unreadable one is an error). A directory: one
    line per .mcap log under it (recursively); status 1 if any is corrupt or unreadable.
    `render ...`: an episode video (pushaff.video)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["render"]:
        from pushaff.video import main as render

        return render(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m pushaff.logs", description=describe.__doc__)
    ap.add_argument("paths", type=Path, nargs="+", metavar="file|dir",
                    help="episode log (.mcap), or a directory of them (one line each); "
                    "`render <logs> --out <mp4|gif|png>` renders a video")
    args = ap.parse_args(argv)
    bad = 0
    for path in args.paths:
        if path.is_dir():
            logs = sorted(path.rglob("*.mcap"))
            if not logs:
                raise InputFileError(f"{path}: no .mcap episode logs in this directory")
            for log in logs:
                line, ok = status_line(log)
                print(line)
                bad += not ok
            if bad:
                print(f"{bad} of {len(logs)} logs under {path} are corrupt or unreadable",
                      file=sys.stderr)
        elif len(args.paths) > 1:
            line, ok = status_line(path)
            print(line)
            bad += not ok
        else:
            if not path.exists():
                raise MissingFileError(f"no such episode log: {path} (give an .mcap file or a "
                                       f"directory of them)")
            print(describe(path))
            line, ok = status_line(path)  # a version this pushaff does not read: status 1
            if not ok:
                print(line, file=sys.stderr)
                bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    from pushaff.entry import cli

    sys.exit(cli(main))

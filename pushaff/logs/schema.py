"""The log format: its version, the topics' schemas, and the conversions between the
messages and numpy (images, depth, points); shared by the recorder and the reader."""

from __future__ import annotations

import base64
import json
import math
from typing import Any

import foxglove
import numpy as np
from foxglove import messages as fm
from numpy.typing import ArrayLike

FORMAT_VERSION = 2  # 1: Foxglove's schemas as JSON (the first log writer), still read
READABLE_VERSIONS = (1, 2)
WORLD = "world"
STATE_NAMES = ("px", "py", "theta", "cx", "cy", "l", "mu")



# ---- JSON schemas of the /pushaff messages -----------------------------------------------
def _obj(title: str | None = None, **props: dict) -> dict:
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


def _flat(a: ArrayLike | None) -> list | None:
    """A numeric array as a flat row-major list of floats (None stays None)."""
    return None if a is None else _jsonable(np.asarray(a, dtype=float).ravel())


def _xy(a: ArrayLike) -> list[dict]:
    """(n, 2) points as [{x, y}, ...]."""
    return [{"x": x, "y": y} for x, y in _jsonable(np.asarray(a, float).reshape(-1, 2))]


def _array(v: list | None, shape: tuple | None = None) -> np.ndarray | None:
    """Back from a flat list; null entries are NaN."""
    if v is None:
        return None
    a = np.array(v, dtype=float)
    return a.reshape(shape) if shape is not None else a


def _points(v: list[dict] | None) -> np.ndarray | None:
    """Back from [{x, y}, ...] to (n, 2)."""
    return None if v is None else _array([[p["x"], p["y"]] for p in v], (-1, 2))


def _plan_value(key: str, v: Any) -> Any:
    """A plan entry in its logged form: declared keys as the schema says, extras as JSON."""
    if key == "candidates":
        return _xy(v)
    if key in ("score", "plan_ms"):
        return _jsonable(float(v))
    if key in ("contact", "normal", "push", "predicted", "candidate_scores"):
        return _flat(v)
    return _jsonable(v)


def _field_schema(v: object) -> dict | None:
    """Schema of a plain JSON value for a declared field, None for composite ones."""
    if isinstance(v, bool):
        return _BOOL
    if isinstance(v, str):
        return _STR
    return _NUM if v is None or isinstance(v, (int, float)) else None


# ---- Foxglove messages ------------------------------------------------------------------
def _stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _vec3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> fm.Vector3:
    return fm.Vector3(x=float(x), y=float(y), z=float(z))


def _point3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> fm.Point3:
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


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, theta: float = 0.0) -> fm.Pose:
    return fm.Pose(position=_vec3(x, y, z), orientation=_yaw_quat(theta))


def _color(r: float, g: float, b: float, a: float = 1.0) -> fm.Color:
    return fm.Color(r=float(r), g=float(g), b=float(b), a=float(a))


def _transform(ns: int, child: str, translation: fm.Vector3, rotation: fm.Quaternion
               ) -> fm.FrameTransform:
    return fm.FrameTransform(timestamp=_stamp(ns), parent_frame_id=WORLD, child_frame_id=child,
                             translation=translation, rotation=rotation)


def _entity(ns: int, id: str, **prims: list) -> fm.SceneEntity:
    """A world-frame SceneEntity (no primitives: it replaces, so removes, an old one)."""
    return fm.SceneEntity(timestamp=_stamp(ns), frame_id=WORLD, id=id,
                          lifetime=fm.Duration(sec=0, nsec=0), frame_locked=False, **prims)


def _loop(pts: np.ndarray, z: float, color: fm.Color, thickness: float = 0.002) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, pose=_pose(),
                            thickness=thickness, scale_invariant=False,
                            points=[_point3(x, y, z) for x, y in pts], color=color)


def _sphere(xy: np.ndarray, z: float, diameter: float, color: fm.Color
            ) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=_pose(xy[0], xy[1], z),
                              size=_vec3(diameter, diameter, diameter), color=color)


def _text(xy: np.ndarray, z: float, text: str, color: fm.Color) -> fm.TextPrimitive:
    return fm.TextPrimitive(pose=_pose(xy[0], xy[1], z), billboard=True, font_size=12.0,
                            scale_invariant=True, color=color, text=text)


def _arrow(start: np.ndarray, vec: np.ndarray, z: float, color: fm.Color
           ) -> fm.ArrowPrimitive:
    length = float(np.hypot(*vec))
    return fm.ArrowPrimitive(pose=_pose(start[0], start[1], z, math.atan2(vec[1], vec[0])),
                             shaft_length=0.75 * length, shaft_diameter=0.003,
                             head_length=0.25 * length, head_diameter=0.008, color=color)


def _score_color(good: float) -> fm.Color:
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


def depth_image(ns: int, depth: ArrayLike, encoding: str) -> fm.RawImage:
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

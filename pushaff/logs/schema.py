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


NUMBER, _STR, _BOOL = {"type": "number"}, {"type": "string"}, {"type": "boolean"}
_UINT = {"type": "integer", "minimum": 0}

# Shaped so Foxglove's JSON-schema parser (mcap-support parseJsonSchema) accepts them: one
# type per field, no arrays of arrays, `properties` on every object. A null value
# (unknown, or a non-finite float) is fine at run time.
_XY = _obj("pushaff.Point2", x=NUMBER, y=NUMBER)
_VEC = _arr(NUMBER)
FREE_OBJECT = {**_obj(), "additionalProperties": True}  # a free dict: its keys are not declared
_PUSHAFF = {
    "pushaff.EpisodeMetadata": _obj(
        format_version=_UINT, metadata=FREE_OBJECT, goal=_arr(NUMBER, 3),
        object=_obj(name=_STR, thickness=NUMBER, outline=_arr(_XY))),
    "pushaff.Observation": _obj(time=NUMBER, pose=_arr(NUMBER, 3), pusher=_arr(NUMBER, 2),
                                camera_K=_arr(NUMBER, 9), camera_T_world=_arr(NUMBER, 16),
                                measured_pose=_arr(NUMBER, 3), yaw_offset=NUMBER),
    "pushaff.PushFrame": _obj(time=NUMBER, yaw_offset=NUMBER, camera_K=_arr(NUMBER, 9),
                              camera_T_world=_arr(NUMBER, 16)),
    "pushaff.StateEstimate": _obj(time=NUMBER, names=_arr(_STR), mean=_VEC, std=_VEC, cov=_VEC),
    "pushaff.Plan": {**_obj(time=NUMBER, contact=_VEC, normal=_VEC, push=_VEC, score=NUMBER,
                            predicted=_VEC, candidates=_arr(_XY), candidate_scores=_VEC,
                            plan_ms=NUMBER), "additionalProperties": True},
    "pushaff.PushResult": _obj(time=NUMBER, start=_VEC, end=_VEC, duration=NUMBER,
                               contact_lost=_BOOL, path=_arr(_XY)),
    "pushaff.Metrics": _obj(time=NUMBER, values=FREE_OBJECT),  # values declared from the first call
    "pushaff.EpisodeSummary": _obj(summary=FREE_OBJECT),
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
def jsonable(v: Any, strict: bool = True) -> Any:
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
        return jsonable(v.tolist(), strict)
    if isinstance(v, dict):
        return {str(k): jsonable(x, strict) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x, strict) for x in v]
    if strict:
        raise TypeError(f"not JSON-serialisable: {type(v).__name__}")
    return str(v)


def flat_list(a) -> list | None:
    """A numeric array as a flat row-major list of floats (None stays None)."""
    return None if a is None else jsonable(np.asarray(a, dtype=float).ravel())


def xy_points(a) -> list[dict]:
    """(n, 2) points as [{x, y}, ...]."""
    return [{"x": x, "y": y} for x, y in jsonable(np.asarray(a, float).reshape(-1, 2))]


def to_array(v, shape: tuple | None = None) -> np.ndarray | None:
    """Back from a flat list; null entries are NaN."""
    if v is None:
        return None
    a = np.array(v, dtype=float)
    return a.reshape(shape) if shape is not None else a


def to_points(v) -> np.ndarray | None:
    """Back from [{x, y}, ...] to (n, 2)."""
    return None if v is None else to_array([[p["x"], p["y"]] for p in v], (-1, 2))


def plan_value(key: str, v):
    """A plan entry in its logged form: declared keys as the schema says, extras as JSON."""
    if key == "candidates":
        return xy_points(v)
    if key in ("score", "plan_ms"):
        return jsonable(float(v))
    if key in ("contact", "normal", "push", "predicted", "candidate_scores"):
        return flat_list(v)
    return jsonable(v)


def field_schema(v) -> dict | None:
    """Schema of a plain JSON value for a declared field, None for composite ones."""
    if isinstance(v, bool):
        return _BOOL
    if isinstance(v, str):
        return _STR
    return NUMBER if v is None or isinstance(v, (int, float)) else None


# ---- Foxglove messages ------------------------------------------------------------------
def fg_stamp(ns: int) -> fm.Timestamp:
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def fg_vec3(x=0.0, y=0.0, z=0.0) -> fm.Vector3:
    return fm.Vector3(x=float(x), y=float(y), z=float(z))


def _point3(x=0.0, y=0.0, z=0.0) -> fm.Point3:
    return fm.Point3(x=float(x), y=float(y), z=float(z))


def fg_yaw_quat(theta: float) -> fm.Quaternion:
    return fm.Quaternion(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))


def fg_matrix_quat(R: np.ndarray) -> fm.Quaternion:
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
    return fm.Pose(position=fg_vec3(x, y, z), orientation=fg_yaw_quat(theta))


def fg_color(r, g, b, a=1.0) -> fm.Color:
    return fm.Color(r=float(r), g=float(g), b=float(b), a=float(a))


def fg_transform(ns: int, child: str, translation, rotation) -> fm.FrameTransform:
    return fm.FrameTransform(timestamp=fg_stamp(ns), parent_frame_id=WORLD, child_frame_id=child,
                             translation=translation, rotation=rotation)


def fg_entity(ns: int, id: str, **prims) -> fm.SceneEntity:
    """A world-frame SceneEntity (no primitives: it replaces, so removes, an old one)."""
    return fm.SceneEntity(timestamp=fg_stamp(ns), frame_id=WORLD, id=id,
                          lifetime=fm.Duration(sec=0, nsec=0), frame_locked=False, **prims)


def fg_loop(pts: np.ndarray, z: float, color, thickness: float = 0.002) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineLoop, pose=_pose(),
                            thickness=thickness, scale_invariant=False,
                            points=[_point3(x, y, z) for x, y in pts], color=color)


def fg_sphere(xy, z: float, diameter: float, color) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=_pose(xy[0], xy[1], z),
                              size=fg_vec3(diameter, diameter, diameter), color=color)


def fg_text(xy, z: float, text: str, color) -> fm.TextPrimitive:
    return fm.TextPrimitive(pose=_pose(xy[0], xy[1], z), billboard=True, font_size=12.0,
                            scale_invariant=True, color=color, text=text)


def fg_arrow(start, vec, z: float, color) -> fm.ArrowPrimitive:
    length = float(np.hypot(*vec))
    return fm.ArrowPrimitive(pose=_pose(start[0], start[1], z, math.atan2(vec[1], vec[0])),
                             shaft_length=0.75 * length, shaft_diameter=0.003,
                             head_length=0.25 * length, head_diameter=0.008, color=color)


def score_color(good: float):
    """Red (worst, 0) to green (best, 1); grey for unknown."""
    if not math.isfinite(good):
        return fg_color(0.6, 0.6, 0.6)
    good = min(max(good, 0.0), 1.0)
    return fg_color(1.0 - good, good, 0.0)


GT_COLOR, EST_COLOR, GOAL_COLOR = (0.2, 0.4, 1.0), (1.0, 0.6, 0.0), (0, 0.8, 0.2)
PUSHER_COLOR, PUSH_COLOR = (0.5, 0.5, 0.5), (1.0, 0.0, 0.3)
REPLAY_COLOR = (0.8, 0.2, 0.9)
PUSHER_DIAMETER = 0.0094


def fg_raw_image(ns: int, img: np.ndarray, encoding: str) -> fm.RawImage:
    img = np.ascontiguousarray(img)
    h, w = img.shape[:2]
    return fm.RawImage(timestamp=fg_stamp(ns), frame_id="camera", width=w, height=h,
                       encoding=encoding, step=img.nbytes // h, data=img.tobytes())


def depth_image(ns: int, depth, encoding: str) -> fm.RawImage:
    """32FC1: metres as they are (NaN holes kept); 16UC1: millimetres, holes 0."""
    if encoding == "16UC1":
        mm = np.nan_to_num(np.asarray(depth, float) * 1e3, nan=0.0, posinf=0.0)
        return fg_raw_image(ns, np.clip(np.round(mm), 0, 65535).astype("<u2"), "16UC1")
    return fg_raw_image(ns, np.asarray(depth, dtype="<f4"), "32FC1")


_IMAGE_DTYPES = {"rgb8": (np.uint8, 3), "mono8": (np.uint8, 1), "8UC1": (np.uint8, 1),
                 "32FC1": (np.dtype("<f4"), 1), "16UC1": (np.dtype("<u2"), 1)}


def image_bytes(msg: dict) -> bytes:
    """The pixel bytes of a decoded RawImage (base64 text in a decoded message)."""
    data = msg["data"]
    return data if isinstance(data, bytes) else base64.b64decode(data)


def decode_image(msg: dict) -> np.ndarray:
    dtype, channels = _IMAGE_DTYPES[msg["encoding"]]
    h, w, step = int(msg["height"]), int(msg["width"]), int(msg["step"])
    raw = np.frombuffer(image_bytes(msg), np.uint8).reshape(h, step)
    row_bytes = w * channels * np.dtype(dtype).itemsize  # rows may be padded to `step`
    img = raw[:, :row_bytes].copy().view(dtype).reshape(h, w, channels)  # writable, own memory
    return img[..., 0] if channels == 1 else img


def depth_metres(msg: dict) -> np.ndarray:
    depth = decode_image(msg)
    # 16UC1 is the millimetre convention of depth sensors (0: no reading)
    if depth.dtype == np.uint16:
        return np.where(depth > 0, depth * np.float32(1e-3), np.float32(np.nan)).astype(
            np.float32)
    return depth.astype(np.float32)

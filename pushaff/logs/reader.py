"""Reading an episode back: records, format-version check, typed steps (`read_episode`)."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from pushaff.core.errors import InputFileError, MissingFileError
from pushaff.logs.schema import READABLE_VERSIONS, decode_image, depth_metres, to_array, to_points  # noqa: F401
from pushaff.objects.shape import Shape
from pushaff.rig.base import Observation, PushResult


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


def _ends_with_magic(path: str | Path) -> bool:
    """Whether the file ends with MCAP's magic: the writer finished it (a file cut short by
    a crash, or a copy of one still being written, does not)."""
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() < 2 * len(MCAP_MAGIC):
            return False
        f.seek(-len(MCAP_MAGIC), 2)
        return f.read() == MCAP_MAGIC


def _summary_crc(path: str | Path, footer: Footer) -> int:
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


def read_records(path: str | Path) -> tuple[list[Record], bool]:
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
class PlanRecord:
    """A plan as a log holds it (`/pushaff/plan`): what a planner's Plan was when recorded."""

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
    def from_msg(cls, msg: dict) -> PlanRecord:
        msg = dict(msg)
        kw = {k: to_array(msg.pop(k, None), s) for k, s in _PLAN_SHAPES.items()}
        kw["candidates"] = to_points(msg.pop("candidates", None))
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
    plan: PlanRecord | None = None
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
    return Observation(time=msg["time"], pose=to_array(msg.get("pose")),
                       pusher=to_array(msg.get("pusher")),
                       camera_K=to_array(msg.get("camera_K"), (3, 3)),
                       camera_T_world=to_array(msg.get("camera_T_world"), (4, 4)),
                       measured_pose=to_array(msg.get("measured_pose")),
                       yaw_offset=float(msg.get("yaw_offset") or 0.0))


def _push_result(msg: dict) -> PushResult:
    return PushResult(start=to_array(msg["start"]), end=to_array(msg["end"]),
                      duration=msg["duration"], contact_lost=msg["contact_lost"],
                      path=to_points(msg["path"]))


def _attach(step: Step, topic: str, msg: dict) -> None:
    """Put a message that followed an observation into that observation's step."""
    obs = step.observation
    if topic == "/camera/rgb":
        obs.rgb = decode_image(msg)
    elif topic == "/camera/depth":
        obs.depth = depth_metres(msg)
    elif topic == "/camera/mask":
        obs.mask = decode_image(msg) > 0
    elif topic == "/pushaff/estimate":
        mean = to_array(msg["mean"])
        step.estimate = Estimate(msg["time"], mean, to_array(msg["cov"], (len(mean), len(mean))))
    elif topic == "/pushaff/plan":
        step.plan = PlanRecord.from_msg(msg)
    elif topic == "/pushaff/push_frame":
        step.push_frames.append(Observation(
            time=msg["time"], pose=None, camera_K=to_array(msg.get("camera_K"), (3, 3)),
            camera_T_world=to_array(msg.get("camera_T_world"), (4, 4)),
            yaw_offset=float(msg.get("yaw_offset") or 0.0)))
    elif topic == "/camera/push/rgb" and step.push_frames:
        step.push_frames[-1].rgb = decode_image(msg)
    elif topic == "/camera/push/depth" and step.push_frames:
        step.push_frames[-1].depth = depth_metres(msg)
    elif topic == "/pushaff/action":
        step.action = _push_result(msg)
        step.action.frames = step.push_frames
    elif topic == "/pushaff/metrics":
        step.metrics.update({k: math.nan if v is None else v for k, v in msg["values"].items()})


def check_head(path: str | Path, head: dict | None) -> dict:
    """A log's /pushaff/metadata message, if there is one and its format version is one
    this pushaff reads; else InputFileError naming the file. The one check of every reader
    (read_episode, pushaff.logs.render_log.load, the status lines of `python -m pushaff.logs`)."""
    if head is None:
        raise InputFileError(f"{path}: no /pushaff/metadata message; not a pushaff episode "
                             "log (or cut before its first message)")
    version = head.get("format_version")
    if version not in READABLE_VERSIONS:
        raise InputFileError(f"{path}: log format version {version}; this pushaff reads "
                             f"versions {list(READABLE_VERSIONS)} (record it again, or use "
                             "the pushaff that wrote it)")
    return head


def read_episode(path: str | Path) -> Episode:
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
                   outline=to_points(obj["outline"]), thickness=obj["thickness"],
                   goal=to_array(head["goal"]), steps=steps, complete=complete)


REPLAY_SUFFIX = ".replay.mcap"  # evaluation.replay's outputs beside the logs they replay


def logs_in(directory: Path) -> list[Path]:
    """The episode logs under `directory`: every *.mcap, sorted, replay outputs
    (*.replay.mcap) left out."""
    return sorted(f for f in Path(directory).rglob("*.mcap")
                  if not f.name.endswith(REPLAY_SUFFIX))

"""Writing an episode: the MCAP recorder and the Foxglove live view (`viz=live`)."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import foxglove
import numpy as np
from foxglove import messages as fm
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from pushaff.core.errors import ConfigError
from pushaff.logs.schema import (  # noqa: F401 (the message helpers this module builds with)
    EST_COLOR,
    FORMAT_VERSION,
    FREE_OBJECT,
    GOAL_COLOR,
    GT_COLOR,
    NUMBER,
    PUSH_COLOR,
    PUSHER_COLOR,
    PUSHER_DIAMETER,
    REPLAY_COLOR,
    SCHEMAS,
    STATE_NAMES,
    WORLD,
    depth_image,
    fg_arrow,
    fg_color,
    fg_entity,
    fg_loop,
    fg_matrix_quat,
    fg_raw_image,
    fg_sphere,
    fg_stamp,
    fg_text,
    fg_transform,
    fg_vec3,
    fg_yaw_quat,
    field_schema,
    flat_list,
    jsonable,
    plan_value,
    score_color,
    topic_schema,
    xy_points,
)
from pushaff.objects.shape import Shape
from pushaff.rig.base import Observation, PushResult

if TYPE_CHECKING:
    from omegaconf import DictConfig


# ---- live view ----------------------------------------------------------------------------
class LiveView:
    """Foxglove's WebSocket server (the SDK's): every message a recorder writes also goes to
    the Foxglove app connected to ws://host:port (`viz=live`). One per run; binds to
    loopback unless told otherwise; `port=0` picks a free one (`.port`)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "pushaff"
                 ) -> None:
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


LIVE_VIEWS: dict[tuple[str, int], LiveView] = {}  # one server per host and port, for the run


def recorder_options(cfg: DictConfig) -> dict:
    """EpisodeRecorder options of an eval config: `record_depth`, and `viz=live`'s server
    (started on first use, kept for the process)."""
    viz = cfg.get("viz") or {}
    live = None
    if viz.get("name") == "live":
        key = (str(viz.get("host", "127.0.0.1")), int(viz.get("port", 8765)))
        if key not in LIVE_VIEWS:
            LIVE_VIEWS[key] = LiveView(*key)
            print(f"Foxglove live view: open ws://{key[0]}:{LIVE_VIEWS[key].port} in the Foxglove "
                  "app", file=sys.stderr)
        live = LIVE_VIEWS[key]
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

    def __init__(self, path: str | Path, metadata: dict, shape: Shape, goal: np.ndarray,
                 flush_every: int = 20, live: LiveView | None = None,
                 depth_encoding: str = "32FC1") -> None:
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

    def _write(self, topic: str, ns: int, msg: Any) -> None:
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
        meta = jsonable(dict(metadata or {}), strict=False)
        msg = {"format_version": FORMAT_VERSION, "metadata": meta, "goal": flat_list(self.goal),
               "object": {"name": self.shape.name, "thickness": float(self.shape.thickness),
                          "outline": xy_points(self.shape.outline)}}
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
            "time": float(obs.time), "pose": flat_list(obs.pose), "pusher": flat_list(obs.pusher),
            "camera_K": flat_list(obs.camera_K), "camera_T_world": flat_list(obs.camera_T_world),
            "measured_pose": flat_list(obs.measured_pose), "yaw_offset": float(obs.yaw_offset)})
        if obs.rgb is not None:
            self._write("/camera/rgb", ns, fg_raw_image(ns, np.asarray(obs.rgb, np.uint8), "rgb8"))
        if obs.depth is not None:
            self._write("/camera/depth", ns, depth_image(ns, obs.depth, self.depth_encoding))
        if obs.mask is not None:
            mask = np.where(np.asarray(obs.mask, bool), 255, 0).astype(np.uint8)
            self._write("/camera/mask", ns, fg_raw_image(ns, mask, "mono8"))
        if obs.camera_K is not None:
            self._write("/camera/calibration", ns, self._calibration(ns, obs))
        self._write("/tf", ns, fm.FrameTransforms(transforms=self._transforms(ns, obs)))
        self._write("/scene", ns, fm.SceneUpdate(entities=self._state_entities(ns, obs)))

    def _calibration(self, ns: int, obs: Observation) -> fm.CameraCalibration:
        K = np.asarray(obs.camera_K, dtype=float).reshape(3, 3)
        img = obs.rgb if obs.rgb is not None else obs.depth
        h, w = (0, 0) if img is None else np.shape(img)[:2]
        P = np.hstack([K, np.zeros((3, 1))])
        return fm.CameraCalibration(timestamp=fg_stamp(ns), frame_id="camera", width=int(w),
                                    height=int(h), distortion_model="plumb_bob", D=[0.0] * 5,
                                    K=flat_list(K), R=flat_list(np.eye(3)), P=flat_list(P))

    def _transforms(self, ns: int, obs: Observation) -> list:
        g = self.goal
        tfs = [fg_transform(ns, "goal", fg_vec3(g[0], g[1]), fg_yaw_quat(g[2]))]
        if obs.pose is not None:
            p = np.asarray(obs.pose, float)
            tfs.append(fg_transform(ns, "object", fg_vec3(p[0], p[1]), fg_yaw_quat(p[2])))
        if obs.pusher is not None:
            tfs.append(fg_transform(ns, "pusher", fg_vec3(*obs.pusher[:2]), fg_yaw_quat(0.0)))
        if obs.camera_T_world is not None:
            T = np.asarray(obs.camera_T_world, float)
            tfs.append(fg_transform(ns, "camera", fg_vec3(*T[:3, 3]), fg_matrix_quat(T[:3, :3])))
        return tfs

    def _state_entities(self, ns: int, obs: Observation) -> list:
        # the goal goes out with every frame so that seeking in Foxglove always shows it
        ents = [fg_entity(ns, "goal", lines=[
            fg_loop(self.shape.transformed(self.goal), self._z, fg_color(*GOAL_COLOR))])]
        if obs.pose is not None:
            pts = self.shape.transformed(np.asarray(obs.pose, float))
            ents.append(fg_entity(ns, "object", lines=[fg_loop(pts, self._z, fg_color(*GT_COLOR))]))
        if obs.pusher is not None:
            ents.append(fg_entity(ns, "pusher", spheres=[
                fg_sphere(obs.pusher, self._z, PUSHER_DIAMETER, fg_color(*PUSHER_COLOR))]))
        return ents

    def estimate(self, time: float, mean: np.ndarray, cov: np.ndarray,
                 replay: bool = False) -> None:
        """State estimate: mean (px, py, theta, cx, cy, l, mu) and its covariance
        (`replay`: a replay's re-estimate, /replay/estimate, drawn as `replay_estimate`)."""
        ns = self._ns(time)
        mean = np.asarray(mean, float).ravel()
        cov = np.asarray(cov, float).reshape(len(mean), len(mean))
        self._write("/replay/estimate" if replay else "/pushaff/estimate", ns, {
            "time": float(time), "names": list(STATE_NAMES[:len(mean)]), "mean": flat_list(mean),
            "std": flat_list(np.sqrt(np.clip(np.diag(cov), 0, None))), "cov": flat_list(cov)})
        if len(mean) >= 5 and np.isfinite(mean[:5]).all():
            shape = self.estimate_shape or self.shape
            pts = shape.transformed(mean[:3])
            com = shape.transformed(mean[:3], mean[3:5][None])[0]
            c = fg_color(*(REPLAY_COLOR if replay else EST_COLOR))
            self._write("/scene", ns, fm.SceneUpdate(entities=[fg_entity(
                ns, "replay_estimate" if replay else "estimate", lines=[fg_loop(pts, self._z, c)],
                spheres=[fg_sphere(com, self._z, 0.006, c)])]))

    def overlay(self, time: float, outlines: dict, arrows: dict | None = None) -> None:
        """More of the scene in world coordinates: the object's outline at other poses
        (name -> (pose, rgb), e.g. models' predictions beside the measured pose) and
        arrows (name -> (start, vector, rgb), e.g. a measured force)."""
        ns = self._ns(time)
        ents = [fg_entity(ns, name, lines=[fg_loop(self.shape.transformed(np.asarray(pose, float)),
                                                   self._z, fg_color(*rgb))])
                for name, (pose, rgb) in outlines.items()]
        ents += [fg_entity(ns, name, arrows=[fg_arrow(np.asarray(a, float), np.asarray(v, float),
                                                      self._z, fg_color(*rgb))])
                 for name, (a, v, rgb) in (arrows or {}).items()]
        self._write("/scene", ns, fm.SceneUpdate(entities=ents))

    def plan(self, time: float, plan: dict, replay: bool = False) -> None:
        """The chosen push and its candidates, world frame (see the module docstring);
        `replay`: a replay's plan (/replay/plan, /replay/scene/plan)."""
        ns = self._ns(time)
        msg = {"time": float(time)}
        for k, v in plan.items():
            try:
                msg[str(k)] = plan_value(k, v)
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
        spheres = [fg_sphere(c, z, 0.006, score_color(g))
                   for c, g in zip(cand, good, strict=True)]
        texts = [fg_text(c, z + 0.01, f"{s:.3g}", fg_color(1, 1, 1))
                 for c, s in zip(cand, scores, strict=True)]
        ents = [fg_entity(ns, "candidates", spheres=spheres, texts=texts)]
        push = plan.get("push")
        contact = plan.get("contact")
        if contact is not None and push is not None and np.hypot(*np.ravel(push)[:2]) > 0:
            c, u = np.ravel(contact).astype(float), np.ravel(push).astype(float)
            pc = fg_color(*PUSH_COLOR)
            ents.append(fg_entity(ns, "push", arrows=[fg_arrow(c, u, z, pc)],
                                  spheres=[fg_sphere(c, z, 0.008, pc)]))
        else:  # remove a stale arrow from the previous step
            ents.append(fg_entity(ns, "push"))
        return ents

    def action(self, time: float, result: PushResult) -> None:
        """The executed push and the camera frames taken during it (what an estimator
        that follows the push saw: a replay feeds them again)."""
        ns = self._ns(time)
        for f in result.frames:
            self._write("/pushaff/push_frame", ns, {
                "time": float(f.time), "yaw_offset": float(f.yaw_offset),
                "camera_K": flat_list(f.camera_K), "camera_T_world": flat_list(f.camera_T_world)})
            if f.rgb is not None:
                self._write("/camera/push/rgb", ns,
                            fg_raw_image(ns, np.asarray(f.rgb, np.uint8), "rgb8"))
            if f.depth is not None:
                self._write("/camera/push/depth", ns,
                            depth_image(ns, f.depth, self.depth_encoding))
        self._write("/pushaff/action", ns, {
            "time": float(time), "start": flat_list(result.start), "end": flat_list(result.end),
            "duration": float(result.duration), "contact_lost": bool(result.contact_lost),
            "path": xy_points(result.path)})

    def metrics(self, time: float, metrics: dict, topic: str = "/pushaff/metrics") -> None:
        ns = self._ns(time)
        values = {str(k): jsonable(v, strict=False) for k, v in metrics.items()}
        if topic not in self._channels:  # declare the first call's keys to plot
            fields = {k: f for k, v in values.items() if (f := field_schema(v)) is not None}
            self._channel(topic, {**SCHEMAS["pushaff.Metrics"], "properties": {
                "time": NUMBER, "values": {**FREE_OBJECT, "properties": fields}}})
        self._write(topic, ns, {"time": float(time), "values": values})

    def close(self, summary: dict | None = None) -> None:
        """Write the summary (if given) and finish the file; idempotent."""
        if self._closed:
            return
        try:
            if summary is not None:
                s = jsonable(dict(summary), strict=False)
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

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        # an episode that died still gets a finished file, with the error as its summary
        self.close(None if exc is None else {"error": repr(exc)})

"""MCAP episode logs: write a synthetic episode, read every topic back."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from pushaff import logs
from pushaff.core.errors import ConfigError, InputFileError
from pushaff.logs import EpisodeRecorder, read_episode, read_records
from pushaff.logs.__main__ import main as logs_main
from pushaff.objects.shape import Shape
from pushaff.rig.base import Observation, PushResult

H, W = 24, 32
GOAL = np.array([0.1, 0.05, 0.5])


@pytest.fixture
def shape():
    return Shape("box", [[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03], [-0.05, 0.03]])


def camera_T(i: int) -> np.ndarray:
    """A camera looking down at the table, slightly tilted (a non-trivial rotation)."""
    a, b = 0.1 * i + 0.2, -0.3
    Rx = np.array([[1, 0, 0], [0, np.cos(np.pi + a), -np.sin(np.pi + a)],
                   [0, np.sin(np.pi + a), np.cos(np.pi + a)]])
    Rz = np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Rx
    T[:3, 3] = [0.01 * i, -0.2, 0.6]
    return T


def make_obs(i: int, rng, images: bool = True) -> Observation:
    depth = rng.uniform(0.5, 0.7, (H, W)).astype(np.float32)
    depth[0, 0] = np.nan  # sensor holes survive the round trip
    K = np.array([[40.0 + i, 0, W / 2], [0, 40.0, H / 2], [0, 0, 1]])
    return Observation(
        time=0.5 + 3.0 * i, pose=np.array([0.01 * i, -0.02 * i, 0.1 * i]),
        pusher=np.array([0.1 + i, 0.2]),
        rgb=rng.integers(0, 256, (H, W, 3), dtype=np.uint8) if images else None,
        depth=depth if images else None,
        mask=rng.random((H, W)) > 0.5 if images else None,
        camera_K=K if images else None, camera_T_world=camera_T(i) if images else None)


def make_plan(i: int, rng) -> dict:
    k = 3 + i
    return {"contact": rng.normal(size=2), "normal": np.array([0.0, 1.0]),
            "push": np.array([0.01, 0.02 * i]), "score": float(-i), "predicted": rng.normal(
                size=3), "candidates": rng.normal(size=(k, 2)),
            "candidate_scores": rng.normal(size=k), "plan_ms": 4.5 + i,
            "method": "ana", "n_iter": np.int64(7)}


def write_episode(path, shape, n: int = 3, seed: int = 0, close: bool = True, **kw):
    rng = np.random.default_rng(seed)
    truth = {"obs": [], "est": [], "plan": [], "act": [], "met": []}
    rec = EpisodeRecorder(path, {"object": "box", "seed": seed, "cfg": {"k": np.int32(3)}},
                          shape, GOAL, **kw)
    for i in range(n):
        obs = make_obs(i, rng)
        rec.observation(obs)
        A = rng.normal(size=(7, 7))
        est = (obs.time, rng.normal(size=7), A @ A.T)
        rec.estimate(*est)
        plan = make_plan(i, rng)
        rec.plan(obs.time + 0.01, plan)
        act = PushResult(start=rng.normal(size=2), end=rng.normal(size=2), duration=1.5,
                         contact_lost=bool(i % 2), path=rng.normal(size=(5, 2)))
        rec.action(obs.time + 1.5, act)
        met = {"pos_err_mm": 10.0 - i, "rot_err_deg": float(i), "nan_metric": math.nan}
        rec.metrics(obs.time + 1.5, met)
        for key, v in zip(truth, (obs, est, plan, act, met), strict=True):
            truth[key].append(v)
    if close:
        rec.close({"success": 1, "steps": n})
    return rec, truth


def test_roundtrip_every_topic(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    _, truth = write_episode(path, shape)
    records, complete = read_records(path)
    assert complete
    counts = {}
    for r in records:
        counts[r.topic] = counts.get(r.topic, 0) + 1
    assert counts == {
        "/pushaff/metadata": 1, "/pushaff/observation": 3, "/camera/rgb": 3,
        "/camera/depth": 3, "/camera/mask": 3, "/camera/calibration": 3, "/tf": 3,
        "/scene": 6, "/scene/plan": 3, "/pushaff/estimate": 3, "/pushaff/plan": 3,
        "/pushaff/action": 3, "/pushaff/metrics": 3, "/pushaff/summary": 1}
    times = [r.log_time for r in records]
    assert times == sorted(times)
    assert times[-1] == round((6.5 + 1.5) * 1e9)

    ep = read_episode(path)
    assert ep.complete
    assert ep.metadata == {"object": "box", "seed": 0, "cfg": {"k": 3}}
    assert ep.summary == {"success": 1, "steps": 3}
    np.testing.assert_array_equal(ep.outline, shape.outline)
    np.testing.assert_array_equal(ep.goal, GOAL)
    assert ep.shape.name == "box" and ep.thickness == shape.thickness
    assert len(ep.steps) == 3
    for step, obs, est, plan, act, met in zip(ep.steps, *truth.values(), strict=True):
        o = step.observation
        assert step.time == o.time == obs.time
        assert o.rgb.dtype == np.uint8 and o.depth.dtype == np.float32
        np.testing.assert_array_equal(o.rgb, obs.rgb)
        np.testing.assert_array_equal(o.depth, obs.depth)  # bit-exact, NaN included
        np.testing.assert_array_equal(o.mask, obs.mask)
        for name in ("pose", "pusher", "camera_K", "camera_T_world"):
            np.testing.assert_array_equal(getattr(o, name), getattr(obs, name))
        assert step.estimate.time == est[0]
        np.testing.assert_array_equal(step.estimate.mean, est[1])
        np.testing.assert_array_equal(step.estimate.cov, est[2])
        p = step.plan
        for name in ("contact", "normal", "push", "predicted", "candidates",
                     "candidate_scores"):
            np.testing.assert_array_equal(getattr(p, name), plan[name])
        assert (p.score, p.plan_ms) == (plan["score"], plan["plan_ms"])
        assert p.extra == {"method": "ana", "n_iter": 7}
        a = step.action
        np.testing.assert_array_equal(a.start, act.start)
        np.testing.assert_array_equal(a.end, act.end)
        np.testing.assert_array_equal(a.path, act.path)
        assert (a.duration, a.contact_lost) == (act.duration, act.contact_lost)
        assert step.metrics["pos_err_mm"] == met["pos_err_mm"]
        assert math.isnan(step.metrics["nan_metric"])  # NaN is logged as JSON null


def file_schemas(path) -> dict[str, tuple[str, str, bytes]]:
    """Topic -> (schema name, schema encoding, schema data) as stored in the file (read
    with mcap's seeking reader, not pushaff's)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                      summary.schemas[c.schema_id].data) for c in summary.channels.values()}


def protobuf_class(name: str, data: bytes):
    """The message class of a protobuf schema, built from the file's FileDescriptorSet."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def decode_all(path) -> dict[str, list]:
    """Every message of a log, decoded by its channel's encoding: protobuf messages parse
    with the protobuf decoder and re-encode to the same bytes (no unknown or extra
    fields); JSON ones are JSON. Topic -> decoded messages."""
    classes, out = {}, {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf", channel.topic
                cls = classes.setdefault(schema.id, protobuf_class(schema.name, schema.data))
                m = cls.FromString(msg.data)
                assert m.SerializeToString() == msg.data, channel.topic
            else:
                assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema")
                m = json.loads(msg.data)
            out.setdefault(channel.topic, []).append(m)
    return out


def test_foxglove_schemas_and_messages(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    _, truth = write_episode(path, shape, n=2)
    records, _ = read_records(path)
    schemas = file_schemas(path)
    name = {t: s[0] for t, s in schemas.items()}
    assert name["/camera/rgb"] == name["/camera/depth"] == "foxglove.RawImage"
    assert name["/camera/calibration"] == "foxglove.CameraCalibration"
    assert name["/tf"] == "foxglove.FrameTransforms"
    assert name["/scene"] == name["/scene/plan"] == "foxglove.SceneUpdate"
    for topic, (n, enc, data) in schemas.items():
        assert enc == ("protobuf" if n.startswith("foxglove.") else "jsonschema"), topic
        assert n.startswith("foxglove." if not topic.startswith("/pushaff/") else "pushaff.")
        if enc == "jsonschema":
            schema = json.loads(data)
            assert schema["title"] == n
            foxglove_parse(schema, topic)
    for r in records:  # every JSON field written is one the schema declares, with its type
        if r.topic.startswith("/pushaff/"):
            assert_fits(r.data, json.loads(schemas[r.topic][2]), r.topic)
    assert set(json.loads(schemas["/pushaff/metrics"][2])["properties"]["values"][
        "properties"]) == {"pos_err_mm", "rot_err_deg", "nan_metric"}

    msgs = decode_all(path)
    assert sum(map(len, msgs.values())) == len(records)  # every message decoded
    rgb, depth = msgs["/camera/rgb"][0], msgs["/camera/depth"][0]
    assert (rgb.encoding, rgb.width, rgb.height, rgb.step) == ("rgb8", W, H, 3 * W)
    assert (depth.encoding, depth.step) == ("32FC1", 4 * W)
    img = np.frombuffer(rgb.data, np.uint8).reshape(H, W, 3)
    np.testing.assert_array_equal(img, truth["obs"][0].rgb)
    assert rgb.timestamp.seconds == 0 and rgb.timestamp.nanos == 500_000_000  # rig time
    cal = msgs["/camera/calibration"][1]
    np.testing.assert_array_equal(np.reshape(cal.K, (3, 3)), truth["obs"][1].camera_K)
    frames = {t.child_frame_id: t for t in msgs["/tf"][1].transforms}
    assert set(frames) == {"object", "goal", "pusher", "camera"}
    assert all(t.parent_frame_id == "world" for t in frames.values())
    T = truth["obs"][1].camera_T_world
    q = frames["camera"].rotation
    np.testing.assert_allclose(quat_matrix({"x": q.x, "y": q.y, "z": q.z, "w": q.w}),
                               T[:3, :3], atol=1e-12)
    q = frames["object"].rotation
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(truth["obs"][1].pose[2])
    plan_scene = {e.id: e for e in msgs["/scene/plan"][1].entities}
    assert len(plan_scene["candidates"].spheres) == len(truth["plan"][1]["candidates"])
    assert len(plan_scene["candidates"].texts) == len(truth["plan"][1]["candidates"])
    assert len(plan_scene["push"].arrows) == 1
    scene = {e.id: e for m in msgs["/scene"] for e in m.entities}
    assert {"object", "goal", "estimate", "pusher"} <= set(scene)
    assert scene["object"].lines[0].type == 1  # LINE_LOOP
    assert len(scene["goal"].lines[0].points) == len(shape.outline)


def test_depth_16uc1_and_push_frames(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    rng = np.random.default_rng(3)
    obs = make_obs(0, rng)
    frames = [make_obs(1, rng), make_obs(2, rng)]
    for f in frames:
        f.yaw_offset = 0.3
    with EpisodeRecorder(path, {}, shape, GOAL, depth_encoding="16UC1") as rec:
        rec.observation(obs)
        rec.action(1.0, PushResult(np.zeros(2), np.ones(2), 1.0, False, np.zeros((2, 2)),
                                   frames=frames))
    step = read_episode(path).steps[0]
    d = step.observation.depth
    assert np.isnan(d[0, 0])  # a hole stays a hole (0 in 16UC1)
    np.testing.assert_allclose(d[1:], np.round(obs.depth[1:] * 1e3) * 1e-3, atol=1e-6)
    got = step.action.frames
    assert len(got) == 2 and all(f.yaw_offset == 0.3 for f in got)
    np.testing.assert_array_equal(got[1].rgb, frames[1].rgb)
    np.testing.assert_array_equal(got[1].camera_T_world, frames[1].camera_T_world)
    assert decode_all(path)["/camera/depth"][0].encoding == "16UC1"


def test_other_format_version_is_refused(tmp_path, shape, monkeypatch):
    monkeypatch.setattr(logs.recorder, "FORMAT_VERSION", 99)
    with EpisodeRecorder(tmp_path / "v99.mcap", {}, shape, GOAL) as rec:
        rec.observation(make_obs(0, np.random.default_rng(0)))
    with pytest.raises(InputFileError, match=r"v99.mcap: log format version 99"):
        read_episode(tmp_path / "v99.mcap")


def test_live_view_serves_on_loopback(tmp_path, shape):
    """viz=live: the SDK's WebSocket server on 127.0.0.1, a free port; a client sees the
    advertised channels of a running episode."""
    import socket

    live = logs.LiveView(port=0)
    try:
        assert live.host == "127.0.0.1" and live.port > 0
        with EpisodeRecorder(tmp_path / "ep.mcap", {}, shape, GOAL, live=live) as rec:
            rec.observation(make_obs(0, np.random.default_rng(0)))
        assert {"/camera/rgb", "/scene", "/pushaff/observation"} <= set(live._channels)
        with socket.create_connection((live.host, live.port), timeout=5) as s:
            s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                      b"Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                      b"Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"
                      b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n")
            data = s.recv(65536)
            assert data.startswith(b"HTTP/1.1 101"), data[:80]  # the handshake accepted
            while b'"/camera/rgb"' not in data and len(data) < 1 << 22:
                chunk = s.recv(65536)  # serverInfo, then the advertised channels
                if not chunk:
                    break
                data += chunk
            assert b'"op":"serverInfo"' in data and b'"op":"advertise"' in data
            assert b'"topic":"/camera/rgb"' in data and b'"foxglove.RawImage"' in data
        with pytest.raises(ConfigError, match=f"cannot serve on 127.0.0.1:{live.port}"):
            logs.LiveView(port=live.port)  # the port is taken
    finally:
        live.close()


_PRIMITIVES = {"boolean", "string", "number", "integer"}


def foxglove_parse(schema: dict, where: str) -> None:
    """The rules of Foxglove's JSON-schema parser (mcap-support parseJsonSchema.ts): an object
    with properties; each field one type, or a oneOf of numeric consts; arrays of primitives
    or objects only (no arrays of arrays); base64 only on plain string fields."""
    assert schema.get("type") == "object" and "properties" in schema, where
    for name, f in schema["properties"].items():
        at = f"{where}.{name}"
        if "oneOf" in f:
            assert all(isinstance(a.get("const"), int) for a in f["oneOf"]), at
        elif f.get("type") == "object":
            foxglove_parse(f, at)
        elif f.get("type") == "array":
            item = f["items"]
            if item.get("type") == "object":
                foxglove_parse(item, at)
            else:
                assert item.get("type") in _PRIMITIVES and "contentEncoding" not in item, at
        else:
            assert f.get("type") in _PRIMITIVES, at
            assert f.get("contentEncoding") in (None, "base64"), at


_PY_TYPES = {"boolean": bool, "string": str, "integer": int, "number": (int, float)}


def assert_fits(msg, schema: dict, where: str) -> None:
    """Recursively: declared fields have the declared type (null allowed: unknown), and
    objects only use declared properties unless they are free dicts."""
    if msg is None:
        return
    if "oneOf" in schema:
        assert msg in [a["const"] for a in schema["oneOf"]], where
        return
    kind = schema["type"]
    if kind == "object":
        assert isinstance(msg, dict), where
        extra = set(msg) - set(schema["properties"])
        assert not extra or schema.get("additionalProperties"), f"{where}: undeclared {extra}"
        for k in set(msg) & set(schema["properties"]):
            assert_fits(msg[k], schema["properties"][k], f"{where}.{k}")
    elif kind == "array":
        assert isinstance(msg, list), where
        for i, v in enumerate(msg):
            assert_fits(v, schema["items"], f"{where}[{i}]")
    else:
        assert isinstance(msg, _PY_TYPES[kind]), f"{where}: {msg!r} is not {kind}"
        assert kind != "integer" or not isinstance(msg, bool), where


def quat_matrix(q: dict) -> np.ndarray:
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_finishes_file_when_body_raises(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    rng = np.random.default_rng(1)
    with pytest.raises(RuntimeError, match="rig died"):
        with EpisodeRecorder(path, {"trial": 3}, shape, GOAL) as rec:
            rec.observation(make_obs(0, rng))
            raise RuntimeError("rig died")
    rec.close()  # idempotent
    ep = read_episode(path)
    assert ep.complete and len(ep.steps) == 1
    assert "rig died" in ep.summary["error"]
    with pytest.raises(RuntimeError, match="closed"):
        rec.estimate(1.0, np.zeros(7), np.eye(7))


def test_images_none(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    rng = np.random.default_rng(2)
    with EpisodeRecorder(path, {}, shape, GOAL) as rec:
        rec.observation(make_obs(0, rng, images=False))
        rec.observation(Observation(time=1.0, pose=None))  # no camera, no ground truth
    records, complete = read_records(path)
    assert complete
    assert not any(r.topic.startswith("/camera/") for r in records)
    ep = read_episode(path)
    assert ep.summary is None and len(ep.steps) == 2
    o0, o1 = ep.steps[0].observation, ep.steps[1].observation
    assert o0.rgb is None and o0.depth is None and o0.mask is None and o0.camera_K is None
    np.testing.assert_array_equal(o0.pose, [0.0, 0.0, 0.0])
    assert o1.pose is None and o1.pusher is None
    assert ep.steps[0].plan is None and ep.steps[0].metrics == {}


def test_crashed_file_reads_up_to_the_cut(tmp_path, shape):
    path, copy = tmp_path / "ep.mcap", tmp_path / "crashed.mcap"
    rec, _ = write_episode(path, shape, n=2, close=False, flush_every=1)
    shutil.copy(path, copy)  # the file as a killed process would leave it
    rec.close()
    with pytest.warns(UserWarning, match="unfinished"):
        ep = read_episode(copy)
    assert not ep.complete and len(ep.steps) == 2 and ep.steps[1].metrics
    data = copy.read_bytes()
    copy.write_bytes(data[:-200])  # cut inside the last chunk
    with pytest.warns(UserWarning, match="unfinished"):
        ep = read_episode(copy)
    assert len(ep.steps) >= 1 and ep.steps[0].observation.rgb is not None


def test_killed_process_leaves_a_readable_file(tmp_path):
    """A recorder in a process that dies without closing (os._exit: no finally, no atexit)."""
    path = tmp_path / "killed.mcap"
    script = f"""
import os, numpy as np
from pushaff.logs import EpisodeRecorder
from pushaff.rig.base import Observation
from pushaff.objects.shape import Shape
shape = Shape("tri", [[0, 0], [0.1, 0], [0, 0.1]])
rec = EpisodeRecorder({str(path)!r}, {{"run": "killed"}}, shape, np.zeros(3), flush_every=4)
for i in range(10):
    rec.observation(Observation(time=float(i), pose=np.array([i, 0.0, 0.0])))
    rec.metrics(float(i), {{"i": i}})
os._exit(1)
"""
    env = {**os.environ, "PYTHONPATH": str(Path(logs.__file__).resolve().parents[2])}
    subprocess.run([sys.executable, "-c", script], env=env, check=False, timeout=60)
    with pytest.warns(UserWarning, match="unfinished"):
        ep = read_episode(path)
    assert not ep.complete and ep.metadata == {"run": "killed"}
    # observation, /tf, /scene, metrics: 4 messages a step, a flush every 4 messages
    assert 8 <= len(ep.steps) <= 10
    assert [s.observation.pose[0] for s in ep.steps] == list(range(len(ep.steps)))


def test_plan_extras_and_time_order(tmp_path, shape):
    path = tmp_path / "ep.mcap"
    with EpisodeRecorder(path, {}, shape, GOAL) as rec:
        rec.observation(Observation(time=2.0, pose=np.zeros(3)))
        with pytest.warns(UserWarning, match="not logged"):
            rec.plan(2.0, {"contact": [0.0, 0.0], "push": [0.0, 0.0], "bad": object(),
                           "arr": np.arange(3)})
        with pytest.warns(UserWarning, match="time order"):
            rec.metrics(1.0, {"x": 1.0})  # earlier than the last message
    records, _ = read_records(path)
    times = [r.log_time for r in records]
    assert times == sorted(times)
    plan = read_episode(path).steps[0].plan
    assert plan.extra == {"arr": [0, 1, 2]} and plan.score is None and plan.candidates is None
    assert read_episode(path).steps[0].metrics == {"x": 1.0}


def test_cli(tmp_path, shape, capsys):
    path = tmp_path / "ep.mcap"
    write_episode(path, shape, n=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert logs_main([str(path)]) == 0
    out = capsys.readouterr().out
    assert "/camera/rgb" in out and "foxglove.RawImage" in out
    assert "duration:  5.000 s" in out  # metadata at 0 s to the last push ending at 5 s
    assert '"object": "box"' in out and "UNFINISHED" not in out
    with pytest.raises(FileNotFoundError, match="missing.mcap"):
        logs_main([str(tmp_path / "missing.mcap")])

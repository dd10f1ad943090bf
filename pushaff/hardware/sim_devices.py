"""The pybullet world behind the device interfaces, so `rig=hardware_sim` runs the whole
hardware code path (streaming camera, arm moves, calibration loading, operator prompts
answered automatically, safety limits, recording) without hardware.

One `SimBench` (a `SimWorld` and its clock) is shared by the devices: `SimCamera` renders
the newest frame on request (pybullet's client is not thread-safe, so there is no
background thread: a request renders now), `SimArm` executes a push line as `SimRig` does,
`SimOperator` places the object as asked, `SimTracker` reads the true pose (the motion
capture of a simulated rig). The arm's base frame is the world (table) frame.
A sim rig config with `realism` (rig=sim_real) applies its knobs here as `SimRig` does:
the per-trial draws on placing, the tracking error, speed and table friction per push,
and the camera's latency (the first frame after a push, the arm retracted, shows the
world `latency` before the push ended).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from pushaff.hardware.devices import (
    Arm,
    Camera,
    DeviceError,
    Frame,
    Move,
    Operator,
    Progress,
    Tracker,
)
from pushaff.rig.sim_rig import add_residual, latency_taker
from pushaff.sim import SimConfig, SimWorld
from pushaff.sim.realism import Realism

if TYPE_CHECKING:
    from pushaff.objects.params import ObjectParams
    from pushaff.objects.shape import Shape
    from pushaff.rig.base import Placement

log = logging.getLogger(__name__)
_RETRIES = 10  # backing off 2 mm each, as SimRig does


class SimBench:
    """The simulated table: a `SimWorld`, the rig clock, the loaded object and the
    realism knobs (`realism`: a `Realism`; None: none; its SimConfig fields are the
    caller's to merge into `cfg`, as `pushaff.hardware.rig` does)."""

    def __init__(self, cfg: SimConfig, realism: Realism | None = None) -> None:
        self.cfg = cfg
        self.realism = realism or Realism(None)
        self.draws = self.realism.draw(0, "")
        self.world = SimWorld(cfg)
        self.time = 0.0
        self.yaw_offset = 0.0  # the turn of the frame the world runs the push in, if any
        # (object pose, pusher xy) the next frame shows (realism.latency)
        self.stale: tuple | None = None
        # the object's pose before the push not yet retracted from
        self.before: np.ndarray | None = None
        self.params: ObjectParams | None = None
        self._loaded: tuple | None = None
        self._l: float | None = None

    def place(self, shape: Shape, placement: Placement) -> None:
        self.draws = d = self.realism.draw(placement.seed or 0, shape.name)
        params = dataclasses.replace(  # the drawn pusher friction is the truth
            placement.params, mu_pusher=placement.params.mu_pusher * d.mu_pusher_scale)
        self.mu_table = params.mu_surface
        self.world.cfg.pressure_l_scale = d.l_scale
        key = (shape.name, shape.outline.tobytes(), shape.thickness,
               np.asarray(params.com, float).tobytes(), float(params.mass), d.l_scale)
        if key != self._loaded:
            self.world.load_object(shape, params)
            self._loaded, self._l = key, None
        self.world.set_friction(params.mu_surface, params.mu_pusher)
        self.world.set_object_pose(placement.pose)  # parks the pusher first
        self.params, self.time, self.stale = params, 0.0, None

    def realise(self, start: np.ndarray, move: np.ndarray) -> tuple:
        """(start, move, push speed) of a push line as the realism knobs execute it, the
        table friction set under the object (SimRig.push's order of draws)."""
        r, d = self.realism, self.draws
        if r.get("tracking", "std") > 0:
            start, end = r.executed(d, start, start + move)
            move = end - start
        speed = r.push_speed(d, self.cfg.push_speed)
        heading = move / max(float(np.linalg.norm(move)), 1e-12)
        mu = r.table_mu_under(d, self.mu_table, self.world.object_pose(), self.params.com,
                              heading)
        if mu is not None:
            self.world.set_friction(mu, self.params.mu_pusher)
        return start, move, speed

    def close(self) -> None:
        if self.world is not None:
            self.world.close()
            self.world = None


class SimCamera(Camera):
    """Renders the world's camera; `depth_format` "float" (float32 metres, scale 1, the
    sim rig's frames exactly) or "z16" (uint16 millimetres, as a RealSense streams)."""

    def __init__(self, bench: SimBench, depth_format: str = "float") -> None:
        if depth_format not in ("float", "z16"):
            raise ValueError(f"depth_format {depth_format!r}: one of float, z16")
        self.bench, self.depth_format = bench, depth_format

    def frame(self) -> Frame:
        b = self.bench
        stale, b.stale = b.stale, None
        img = b.world.render() if stale is None or not b.world.pusher_parked() else \
            b.world.render_at(*stale)  # latency: the arm has retracted, the frame is old
        depth, scale = img["depth"], 1.0
        if self.depth_format == "z16":
            depth = np.clip(np.round(depth / 0.001), 0, 65535).astype(np.uint16)
            scale = 0.001
        return Frame(time=self.bench.time, rgb=img["rgb"], depth=depth, K=img["K"],
                     depth_scale=scale, yaw_offset=self.bench.yaw_offset)


class SimArm(Arm):
    """The pusher as an arm in the world frame. A line whose start overlaps the object (the
    estimate was off) is backed off 2 mm at a time, as the pusher's compliance would let a
    real push start; the move must be at the world's push speed."""

    def __init__(self, bench: SimBench) -> None:
        self.bench = bench

    def move_line(self, start: np.ndarray, end: np.ndarray, speed: float,
                  on_progress: Progress | None = None) -> Move:
        w, c = self.bench.world, self.bench.cfg
        if not math.isclose(speed, c.push_speed, rel_tol=1e-9):
            raise DeviceError(f"SimArm: speed {speed} m/s differs from the simulated "
                              f"pusher's push_speed {c.push_speed} m/s")
        start3, end3 = np.asarray(start, float), np.asarray(end, float)
        s, move = start3[:2].copy(), end3[:2] - start3[:2]
        s, move, pushed_at = self.bench.realise(s, move)
        d = move / max(float(np.linalg.norm(move)), 1e-12)
        yaw = float(np.arctan2(move[1], move[0])) if c.align_pushes else 0.0
        step_len = pushed_at * c.time_step
        steps = [0]

        lag = [None]

        def tick(world) -> None:
            steps[0] += 1
            if lag[0] is not None:
                lag[0](world)
            if on_progress is not None:
                on_progress(steps[0] * step_len)

        nominal, c.push_speed = c.push_speed, pushed_at
        before = w.object_pose()
        try:
            for _ in range(_RETRIES):
                steps[0] = 0
                try:
                    self.bench.yaw_offset = yaw
                    lag[0] = latency_taker(self.bench.realism, w, s, move)
                    res = w.push(s, move, record_at=(), callback=tick)
                    break
                except ValueError:
                    s, move = s - 0.002 * d, move + 0.002 * d
                finally:
                    self.bench.yaw_offset = 0.0
            else:
                res = None
        finally:
            c.push_speed = nominal
        if res is None:
            log.warning("push at %s skipped: no start clear of the object", start3[:2])
            w.park_pusher()
            return Move(start3, start3, 0.0, start3[None], contact_lost=True)
        self.bench.time += res.duration
        self.bench.before = before
        self.bench.stale = None if lag[0] is None else lag[0].state
        z = start3[2]
        path = np.column_stack([res.path, np.full(len(res.path), z)])
        return Move(np.r_[res.start, z], np.r_[res.end, z], res.duration, path,
                    contact_lost=res.contact_lost)

    def tip(self) -> np.ndarray:
        return np.r_[self.bench.world.pusher_xy(), 0.0]

    def retract(self) -> None:
        # parking re-creates the pusher's collision pairs: only when it is out, so the
        # world steps exactly as the sim rig's does
        if not self.is_retracted():
            self.bench.world.park_pusher()
        b = self.bench
        if b.before is not None:  # realism.residual: the object moved as the arm leaves
            add_residual(b.realism, b.draws, b.world, b.params.com, b.before)
            b.before = None

    def is_retracted(self) -> bool:
        return self.bench.world.pusher_parked()


class SimOperator(Operator):
    """Answers the placement prompt: puts the object where the protocol asks."""

    def __init__(self, bench: SimBench) -> None:
        self.bench = bench
        self.prompts: list[str] = []

    def place(self, shape_name: str, placement: Placement | None) -> None:
        if placement is None:
            raise DeviceError("hardware_sim: the simulated operator needs a Placement")
        self.prompts.append(f"place '{shape_name}' at {np.round(placement.pose, 4).tolist()}")
        self.bench.place(placement.shape, placement)


class SimTracker(Tracker):
    """Motion capture of the simulated rig: the true pose (plus optional noise, seeded)."""

    def __init__(self, bench: SimBench, pos_std: float = 0.0, rot_std_deg: float = 0.0,
                 seed: int = 0) -> None:
        self.bench, self.std = bench, np.array([pos_std, pos_std, np.radians(rot_std_deg)])
        self.rng = np.random.default_rng(seed)

    def pose(self) -> np.ndarray:
        p = self.bench.world.object_pose()
        return p + self.rng.normal(0.0, self.std) if self.std.any() else p

    def params(self) -> ObjectParams | None:
        return self.bench.params

    def limit_surface_ratio(self) -> float:
        if self.bench._l is None:
            self.bench._l = self.bench.world.limit_surface_ratio()
        return self.bench._l

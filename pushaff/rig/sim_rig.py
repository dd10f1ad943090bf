"""The simulated rig: a `Rig` backed by the pybullet `SimWorld`.

Pushes start as every rig starts them (pushaff.dynamics.push_path): behind the contact along the
push
line, backed off while the start would overlap the object at its true pose. On a flat or
convex edge at the true pose the pusher therefore touches exactly at `contact` and is then
displaced by exactly `u` (minus the soft contact's ≈0.2 mm compression). When Bullet's
collision hull (margin, simplified outline) still overlaps a start the outline test
passed, the push is retried from further back.
"""

from __future__ import annotations

import dataclasses
import logging
from collections import deque

import numpy as np

from pushaff.core.errors import ConfigError
from pushaff.core.geometry import rotate, to_world
from pushaff.dynamics.push_path import approach, back_off
from pushaff.rig.base import Observation, Placement, PoseSensor, PushResult, Rig, Truth
from pushaff.sim import SimConfig, SimPushResult, SimWorld
from pushaff.sim.realism import Realism

log = logging.getLogger(__name__)
_RETRIES = 10  # backing off 2 mm each


def with_realism(world: SimConfig | None, realism: Realism) -> SimConfig:
    """A copy of `world` (None: SimConfig's defaults; the rig changes its copy's push speed
    and pressure per push) with the realism knobs' world-level fields."""
    return dataclasses.replace(world or SimConfig(), **realism.sim_fields())


class SimRig(Rig):
    """Simulated rig. `world`: the simulator's settings (conf/rig/sim.yaml's `world`,
    built as a `SimConfig`; None: its defaults); `name`: the rig config's label (None: a
    rig made in code); `retract`: park the pusher out of view after each push (as a robot
    clears the camera's view before the next image); `render`: observations carry images;
    `min_gap`: the least pusher-object gap a push may start with; `hide_truth`,
    `pose_sensor`: see `Rig`; `realism`: the knobs of rig=sim_real (pushaff.sim.realism;
    None: none), whose world-level fields are set on `world`; `reload`: rebuild the object
    at every reset, so that an episode is the same bit for bit whatever ran before it
    (Bullet's contact caches survive a reset of the pose: the same push then ends ~5e-8
    rad off; ~50 ms a reset; pushaff.envs sets it, `+rig.reload=true` in the harness).
    """

    def __init__(self, world: SimConfig | None = None, *, name: str | None = None,
                 retract: bool = True, render: bool = True, min_gap: float = 0.0005,
                 hide_truth: bool = False, pose_sensor=None, realism=None,
                 reload: bool = False):
        self.name = name
        self.realism = Realism(realism)
        if self.realism.on("latency") and not retract:
            raise ConfigError("rig.realism.latency needs rig.retract=true (the stale frame "
                              "is rendered with the pusher parked)")
        if self.realism.on("residual") and not retract:
            raise ConfigError("rig.realism.residual needs rig.retract=true (the object is "
                              "moved with the pusher parked)")
        self.cfg = with_realism(world, self.realism)
        self.world = SimWorld(self.cfg)
        self.pusher_radius = self.cfg.pusher_radius
        self.push_speed, self.clearance = self.cfg.push_speed, self.cfg.clearance
        self.retract, self.render, self.min_gap = retract, render, min_gap
        self.reload = bool(reload)
        self.hide_truth = bool(hide_truth)
        self.pose_sensor = PoseSensor(**dict(pose_sensor or {}))
        self._mask = None  # the latest frame's segmentation (truth)
        self._stale = None  # (object pose, pusher xy) the next frame shows (realism.latency)
        self.time = 0.0
        self.last: SimPushResult | None = None  # the full result of the latest push
        self._loaded: tuple | None = None

    def reset(self, placement: Placement | None) -> Observation:
        if placement is None:
            raise ValueError("the sim rig needs a Placement (shape, pose, params)")
        shape, pose, params = placement.shape, placement.pose, placement.params
        self.draws = self.realism.draw(placement.seed or 0, shape.name)
        params = dataclasses.replace(  # the drawn pusher friction is the truth
            params, mu_pusher=params.mu_pusher * self.draws.mu_pusher_scale)
        self.sensor_rng, self.params, self._mu_table = placement.sensor_rng, params, \
            params.mu_surface
        self._l = None  # the support's l, computed once per episode (truth())
        self.world.cfg.pressure_l_scale = self.draws.l_scale
        key = (shape.name, shape.outline.tobytes(), shape.thickness,
               np.asarray(params.com, float).tobytes(), float(params.mass),
               self.draws.l_scale)
        if key != self._loaded or self.reload:  # rebuilding costs ~50 ms; friction changes
            # do not need it
            self.world.load_object(shape, params)
            self._loaded = key
        self.world.set_friction(params.mu_surface, params.mu_pusher)
        self.world.set_object_pose(pose)
        self.time, self.last, self._stale = 0.0, None, None
        return self.observe()

    def observe(self) -> Observation:
        w = self.world
        obs = Observation(time=self.time, pose=w.object_pose(),
                          pusher=None if w.pusher_parked() else w.pusher_xy())
        if self.render:
            stale, self._stale = self._stale, None
            img = w.render() if stale is None else w.render_at(*stale)
            if stale is not None:  # the frame of `latency` ago: the pusher in view
                obs.pusher = stale[1]
            obs.rgb, obs.depth, obs.mask = img["rgb"], img["depth"], img["mask"]
            obs.camera_K, obs.camera_T_world = img["K"], img["camera_T_world"]
        self._mask = obs.mask
        return self.shown(obs)

    def truth(self) -> Truth:
        """The object's pose, parameters, the l of its simulated support (its feet's loads;
        uniform pressure if centred) and the latest frame's mask."""
        if self._l is None:
            self._l = self.world.limit_surface_ratio()
        return Truth(self.world.object_pose(), self.params, self._l, self._mask)

    def plan_start(self, contact: np.ndarray, normal: np.ndarray,
                   u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pusher start, pusher displacement) of a push (pushaff.dynamics.push_path)."""
        start, move, d = approach(contact, normal, u, self.cfg.pusher_radius,
                                  self.cfg.clearance)
        start, move, _ = back_off(start, move, d, lambda s: self._gap(s) >= self.min_gap)
        return start, move

    def _gap(self, xy: np.ndarray) -> float:
        """Distance between the pusher at `xy` and the object at its true pose."""
        w = self.world
        pose = w.object_pose()
        c, s = np.cos(pose[2]), np.sin(pose[2])
        local = np.array([[c, s], [-s, c]]) @ (np.asarray(xy, float) - pose[:2])
        return float(w.shape.signed_distance(local)) - self.cfg.pusher_radius

    def push(self, contact: np.ndarray, normal: np.ndarray, u: np.ndarray) -> PushResult:
        start, move = self._as_executed(*self.plan_start(np.asarray(contact, float),
                                                         normal, u))
        d = move / max(float(np.linalg.norm(move)), 1e-12)
        frames: list[Observation] = []
        speed = self.world.cfg.push_speed
        # a real arm's speed varies per push
        self.world.cfg.push_speed = self.realism.push_speed(self.draws, speed)
        self._set_table_friction(d)
        before = self.world.object_pose()
        try:
            for _ in range(_RETRIES):
                frames.clear()
                seen = self._latency_taker(start, move)
                try:
                    res = self.world.push(start, move, record_at=(), callback=_both(
                        self._frame_taker(move, frames), seen))
                    break
                except ValueError:
                    # The outline test of plan_start passed but Bullet's collision hull
                    # (margin, simplified outline) still overlaps: back off further along
                    # the push line.
                    start, move = start - 0.002 * d, move + 0.002 * d
            else:
                res = None
        finally:
            self.world.cfg.push_speed = speed
        if res is None:
            log.warning("push at %s skipped: no start clear of the object", contact)
            self.world.park_pusher()
            return PushResult(start=start, end=start, duration=0.0, contact_lost=True)
        if self.retract:
            self.world.park_pusher()
            add_residual(self.realism, self.draws, self.world, self.params.com, before)
        if seen is not None and self.render:  # the next observation's frame is stale
            self._stale = seen.state
        self.time += res.duration
        self.last = res
        return PushResult(start=res.start, end=res.end, duration=res.duration,
                          contact_lost=res.contact_lost, path=res.path, frames=frames)

    def _as_executed(self, start: np.ndarray, move: np.ndarray):
        """(start, move) as the arm executes them (realism.tracking)."""
        if self.realism.get("tracking", "std") <= 0:
            return start, move  # bit for bit: end - start would round differently
        start, end = self.realism.executed(self.draws, start, start + move)
        return start, end - start

    def _set_table_friction(self, heading: np.ndarray) -> None:
        """Table friction under the object for this push (realism: friction patches at its
        COM, anisotropy along its grain); the nominal one without those knobs."""
        mu = self.realism.table_mu_under(self.draws, self._mu_table, self.world.object_pose(),
                                         self.params.com, heading)
        if mu is not None:
            self.world.set_friction(mu, self.params.mu_pusher)

    def _latency_taker(self, start: np.ndarray, move: np.ndarray):
        return latency_taker(self.realism, self.world, start, move)

    def _frame_taker(self, move: np.ndarray, frames: list):
        """A step callback rendering a frame every `frames_every` of pusher travel (None
        when off). The world runs pushes in a frame turned to the push direction
        (SimConfig.align_pushes): the frames carry that turn as yaw_offset."""
        c = self.world.cfg
        if not (self.render and self.frames_every > 0):
            return None
        every = max(1, round(self.frames_every / (c.push_speed * c.time_step)))
        yaw = float(np.arctan2(move[1], move[0])) if c.align_pushes else 0.0
        steps = [0]

        def take(world) -> None:
            steps[0] += 1
            if steps[0] % every == 0:
                img = world.render()
                frames.append(Observation(
                    time=self.time + steps[0] * c.time_step, pose=None, rgb=img["rgb"],
                    depth=img["depth"], mask=None if self.hide_truth else img["mask"],
                    camera_K=img["K"],
                    camera_T_world=img["camera_T_world"], yaw_offset=yaw))
                if self.frame_sink is not None:
                    self.frame_sink(frames[-1])
        return take

    def close(self) -> None:
        if getattr(self, "world", None) is not None:
            self.world.close()
            self.world = None


def add_residual(realism: Realism, draws, world: SimWorld, com, before: np.ndarray) -> None:
    """The model error the real pushes leave after identification (realism.residual): the
    rest pose moved about the COM by a draw that grows with the COM's travel since
    `before` (the pose before the push). The pusher must be parked."""
    com = np.asarray(com, float)
    after = world.object_pose()
    travel = float(np.linalg.norm(to_world(after, com) - to_world(before, com)))
    dev = realism.residual(draws, travel)
    if dev is None:
        return
    theta = after[2] + dev[2]
    xy = to_world(after, com) + dev[:2] - rotate(com, theta)
    world.set_object_pose([xy[0], xy[1], theta])


def latency_taker(realism: Realism, world: SimWorld, start: np.ndarray, move: np.ndarray):
    """A step callback for `world.push(start, move)` keeping the last `latency` of (object
    pose, pusher xy), in the world frame; its `state` is what the camera showed as the
    pusher reached the push's end (None if it never did: the next frame is fresh). None
    with no latency. (SimRig; SimArm on rig=hardware_sim.)"""
    seconds = realism.get("latency", "seconds")
    if seconds <= 0:
        return None
    return _Lag(world.push_frame(start, move), float(np.hypot(*move)),
                max(1, round(seconds / world.cfg.time_step)))


class _Lag:
    """The step callback of realism.latency (SimRig._latency_taker)."""

    def __init__(self, frame, length: float, steps: int):
        self.frame, self.length = frame, length
        self.buf: deque = deque(maxlen=steps + 1)  # the step now and `steps` before it
        self.state = None

    def __call__(self, world) -> None:
        if self.state is not None:
            return
        self.buf.append((world.object_pose(), world.pusher_xy()))
        if world.pusher_travel() >= self.length - 1e-7:  # the push's end (SimWorld's test)
            pose, xy = self.buf[0]  # `steps` ago, or the push's first step
            self.state = (self.frame.to_world(pose), self.frame.point_to_world(xy))


def _both(*callbacks):
    """One step callback running the given ones (None: skipped; none at all: None)."""
    cbs = [c for c in callbacks if c is not None]
    if len(cbs) <= 1:
        return cbs[0] if cbs else None

    def run(world) -> None:
        for c in cbs:
            c(world)
    return run

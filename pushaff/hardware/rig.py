"""The real rig: a camera and an arm behind `pushaff.hardware`'s interfaces, a calibration,
safety limits, an operator who places the object and an optional tracker (docs/guide/hardware.md).

`rig=hardware` drives a RealSense and a UR arm; `rig=hardware_sim` drives the pybullet
devices of `pushaff.hardware.sim_devices` through exactly the same code (streaming
frames, calibration file, operator prompt answered automatically, safety checks). The
controller sees only camera frames and the executed pushes: observations carry no pose or
mask (`hide_truth` is always on); `truth()` is the tracker's pose, for evaluation only
(None without a tracker).
"""

from __future__ import annotations

import dataclasses
import logging
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pushaff.core.errors import ConfigError, UserError
from pushaff.dynamics.push_path import approach
from pushaff.hardware.calibration import Calibration, load_calibration
from pushaff.hardware.devices import (
    Arm,
    Camera,
    ConsolePrompt,
    DeviceError,
    Frame,
    Operator,
    SafetyError,
    Tracker,
)
from pushaff.hardware.safety import DryRunArm, SafetyLimits
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.rig.base import Observation, Placement, PushResult, Rig, Truth

if TYPE_CHECKING:
    pass

log = logging.getLogger(__name__)


class HardwareRig(Rig):
    """`clearance`: the pusher starts this far behind the contact along the push line (the
    rig knows no true pose to back off from); the tip moves at `safety.height`."""

    hide_truth = True

    def __init__(self, camera: Camera, arm: Arm, calibration: Calibration,
                 safety: SafetyLimits, operator: Operator, tracker: Tracker | None = None,
                 push_speed: float = 0.02, pusher_radius: float = PUSHER_RADIUS,
                 clearance: float = 0.002, retract: bool = True, closers=()):
        self.camera, self.arm, self.cal, self.safety = camera, arm, calibration, safety
        self.operator, self.tracker = operator, tracker
        self.push_speed, self.pusher_radius, self.clearance = push_speed, pusher_radius, clearance
        self.retract, self._closers = retract, list(closers)
        self.t0: float | None = None
        if push_speed > safety.max_speed:
            raise ConfigError(f"rig.push_speed={push_speed} exceeds rig.safety.max_speed="
                              f"{safety.max_speed}")

    # ---- episode ------------------------------------------------------------------------
    def reset(self, placement: Placement | None) -> Observation:
        name = placement.shape.name if placement is not None else "object"
        self.arm.retract()
        self.operator.place(name, placement)
        self.t0 = None
        return self.observe()

    def _frame(self) -> Frame:
        try:
            f = self.camera.frame()
        except DeviceError:
            raise
        except Exception as e:  # noqa: BLE001 (any SDK failure: one clear error)
            raise DeviceError(f"camera: {type(e).__name__}: {e}") from None
        if self.t0 is None:
            self.t0 = f.time
        return f

    def _observation(self, f: Frame, pusher=None) -> Observation:
        return Observation(time=f.time - self.t0, pose=None, pusher=pusher, rgb=f.rgb,
                           depth=f.depth_m(), mask=None, camera_K=f.K,
                           camera_T_world=self.cal.camera_T_table, yaw_offset=f.yaw_offset)

    def observe(self) -> Observation:
        f = self._frame()
        pusher = None if self.arm.is_retracted() else self.cal.to_table(self.arm.tip())[:2]
        return self._observation(f, pusher)

    def truth(self) -> Truth:
        if self.tracker is None:
            return Truth(None)
        return Truth(self.tracker.pose(), self.tracker.params(),
                     self.tracker.limit_surface_ratio())

    # ---- pushing ------------------------------------------------------------------------
    def push(self, contact, normal, u) -> PushResult:
        start, move, _ = approach(np.asarray(contact, float), normal, u, self.pusher_radius,
                                  self.clearance)
        end = start + move
        self.safety.check_push(start, end, self.push_speed)  # SafetyError: nothing moved
        h = self.safety.height
        frames: list[Observation] = []
        try:
            mv = self.arm.move_line(self.cal.to_arm([*start, h]), self.cal.to_arm([*end, h]),
                                    self.push_speed, self._frame_taker(frames))
            if self.retract:
                self.arm.retract()
        except SafetyError:
            raise
        except Exception as e:  # noqa: BLE001 (protective stop, SDK fault: a clean abort)
            self.arm.stop()
            if isinstance(e, UserError):
                raise
            raise DeviceError(f"arm: {type(e).__name__}: {e}") from None
        to_table = self.cal.to_table
        path = np.array([to_table(p)[:2] for p in mv.path]).reshape(-1, 2)
        return PushResult(start=to_table(mv.start)[:2], end=to_table(mv.end)[:2],
                          duration=mv.duration, contact_lost=bool(mv.contact_lost),
                          path=path, frames=frames)

    def _frame_taker(self, frames: list):
        """on_progress for the arm: a camera frame every `frames_every` of travel."""
        every = self.frames_every
        if every <= 0:
            return None
        taken = [0]

        def on_progress(travel: float) -> None:
            if travel >= (taken[0] + 1) * every - 1e-9:
                taken[0] += 1
                frames.append(self._observation(self._frame()))
                if self.frame_sink is not None:
                    self.frame_sink(frames[-1])
        return on_progress

    def close(self) -> None:
        for c in [self.camera, self.arm, *self._closers]:
            try:
                c.close()
            except Exception as e:  # noqa: BLE001 (closing must not mask the run's error)
                log.warning("closing %s: %s", type(c).__name__, e)
        self._closers, self.camera, self.arm = [], _Closed(), _Closed()


class _Closed:
    def close(self) -> None:
        pass


# ---- construction from the `rig` config group ------------------------------------------
def _sim_bench(sim, retract: bool, push_speed: float, pusher_radius: float,
               clearance: float):
    """The pybullet devices of rig=hardware_sim: the world of the sim rig config `sim`
    (its `world` and `realism`), pushed at the hardware rig's own speed, radius and
    clearance."""
    from pushaff.core.config import instantiate
    from pushaff.hardware.sim_devices import SimBench
    from pushaff.sim import SimConfig
    from pushaff.sim.realism import Realism

    realism = Realism(sim.get("realism"))  # rig.sim=sim_real: its knobs, as SimRig's
    if realism.on("latency") and not retract:
        raise ConfigError("rig.sim.realism.latency needs rig.retract=true (the stale frame "
                          "is rendered with the pusher parked)")
    if realism.on("residual") and not retract:
        raise ConfigError("rig.sim.realism.residual needs rig.retract=true (the object is "
                          "moved with the pusher parked)")
    node = sim.get("world")
    own = dict(push_speed=push_speed, pusher_radius=pusher_radius, clearance=clearance)
    for key, value in own.items():
        if node is not None and key in node and float(node[key]) != value:
            raise ConfigError(f"rig.sim.world.{key}={node[key]}: the arm's rig.{key}={value} "
                              f"sets it on rig=hardware_sim (override rig.{key})")
    world = instantiate(node) if node is not None else SimConfig()
    return SimBench(dataclasses.replace(world, **realism.sim_fields(), **own), realism)


def _camera(c, bench) -> Camera:
    kind = c.get("kind")
    args = {k: v for k, v in dict(c).items() if k != "kind"}
    if kind == "realsense":
        from pushaff.hardware.realsense import RealSenseCamera

        return RealSenseCamera(**args)
    if kind == "sim" and bench is not None:
        from pushaff.hardware.sim_devices import SimCamera

        return SimCamera(bench, c.get("depth_format", "float"))  # vendor keys merged in: ignored
    raise ConfigError(f"rig.camera.kind={kind!r}: one of realsense (rig=hardware), sim "
                      "(rig=hardware_sim)")


def _arm(c, bench, dry_run: bool) -> Arm | None:
    kind = c.get("kind")
    args = {k: v for k, v in dict(c).items() if k != "kind"}
    if kind == "none" and dry_run:  # a dry run needs no arm at all
        return None
    if kind == "ur":
        from pushaff.hardware.ur import URArm

        return URArm(**args)
    if kind == "sim" and bench is not None:
        from pushaff.hardware.sim_devices import SimArm

        return SimArm(bench)
    raise ConfigError(f"rig.arm.kind={kind!r}: one of ur (rig=hardware), sim "
                      "(rig=hardware_sim), none (with rig.dry_run=true)")


def _tracker(c, bench) -> Tracker | None:
    if c is None or c.get("kind") in (None, "none"):
        return None
    if c.get("kind") == "sim" and bench is not None:
        from pushaff.hardware.sim_devices import SimTracker

        return SimTracker(bench, **{k: v for k, v in dict(c).items() if k != "kind"})
    raise ConfigError(f"rig.tracker.kind={c.get('kind')!r}: none, or sim (rig=hardware_sim);"
                      " a motion-capture system implements pushaff.hardware.Tracker")


def _operator(kind, bench) -> Operator:
    if kind == "console":
        return ConsolePrompt()
    if kind == "auto" and bench is not None:
        from pushaff.hardware.sim_devices import SimOperator

        return SimOperator(bench)
    raise ConfigError(f"rig.operator={kind!r}: console (rig=hardware) or auto "
                      "(rig=hardware_sim, the simulator places the object)")


class _TempDir:
    """A temporary directory removed when the rig closes."""

    def __init__(self):
        self.path = Path(tempfile.mkdtemp(prefix="pushaff_cal_"))

    def close(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)


def sim_calibration(bench, path) -> Path:
    """The simulated camera's exact pose as a calibration file (arm base = table frame)."""
    _, _, K, cam_T = bench.world.camera()
    return Calibration(cam_T, np.eye(4), K, {"board_reproj_px": 0.0, "touch_max_mm": 0.0},
                       source="hardware_sim: the simulated camera's exact pose").save(path)


def make_hardware_rig(*, name: str, render: bool, hide_truth: bool, calibration,
                      calibration_limits, camera, arm, tracker, operator, dry_run: bool,
                      retract: bool, push_speed: float, pusher_radius: float,
                      clearance: float, safety, sim=None) -> HardwareRig:
    """`rig=hardware` or `rig=hardware_sim` from its config group (conf/rig/hardware*.yaml,
    `_target_` this builder, `_recursive_: false`: the nested groups are read here); `sim`:
    the sim rig config whose world rig=hardware_sim's devices simulate (None: real
    devices); `name`: the config's label."""
    if hide_truth is False:
        raise ConfigError("rig.hide_truth=false: a hardware rig has no true pose or mask to "
                          "show the controller (its tracker is for evaluation only)")
    if not render:
        raise ConfigError("rig.render=false: a hardware rig observes only through its camera")
    bench = (_sim_bench(sim, bool(retract), float(push_speed), float(pusher_radius),
                        float(clearance)) if sim is not None else None)
    extra = [bench] if bench is not None else []  # closed after the camera and the arm
    opened = []  # closed, newest first, if building fails
    try:
        path = calibration
        if path is None and bench is not None:
            tmp = _TempDir()
            extra.append(tmp)
            path = sim_calibration(bench, tmp.path / "calibration.yaml")
        if path is None:
            raise ConfigError("rig.calibration: give the calibration YAML of this rig "
                              "(python -m pushaff.hardware.calibration)")
        cal = load_calibration(path, **dict(calibration_limits or {}))
        limits = SafetyLimits(**dict(safety))
        cam = _camera(camera, bench)
        opened.append(cam)
        robot = _arm(arm, bench, bool(dry_run))
        if dry_run:
            robot = DryRunArm(robot)
        opened.append(robot)
        return HardwareRig(cam, robot, cal, limits, _operator(operator, bench),
                           _tracker(tracker, bench), float(push_speed),
                           float(pusher_radius), float(clearance), bool(retract),
                           closers=extra)
    except BaseException:
        for c in [*reversed(opened), *extra]:
            c.close()
        raise

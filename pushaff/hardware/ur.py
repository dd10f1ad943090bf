"""Universal Robots arms through `ur_rtde` (`pip install -e '.[ur]'`): `moveL` at the push
speed with the tool pointing down at a fixed height; a protective stop, a lost connection
or any SDK exception stops the arm and raises `DeviceError` (a clean abort). Thin on
purpose: untested here without an arm (tests/hardware/test_hardware_vendors.py runs only with the
SDK and PUSHAFF_UR_HOST set). Another arm (ABB, as in the paper) implements
`pushaff.hardware.devices.Arm` the same way: docs/guide/hardware.md."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pushaff.hardware.devices import Arm, DeviceError, Move, Progress
from pushaff.hardware.extras import require_sdk


class URArm(Arm):
    def __init__(self, host: str, tool_rotvec: Sequence[float] = (np.pi, 0.0, 0.0),
                 acceleration: float = 0.5, approach_height: float = 0.05,
                 park: npt.ArrayLike = (0.3, -0.3, 0.25), travel_speed: float = 0.1) -> None:
        ctrl = require_sdk("rtde_control", "rig.arm.kind=ur")
        recv = require_sdk("rtde_receive", "rig.arm.kind=ur")
        try:
            self.c = ctrl.RTDEControlInterface(host)
            self.r = recv.RTDEReceiveInterface(host)
        except RuntimeError as e:
            raise DeviceError(f"UR arm at {host}: cannot connect: {e}") from None
        self.host, self.rot = host, [float(v) for v in tool_rotvec]
        self.acc, self.up, self.travel = acceleration, approach_height, travel_speed
        self.park, self._parked = np.asarray(park, float), False

    def _pose(self, xyz: np.ndarray) -> list:
        return [float(v) for v in xyz] + self.rot

    def _check(self) -> None:
        if self.r.isProtectiveStopped() or self.r.isEmergencyStopped():
            self.stop()
            raise DeviceError(f"UR arm at {self.host}: protective/emergency stop "
                              f"(safety mode {self.r.getSafetyMode()}); clear it on the "
                              "pendant before the next episode")

    def _move(self, xyz: np.ndarray, speed: float) -> None:
        self._check()
        if not self.c.moveL(self._pose(xyz), speed, self.acc):
            self._check()
            raise DeviceError(f"UR arm at {self.host}: moveL to {list(xyz)} refused")

    def move_line(self, start: np.ndarray, end: np.ndarray, speed: float,
                  on_progress: Progress | None = None) -> Move:
        start, end = np.asarray(start, float), np.asarray(end, float)
        try:
            self._move(start + [0, 0, self.up], self.travel)  # above the start, then down
            self._move(start, self.travel)
            self._parked = False
            t0, path = time.monotonic(), []
            self.c.moveL(self._pose(end), speed, self.acc, True)  # asynchronous
            while self.c.getAsyncOperationProgress() >= 0:
                self._check()
                tip = np.asarray(self.r.getActualTCPPose()[:3], float)
                path.append(tip)
                if on_progress is not None:
                    on_progress(float(np.linalg.norm(tip - start)))
                time.sleep(0.008)
            self._check()
            tip = self.tip()
            return Move(start, tip, time.monotonic() - t0,
                        np.array(path or [start, tip]).reshape(-1, 3))
        except DeviceError:
            raise
        except Exception as e:  # noqa: BLE001 (any SDK failure: stop and abort cleanly)
            self.stop()
            raise DeviceError(f"UR arm at {self.host}: {type(e).__name__}: {e}") from None

    def tip(self) -> np.ndarray:
        return np.asarray(self.r.getActualTCPPose()[:3], float)

    def retract(self) -> None:
        tip = self.tip()
        self._move(tip + [0, 0, self.up], self.travel)
        self._move(self.park, self.travel)
        self._parked = True

    def is_retracted(self) -> bool:
        return self._parked

    def stop(self) -> None:
        try:
            self.c.stopL(2.0)
        except Exception:  # noqa: BLE001 (already stopped or disconnected)
            pass

    def close(self) -> None:
        try:
            self.c.stopScript()
            self.c.disconnect()
            self.r.disconnect()
        except Exception:  # noqa: BLE001
            pass

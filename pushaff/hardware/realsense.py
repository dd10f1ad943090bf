"""Intel RealSense (D415, as in the paper) through `pyrealsense2` (`pip install -e
'.[realsense]'`): depth aligned to colour, intrinsics and depth scale from the device,
fixed exposure, and a background thread that keeps the newest frame, so `frame()`
returns the latest one instead of a stale buffered one. Thin on purpose: untested here
without a device (tests/hardware/test_hardware_vendors.py runs only with the SDK and
PUSHAFF_REALSENSE set)."""

from __future__ import annotations

import threading
import time

import numpy as np

from pushaff.hardware.devices import Camera, DeviceError, Frame
from pushaff.hardware.extras import require_sdk


class RealSenseCamera(Camera):
    def __init__(self, serial: str | None = None, width: int = 640, height: int = 480,
                 fps: int = 30, exposure: float | None = 8000.0, timeout_s: float = 2.0
                 ) -> None:
        rs = self.rs = require_sdk("pyrealsense2", "rig.camera.kind=realsense")
        cfg = rs.config()
        if serial:
            cfg.enable_device(str(serial))
        cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        cfg.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
        self.pipe = rs.pipeline()
        try:
            profile = self.pipe.start(cfg)
        except RuntimeError as e:
            raise DeviceError(f"RealSense {serial or '(first found)'}: cannot start "
                              f"streaming: {e}") from None
        dev = profile.get_device()
        self.depth_scale = float(dev.first_depth_sensor().get_depth_scale())
        if exposure is not None:  # fixed exposure: the segmentation CNN saw steady images
            color = dev.first_color_sensor()
            color.set_option(rs.option.enable_auto_exposure, 0)
            color.set_option(rs.option.exposure, float(exposure))
        self.align = rs.align(rs.stream.color)
        self.timeout_s = timeout_s
        self._latest: Frame | None = None
        self._error: Exception | None = None
        self._lock, self._stop = threading.Lock(), threading.Event()
        self._thread = threading.Thread(target=self._stream, daemon=True)
        self._thread.start()

    def _stream(self) -> None:
        while not self._stop.is_set():
            try:
                frames = self.align.process(self.pipe.wait_for_frames(1000))
                d, c = frames.get_depth_frame(), frames.get_color_frame()
                if not d or not c:
                    continue
                i = c.profile.as_video_stream_profile().intrinsics
                K = np.array([[i.fx, 0, i.ppx], [0, i.fy, i.ppy], [0, 0, 1]], float)
                f = Frame(time=frames.get_timestamp() * 1e-3,
                          rgb=np.asanyarray(c.get_data()).copy(),
                          depth=np.asanyarray(d.get_data()).copy(), K=K,
                          depth_scale=self.depth_scale)
                with self._lock:
                    self._latest = f
            except RuntimeError as e:  # the SDK's timeout or a lost device
                self._error = e

    def frame(self) -> Frame:
        t0 = time.monotonic()
        while time.monotonic() - t0 < self.timeout_s:
            with self._lock:
                f, self._latest = self._latest, None
            if f is not None:
                return f
            time.sleep(0.005)
        raise DeviceError(f"RealSense: no frame within {self.timeout_s} s"
                          f"{f' ({self._error})' if self._error else ''}")

    def close(self) -> None:
        if not self._stop.is_set():
            self._stop.set()
            self._thread.join(timeout=2.0)
            self.pipe.stop()

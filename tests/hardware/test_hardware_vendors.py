"""The vendor adapters on real devices. Skipped unless the SDK is installed (pip install -e
'.[realsense,ur]') *and* an environment variable names the device:
PUSHAFF_REALSENSE=<serial or "any">, PUSHAFF_UR_HOST=<ip>. Never run in CI; nothing here
has run on hardware in this repository's history (docs/guide/hardware.md)."""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest


def device(module: str, env: str):
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} not installed")
    if not os.environ.get(env):
        pytest.skip(f"{env} not set: no device named")
    return os.environ[env]


def test_realsense_streams_aligned_frames():
    serial = device("pyrealsense2", "PUSHAFF_REALSENSE")
    from pushaff.hardware.realsense import RealSenseCamera

    cam = RealSenseCamera(serial=None if serial == "any" else serial)
    try:
        a, b = cam.frame(), cam.frame()
        assert a.rgb.shape[:2] == a.depth.shape and a.rgb.dtype == np.uint8
        assert a.depth.dtype == np.uint16 and 0 < a.depth_scale < 0.01
        assert a.K[0, 0] > 100 and 0 < a.K[0, 2] < a.rgb.shape[1]
        assert b.time > a.time  # the newest frame, not a buffered one
    finally:
        cam.close()


def test_ur_reports_its_tip():
    host = device("rtde_control", "PUSHAFF_UR_HOST")
    from pushaff.hardware.ur import URArm

    arm = URArm(host)
    try:
        tip = arm.tip()
        assert tip.shape == (3,) and np.all(np.isfinite(tip))
        assert not arm.r.isProtectiveStopped()
    finally:
        arm.close()

"""The hardware code path on the pybullet devices (rig=hardware_sim): streaming frames,
calibration loading, the operator prompt, safety limits, dry run, clean aborts; and the
vendor adapters' missing-extra errors."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from pushaff.agent import Goal, build_controller, run_episode
from pushaff.agent.build import make_rig
from pushaff.core.errors import ConfigError, InputFileError
from pushaff.hardware import DeviceError, SafetyError
from pushaff.hardware.calibration import Calibration, load_calibration
from pushaff.hardware.sim_devices import SimArm
from pushaff.objects.params import ObjectParams
from pushaff.perception.pipeline import make_perception
from pushaff.rig.base import Placement
from tests.conftest import ROOT


def rig_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=["rig=hardware_sim", "estimation=ekf", "contacts=3",
                                         "task=real_rig", "progress=false", *overrides])
    return cfg


def placement(shape, pose=(0.0, 0.0, 0.3)):
    return Placement(shape, np.array(pose), ObjectParams(shape.centroid.copy()))


@pytest.fixture()
def butter(test_shapes):
    return test_shapes["butter"]


def test_episode_through_the_hardware_path(butter):
    cfg = rig_cfg()
    with make_rig(cfg.rig) as rig:
        obs = rig.reset(placement(butter))
        assert rig.operator.prompts == ["place 'butter' at [0.0, 0.0, 0.3]"]
        # the controller's frame: images, the calibration's camera pose, no truth
        assert obs.pose is None and obs.mask is None and obs.rgb.shape == (128, 128, 3)
        assert obs.depth.dtype == np.float32 and obs.time == 0.0
        cal = load_calibration(rig.cal.path)
        np.testing.assert_array_equal(obs.camera_T_world, cal.camera_T_table)
        np.testing.assert_array_equal(obs.camera_T_world, rig.camera.bench.world.camera()[3])
        rng = np.random.default_rng(0)
        ctl = build_controller(cfg, None, rng, make_perception(cfg.perception),
                               truth=rig.truth, hide_truth=True)
        log = run_episode(rig, ctl, Goal([0.05, 0.0, 0.0], frame="start"),
                          placement(butter), max_steps=6)
        assert log.steps >= 1
        truth = rig.truth()  # the tracker: the simulator's pose, for evaluation only
        np.testing.assert_array_equal(truth.pose, rig.camera.bench.world.object_pose())
        assert truth.pose[0] > 0.02  # the object was pushed along +x
        assert rig.arm.is_retracted()
    assert not rig.cal.path.exists()  # the simulated calibration's temporary file is gone


def test_push_frames_and_z16_depth(butter):
    with make_rig(rig_cfg("rig.camera.depth_format=z16").rig) as rig:
        obs = rig.reset(placement(butter))
        # z16: millimetre steps, as a RealSense streams
        valid = obs.depth[obs.depth > 0]
        np.testing.assert_allclose(valid * 1000, np.round(valid * 1000), atol=1e-3)
        rig.frames_every = 0.01
        res = rig.push(np.array([-0.06, 0.0]), np.array([1.0, 0.0]), np.array([0.03, 0.0]))
        assert len(res.frames) == 3  # one per cm of the 3.2 cm line (2 mm clearance)
        assert [f.time for f in res.frames] == sorted(f.time for f in res.frames)
        assert res.duration > 0 and not res.contact_lost


def test_safety_refuses_before_moving(butter):
    with make_rig(rig_cfg("rig.safety.workspace=[[-0.1,-0.1],[0.1,-0.1],[0.1,0.1],[-0.1,0.1]]"
                          ).rig) as rig:
        rig.reset(placement(butter, (0.05, 0.0, 0.0)))
        before = rig.camera.bench.world.object_pose()
        with pytest.raises(SafetyError, match="outside the workspace polygon"):
            rig.push(np.array([0.01, 0.0]), np.array([1.0, 0.0]), np.array([0.12, 0.0]))
        np.testing.assert_array_equal(rig.camera.bench.world.object_pose(), before)
    with pytest.raises(ConfigError, match="exceeds rig.safety.max_speed"):
        make_rig(rig_cfg("rig.safety.max_speed=0.01").rig)
    with pytest.raises(ConfigError, match="hide_truth=false"):
        make_rig(rig_cfg("rig.hide_truth=false").rig)


def test_dry_run_plans_without_moving(butter):
    with pytest.raises(ConfigError, match="none \\(with rig.dry_run=true\\)"):
        make_rig(rig_cfg("rig.arm.kind=none").rig)
    with make_rig(rig_cfg("rig.dry_run=true").rig) as rig:
        rig.reset(placement(butter))
        before = rig.camera.bench.world.object_pose()
        res = rig.push(np.array([-0.06, 0.0]), np.array([1.0, 0.0]), np.array([0.03, 0.0]))
        np.testing.assert_array_equal(rig.camera.bench.world.object_pose(), before)
        (start, end, speed), = rig.arm.commands
        assert start[2] == end[2] == rig.safety.height and speed == rig.push_speed
        np.testing.assert_allclose(res.end - res.start, [0.032, 0.0])


class StoppingArm(SimArm):
    """The simulated arm with a protective stop half way through the line."""

    stopped = False

    def move_line(self, start, end, speed, on_progress=None):
        def progress(travel):
            if travel > 0.01:
                raise RuntimeError("protective stop")
        return super().move_line(start, end, speed, progress)

    def stop(self):
        self.stopped = True


def test_device_fault_is_a_clean_abort(butter):
    with make_rig(rig_cfg().rig) as rig:
        rig.reset(placement(butter))
        rig.arm = StoppingArm(rig.camera.bench)
        with pytest.raises(DeviceError, match="arm: RuntimeError: protective stop"):
            rig.push(np.array([-0.06, 0.0]), np.array([1.0, 0.0]), np.array([0.03, 0.0]))
        assert rig.arm.stopped


# a camera 1 m above the table origin looking straight down (a calibration that loads)
CAMERA_ABOVE = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 1.0], [0, 0, 0, 1]])


def test_calibration_file_checked_at_construction(tmp_path):
    Calibration(CAMERA_ABOVE, np.eye(4), residuals={"board_reproj_px": 3.0}).save(
        tmp_path / "cal.yaml")
    with pytest.raises(InputFileError, match="cal.yaml: calibration residual board_reproj_px"):
        make_rig(rig_cfg(f"rig.calibration={tmp_path / 'cal.yaml'}").rig)
    with pytest.raises(InputFileError, match="missing.yaml"):
        make_rig(rig_cfg(f"rig.calibration={tmp_path / 'missing.yaml'}").rig)


@pytest.mark.skipif(importlib.util.find_spec("pyrealsense2") is not None,
                    reason="pyrealsense2 installed: the missing-extra error cannot show")
def test_missing_extra_is_named(tmp_path):
    Calibration(CAMERA_ABOVE, np.eye(4)).save(tmp_path / "cal.yaml")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=["rig=hardware", f"rig.calibration={tmp_path}/cal.yaml"])
    with pytest.raises(ConfigError, match=r"pip install -e '\.\[realsense\]'"):
        make_rig(cfg.rig)
    with open_dict(cfg):
        cfg.rig.camera.kind = "sim"
    with pytest.raises(ConfigError, match="rig.camera.kind='sim'"):
        make_rig(cfg.rig)  # the simulated devices exist only on rig=hardware_sim

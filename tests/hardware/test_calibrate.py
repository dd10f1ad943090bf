"""Calibration: the board pose from synthetic ChArUco images with a known camera pose, the
touch-point fit, the YAML the hardware rig loads and its refusals."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pushaff.core.errors import ConfigError, InputFileError, MissingFileError, UserError
from pushaff.hardware.calibration import (
    Board,
    Calibration,
    board_pose,
    calibrate,
    fit_touch_points,
    load_calibration,
    main,
)

BOARD = Board()
K = np.array([[900.0, 0, 640], [0, 900, 360], [0, 0, 1]])


def synth(R, t, size=(1280, 720), ss=4, pps=120) -> np.ndarray:
    """The board seen by a pinhole camera K at board pose (R, t) in the camera frame,
    rendered at `ss`x resolution and area-averaged down (no aliasing)."""
    m = pps // 2
    img = BOARD.cv().generateImage((BOARD.squares[0] * pps + 2 * m,
                                    BOARD.squares[1] * pps + 2 * m), marginSize=m)
    s = BOARD.square / pps  # board pixel u covers [u - m, u - m + 1] * s metres
    S = np.array([[s, 0, (0.5 - m) * s], [0, s, (0.5 - m) * s], [0, 0, 1]])
    A = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1]])
    H = A @ K @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
    big = cv2.warpPerspective(img, H, (size[0] * ss, size[1] * ss), flags=cv2.INTER_LINEAR,
                              borderValue=128)
    return cv2.resize(big, size, interpolation=cv2.INTER_AREA)


def poses(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R, _ = cv2.Rodrigues(rng.normal(0, 0.25, 3))
        yield R, np.array([-0.15, -0.1, 0.55]) + rng.normal(0, 0.03, 3)


def angle_deg(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def test_board_pose_recovered_within_1mm_and_0_2deg():
    for R, t in poses(4):
        bp = board_pose(synth(R, t), K, BOARD)
        assert bp.n_corners == (BOARD.squares[0] - 1) * (BOARD.squares[1] - 1)
        assert np.linalg.norm(bp.board_T_camera[:3, 3] - t) < 1e-3
        assert angle_deg(bp.board_T_camera[:3, :3], R) < 0.2
        assert bp.reproj_rms_px < 0.5


def test_table_frame_is_the_board_turned_up():
    R, t = next(poses(1, seed=3))
    cal = calibrate(synth(R, t), K, BOARD, offset=(0.1, -0.05))
    T = cal.camera_T_table
    # the camera looks down on the table: its optical axis points to -z of the table
    assert T[2, 3] > 0.3 and T[:3, 2] @ [0, 0, 1] < -0.5
    # a board corner maps to its table point: project the table point, find the corner
    corners = BOARD.corners()
    table = BOARD.table_points(range(len(corners)), (0.1, -0.05))
    cam = (np.linalg.inv(T) @ np.c_[table, np.ones(len(table))].T).T[:, :3]
    direct = corners @ R.T + t
    np.testing.assert_allclose(cam, direct, atol=1.5e-3)
    n, d = cal.table_plane[:3], cal.table_plane[3]
    np.testing.assert_allclose(direct @ n + d, 0, atol=1e-3)  # the board is on the plane


def test_touch_points_fit_and_residuals():
    rng = np.random.default_rng(1)
    Rt, _ = cv2.Rodrigues(np.array([0.0, 0.0, 0.7]))
    truth = np.eye(4)
    truth[:3, :3], truth[:3, 3] = Rt, [0.4, -0.2, 0.01]
    table = np.c_[rng.uniform(-0.1, 0.2, (5, 2)), np.zeros(5)]
    arm = (np.linalg.inv(truth) @ np.c_[table, np.ones(5)].T).T[:, :3]
    T, err = fit_touch_points(arm + rng.normal(0, 3e-4, arm.shape), table)
    assert np.linalg.norm(T[:3, 3] - truth[:3, 3]) < 1.5e-3 and angle_deg(T[:3, :3], Rt) < 0.5
    assert err.shape == (5,) and 0 < err.max() < 2e-3
    with pytest.raises(ConfigError, match="need >= 3"):
        fit_touch_points(arm[:2], table[:2])
    line = np.c_[np.linspace(0, 0.2, 4), np.zeros(4), np.zeros(4)]
    with pytest.raises(ConfigError, match="collinear"):
        fit_touch_points(line, line)


def test_yaml_roundtrip_and_refusals(tmp_path):
    R, t = next(poses(1, seed=2))
    cal = calibrate(synth(R, t), K, BOARD)
    path = cal.save(tmp_path / "cal.yaml")
    back = load_calibration(path)
    np.testing.assert_array_equal(back.camera_T_table, cal.camera_T_table)
    assert back.residuals["board_reproj_px"] == pytest.approx(cal.residuals["board_reproj_px"])
    bad = Calibration(cal.camera_T_table, np.eye(4), residuals={"touch_max_mm": 7.5})
    bad.save(tmp_path / "bad.yaml")
    with pytest.raises(InputFileError, match=r"bad.yaml: calibration residual touch_max_mm"):
        load_calibration(tmp_path / "bad.yaml")
    assert load_calibration(tmp_path / "bad.yaml", max_touch_mm=10).residuals
    with pytest.raises(MissingFileError, match="nope.yaml"):
        load_calibration(tmp_path / "nope.yaml")
    (tmp_path / "other.yaml").write_text("format: something/2\n")
    with pytest.raises(InputFileError, match="other.yaml: not a pushaff calibration"):
        load_calibration(tmp_path / "other.yaml")


def test_cli_writes_the_yaml_the_rig_loads(tmp_path):
    R, t = next(poses(1, seed=4))
    cv2.imwrite(str(tmp_path / "board.png"), synth(R, t))
    ids = [0, 8, 40, 53]  # four corners spread over the board, touched by the arm
    table = BOARD.table_points(ids)
    arm = table + [0.3, 0.1, -0.02]  # the arm base: a pure shift from the table frame
    (tmp_path / "touch.csv").write_text("corner,arm_x,arm_y,arm_z\n" + "".join(
        f"{i},{x},{y},{z}\n" for i, (x, y, z) in zip(ids, arm)))
    out = tmp_path / "calibration.yaml"
    assert main(["--image", str(tmp_path / "board.png"), "--K", "900,900,640,360",
                 "--touch", str(tmp_path / "touch.csv"), "--out", str(out)]) == 0
    cal = load_calibration(out)
    np.testing.assert_allclose(cal.arm_T_table[:3, 3], [-0.3, -0.1, 0.02], atol=1e-9)
    assert cal.residuals["touch_points"] == 4 and cal.residuals["touch_max_mm"] < 1e-6
    np.testing.assert_allclose(cal.to_arm(table[0]), arm[0], atol=1e-9)


def test_cli_errors_name_the_file(tmp_path):
    from pushaff.core.entry import cli

    with pytest.raises(SystemExit) as e:
        cli(main, ["--image", str(tmp_path / "none.png"), "--K", "900,900,640,360"])
    assert e.value.code == 2
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((720, 1280), 128, np.uint8))
    with pytest.raises(UserError, match="ChArUco board .* not found"):
        main(["--image", str(tmp_path / "blank.png"), "--K", "900,900,640,360"])


@pytest.fixture(scope="module")
def board_png(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    R, t = next(poses(1, seed=4))
    cv2.imwrite(str(d / "board.png"), synth(R, t))
    img = synth(R, t)
    img[:, 640:] = 128  # the right half of the board out of view
    cv2.imwrite(str(d / "half.png"), img)
    return d


def _touch(d, name, text):
    (d / name).write_text(text)
    return ["--touch", str(d / name)]


@pytest.mark.parametrize("args, message", [
    (["--K", "900,900,640"], r"--K=900,900,640: give 4 comma-separated finite numbers"),
    (["--K", "900,x,640,360"], r"--K=900,x,640,360: give 4"),
    (["--K", "0,0,0,0"], r"focal lengths fx, fy must be > 0"),
    (["--K", "640,360,900,900"], r"principal point cx, cy must lie inside the 1280x720"),
    (["--K", "900,900,640,360", "--squares", "10-7"], r"--squares=10-7: give the board's"),
    (["--K", "900,900,640,360", "--squares", "1x7"], r"each >= 2"),
    (["--K", "900,900,640,360", "--marker", "0.05"], r"0 < marker < square"),
    (["--K", "900,900,640,360", "--dictionary", "DICT_NOPE"], r"not an aruco dictionary"),
    (["--K", "900,900,640,360", "--offset", "0"], r"--offset=0: give 2"),
    (["--K", "900,1400,640,360"], r"board_reproj_px=.* exceeds the limit 1.0 px"),
])
def test_cli_refuses_bad_arguments_and_implausible_fits(board_png, tmp_path, args, message):
    out = tmp_path / "cal.yaml"
    with pytest.raises(UserError, match=message):
        main(["--image", str(board_png / "board.png"), *args, "--out", str(out)])
    assert not out.exists()  # nothing written that a rig could load


@pytest.mark.parametrize("csv, message", [
    ("corner,arm_x,arm_y,arm_z\n0,0.1,0.2,nan\n8,0.2,0.1,0\n40,0.3,0.3,0\n",
     r"row 1, arm_z=nan is not a finite number"),
    ("corner,arm_x,arm_y,arm_z\n0,0.1,0.2,0\n8,abc,0.1,0\n40,0.3,0.3,0\n",
     r"row 2, arm_x=abc is not a finite number"),
    ("id,x,y,z\n0,0.1,0.2,0\n", r"header id,x,y,z; expected corner,arm_x,arm_y,arm_z or"),
    ("corner,arm_x,arm_y,arm_z\n", r"no touch points \(only a header\)"),
    ("", r"not a touch-point CSV \(EmptyDataError"),
    ("corner,arm_x,arm_y,arm_z\n0,300,100,-20\n8,330,100,-20\n40,300,160,-20\n",
     r"millimetres\? divide by 1000"),
    ("corner,arm_x,arm_y,arm_z\n0,0.3,0.1,0\n99,0.3,0.2,0\n40,0.4,0.1,0\n",
     r"corner ids must be whole numbers 0\.\.53"),
])
def test_cli_refuses_bad_touch_csvs(board_png, tmp_path, csv, message):
    with pytest.raises(InputFileError, match=message):
        main(["--image", str(board_png / "board.png"), "--K", "900,900,640,360",
              *_touch(tmp_path, "touch.csv", csv), "--out", str(tmp_path / "cal.yaml")])
    assert not (tmp_path / "cal.yaml").exists()


def test_cli_refuses_a_partly_seen_board(board_png, tmp_path):
    with pytest.raises(InputFileError, match=r"only partly seen \(\d+ of 54 corners\)"):
        main(["--image", str(board_png / "half.png"), "--K", "900,900,640,360",
              "--out", str(tmp_path / "cal.yaml")])


def test_loading_checks_what_the_cli_checks(board_png, tmp_path):
    import yaml

    main(["--image", str(board_png / "board.png"), "--K", "900,900,640,360",
          "--out", str(tmp_path / "good.yaml")])
    good = yaml.safe_load((tmp_path / "good.yaml").read_text())

    def edited(name, **changes):
        (tmp_path / name).write_text(yaml.safe_dump({**good, **changes}))
        return tmp_path / name

    T = np.array(good["camera_T_table"])
    below = T.copy()
    below[:3, :3] = below[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # looking up
    below[2, 3] = -abs(below[2, 3])
    mm = T.copy()
    mm[:3, 3] *= 1000
    cases = {"nan.yaml": (dict(camera_T_table=np.full((4, 4), np.nan).tolist()),
                          r"camera_T_table is not a rigid transform"),
             "shear.yaml": (dict(arm_T_table=(np.eye(4) * 2).tolist()),
                            r"arm_T_table is not a rigid transform"),
             "below.yaml": (dict(camera_T_table=below.tolist()),
                            r"must be above the table \(z > 0\) looking down"),
             "mm.yaml": (dict(camera_T_table=mm.tolist()), r"millimetres\?"),
             "k.yaml": (dict(K=np.zeros((3, 3)).tolist()), r"focal lengths fx=0, fy=0"),
             "partial.yaml": (dict(residuals={**good["residuals"], "board_corners": 30}),
                              r"only partly seen \(30 of 54 corners\)")}
    for name, (change, message) in cases.items():
        with pytest.raises(InputFileError, match=rf"{name}: .*{message}"):
            load_calibration(edited(name, **change))
    assert load_calibration(tmp_path / "good.yaml").residuals["board_corners"] == 54


def test_calibrate_takes_the_touch_points_in_both_frames_or_neither():
    R, t = next(poses(1))
    img = synth(R, t)
    pts = np.zeros((4, 3))
    for arm, table in ((pts, None), (None, pts)):
        with pytest.raises(ValueError, match="arm_pts and table_pts together"):
            calibrate(img, K, BOARD, arm_pts=arm, table_pts=table)
    cal = calibrate(img, K, BOARD)  # neither: the arm frame is the table's
    assert np.array_equal(cal.arm_T_table, np.eye(4))

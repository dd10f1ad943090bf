"""Rig calibration: `python -m pushaff.hardware.calibration` (docs/guide/hardware.md).

1. **Camera to table** from one image of a ChArUco board lying on the table (OpenCV's
   aruco module): the board's corners are detected, the board pose solved (PnP, refined by
   Levenberg-Marquardt) and the table plane is the board's plane. The table frame is the
   board's frame turned over so that z points up: x along the board's first row of
   squares, y = -board y, origin at the board's first chessboard corner (plus
   `table_offset`).
2. **Pusher (arm) to camera** from three or more touch points: the arm's tip touched known
   points of the table frame (board corners); a rigid fit (Kabsch) gives the arm base in
   the table frame and, through 1., in the camera frame.

Both fits report residuals, the YAML holds them, and `load_calibration` refuses a file
whose residuals exceed the given limits (naming the file), so a bad calibration is never
used silently. Transforms `A_T_B` are the pose of frame A in frame B (they map A
coordinates to B coordinates), as `camera_T_world` elsewhere.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from pushaff.core.camera import intrinsics
from pushaff.core.errors import ConfigError, InputFileError, MissingFileError, UserError

FORMAT = "pushaff.calibration/1"
BOARD_TO_TABLE = np.diag([1.0, -1.0, -1.0, 1.0])  # board z points into the board


@dataclass
class Board:
    """A ChArUco board: squares (x, y), square and marker side (m), aruco dictionary."""

    squares: tuple = (10, 7)
    square: float = 0.03
    marker: float = 0.022
    dictionary: str = "DICT_5X5_100"

    def cv(self) -> Any:
        import cv2

        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(tuple(int(v) for v in self.squares), self.square,
                                      self.marker, d)

    def corners(self) -> np.ndarray:
        """(N, 3) chessboard corners in the board frame, by id."""
        return np.asarray(self.cv().getChessboardCorners(), float).reshape(-1, 3)

    def table_points(self, ids: npt.ArrayLike, offset: npt.ArrayLike = (0.0, 0.0)
                     ) -> np.ndarray:
        """Board corners `ids` in the table frame."""
        pts = self.corners()[np.asarray(ids, int)]
        return _apply(BOARD_TO_TABLE, pts) + np.r_[offset, 0.0]


def _apply(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return np.asarray(pts, float) @ T[:3, :3].T + T[:3, 3]


def _rt(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.ravel(t)
    return T


@dataclass
class BoardPose:
    board_T_camera: np.ndarray  # (4, 4)
    reproj_rms_px: float
    n_corners: int


def board_pose(image: np.ndarray, K: np.ndarray, board: Board,
               dist: np.ndarray | None = None) -> BoardPose:
    """Pose of the board in the camera frame from one image (grey or RGB)."""
    import cv2

    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    cb = board.cv()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(cb).detectBoard(gray)
    if ids is None or len(ids) < 6:
        raise UserError(f"ChArUco board {board.squares} not found in the image "
                        f"({0 if ids is None else len(ids)} corners; need >= 6)")
    obj, img = cb.matchImagePoints(corners, ids)
    dist = np.zeros(5) if dist is None else np.asarray(dist, float)
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise UserError("solvePnP failed on the detected board corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img.reshape(-1, 2)) ** 2, 1))))
    R, _ = cv2.Rodrigues(rvec)
    return BoardPose(_rt(R, tvec), rms, len(ids))


def camera_to_table(bp: BoardPose, offset: npt.ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """camera_T_table: the camera's pose in the table frame."""
    board_T_table = _rt(np.eye(3), np.r_[offset, 0.0]) @ BOARD_TO_TABLE
    return board_T_table @ np.linalg.inv(bp.board_T_camera)


def table_plane(camera_T_table: np.ndarray) -> np.ndarray:
    """The table plane in the camera frame, (nx, ny, nz, d) with n.x + d = 0, n up."""
    table_T_camera = np.linalg.inv(camera_T_table)
    n = table_T_camera[:3, 2]
    return np.r_[n, -n @ table_T_camera[:3, 3]]


def fit_touch_points(arm_pts: npt.ArrayLike, table_pts: npt.ArrayLike
                     ) -> tuple[np.ndarray, np.ndarray]:
    """arm_T_table (4, 4) from >= 3 non-collinear pairs (Kabsch) and the residuals (m)."""
    a, b = np.asarray(arm_pts, float), np.asarray(table_pts, float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3:
        raise ConfigError(f"touch points: arm {a.shape} and table {b.shape} must both be "
                          "(N, 3)")
    if len(a) < 3:
        raise ConfigError(f"touch points: {len(a)} given, need >= 3 (non-collinear)")
    ca, cb = a.mean(0), b.mean(0)
    sv = np.linalg.svd(a - ca, compute_uv=False)
    if sv[1] < 1e-3 * max(sv[0], 1e-12):
        raise ConfigError("touch points are (nearly) collinear: touch three or more points "
                          "spread over the table")
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ S @ U.T
    T = _rt(R, cb - R @ ca)
    return T, np.linalg.norm(_apply(T, a) - b, axis=1)


@dataclass
class Calibration:
    camera_T_table: np.ndarray  # (4, 4) camera pose in the table (world) frame
    arm_T_table: np.ndarray  # (4, 4) arm base pose in the table frame
    K: np.ndarray | None = None  # (3, 3) intrinsics used (the camera reports its own)
    residuals: dict = field(default_factory=dict)  # board_reproj_px, touch_rms_mm, ...
    source: str = ""
    path: Path | None = None

    @property
    def table_plane(self) -> np.ndarray:
        return table_plane(self.camera_T_table)

    @property
    def arm_T_camera(self) -> np.ndarray:
        """The pusher's (arm base) frame in the camera frame."""
        return np.linalg.inv(self.camera_T_table) @ self.arm_T_table

    def to_arm(self, xyz: npt.ArrayLike) -> np.ndarray:
        return _apply(np.linalg.inv(self.arm_T_table), np.atleast_2d(xyz))[0]

    def to_table(self, xyz: npt.ArrayLike) -> np.ndarray:
        return _apply(self.arm_T_table, np.atleast_2d(xyz))[0]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        d = {"format": FORMAT, "source": self.source,
             "camera_T_table": self.camera_T_table.tolist(),  # full precision: a sim rig
             # compares its frames with these exactly
             "arm_T_table": self.arm_T_table.tolist(),
             "arm_T_camera": np.round(self.arm_T_camera, 9).tolist(),
             "table_plane_camera": np.round(self.table_plane, 9).tolist(),
             "K": None if self.K is None else np.round(self.K, 6).tolist(),
             "residuals": {k: float(v) for k, v in self.residuals.items()}}
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(d, sort_keys=False))
        return path


MAX_RANGE_M = 5.0  # a camera or arm base further than this from the table: not metres


def _rigid(T: np.ndarray) -> bool:
    R = T[:3, :3]
    return (np.isfinite(T).all() and np.allclose(T[3], [0, 0, 0, 1])
            and np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0)


def check_calibration(cal: Calibration, where: str, max_reproj_px: float = 1.0,
                      max_touch_mm: float = 2.0) -> Calibration:
    """`cal` if it is plausible, else InputFileError starting with `where`: rigid, finite
    transforms; the camera above the table looking down; the camera and arm within
    MAX_RANGE_M (a hint when a value is 1000x off: millimetres); positive focal lengths;
    the board fully seen; residuals within the limits."""
    for name in ("camera_T_table", "arm_T_table"):
        T = getattr(cal, name)
        if not _rigid(T):
            raise InputFileError(f"{where}: {name} is not a rigid transform (finite, rotation "
                                 "orthonormal with det +1, last row 0 0 0 1): recalibrate")
        if np.linalg.norm(T[:3, 3]) > MAX_RANGE_M:
            raise InputFileError(f"{where}: {name} puts it {np.linalg.norm(T[:3, 3]):.4g} m "
                                 f"from the table origin (more than {MAX_RANGE_M} m): "
                                 "millimetres? calibration lengths are metres")
    cam = cal.camera_T_table
    if not (cam[2, 3] > 0 and cam[2, 2] < 0):
        raise InputFileError(f"{where}: the camera is at z={cam[2, 3]:.3g} m, looking along "
                             f"table z {cam[2, 2]:+.2f}: it must be above the table (z > 0) "
                             "looking down; is the board image upside down, or K wrong?")
    if cal.K is not None and not (np.isfinite(cal.K).all() and cal.K[0, 0] > 0
                                  and cal.K[1, 1] > 0):
        raise InputFileError(f"{where}: focal lengths fx={cal.K[0, 0]:.4g}, fy="
                             f"{cal.K[1, 1]:.4g} px must be finite and > 0")
    r = cal.residuals
    seen, total = r.get("board_corners"), r.get("board_corners_total")
    if seen is not None and total is not None and int(seen) < int(total):
        raise InputFileError(f"{where}: the board was only partly seen ({int(seen)} of "
                             f"{int(total)} corners): take an image with the whole board "
                             "in view")
    for key, limit, unit in (("board_reproj_px", max_reproj_px, "px"),
                             ("touch_max_mm", max_touch_mm, "mm")):
        if key in r and not float(r[key]) <= limit:
            raise InputFileError(f"{where}: calibration residual {key}={float(r[key]):.3g} "
                                 f"{unit} exceeds the limit {limit} {unit}: recalibrate "
                                 "(python -m pushaff.hardware.calibration) or raise the limit "
                                 "(rig.calibration_limits)")
    return cal


def load_calibration(path: str | Path, max_reproj_px: float = 1.0, max_touch_mm: float = 2.0
                     ) -> Calibration:
    """A calibration YAML, refused (naming the file) when missing, of another format, or
    implausible (`check_calibration`: residuals above the limits among them)."""
    path = Path(str(path)).expanduser()
    if not path.is_file():
        raise MissingFileError(f"calibration file not found: {path} (make one with "
                               "`python -m pushaff.hardware.calibration`)")
    try:
        d = yaml.safe_load(path.read_text())
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"format {d.get('format') if isinstance(d, dict) else d!r}, "
                             f"expected {FORMAT}")
        cal = Calibration(np.array(d["camera_T_table"], float).reshape(4, 4),
                          np.array(d["arm_T_table"], float).reshape(4, 4),
                          None if d.get("K") is None else np.array(d["K"], float).reshape(3, 3),
                          dict(d.get("residuals") or {}), str(d.get("source", "")), path)
    except (ValueError, KeyError, TypeError, yaml.YAMLError) as e:
        raise InputFileError(f"{path}: not a pushaff calibration ({type(e).__name__}: "
                             f"{e})") from None
    return check_calibration(cal, str(path), max_reproj_px, max_touch_mm)


def calibrate(image: np.ndarray, K: npt.ArrayLike, board: Board,
              arm_pts: npt.ArrayLike | None = None, table_pts: npt.ArrayLike | None = None,
              offset: npt.ArrayLike = (0.0, 0.0), source: str = "") -> Calibration:
    """Both fits: the board image gives camera_T_table, the touch points arm_T_table
    (identity when none are given); the two point sets go together."""
    if (arm_pts is None) != (table_pts is None):
        raise ValueError("calibrate: give arm_pts and table_pts together (the same touch "
                         "points in the arm's and the table's frame), or neither")
    bp = board_pose(np.asarray(image), np.asarray(K, float), board)
    total = (int(board.squares[0]) - 1) * (int(board.squares[1]) - 1)
    res = {"board_reproj_px": bp.reproj_rms_px, "board_corners": bp.n_corners,
           "board_corners_total": total}
    arm_T_table = np.eye(4)
    if arm_pts is not None:
        arm_T_table, err = fit_touch_points(arm_pts, table_pts)
        res.update(touch_points=len(err), touch_rms_mm=float(np.sqrt(np.mean(err ** 2)) * 1e3),
                   touch_max_mm=float(err.max() * 1e3))
    return Calibration(camera_to_table(bp, offset), arm_T_table, np.asarray(K, float), res,
                       source)


TOUCH_HEADERS = (("corner", "arm_x", "arm_y", "arm_z"),
                 ("table_x", "table_y", "table_z", "arm_x", "arm_y", "arm_z"))


def _read_touch(path: Path, board: Board, offset: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """CSV with a header: `corner,arm_x,arm_y,arm_z` (a board corner id) or
    `table_x,table_y,table_z,arm_x,arm_y,arm_z` (metres); InputFileError naming the file
    and the row of a bad value."""
    import pandas as pd

    if not path.is_file():
        raise MissingFileError(f"touch-point file not found: {path}")
    try:
        t = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise InputFileError(f"{path}: not a touch-point CSV ({type(e).__name__}: "
                             f"{str(e).strip().splitlines()[0]})") from None
    cols = [str(c).strip() for c in t.columns]
    header = next((h for h in TOUCH_HEADERS if set(h) <= set(cols)), None)
    if header is None:
        raise InputFileError(f"{path}: header {','.join(cols)}; expected "
                             f"{' or '.join(','.join(h) for h in TOUCH_HEADERS)}")
    t.columns = cols
    if not len(t):
        raise InputFileError(f"{path}: no touch points (only a header)")
    v = t[list(header)].apply(pd.to_numeric, errors="coerce")
    bad = np.argwhere(~np.isfinite(v.to_numpy(float)))
    if len(bad):
        row, col = bad[0]
        raise InputFileError(f"{path}: row {row + 1}, {header[col]}="
                             f"{t[header[col]].iloc[row]} is not a finite number")
    arm = v[["arm_x", "arm_y", "arm_z"]].to_numpy(float)
    if "corner" in header:
        ids = v.corner.to_numpy()
        n = len(board.corners())
        if (ids != np.round(ids)).any() or ids.min() < 0 or ids.max() >= n:
            raise InputFileError(f"{path}: corner ids must be whole numbers 0..{n - 1} "
                                 f"(the board's {n} chessboard corners)")
        table = board.table_points(ids.astype(int), offset)
    else:
        table = v[["table_x", "table_y", "table_z"]].to_numpy(float)
    far = float(np.abs(np.r_[arm.ravel(), table.ravel()]).max())
    if far > MAX_RANGE_M:
        raise InputFileError(f"{path}: a touch-point coordinate of {far:.4g} m: coordinates "
                             "are metres; millimetres? divide by 1000")
    return arm, table


def _numbers(text: str, n: int, what: str) -> list[float]:
    """`n` finite comma-separated numbers of an argument, else ConfigError naming it."""
    try:
        vals = [float(v) for v in str(text).split(",")]
    except ValueError:
        vals = []
    if len(vals) != n or not all(np.isfinite(vals)):
        raise ConfigError(f"{what}={text}: give {n} comma-separated finite numbers")
    return vals


def _board(a: argparse.Namespace) -> Board:
    """The board of the arguments, checked: squares AxB (>= 2 each), sides > 0 with the
    marker inside its square, a dictionary OpenCV knows."""
    import cv2

    try:
        squares = tuple(int(v) for v in a.squares.lower().split("x"))
    except ValueError:
        squares = ()
    if len(squares) != 2 or min(squares) < 2:
        raise ConfigError(f"--squares={a.squares}: give the board's squares as AxB, "
                          "each >= 2 (e.g. 10x7)")
    if not (a.square > 0 and 0 < a.marker < a.square):
        raise ConfigError(f"--square={a.square} --marker={a.marker}: sides in metres, "
                          "0 < marker < square (e.g. 0.03 and 0.022)")
    if not (a.dictionary.startswith("DICT_") and hasattr(cv2.aruco, a.dictionary)):
        known = sorted(d for d in dir(cv2.aruco) if d.startswith("DICT_"))
        raise ConfigError(f"--dictionary={a.dictionary}: not an aruco dictionary; one of "
                          f"{', '.join(known[:6])}, ...")
    return Board(squares, a.square, a.marker, a.dictionary)


def _intrinsics(text: str, shape: tuple[int, ...]) -> np.ndarray:
    """K of `--K fx,fy,cx,cy`: focal lengths > 0, the principal point inside the image."""
    fx, fy, cx, cy = _numbers(text, 4, "--K")
    h, w = shape[:2]
    if not (fx > 0 and fy > 0):
        raise ConfigError(f"--K={text}: focal lengths fx, fy must be > 0 (pixels)")
    if not (0 < cx < w and 0 < cy < h):
        raise ConfigError(f"--K={text}: the principal point cx, cy must lie inside the "
                          f"{w}x{h} image (the order is fx,fy,cx,cy)")
    return intrinsics(fx, fy, cx, cy)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pushaff.hardware.calibration", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--image", type=Path, required=True, help="board image (png/jpg)")
    ap.add_argument("--K", required=True, help="intrinsics fx,fy,cx,cy (pixels)")
    ap.add_argument("--touch", type=Path, help="touch-point CSV (see _read_touch)")
    ap.add_argument("--squares", default="10x7", help="board squares, e.g. 10x7")
    ap.add_argument("--square", type=float, default=0.03, help="square side (m)")
    ap.add_argument("--marker", type=float, default=0.022, help="marker side (m)")
    ap.add_argument("--dictionary", default="DICT_5X5_100")
    ap.add_argument("--offset", default="0,0", help="table-frame x,y of the board origin")
    ap.add_argument("--out", type=Path, default=Path("calibration.yaml"))
    ap.add_argument("--max-reproj-px", type=float, default=1.0,
                    help="refuse a board fit with a larger RMS reprojection error")
    ap.add_argument("--max-touch-mm", type=float, default=2.0,
                    help="refuse a touch-point fit with a larger residual")
    a = ap.parse_args(argv)
    import cv2

    board = _board(a)
    offset = tuple(_numbers(a.offset, 2, "--offset"))
    if not a.image.is_file():
        raise MissingFileError(f"board image not found: {a.image}")
    img = cv2.imread(str(a.image), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputFileError(f"{a.image}: not a readable image")
    K = _intrinsics(a.K, img.shape)
    arm = table = None
    if a.touch is not None:
        arm, table = _read_touch(a.touch, board, offset)
    cal = calibrate(img, K, board, arm, table, offset, source=str(a.image))
    check_calibration(cal, f"{a.image}: not written to {a.out}", a.max_reproj_px,
                      a.max_touch_mm)
    cal.save(a.out)
    print(f"wrote {a.out}: " + ", ".join(f"{k}={v:.3g}" for k, v in cal.residuals.items()))
    return 0


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))

"""Calibrating a robot's camera from views of a ChArUco board: the intrinsics (K, dist)
from several views, the foam frame (R, P0) from one view of the board lying flat on the
mounting plate.

The board (OpenCV's ``aruco.CharucoBoard``): COLS x ROWS squares of SQUARE_M, markers of
MARKER_M from an ArUco dictionary. Its own frame is OpenCV's: origin at the board's outer
top-left corner, x along its top row, y down its first column, z into the board.

On the plate the board lies face up, its top edge (its first row) away from the robot,
so that the camera looking down sees it the right way up. Its plane is then parallel to
the foam's top, and its axes are the foam frame's turned: board x = foam -y (to the
robot's right), board y = foam -x (towards the robot), board z = foam -z (down). The
plate offset is where the board's origin lies in the foam frame (m); its z is negative:
the board's face lies the foam's height (less the board's thickness) below the foam's top.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from robot_app.errors import RobotAppError
from robot_app.perception.camera import Camera, check_geometry

DEFAULT_DICT = "DICT_5X5_100"
MIN_VIEWS = 5                   # views with the board found, for the intrinsics
MIN_CORNERS = 6                 # ChArUco corners a view needs to count
MIN_TILT_SPREAD_DEG = 10.0      # the views' board normals must differ by this much
MAX_PLATE_RMS_PX = 2.0          # the plate pose's reprojection error must stay below
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")

#: the foam frame's axes (columns) in the coordinates of the board lying on the plate
FOAM_IN_BOARD = np.array([[0.0, -1.0, 0.0],
                          [-1.0, 0.0, 0.0],
                          [0.0, 0.0, -1.0]])


class CameraCalibrationError(RobotAppError):
    """The views, the board or the pose do not allow a calibration."""


@dataclass(frozen=True)
class Board:
    """A ChArUco board: ``cols`` x ``rows`` squares of ``square_m``, markers of
    ``marker_m`` (m) from the ArUco dictionary ``dictionary``."""

    cols: int
    rows: int
    square_m: float
    marker_m: float
    dictionary: str = DEFAULT_DICT

    @staticmethod
    def parse(text: str) -> Board:
        """``charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]``; errors say the rule."""
        form = "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]"
        parts = text.split(":")
        if len(parts) not in (4, 5) or parts[0] != "charuco":
            raise CameraCalibrationError(f"--board {text!r}: must be {form}")
        try:
            cols, rows = (int(v) for v in parts[1].lower().split("x"))
            square, marker = float(parts[2]), float(parts[3])
        except ValueError:
            raise CameraCalibrationError(f"--board {text!r}: must be {form}, COLS and ROWS "
                                         f"whole numbers, SQUARE_M and MARKER_M in metres"
                                         ) from None
        board = Board(cols, rows, square, marker, parts[4] if len(parts) == 5 else DEFAULT_DICT)
        board.check(f"--board {text!r}")
        return board

    def check(self, where: str) -> None:
        if self.cols < 2 or self.rows < 2:
            raise CameraCalibrationError(f"{where}: a ChArUco board needs at least 2x2 "
                                         f"squares")
        if not (0 < self.marker_m < self.square_m < 1.0):
            raise CameraCalibrationError(f"{where}: need 0 < MARKER_M < SQUARE_M < 1 m "
                                         f"(got {self.marker_m:g} and {self.square_m:g})")
        name = self.dictionary
        if not name.startswith("DICT_") or not isinstance(getattr(cv2.aruco, name, None),
                                                           int):
            raise CameraCalibrationError(f"{where}: {name!r} is not an OpenCV ArUco "
                                         f"dictionary (e.g. DICT_5X5_100, DICT_4X4_50)")
        n_markers = (self.cols * self.rows) // 2
        size = int(name.rsplit("_", 1)[1]) if name.rsplit("_", 1)[1].isdigit() else None
        if size is not None and n_markers > size:
            raise CameraCalibrationError(f"{where}: {self.cols}x{self.rows} squares need "
                                         f"{n_markers} markers; {name} has {size}")

    def opencv(self) -> cv2.aruco.CharucoBoard:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square_m, self.marker_m, d)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width along x, height along y) of the board's squares (m)."""
        return self.cols * self.square_m, self.rows * self.square_m


@dataclass
class View:
    """The board found in one image: its ChArUco corners (px) and their board points
    (m), or why not."""

    name: str
    image_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    object_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    problem: str | None = None


def read_image(path: str | os.PathLike[str]) -> np.ndarray:
    """A BGR image; errors name the file."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise CameraCalibrationError(f"{path}: not an image OpenCV can read")
    return img


def image_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The images in ``folder`` (by suffix), sorted; errors name the folder."""
    p = Path(folder)
    if not p.is_dir():
        raise CameraCalibrationError(f"--images {folder}: not a folder")
    files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise CameraCalibrationError(f"--images {folder}: no images "
                                     f"({', '.join(IMAGE_SUFFIXES)})")
    return files


def find_board(board: Board, img: np.ndarray, name: str) -> View:
    """The board's ChArUco corners in ``img`` (OpenCV's CharucoDetector), refined to
    sub-pixel; a view with fewer than MIN_CORNERS says so in ``problem``."""
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    cb = board.opencv()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(cb).detectBoard(gray)
    if ids is None or len(ids) < MIN_CORNERS:
        n = 0 if ids is None else len(ids)
        return View(name, problem=f"board not found ({n} ChArUco corners, need "
                                  f"{MIN_CORNERS})")
    obj, imgp = cb.matchImagePoints(corners, ids)
    return View(name, imgp.reshape(-1, 2).astype(np.float64),
                obj.reshape(-1, 3).astype(np.float64), ids.reshape(-1))


@dataclass(frozen=True)
class Intrinsics:
    """K (px), dist (k1, k2, p1, p2, k3), the reprojection RMS (px) and the views used."""

    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    views: tuple[str, ...]
    skipped: tuple[tuple[str, str], ...]


def _normal_spread_deg(rvecs) -> float:
    """The largest angle between two views' board normals (deg)."""
    normals = np.array([cv2.Rodrigues(np.asarray(r, float))[0][:, 2] for r in rvecs])
    cos = np.clip(normals @ normals.T, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos.min())))


def calibrate_intrinsics(board: Board, views: list[View], size: tuple[int, int],
                         where: str) -> Intrinsics:
    """K and dist from the views the board was found in (OpenCV calibrateCamera);
    refuses too few views and views that all see the board from one direction."""
    good = [v for v in views if v.problem is None]
    skipped = tuple((v.name, v.problem) for v in views if v.problem is not None)
    if len(good) < MIN_VIEWS:
        why = "; ".join(f"{n}: {p}" for n, p in skipped[:5])
        raise CameraCalibrationError(
            f"{where}: the board was found in {len(good)} of {len(views)} images; need at "
            f"least {MIN_VIEWS} views" + (f" ({why})" if why else ""))
    obj = [v.object_points.astype(np.float32) for v in good]
    img = [v.image_points.astype(np.float32) for v in good]
    try:
        rms, K, dist, rvecs, _ = cv2.calibrateCamera(obj, img, size, None, None)
    except cv2.error as exc:
        raise CameraCalibrationError(f"{where}: calibration failed: "
                                     f"{str(exc).strip().splitlines()[-1]}") from None
    spread = _normal_spread_deg(rvecs)
    if spread < MIN_TILT_SPREAD_DEG:
        raise CameraCalibrationError(
            f"{where}: the views see the board from nearly one direction (normals within "
            f"{spread:.1f} deg, need {MIN_TILT_SPREAD_DEG:g}): tilt the board between views, "
            f"or the focal length cannot be told from the distance")
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(dist)) and K[0, 0] > 0
            and K[1, 1] > 0):
        raise CameraCalibrationError(f"{where}: calibration diverged (K {K.tolist()})")
    return Intrinsics(size[0], size[1], K, dist.reshape(-1)[:5], float(rms),
                      tuple(v.name for v in good), skipped)


@dataclass(frozen=True)
class PlatePose:
    """The foam frame (R, P0) in camera coordinates from the board on the plate, and the
    reprojection RMS (px) of its corners."""

    R: np.ndarray
    P0: np.ndarray
    rms_px: float
    corners: int


def plate_pose(view: View, K: np.ndarray, dist: np.ndarray, offset_m: np.ndarray,
               where: str) -> PlatePose:
    """R and P0 from the board lying on the plate (solvePnP), its origin at ``offset_m``
    in the foam frame; refuses a board not found, a pose that does not fit its corners,
    and a board seen edge-on."""
    if view.problem is not None:
        raise CameraCalibrationError(f"{where}: {view.problem}")
    ok, rvec, tvec = cv2.solvePnP(view.object_points, view.image_points, K, dist,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise CameraCalibrationError(f"{where}: no board pose fits the corners found")
    rvec, tvec = cv2.solvePnPRefineLM(view.object_points, view.image_points, K, dist,
                                      rvec, tvec)
    proj, _ = cv2.projectPoints(view.object_points, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - view.image_points) ** 2, 1))))
    if rms > MAX_PLATE_RMS_PX:
        raise CameraCalibrationError(f"{where}: the board's pose fits its corners to "
                                     f"{rms:.2f} px RMS (limit {MAX_PLATE_RMS_PX:g}): a "
                                     f"bent board, or the wrong intrinsics")
    Rb = cv2.Rodrigues(rvec)[0]
    t = tvec.reshape(3)
    if t[2] <= 0:
        raise CameraCalibrationError(f"{where}: the board's pose puts it behind the camera")
    facing = abs(float(Rb[:, 2] @ t)) / float(np.linalg.norm(t))
    if facing < np.sin(np.radians(10.0)):
        raise CameraCalibrationError(f"{where}: the board is seen nearly edge-on "
                                     f"({np.degrees(np.arcsin(facing)):.1f} deg): a "
                                     f"degenerate pose")
    R = Rb @ FOAM_IN_BOARD
    P0 = t - R @ np.asarray(offset_m, float)
    return PlatePose(R, P0, rms, len(view.ids))


def camera_from(intr: Intrinsics, R: np.ndarray, P0: np.ndarray, foam_corners: np.ndarray,
                where: str) -> Camera:
    """The camera file's model; refuses a foam frame the camera cannot use."""
    u, _, vt = np.linalg.svd(R)
    cam = Camera(intr.width, intr.height, intr.K.copy(), intr.dist.copy(),
                 np.asarray(P0, float), u @ vt, source=where)
    check_geometry(cam, foam_corners, where)
    return cam


def picture(img: np.ndarray, view: View, cam: Camera, rod_outline_m: np.ndarray
            ) -> np.ndarray:
    """The plate image with the corners found (green) and the idle rod's outline as the
    new camera projects it (orange): the user sees at once whether it fits."""
    out = img.copy()
    for u, v in view.image_points:
        cv2.circle(out, (int(round(u)), int(round(v))), 4, (0, 200, 0), 1, cv2.LINE_AA)
    uv = cam.plane_to_pixel(rod_outline_m)
    cv2.polylines(out, [np.round(uv * 16).astype(np.int32)], True, (0, 140, 255), 2,
                  cv2.LINE_AA, 4)
    return out

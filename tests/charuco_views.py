"""Pictures of a ChArUco board seen by a known camera, for the camera calibration tests.

Made by ray casting, sharing nothing with the calibration: each pixel's ray (the lens
distortion undone by OpenCV's point undistortion) meets the board's plane, and the
point's board coordinates look up the board's printed image (paper margin round it,
a textured gray floor beyond); then a little blur and sensor noise.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from robot_app.perception.camera import UNDISTORT_CRITERIA, Camera
from robot_app.perception.camera_calibration import Board

#: the board on the plate as the calibration documents it, written out here on its own:
#: its x axis along foam -y, its y axis along foam -x, its z axis down (columns, foam frame)
BOARD_IN_FOAM = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]).T
PX_PER_M = 6000.0              # the printed board's texture (6 px per mm)
MARGIN_SQUARES = 1.0           # white paper round the squares


@functools.lru_cache(maxsize=4)
def _rays(width: int, height: int, K: tuple, dist: tuple) -> np.ndarray:
    """Each pixel's undistorted ray (H, W, 3), z = 1."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    uv = np.stack([u.ravel(), v.ravel()], 1).reshape(-1, 1, 2)
    xy = cv2.undistortPointsIter(uv, np.array(K), np.array(dist), None, None,
                                 UNDISTORT_CRITERIA).reshape(height, width, 2)
    return np.concatenate([xy, np.ones((height, width, 1))], axis=2)


@functools.lru_cache(maxsize=4)
def _printed(board: Board) -> tuple[np.ndarray, float]:
    """The board as printed (gray, margin included) and the margin (m)."""
    w, h = board.size_m
    margin = MARGIN_SQUARES * board.square_m
    px = (int(round(w * PX_PER_M)), int(round(h * PX_PER_M)))
    img = board.opencv().generateImage(px, marginSize=0, borderBits=1)
    m = int(round(margin * PX_PER_M))
    img = cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255)
    return cv2.GaussianBlur(img, (0, 0), 1.0), margin


def _floor(shape: tuple[int, int], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    coarse = rng.normal(0.0, 18.0, (shape[0] // 16 + 2, shape[1] // 16 + 2)).astype(np.float32)
    return np.clip(105 + cv2.resize(coarse, (shape[1], shape[0])), 0, 255)


def render_board(cam: Camera, board: Board, R_board: np.ndarray, t_board: np.ndarray,
                 seed: int = 0) -> np.ndarray:
    """The BGR image of ``board`` at pose (``R_board``, ``t_board``: its axes and origin
    in camera coordinates, m) through ``cam``'s lens."""
    rays = _rays(cam.width, cam.height, tuple(map(tuple, cam.K)), tuple(cam.dist))
    n = R_board[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (n @ t_board) / (rays @ n)
    pts = rays * s[..., None] - t_board
    bx, by = pts @ R_board[:, 0], pts @ R_board[:, 1]
    printed, margin = _printed(board)
    mx = ((bx + margin) * PX_PER_M - 0.5).astype(np.float32)
    my = ((by + margin) * PX_PER_M - 0.5).astype(np.float32)
    behind = ~(s > 0)
    mx[behind] = my[behind] = -1e6
    page = cv2.remap(printed, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=-1).astype(np.float32)
    inside = cv2.remap(np.ones_like(printed, np.float32), mx, my, cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    gray = inside * page + (1 - inside) * _floor(page.shape, seed)
    gray = cv2.GaussianBlur(gray, (0, 0), 0.6)
    gray += np.random.default_rng(seed + 1).normal(0.0, 2.0, gray.shape)
    g8 = np.clip(gray + 0.5, 0, 255).astype(np.uint8)
    return cv2.cvtColor(g8, cv2.COLOR_GRAY2BGR)


def rot(ax: float, ay: float, az: float) -> np.ndarray:
    """Rotation by az about z, then ay about y, then ax about x (deg)."""
    a, b, c = np.radians([ax, ay, az])
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def view_poses(board: Board, count: int, seed: int = 0, distance_m: float = 0.3,
               tilt_deg: float = 30.0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses facing the camera from ``count`` directions: tilted up to
    ``tilt_deg`` about x and y, turned about z, its centre on the optical axis at about
    ``distance_m``, moved a little across the view."""
    rng = np.random.default_rng(seed)
    w, h = board.size_m
    out = []
    for k in range(count):
        a = 2 * np.pi * k / count
        R = rot(tilt_deg * np.cos(a), tilt_deg * np.sin(a), rng.uniform(-20, 20))
        centre = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.02),
                           distance_m * rng.uniform(0.9, 1.15)])
        out.append((R, centre - R @ np.array([w / 2, h / 2, 0.0])))
    return out


def plate_pose(cam: Camera, offset_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pose of a board lying on the plate as documented, its origin at ``offset_m``
    in ``cam``'s foam frame."""
    return cam.R @ BOARD_IN_FOAM, cam.R @ np.asarray(offset_m, float) + cam.P0

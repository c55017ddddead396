"""Camera model and image <-> foam-plane projection (SPEC section 4, Eqn. 3).

Camera file keys (TOML, or the same keys in JSON): ``image_width``, ``image_height``
(px), ``K`` (3x3 intrinsics, px), ``dist`` (OpenCV k1, k2, p1, p2[, k3]),
``foam_origin_m`` (P0, the foam frame's origin in camera coordinates, m) and
``foam_rotation`` (R, whose columns are the foam frame's x, y, z axes in camera
coordinates). Camera coordinates are OpenCV's: x right, y down, z along the view.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import cv2
import numpy as np

from robot_app.calibfile import CalibrationError, Fields, read_table, write_toml

#: undistortion to well below a micrometre on the foam, even at strong distortion
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 60, 1e-12)
#: rays through the rod closer than this to the plane (deg) are refused
MIN_RAY_ANGLE_DEG = 5.0


@dataclass(frozen=True)
class Camera:
    """Intrinsics, distortion and the foam frame (P0, R) in camera coordinates."""

    width: int
    height: int
    K: np.ndarray
    dist: np.ndarray
    P0: np.ndarray
    R: np.ndarray
    source: str = field(default="<memory>", compare=False)

    def scaled(self, factor: float) -> Camera:
        """The same camera read out at ``factor`` times the resolution (binning): K
        scales, distortion and the foam frame stay."""
        k = self.K.copy()
        k[:2] *= factor
        k[:2, 2] = (self.K[:2, 2] + 0.5) * factor - 0.5
        return Camera(int(round(self.width * factor)), int(round(self.height * factor)), k,
                      self.dist.copy(), self.P0.copy(), self.R.copy(), self.source)

    @property
    def normal(self) -> np.ndarray:
        """The foam plane's normal n = R[:, 2] (towards the camera)."""
        return self.R[:, 2]

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted viewing rays p' = K^-1 p (n, 3) for pixels ``uv`` (n, 2)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        xy = cv2.undistortPointsIter(uv, self.K, self.dist, None, None, UNDISTORT_CRITERIA
                                     ).reshape(-1, 2)
        return np.c_[xy, np.ones(len(xy))]

    def pixel_to_plane(self, uv: np.ndarray, z_m: float = 0.0) -> np.ndarray:
        """Eqn. 3: pixels (n, 2) -> points (n, 2) on the foam-frame plane z = ``z_m``.

        ``P = (P0' . n / p' . n) p'`` with ``P0' = P0 + z_m n``, then
        ``P_F = R^T (P - P0)``; returns the x, y of P_F (m).
        """
        return self.rays_to_plane(self.rays(uv), z_m)

    def rays_to_plane(self, p: np.ndarray, z_m: float = 0.0) -> np.ndarray:
        """:meth:`pixel_to_plane` from rays already undistorted (:meth:`rays`, (n, 3)):
        their points (n, 2) on the plane z = ``z_m`` (m)."""
        n = self.normal
        origin = self.P0 + z_m * n
        t = (origin @ n) / (p @ n)
        pts = p * t[:, None]
        return ((pts - self.P0) @ self.R)[:, :2]

    def foam_to_camera(self, pts: np.ndarray) -> np.ndarray:
        """Foam-frame points (n, 2) on z = 0 or (n, 3) -> camera coordinates (n, 3)."""
        pts = np.asarray(pts, dtype=np.float64)
        if pts.shape[-1] == 2:
            pts = np.c_[pts.reshape(-1, 2), np.zeros(len(pts.reshape(-1, 2)))]
        return pts.reshape(-1, 3) @ self.R.T + self.P0

    def plane_to_pixel(self, pts: np.ndarray) -> np.ndarray:
        """Foam-frame points (n, 2) on z = 0, or (n, 3) -> pixels (n, 2), with distortion."""
        cam = self.foam_to_camera(pts)
        uv, _ = cv2.projectPoints(cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K,
                                  self.dist)
        return uv.reshape(-1, 2)


def camera_centre(cam: Camera) -> np.ndarray:
    """The camera's centre in the foam frame (x, y, z m)."""
    return -cam.R.T @ cam.P0


def _check_facing(cam: Camera, where: str) -> None:
    if not cam.P0 @ cam.normal < 0:
        raise CalibrationError(f"{where}: foam_origin_m / foam_rotation: the foam plane is "
                               f"behind the camera or faces away from it (its z axis must "
                               f"point towards the camera)")


def check_geometry(cam: Camera, foam_corners: np.ndarray, where: str) -> None:
    """Refuse a foam frame the camera cannot see as a plane: the plane behind the camera,
    the rod behind it, or rays through the rod (nearly) parallel to the plane."""
    n = cam.normal
    _check_facing(cam, where)
    cam_pts = cam.foam_to_camera(foam_corners)
    if np.any(cam_pts[:, 2] <= 0):
        raise CalibrationError(f"{where}: foam_origin_m: part of the rod lies behind the "
                               f"camera")
    cosang = np.abs(cam_pts @ n) / np.linalg.norm(cam_pts, axis=1)
    if np.any(cosang < np.sin(np.radians(MIN_RAY_ANGLE_DEG))):
        raise CalibrationError(f"{where}: foam_rotation: the foam plane is (nearly) parallel "
                               f"to the viewing rays through the rod")


def load_camera(path: str | os.PathLike[str]) -> Camera:
    """Read a camera file; errors name the file and key."""
    where = str(path)
    f = Fields(read_table(path), where)
    w = f.integer("image_width")
    h = f.integer("image_height")
    K = f.array("K", (3, 3))
    if not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1])
            and K[1, 0] == 0):
        raise CalibrationError(f"{where}: K: must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] "
                               f"with fx, fy above 0")
    dist = f.array("dist")
    if dist.ndim != 1 or len(dist) not in (4, 5, 8):
        raise CalibrationError(f"{where}: dist: must be k1, k2, p1, p2[, k3] (4 or 5 "
                               f"numbers, or OpenCV's 8)")
    P0 = f.array("foam_origin_m", (3,))
    R = f.array("foam_rotation", (3, 3))
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-3) or np.linalg.det(R) < 0:
        raise CalibrationError(f"{where}: foam_rotation: must be a rotation matrix (columns "
                               f"orthonormal, right-handed)")
    u, _, vt = np.linalg.svd(R)
    f.reject_unknown()
    cam = Camera(width=w, height=h, K=K, dist=dist, P0=P0, R=u @ vt, source=where)
    _check_facing(cam, where)
    return cam


def save_camera(cam: Camera, path: str | os.PathLike[str], header: str = "") -> None:
    """Write a camera file in the documented TOML form."""
    write_toml(path, {"image_width": cam.width, "image_height": cam.height,
                      "K": cam.K.tolist(), "dist": cam.dist.tolist(),
                      "foam_origin_m": cam.P0.tolist(), "foam_rotation": cam.R.tolist()},
               header)


def look_down_camera(width: int = 1600, height: int = 896, hfov_deg: float = 72.0,
                     height_m: float = 0.2, tilt_deg: float = 8.0, rod_row: float = 0.68,
                     dist: tuple[float, ...] = (-0.04, 0.01, 0.0, 0.0, 0.0)) -> Camera:
    """A camera about ``height_m`` above the foam looking almost straight down, the rod
    along the image rows at ``rod_row`` of the image height, the scene ahead above it.

    Foam x (out of the robot) points up the image, foam y to the image's left.
    """
    f = (width / 2) / np.tan(np.radians(hfov_deg / 2))
    K = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])
    # straight down: foam x -> -y_cam, foam y -> -x_cam, foam z -> -z_cam
    R = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    a = np.radians(tilt_deg)      # pitch the view forwards about the camera's x axis
    tilt = np.array([[1, 0, 0], [0, np.cos(a), np.sin(a)], [0, -np.sin(a), np.cos(a)]])
    R = tilt @ R
    # put the foam origin on the ray through (width/2, rod_row * height) at height_m
    ray = np.linalg.solve(K, [width / 2, rod_row * height, 1.0])
    t = -height_m / (ray @ R[:, 2])
    return Camera(width=width, height=height, K=K, dist=np.array(dist, dtype=float),
                  P0=ray * t, R=R)

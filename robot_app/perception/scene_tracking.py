"""Scene tracking (SPEC section 6): an obstacle ahead before contact, the platform's own
motion from the floor beside the rod, and the pushed object's motion from its surface.

All three work on the camera frames the foam tracker sees, through the same camera model
(Eqn. 3): image features are taken to the floor plane (ego-motion) or to the plane of the
rod's top (the object), where a motion is a rigid one in metres and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from robot_app.perception.camera import Camera, camera_centre


@dataclass(frozen=True)
class SceneParams:
    """Lengths in m, image fractions in [0, 1]."""

    approach_rows: tuple[float, float] = (0.0, 0.3)   # the band ahead, of the image height
    approach_scale: float = 0.125     # the band is downscaled (area) by this
    approach_min_share: float = 0.02  # foreground share of the band that is an obstacle
    approach_history: int = 60        # MOG2 frames of memory
    approach_var_threshold: float = 25.0
    floor_change_share: float = 0.6   # more than this is a new floor, not an obstacle
    retrain_frames: int = 3           # frames learnt fast after a floor change
    floor_drop_m: float = 0.012       # the floor below the rod's top surface
    floor_x_m: tuple[float, float] = (0.005, 0.1)   # floor patches beside the rod: ahead of
    floor_margin_m: float = 0.008     # its inner edge, this far past the rod's ends
    max_features: int = 80
    min_features: int = 8             # fewer on a surface: textureless
    object_min_corner_eig: float = 3e-4   # weaker corners on an object (Shi-Tomasi, 7 px)
    #                                       are image noise: the surface is textureless
    object_noise_eig: float = 3.5e-5  # nor those weaker than this x the noise variance
    #                                   (gray levels^2): white noise's strongest is 1.7e-5
    ransac_m: float = 0.0015          # inlier distance on the plane
    object_depth_m: float = 0.05      # the object's surface this far beyond the contact
    lost_share: float = 0.3           # tracked share below this in one frame: track lost


def scene_params(section) -> SceneParams:
    """SceneParams with the configured band, scale and floor (a config [scene] section)."""
    return SceneParams(approach_rows=(section.approach_top, section.approach_bottom),
                       approach_scale=section.approach_scale,
                       floor_drop_m=section.floor_drop_m)


@dataclass(frozen=True)
class Approach:
    """An obstacle ahead: its share of the band, and how far up the image its nearest
    part is (0 top .. 1 bottom), None when there is none."""

    obstacle: bool
    share: float
    nearest_row: float | None
    floor_changed: bool = False


class ApproachDetector:
    """Zivkovic's adaptive Gaussian mixture (OpenCV MOG2) of the floor in the band of the
    image ahead of the rod, trained online; a new floor (most of the band changes at
    once) restarts the model and learns it fast for a few frames."""

    def __init__(self, height: int, params: SceneParams | None = None) -> None:
        self.p = params or SceneParams()
        r0, r1 = self.p.approach_rows
        self.rows = (int(r0 * height), max(int(r0 * height) + 1, int(r1 * height)))
        self._new_model()

    def _new_model(self) -> None:
        self.mog = cv2.createBackgroundSubtractorMOG2(
            self.p.approach_history, self.p.approach_var_threshold, detectShadows=False)
        self.fast = self.p.retrain_frames
        self.frames = 0

    def update(self, frame: np.ndarray) -> Approach:
        # every other row is averaged: half the memory read for the same small image,
        # whose pixels still average dozens of the frame's
        band = frame[self.rows[0]:self.rows[1]:2]
        small = cv2.resize(band, None, fx=self.p.approach_scale, fy=2 * self.p.approach_scale,
                           interpolation=cv2.INTER_AREA)
        rate = 1.0 / (self.frames + 1) if self.fast > 0 else -1.0
        fg = self.mog.apply(small, learningRate=rate)
        self.frames += 1
        if self.fast > 0:
            self.fast -= 1
            return Approach(False, 0.0, None)
        on = fg > 0
        on = cv2.morphologyEx(on.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)) > 0
        share = float(on.mean())
        if share > self.p.floor_change_share:
            self._new_model()
            self.mog.apply(small, learningRate=1.0)
            self.frames, self.fast = 1, self.p.retrain_frames - 1
            return Approach(False, share, None, floor_changed=True)
        if share < self.p.approach_min_share:
            return Approach(False, share, None)
        rows = np.flatnonzero(on.any(axis=1))
        nearest = (self.rows[0] + (rows.max() + 1) / self.p.approach_scale) / frame.shape[0]
        return Approach(True, share, float(nearest))


@dataclass(frozen=True)
class PlaneMotion:
    """A rigid motion on a plane between two frames: translation (m) and rotation (rad)
    of the thing tracked, in the foam frame of the earlier frame; ``inliers`` features
    agree with it (its confidence), ``features`` were tracked."""

    dx_m: float
    dy_m: float
    dtheta_rad: float
    inliers: int
    features: int


def _rigid_two_sided(a: np.ndarray, b: np.ndarray, side: np.ndarray, thresh: float,
                     trials: int = 64, seed: int = 0
                     ) -> tuple[np.ndarray, np.ndarray] | None:
    """RANSAC rotation + translation taking ``a`` to ``b`` (n, 2) whose minimal samples take
    one point from each side (``side`` 0 or 1): a rotation seen over the whole baseline,
    never over one patch alone, where a turn and a shift look alike. Refined by Kabsch on
    the inliers; None when a side has too few. Even with half the features false, a
    sample is clean one time in four: 64 trials all miss once in 10^8."""
    left, right = np.flatnonzero(side == 0), np.flatnonzero(side == 1)
    if len(left) < 2 or len(right) < 2:
        return None
    rng = np.random.default_rng(seed)
    i, j = rng.choice(left, trials), rng.choice(right, trials)
    da, db = a[j] - a[i], b[j] - b[i]
    ang = np.arctan2(db[:, 1], db[:, 0]) - np.arctan2(da[:, 1], da[:, 0])
    c, s = np.cos(ang), np.sin(ang)
    tx = b[i, 0] - (c * a[i, 0] - s * a[i, 1])
    ty = b[i, 1] - (s * a[i, 0] + c * a[i, 1])
    px = c[:, None] * a[None, :, 0] - s[:, None] * a[None, :, 1] + tx[:, None]
    py = s[:, None] * a[None, :, 0] + c[:, None] * a[None, :, 1] + ty[:, None]
    err = np.hypot(px - b[None, :, 0], py - b[None, :, 1])
    best = int(np.argmax((err < thresh).sum(axis=1)))
    ok = err[best] < thresh
    if ok[left].sum() < 2 or ok[right].sum() < 2:
        return None
    return _kabsch(a[ok], b[ok]), ok


def _kabsch(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """The rotation + translation (2x3) best taking ``pa`` to ``pb`` in least squares."""
    ca, cb = pa.mean(axis=0), pb.mean(axis=0)
    u, _, vt = np.linalg.svd((pa - ca).T @ (pb - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, d]) @ u.T
    return np.c_[rot, cb - rot @ ca]


def _rigid(a: np.ndarray, b: np.ndarray, thresh: float) -> tuple[np.ndarray, np.ndarray] | None:
    """RANSAC rotation + translation (no scale) taking points ``a`` to ``b`` (n, 2):
    (2x3 matrix, inlier mask), refined on the inliers by Kabsch."""
    if len(a) < 3:
        return None
    m, inl = cv2.estimateAffinePartial2D(a.astype(np.float32), b.astype(np.float32),
                                         method=cv2.RANSAC, ransacReprojThreshold=thresh,
                                         maxIters=500, confidence=0.995)
    if m is None:
        return None
    ok = inl.ravel().astype(bool)
    if ok.sum() < 3:
        return None
    return _kabsch(a[ok], b[ok]), ok


class _FeatureTrack:
    """Shi-Tomasi corners in a mask, followed by pyramidal Lucas-Kanade, all inside the
    mask's bounding box plus a margin (the image's other pixels are never touched)."""

    MARGIN_PX = 64

    def __init__(self, params: SceneParams, region: np.ndarray,
                 stay_in_mask: bool = True, min_eig: float = 0.0,
                 noise_eig: float = 0.0) -> None:
        self.p = params
        self.stay_in_mask = stay_in_mask    # or follow a feature wherever it goes
        self.min_eig = min_eig              # weaker corners are not taken,
        self.noise_eig = noise_eig          # nor those below this x the noise variance
        h, w = region.shape
        self.roi = _box(region, self.MARGIN_PX) or (0, h, 0, w)
        self.off = np.float32([self.roi[2], self.roi[0]])
        self.prev: np.ndarray | None = None
        self.pts: np.ndarray | None = None       # (n, 1, 2) in the region's pixels
        self.anchors: np.ndarray | None = None   # where each point was first seen
        self.generation = 0                      # counts fresh sets of corners
        self.flow = np.zeros(2, np.float32)      # the last frame's median flow (px)

    def reset(self) -> None:
        self.prev, self.pts, self.anchors = None, None, None
        self.flow = np.zeros(2, np.float32)

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """(anchors, current points), (n, 2) image pixels."""
        if self.pts is None:
            return np.zeros((0, 2)), np.zeros((0, 2))
        return (self.anchors.reshape(-1, 2) + self.off, self.pts.reshape(-1, 2) + self.off)

    def step(self, frame: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(previous points, current points), image pixels, of the features followed into
        ``frame``, and how many there were to follow (less those followed out of the
        region); new corners are found in ``mask`` when few are left."""
        y0, y1, x0, x1 = self.roi
        gray = _gray(frame[y0:y1, x0:x1])
        mask = mask[y0:y1, x0:x1]
        a = b = np.zeros((0, 2), np.float32)
        had = 0
        if self.prev is not None and self.pts is not None and len(self.pts):
            had = len(self.pts)
            # start from the last frame's flow: a fine texture moving farther than its
            # grain per frame is lost to the pyramid's blur otherwise
            nxt, ok = self._follow(gray, self.pts + self.flow)
            if not ok.all() and np.any(self.flow):
                # what the last frame's flow misled (the motion turned: a rattle, a stop)
                # gets a second look from where it was
                again = ~ok
                nxt2, ok2 = self._follow(gray, self.pts[again], self.pts[again])
                nxt[again], ok[again] = nxt2, ok2
            h, w = gray.shape
            inside = (nxt[:, 0, 0] >= 0) & (nxt[:, 0, 0] < w) & (nxt[:, 0, 1] >= 0) \
                & (nxt[:, 0, 1] < h)
            # a feature followed out of the region left it: not lost (a fall loses
            # features in place, to blur)
            had -= int(np.sum(ok & ~inside))
            ok &= inside
            a, b = self.pts[ok, 0], nxt[ok, 0]
            if len(a) >= 3:
                self.flow = np.median(b - a, axis=0).astype(np.float32)
            iy, ix = b[:, 1].astype(int), b[:, 0].astype(int)
            keep = mask[iy, ix] > 0 if self.stay_in_mask else np.ones(len(b), bool)
            self.pts = nxt[ok][keep]
            self.anchors = self.anchors[ok][keep]
            a, b = a + self.off, b + self.off
        if self.pts is None or len(self.pts) < self.p.max_features // 2:
            self.pts = self._corners(gray, mask)
            self.anchors = self.pts.copy()
            self.generation += 1
        self.prev = gray
        return a, b, had

    def _follow(self, gray: np.ndarray, guess: np.ndarray, pts: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Pyramidal LK of ``pts`` (the current set) from the last frame into ``gray``,
        starting at ``guess``: where they went (n, 1, 2) and which went there surely."""
        pts = self.pts if pts is None else pts
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        nxt, st, _ = cv2.calcOpticalFlowPyrLK(self.prev, gray, pts,
                                              guess.astype(np.float32), winSize=(15, 15),
                                              maxLevel=3, criteria=crit,
                                              flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        # forward-backward check: a track that does not lead back is a false match.
        # The way back starts where the feature came from, so a true match is found at
        # full resolution at once; the pyramid would only cost time
        back, st2, _ = cv2.calcOpticalFlowPyrLK(gray, self.prev, nxt, pts.copy(),
                                                winSize=(15, 15), maxLevel=0, criteria=crit,
                                                flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        fb = np.linalg.norm((back - pts).reshape(-1, 2), axis=1)
        return nxt, (st.ravel() == 1) & (st2.ravel() == 1) & (fb < 0.5)

    def _corners(self, gray: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Shi-Tomasi corners (n, 1, 2) inside ``mask`` (the region's pixels), without those
        whose smaller eigenvalue is below ``min_eig``.

        The search looks only at the mask's bounding box and the few pixels around it that
        a corner's measure reaches (the region's margin is there for the optical flow),
        and the eigenvalue test only at the corners found: a fresh set of corners is
        taken within one tick of the loop."""
        box = _box(mask, _CORNER_REACH_PX + 4)
        if box is None:
            return np.zeros((0, 1, 2), np.float32)
        y0, y1, x0, x1 = box
        g, k = gray[y0:y1, x0:x1], np.ascontiguousarray(mask[y0:y1, x0:x1])
        found = cv2.goodFeaturesToTrack(g, self.p.max_features, 0.01, 7, mask=k, blockSize=7)
        if found is None:
            return np.zeros((0, 1, 2), np.float32)
        if self.min_eig > 0 or self.noise_eig > 0:
            floor = max(self.min_eig, self.noise_eig * noise_sigma(g, k) ** 2)
            found = found[_min_eigenvalues(g, found[:, 0]) >= floor]
        return (found + np.float32([x0, y0])).astype(np.float32)


def _box(mask: np.ndarray, margin: int) -> tuple[int, int, int, int] | None:
    """The bounding box (r0, r1, c0, c1) of ``mask``'s nonzero pixels grown by ``margin``
    px within the image, or None for an empty mask."""
    bx, by, bw, bh = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    if bw == 0 or bh == 0:
        return None
    h, w = mask.shape
    return (max(0, by - margin), min(h, by + bh + margin), max(0, bx - margin),
            min(w, bx + bw + margin))


#: how far (px) from a pixel the smaller eigenvalue of its 7 x 7 structure tensor
#: (over 3 x 3 Sobel derivatives) looks
_CORNER_REACH_PX = 4


def _min_eigenvalues(gray: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """``cv2.cornerMinEigenVal(gray, 7)`` at the pixels ``pts`` (n, 2) (x, y), from a small
    patch around each (the whole image where a patch would cross its border)."""
    r = pts[:, 1].astype(int).clip(0, gray.shape[0] - 1)
    c = pts[:, 0].astype(int).clip(0, gray.shape[1] - 1)
    a = _CORNER_REACH_PX
    if len(r) and (r.min() < a or c.min() < a or r.max() >= gray.shape[0] - a
                   or c.max() >= gray.shape[1] - a):
        return cv2.cornerMinEigenVal(gray, 7)[r, c]
    return np.array([cv2.cornerMinEigenVal(np.ascontiguousarray(
        gray[y - a:y + a + 1, x - a:x + a + 1]), 7)[a, a] for y, x in zip(r, c, strict=True)],
        np.float32)


#: blind to planes and ramps, its response to white noise has the norm 6 x sigma
_NOISE_KERNEL = np.float32([[1, -2, 1], [-2, 4, -2], [1, -2, 1]])


def noise_sigma(gray: np.ndarray, mask: np.ndarray) -> float:
    """White image noise (gray levels) in ``mask`` of ``gray``, after Immerkaer (1996):
    the median absolute response to a filter that smooth surfaces do not excite."""
    if gray.dtype != np.uint8:
        r = cv2.filter2D(gray, cv2.CV_32F, _NOISE_KERNEL)[mask > 0]
        return 1.4826 * float(np.median(np.abs(r))) / 6.0 if len(r) else 0.0
    # 8-bit levels through an integer kernel give integers (|r| <= 16 x 255): their
    # median is read from a histogram, the same number as np.median, in a fraction
    # of the time on a region of a few hundred thousand pixels
    r = np.abs(cv2.filter2D(gray, cv2.CV_16S, _NOISE_KERNEL.astype(np.int16))[mask > 0])
    if not len(r):
        return 0.0
    cum = np.cumsum(np.bincount(r))
    n = len(r)
    lo = int(np.searchsorted(cum, (n - 1) // 2 + 1))     # the (n-1)//2-th smallest
    hi = int(np.searchsorted(cum, n // 2 + 1))           # the n//2-th smallest
    return 1.4826 * (0.5 * (lo + hi)) / 6.0


def _gray(frame: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame


#: plane masks are decided on every MASK_STEP-th pixel in each direction
MASK_STEP = 4
#: the mask grid per camera (the camera kept with it, so its id is not reused): its
#: undistorted rays, the grid's shape, and where the rays meet each plane asked for.
#: Undistorting and intersecting are most of a mask's cost, and a probe makes its
#: object's mask at the moment of contact
MASK_RAYS_CACHE: dict[int, tuple[Camera, np.ndarray, tuple[int, int],
                                 dict[float, np.ndarray]]] = {}


#: a grid whose rays are being made a slice at a time (:func:`warm_mask_grid`): the
#: camera, the grid's pixels and shape, the rays made so far and how many points they cover
_WARMING: dict[int, tuple[Camera, np.ndarray, tuple[int, int], list[np.ndarray], int]] = {}
#: grid points undistorted by one slice of :func:`warm_mask_grid` (a few ms)
WARM_POINTS = 6_000


def _grid_pixels(cam: Camera) -> tuple[np.ndarray, tuple[int, int]]:
    vv, uu = np.mgrid[0:cam.height:MASK_STEP, 0:cam.width:MASK_STEP]
    return np.stack([uu.ravel(), vv.ravel()], axis=1).astype(float), uu.shape


def _keep_grid(cam: Camera, rays: np.ndarray, shape: tuple[int, int]
               ) -> tuple[Camera, np.ndarray, tuple[int, int], dict[float, np.ndarray]]:
    if len(MASK_RAYS_CACHE) >= 8:
        MASK_RAYS_CACHE.clear()
    got = MASK_RAYS_CACHE[id(cam)] = (cam, rays, shape, {})
    return got


def _mask_grid(cam: Camera) -> tuple[Camera, np.ndarray, tuple[int, int],
                                     dict[float, np.ndarray]]:
    got = MASK_RAYS_CACHE.get(id(cam))
    if got is None or got[0] is not cam:
        uv, shape = _grid_pixels(cam)
        got = _keep_grid(cam, cam.rays(uv), shape)
    return got


def warm_mask_grid(cam: Camera, z_m: float, points: int = WARM_POINTS) -> bool:
    """One slice of :func:`mask_rays` (``cam``, ``z_m``): the undistorted rays of up to
    ``points`` more grid points, or, once they are all made, their points on the plane
    z = ``z_m`` (m). True when nothing is left to make. A process calls it a slice per
    tick ahead of its first probe, so that no tick undistorts the whole grid at once
    (some 50 ms for a 1600 x 896 camera); the rays are the same as made in one go."""
    got = MASK_RAYS_CACHE.get(id(cam))
    if got is not None and got[0] is cam:
        _plane_points(cam, z_m)             # made once, then only looked up
        return True
    warming = _WARMING.get(id(cam))
    if warming is None or warming[0] is not cam:
        _WARMING.clear()
        warming = (cam, *_grid_pixels(cam), [], 0)
    _, uv, shape, parts, done = warming
    step = max(1, int(points))
    parts.append(cam.rays(uv[done:done + step]))
    done = min(len(uv), done + step)
    if done < len(uv):
        _WARMING[id(cam)] = (cam, uv, shape, parts, done)
        return False
    _WARMING.pop(id(cam), None)
    _keep_grid(cam, np.concatenate(parts), shape)
    return False


def mask_rays(cam: Camera, z_m: float | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """The mask grid's undistorted rays (n, 3) for ``cam`` and the grid's shape (rows,
    columns); made once per camera. Call it ahead of a time-critical first mask, with
    the plane's height ``z_m`` (m) to have the rays' points on it made too."""
    _, rays, shape, _ = _mask_grid(cam)
    if z_m is not None:
        _plane_points(cam, z_m)
    return rays, shape


def _plane_points(cam: Camera, z_m: float) -> np.ndarray:
    """Where the mask grid's rays meet the plane z = ``z_m`` (n, 2) m; once per plane."""
    _, rays, _, planes = _mask_grid(cam)
    xy = planes.get(z_m)
    if xy is None:
        if len(planes) >= 8:
            planes.clear()
        xy = planes[z_m] = cam.rays_to_plane(rays, z_m)
        xy.setflags(write=False)
    return xy


def plane_mask(cam: Camera, z_m: float, inside, grow_px: int = 0) -> np.ndarray:
    """uint8 mask (H, W) of the pixels whose ray meets the plane z = ``z_m`` at a point
    (x, y) for which ``inside(x, y)`` holds (arrays in, bool array out), grown by about
    ``grow_px`` px (at the mask grid's resolution, where it is cheap)."""
    _, _, shape, _ = _mask_grid(cam)
    xy = _plane_points(cam, z_m)
    small = inside(xy[:, 0], xy[:, 1]).reshape(shape).astype(np.uint8)
    if grow_px > 0:
        cells = -(-grow_px // MASK_STEP)
        small = cv2.dilate(small, cv2.getStructuringElement(cv2.MORPH_ELLIPSE,
                                                            (2 * cells + 1,) * 2))
    return cv2.resize(small, (cam.width, cam.height), interpolation=cv2.INTER_NEAREST)


#: the rod's footprint is left out of the floor patches with this margin (m)
ROD_MARGIN_M = 0.004
#: ... and the patches kept this far (px) inside their borders: the optical flow's half
#: window
PATCH_INSET_PX = 7


def hidden_floor(cam: Camera, floor_drop_m: float, front_x_m: float, y1_m: float,
                 y2_m: float, grow_px: int = 0) -> np.ndarray:
    """uint8 mask (H, W) of the floor that an object standing from ``front_x_m`` (its
    face nearest the camera, m) on, between ``y1_m`` and ``y2_m`` across (m; infinite for
    an object reaching past the rod's end), may hide, whatever its height and depth: the
    floor points beyond its face whose ray from the camera passes through its span
    anywhere beyond the face; grown by ``grow_px`` px. A camera looking down over the
    rod sees a tall object near it spread over much of the image, the floor beside the
    rod too."""
    c = camera_centre(cam)

    def inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        beyond = x > front_x_m
        if front_x_m <= c[0]:
            return beyond
        # where the ray crosses the face's plane; beyond it the ray runs on to (x, y)
        f = (front_x_m - c[0]) / np.where(beyond, x - c[0], 1.0)
        at_face = c[1] + (y - c[1]) * f
        lo, hi = np.minimum(at_face, y), np.maximum(at_face, y)
        return beyond & (hi >= y1_m) & (lo <= y2_m)
    return plane_mask(cam, -floor_drop_m, inside, grow_px)


class EgoMotion:
    """The platform's motion from floor patches left and right of the rod: the floor's
    apparent rigid motion on the floor plane, inverted."""

    def __init__(self, cam: Camera, rod_length_m: float, params: SceneParams | None = None,
                 rod_width_m: float | None = None) -> None:
        self.cam = cam
        self.p = params or SceneParams()
        half = rod_length_m / 2 + self.p.floor_margin_m
        x0, x1 = self.p.floor_x_m
        # the rod stands above the floor: from the camera it hides the floor just beyond
        # its ends (the more, the deeper the floor lies below it), and what moves with
        # the robot is not the floor. Its footprint on its own top's plane, out to its
        # outer edge (``rod_width_m``; without it, all the patches' depth), is left out
        reach = (rod_width_m if rod_width_m is not None else x1) + ROD_MARGIN_M
        rod = plane_mask(cam, 0.0, lambda x, y: (x < reach)
                         & (np.abs(y) < rod_length_m / 2 + ROD_MARGIN_M))
        # one track per side: a turn moves features out of one patch faster than out of
        # the other, and a rotation seen on one patch alone is badly conditioned
        # and no corner so near the patch's border that its window takes in the robot's
        # own edges (the plate's, the rod's), which stand still in the image
        edge = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * PATCH_INSET_PX + 1,) * 2)
        self.masks = [cv2.erode(plane_mask(cam, -self.p.floor_drop_m,
                                           lambda x, y, sgn=sgn: (x > x0) & (x < x1)
                                           & (sgn * y > half)) & (1 - rod), edge)
                      for sgn in (1, -1)]
        self.mask = self.masks[0] | self.masks[1]
        # corners no stronger than the image's noise makes are no texture of the floor
        # (a plain floor, an untextured carpet): they would only be followed into noise.
        # A quarter of max_features a side: the floor's motion has three degrees of
        # freedom, and twice as many features cost twice the flow's time (about a
        # millisecond a frame) for no measurable gain
        self._tracks = [_FeatureTrack(replace(self.p, max_features=self.p.max_features // 4),
                                      m, noise_eig=self.p.object_noise_eig)
                        for m in self.masks]
        self._exclude: np.ndarray | None = None
        self._masked = self.masks

    def reset(self) -> None:
        """Forget the features (frames were skipped): the next update starts afresh."""
        for tr in self._tracks:
            tr.reset()

    def update(self, frame: np.ndarray, exclude: np.ndarray | None = None) -> PlaneMotion | None:
        """The platform's motion since the previous frame (None on the first, or when the
        floor gave too few features); ``exclude`` masks pixels (an object) out."""
        if exclude is not self._exclude:
            # the patches less the excluded pixels, made once per exclusion mask
            self._exclude = exclude
            self._masked = self.masks if exclude is None else \
                [_less(m, exclude, tr.roi) for m, tr in zip(self.masks, self._tracks,
                                                             strict=True)]
        pairs = [tr.step(frame, m) for tr, m in zip(self._tracks, self._masked, strict=True)]
        a = np.concatenate([p[0] for p in pairs])
        b = np.concatenate([p[1] for p in pairs])
        side = np.concatenate([np.full(len(p[0]), k) for k, p in enumerate(pairs)])
        if exclude is not None and len(b):
            # a feature that went where the object now is was not the floor's
            h, w = exclude.shape
            ok = exclude[np.clip(b[:, 1].astype(int), 0, h - 1),
                         np.clip(b[:, 0].astype(int), 0, w - 1)] == 0
            a, b, side = a[ok], b[ok], side[ok]
        had = sum(p[2] for p in pairs)
        if len(a) < self.p.min_features:
            return None
        z = -self.p.floor_drop_m
        fit = _rigid_two_sided(self.cam.pixel_to_plane(a, z), self.cam.pixel_to_plane(b, z),
                               side, self.p.ransac_m)
        if fit is None:
            return None
        m, ok = fit
        # the floor moved by (R(-dth), -R(-dth) d): the platform by the inverse
        dth = -math.atan2(m[1, 0], m[0, 0])
        c, s = math.cos(dth), math.sin(dth)
        d = -np.array([[c, -s], [s, c]]) @ m[:, 2]
        return PlaneMotion(float(d[0]), float(d[1]), dth, int(ok.sum()), had)


def _less(mask: np.ndarray, exclude: np.ndarray, roi: tuple[int, int, int, int]
          ) -> np.ndarray:
    """``mask`` without ``exclude`` (uint8 masks), worked out only within ``roi`` (rows
    r0, r1, columns c0, c1), the only part of the mask a feature track reads."""
    y0, y1, x0, x1 = roi
    out = np.zeros_like(mask)
    out[y0:y1, x0:x1] = mask[y0:y1, x0:x1] & (1 - exclude[y0:y1, x0:x1])
    return out


@dataclass(frozen=True)
class ObjectStep:
    """The pushed object between two frames: its motion on the plane (None when it could
    not be measured), whether its surface shows too few features to track (textureless),
    whether the track was lost at once (a fall), and its turn since tracking began (rad;
    from where the features were first seen, so frame-to-frame noise does not add up)."""

    motion: PlaneMotion | None
    textureless: bool
    lost: bool
    turned_rad: float = 0.0


class ObjectMotion:
    """Features on the object's surface beyond the contact, taken to the plane of the
    rod's top; the plane's homography between frames, restricted to what a rigid object
    on the floor can do (a rotation and a translation, RANSAC then Kabsch), gives the
    turn and the shift. A full 8-parameter homography over a few centimetres of surface
    lets its perspective terms take the turn (a swinging door read the wrong way). A
    track that suddenly loses most of its features, not followed out of its region,
    means the object fell (fast motion, blur).

    Why this plane and not a vertical one through the contact line: the camera looks
    down over the rod, so a turn about the vertical is a rotation within a horizontal
    plane (a 0.01 rad turn moves a feature 100 px off centre by 1 px), while on a
    vertical plane it shows only as foreshortening, second order in the offset (under
    0.1 px for the same turn, below the flow's noise) and nearly the same as a shift."""

    def __init__(self, cam: Camera, params: SceneParams | None = None) -> None:
        self.cam = cam
        self.p = params or SceneParams()
        self._track: _FeatureTrack | None = None
        self.region: tuple[float, float, float] | None = None
        self._turn_base = 0.0          # turns of earlier feature sets
        self._turn_gen = 0.0           # of the current one, from its anchors
        self._gen = 0

    def start(self, front_x_m: float, y1_m: float, y2_m: float,
              circle: tuple[float, float, float] | None = None) -> None:
        """Begin on a new contact: the object's surface lies beyond ``front_x_m`` (the
        contact's contour, m) between ``y1_m`` and ``y2_m`` along the rod; a fitted
        circle (centre x, y, radius, m) narrows it to the disc (less the rim)."""
        y1, y2 = min(y1_m, y2_m), max(y1_m, y2_m)
        x0, depth = front_x_m + 0.003, self.p.object_depth_m
        if circle is not None:
            cx, cy, r = circle
            inner = max(r - 0.004, 0.5 * r)
            # no deeper than a box's surface either: farther out the rays graze the
            # plane, a pixel spans centimetres of it and its texture is no longer rigid
            self.mask = plane_mask(self.cam, 0.0, lambda x, y: (np.hypot(x - cx, y - cy)
                                                                < inner) & (x > x0)
                                   & (x < x0 + depth))
        else:
            # a contact region reaches past the object's sides (the rod's smoothing):
            # keep to its middle, where the object surely is
            trim = min(0.015, 0.25 * (y2 - y1))
            self.mask = plane_mask(self.cam, 0.0, lambda x, y: (x > x0) & (x < x0 + depth)
                                   & (y > y1 + trim) & (y < y2 - trim))
        self.region = (front_x_m, y1, y2)
        # features follow the object wherever it goes (it moves off its first place)
        self._track = _FeatureTrack(self.p, self.mask, stay_in_mask=False,
                                    min_eig=self.p.object_min_corner_eig,
                                    noise_eig=self.p.object_noise_eig)
        self._turn_base = self._turn_gen = 0.0
        self._gen = 0

    def _turned(self) -> float:
        """The turn (rad) since tracking began, from the anchors of the current set."""
        tr = self._track
        if tr.generation != self._gen:           # a fresh set: bank the old one's turn
            self._turn_base += self._turn_gen
            self._turn_gen, self._gen = 0.0, tr.generation
        anchors, pts = tr.points()
        if len(pts) >= 4:
            fit = _rigid(self.cam.pixel_to_plane(anchors, 0.0),
                         self.cam.pixel_to_plane(pts, 0.0), self.p.ransac_m)
            if fit is not None:
                self._turn_gen = math.atan2(fit[0][1, 0], fit[0][0, 0])
        return self._turn_base + self._turn_gen

    def update(self, frame: np.ndarray) -> ObjectStep:
        if self.region is None:
            raise RuntimeError("ObjectMotion.update before start")
        a, b, had = self._track.step(frame, self.mask)
        if len(a) < self.p.min_features and len(self._track.pts) < self.p.min_features:
            # nothing to follow, and a fresh look finds nothing either
            return ObjectStep(None, True, False)
        lost = had >= 2 * self.p.min_features and len(a) < self.p.lost_share * had
        if len(a) < max(4, self.p.min_features // 2):
            return ObjectStep(None, False, lost)
        pa, pb = self.cam.pixel_to_plane(a, 0.0), self.cam.pixel_to_plane(b, 0.0)
        fit = _rigid(pa, pb, self.p.ransac_m)
        if fit is None:
            return ObjectStep(None, False, lost)
        m, ok = fit
        dth = math.atan2(m[1, 0], m[0, 0])
        # the translation of the features' centre (the transform's own is at the
        # frame's origin, where a turn of the object shows as a shift)
        c = pa[ok].mean(axis=0)
        moved = m[:, :2] @ c + m[:, 2] - c
        return ObjectStep(PlaneMotion(float(moved[0]), float(moved[1]), dth,
                                      int(ok.sum()), had), False, lost, self._turned())

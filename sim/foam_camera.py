"""Camera renderer: what the robot's camera sees of the foam rod and the objects on it.

A scene (objects in the foam frame, floor, lighting, noise) is rendered through the
camera model of :mod:`robot_app.perception.camera`: the textured floor below the rod,
the objects as prisms standing on the floor, the mounting plate, and the foam rod
deformed by the contact (:mod:`sim.foam_rod`), then blur, brightness, sensor
noise and camera shake. Each frame comes with its ground truth: delta(s), the contact
regions and their forces by Eqn. 1 with the foam calibration, and the objects' shapes.

Frames are composed in 8-bit, layer by layer, each drawn only where it can show: the floor
(not under the plate nor under the rod's solid middle), the objects in their bounding
boxes, the plate, the rod (filled, with exact coverage on the pixels along its outline).
Static layers are built once per camera. At 1600x896 a frame takes about 12 ms.

The scene file format is in :mod:`sim.scene_file`; coordinates in the foam frame (m).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from robot_app.perception.camera import Camera
from robot_app.perception.foam import Foam, region_force
from sim import textures
from sim.foam_rod import (
    DEFAULT_TENSION_N,
    Circle,
    Polygon,
    intrusion,
    object_forces,
    solve_contour,
)

FOAM_BGR = (40, 135, 250)
PLATE_BGR = (70, 70, 75)
FLOOR_BGR = (150, 160, 170)
FLOOR_DROP_M = 0.012          # the floor below the foam's top surface (m)
PLATE_DEPTH_M = 0.12          # how far the mounting plate reaches behind the rod (m)
PHYSICS_STEP_M = 0.0005       # sample spacing of the rod physics (m)
TRUTH_DELTA_M = 1e-5          # a truth contact region: deformed by more than this (m)


@dataclass(frozen=True)
class SceneObject:
    """An object standing on the floor; footprint in the foam frame (m)."""

    id: str
    shape: Circle | Polygon
    height_m: float = 0.3
    colour: tuple[int, int, int] = (60, 160, 60)
    texture: str = "noise"             # none | noise | stripes | checker
    texture_scale_m: float = 0.01
    # the body frame the texture is fixed to (x, y m, angle rad in the foam frame): a
    # rotating object turns its texture; None is the footprint's centre, unrotated
    texture_pose: tuple[float, float, float] | None = None
    opacity: float = 1.0               # a falling object vanishes: 1 .. 0
    blur_px: float = 0.0               # motion blur of a falling object (Gaussian sigma)

    def to_json(self) -> dict:
        shape = ({"circle": {"x": self.shape.x, "y": self.shape.y, "r": self.shape.r}}
                 if isinstance(self.shape, Circle)
                 else {"polygon": np.asarray(self.shape.vertices).round(6).tolist()})
        return {"id": self.id, **shape, "height_m": self.height_m}

    def moved(self, dx: float, dy: float, dtheta: float = 0.0) -> SceneObject:
        """Shifted by (dx, dy) m and turned by ``dtheta`` rad about its body origin (the
        texture pose, or the footprint's centre), texture and all."""
        ox, oy, oa = self.texture_pose or (*_centre(self.shape), 0.0)
        c, s = np.cos(dtheta), np.sin(dtheta)
        rot = np.array([[c, -s], [s, c]])
        if isinstance(self.shape, Circle):
            cx, cy = rot @ [self.shape.x - ox, self.shape.y - oy] + [ox + dx, oy + dy]
            sh = Circle(float(cx), float(cy), self.shape.r)
        else:
            v = np.asarray(self.shape.vertices, float) - [ox, oy]
            sh = Polygon(v @ rot.T + [ox + dx, oy + dy])
        pose = (ox + dx, oy + dy, oa + dtheta) if (dtheta or self.texture_pose) else None
        return replace(self, shape=sh, texture_pose=pose)


@dataclass(frozen=True)
class Scene:
    """Everything a frame shows besides the camera and the foam."""

    objects: tuple[SceneObject, ...] = ()
    floor_colour: tuple[int, int, int] = FLOOR_BGR
    foam_colour: tuple[int, int, int] = FOAM_BGR    # the foam's top, BGR
    floor_texture: str = "noise"
    floor_texture_scale_m: float = 0.004
    brightness: float = 1.0
    noise_sigma: float = 2.0           # sensor noise, gray levels on each channel
    blur_sigma_px: float = 0.7
    shake_px: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    tension_n: float = DEFAULT_TENSION_N
    edge_jitter_m: float = 0.0         # the foam's fuzzy free edge: per-frame contour noise
    # where the robot is on the floor (x, y m, heading rad; the foam frame in the world):
    # the floor's texture is fixed to the world, so it streams past as the robot drives
    floor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Truth:
    """Ground truth of a frame: delta(s) at the physics samples, contact regions with
    Eqn. 1 forces, and the force each object takes."""

    s_m: np.ndarray
    delta_m: np.ndarray
    regions: list[dict] = field(default_factory=list)
    object_force_n: dict[str, float] = field(default_factory=dict)

    def delta_at(self, s: np.ndarray) -> np.ndarray:
        return np.interp(s, self.s_m, self.delta_m)

    def to_json(self) -> dict:
        return {"s_m": np.round(self.s_m, 6).tolist(),
                "delta_m": np.round(self.delta_m, 8).tolist(),
                "contacts": self.regions, "object_force_n": self.object_force_n}


def deform(foam: Foam, scene: Scene) -> Truth:
    """The rod's contour under the scene's objects, with the truth of the contacts."""
    n = int(round(foam.length_m / PHYSICS_STEP_M)) + 1
    s = np.linspace(-foam.length_m / 2, foam.length_m / 2, n)
    shapes = [o.shape for o in scene.objects]
    depth, which = intrusion(foam, s, shapes) if shapes else (np.zeros(n), np.full(n, -1))
    delta = solve_contour(foam, s, depth, scene.tension_n)
    forces = object_forces(foam, s, delta, depth, which, len(shapes), scene.tension_n)
    truth = Truth(s, delta, object_force_n={o.id: round(float(f), 6)
                                            for o, f in zip(scene.objects, forces, strict=True)})
    # truth regions: where the contour is pushed in by more than TRUTH_DELTA_M
    on = delta > TRUTH_DELTA_M
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(np.int8), 0]))
    for a, b in zip(edges[0::2], edges[1::2] - 1, strict=True):
        touched = sorted({scene.objects[k].id for k in set(which[a:b + 1][
            (depth[a:b + 1] > 0) & (delta[a:b + 1] <= depth[a:b + 1] + 1e-9)]) if k >= 0})
        truth.regions.append({"s1_m": float(s[a]), "s2_m": float(s[b]),
                              "force_n": region_force(foam, s, delta, int(a), int(b)),
                              "objects": touched})
    return truth


# --- static layers (cached per camera) ------------------------------------------------

@functools.lru_cache(maxsize=8)
def _plane_maps(cam_key: tuple, z_m: float) -> np.ndarray:
    cam = _CAMERAS[cam_key]
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)
    return cam.pixel_to_plane(uv, z_m).reshape(cam.height, cam.width, 2).astype(np.float32)


@functools.lru_cache(maxsize=8)
def _plane_xy(cam_key: tuple, z_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The plane coordinates as two contiguous maps (x, y, m) and how far from the origin
    any of them lies (m)."""
    xy = _plane_maps(cam_key, z_m)
    x, y = np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1])
    return x, y, float(np.hypot(x, y).max())


_CAMERAS: dict[tuple, Camera] = {}


def _cam_key(cam: Camera) -> tuple:
    key = (cam.width, cam.height, cam.K.tobytes(), cam.dist.tobytes(), cam.P0.tobytes(),
           cam.R.tobytes())
    _CAMERAS[key] = cam
    return key


def plane_coords(cam: Camera, z_m: float) -> np.ndarray:
    """Foam-frame (x, y) of every pixel's ray on the plane z = ``z_m`` (H, W, 2), cached."""
    return _plane_maps(_cam_key(cam), float(z_m))


@functools.lru_cache(maxsize=8)
def _plate(cam_key: tuple, length_m: float
           ) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray, np.ndarray]:
    """The mounting plate (static in the camera): its bounding box (r0, r1, c0, c1), its
    pixels there (BGR uint8), its mask there (uint8) and its mask over the image (bool)."""
    xy = _plane_maps(cam_key, 0.0)
    plate = (xy[..., 0] < 0) & (xy[..., 0] > -PLATE_DEPTH_M) & \
        (np.abs(xy[..., 1]) < length_m / 2 + 0.01)
    if not plate.any():
        return (0, 0, 0, 0), np.zeros((0, 0, 3), np.uint8), np.zeros((0, 0), np.uint8), plate
    rows, cols = np.flatnonzero(plate.any(axis=1)), np.flatnonzero(plate.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    sub = xy[r0:r1, c0:c1]
    tex = textures.value("noise", sub[..., 0], sub[..., 1], 0.003, 5)
    bgr = np.asarray(PLATE_BGR, np.float32)[None, None] * (1.0 + 0.15 * tex[..., None])
    return ((r0, r1, c0, c1), np.clip(bgr + 0.5, 0, 255).astype(np.uint8),
            plate[r0:r1, c0:c1].astype(np.uint8), plate)


@functools.lru_cache(maxsize=8)
def _floor_rects(cam_key: tuple, length_m: float) -> tuple[tuple[int, int, int, int], ...]:
    """Image rectangles (r0, r1, c0, c1) that together hold every pixel the plate does not
    cover: the floor is only drawn there (the plate hides a third of the image)."""
    cam = _CAMERAS[cam_key]
    h, w = cam.height, cam.width
    _, _, _, plate = _plate(cam_key, length_m)
    rows = np.flatnonzero(plate.any(axis=1))
    if len(rows) == 0:
        return ((0, h, 0, w),)
    sub = plate[rows[0]:rows[-1] + 1]
    on = sub.any(axis=1)
    left = int(np.where(on, sub.argmax(axis=1), 0).max())
    right = int(np.where(on, w - sub[:, ::-1].argmax(axis=1), w).min())
    # the rows where the plate spans [left, right) whole: only its sides need the floor
    full = np.flatnonzero(plate[:, left:right].all(axis=1)) if left < right else []
    if len(full) == 0:
        return ((0, h, 0, w),)
    r0, r1 = int(full[0]), int(full[-1]) + 1
    if not plate[r0:r1, left:right].all():
        return ((0, h, 0, w),)
    rects = [(0, r0, 0, w), (r1, h, 0, w), (r0, r1, 0, left), (r0, r1, right, w)]
    rects = [r for r in rects if r[1] > r[0] and r[3] > r[2]]
    covered = plate.copy()
    for a, b, c, d in rects:
        covered[a:b, c:d] = True
    return tuple(rects) if covered.all() else ((0, h, 0, w),)


@dataclass(frozen=True)
class _FoamLayer:
    """The rod's band of the image (static parts): where it is, each pixel's position
    along the rod (s, m) and along its normal (t, m), its distance to the rod's fixed
    edges (m, negative inside), a pixel's size there (m), and the foam's colour."""

    roi: tuple[int, int, int, int]
    s: np.ndarray
    t: np.ndarray
    fixed_sd: np.ndarray
    px_m: float
    bgr: np.ndarray
    core_cols: tuple[int, int]     # band columns the idle rod spans over most of its rows


@functools.lru_cache(maxsize=8)
def _foam_layer(cam_key: tuple, foam: Foam, colour: tuple[int, int, int] = FOAM_BGR
                ) -> _FoamLayer:
    cam = _CAMERAS[cam_key]
    r0, r1, c0, c1 = _foam_band(cam, foam)
    plane = _plane_maps(cam_key, 0.0)
    sub = plane[r0:r1, c0:c1]
    x, y = sub[..., 0], sub[..., 1]
    r = foam.mounting_radius_m
    if r == 0:
        s, t = y, x                                  # along the rod, along the normal
    else:
        s, t = np.arctan2(y, x + r) * r, np.hypot(x + r, y) - r
    fixed = np.maximum(-t, np.abs(s) - foam.length_m / 2)   # behind it, past its ends
    step = max(1, cam.width // 64)
    px_m = float(np.median(np.abs(np.diff(plane[cam.height // 2, ::step, 1])))) / step
    ftex = textures.value("noise", x, y, 0.002, 7)[..., None]
    # the foam's top darkens slightly towards its free edge (rounded corner)
    edge = np.clip((foam.width_m - x[..., None]) / foam.width_m, 0, 1)
    bgr = np.asarray(colour, np.float32)[None, None] * (0.92 + 0.06 * ftex + 0.08 * edge)
    idle = ((t > 0) & (t < foam.width_m) & (np.abs(s) < foam.length_m / 2)).sum(axis=0)
    top = idle.max(initial=0)
    core = np.flatnonzero(idle >= 0.9 * top) if top > 0 else np.zeros(0, int)
    core_cols = (int(core[0]), int(core[-1]) + 1) if len(core) else (0, 0)
    return _FoamLayer((r0, r1, c0, c1), np.ascontiguousarray(s, np.float32),
                      np.ascontiguousarray(t, np.float32), fixed.astype(np.float32), px_m,
                      np.clip(bgr + 0.5, 0, 255).astype(np.uint8), core_cols)


# --- rendering -----------------------------------------------------------------------

def _draw_floor(img: np.ndarray, key: tuple, foam: Foam, scene: Scene,
                hole: tuple[int, int, int, int] | None = None) -> None:
    """The floor, its texture fixed to the world, seen from ``scene.floor_pose``; not in
    ``hole`` (r0, r1, c0, c1), which something opaque will cover."""
    x, y, bound = _plane_xy(key, -FLOOR_DROP_M)
    colour = tuple(int(c) for c in scene.floor_colour)
    tile = textures.coloured_tile(scene.floor_texture, 11, colour, 0.25)
    k = textures.px_per_m(scene.floor_texture, scene.floor_texture_scale_m)
    x0, y0, a = scene.floor_pose
    for r0, r1, c0, c1 in _without(_floor_rects(key, foam.length_m), hole):
        if scene.floor_texture == "none":
            img[r0:r1, c0:c1] = colour
            continue
        img[r0:r1, c0:c1] = textures.sample(tile, x[r0:r1, c0:c1], y[r0:r1, c0:c1], k, a,
                                            (x0, y0), bound)


def _without(rects, hole):
    """The rectangles (r0, r1, c0, c1) less ``hole``: each split into up to four."""
    if hole is None:
        yield from rects
        return
    h0, h1, g0, g1 = hole
    for r0, r1, c0, c1 in rects:
        a0, a1, b0, b1 = max(r0, h0), min(r1, h1), max(c0, g0), min(c1, g1)
        if a0 >= a1 or b0 >= b1:
            yield r0, r1, c0, c1
            continue
        parts = [(r0, a0, c0, c1), (a1, r1, c0, c1), (a0, a1, c0, b0), (a0, a1, b1, c1)]
        yield from (q for q in parts if q[1] > q[0] and q[3] > q[2])


def _draw_object(img: np.ndarray, cam: Camera, key: tuple, obj: SceneObject, index: int
                 ) -> None:
    """One object's prism, its texture fixed to its body; a falling one fades and blurs."""
    pad = int(math.ceil(3 * obj.blur_px)) + 1 if obj.blur_px > 0 else 0
    found = _object_mask(cam, obj, pad)
    if found is None:
        return
    (r0, r1, c0, c1), mask = found
    x, y, bound = _plane_xy(key, 0.0)
    colour = tuple(int(c) for c in obj.colour)
    cx, cy, ca = obj.texture_pose or (*_centre(obj.shape), 0.0)
    region = img[r0:r1, c0:c1]
    if obj.texture == "none":
        painted = np.empty_like(region)
        painted[:] = colour
    else:
        # body coordinates R(-ca) (p - c)
        c, s = math.cos(ca), math.sin(ca)
        tile = textures.coloured_tile(obj.texture, 100 + index, colour, 0.3)
        painted = textures.sample(tile, x[r0:r1, c0:c1], y[r0:r1, c0:c1],
                                  textures.px_per_m(obj.texture, obj.texture_scale_m), -ca,
                                  (-(c * cx + s * cy), s * cx - c * cy), bound)
    if obj.opacity >= 1.0 and obj.blur_px <= 0:
        cv2.copyTo(painted, mask, region)
        return
    layer = region.copy()
    cv2.copyTo(painted, mask, layer)
    cover = mask.astype(np.float32) * float(np.clip(obj.opacity, 0.0, 1.0))
    if obj.blur_px > 0:
        layer = cv2.GaussianBlur(layer, (0, 0), obj.blur_px)
        cover = cv2.GaussianBlur(cover, (0, 0), obj.blur_px)
    region[:] = cv2.blendLinear(region, layer, 1.0 - cover, cover)


_RING = np.ones((3, 3), np.uint8)


@dataclass
class _FoamCover:
    """Where the deformed rod covers its band this frame: the filled outline and the
    pixels within one of it (uint8 masks of the band)."""

    inside: np.ndarray
    ring: np.ndarray


def _foam_cover(cam: Camera, key: tuple, foam: Foam, drawn: Truth) -> _FoamCover | None:
    """The outline of the rod deformed to ``drawn`` (its deformed outer contour and its
    inner edge), filled; None when the rod is out of sight."""
    r0, r1, c0, c1 = _foam_layer(key, foam).roi
    if r1 <= r0 or c1 <= c0:
        return None
    s_m = np.asarray(drawn.s_m, float)
    inner, normal = foam.inner_curve(s_m)
    outer = inner + (foam.width_m - np.asarray(drawn.delta_m, float))[:, None] * normal
    uv = cam.plane_to_pixel(np.vstack([outer, inner[::-1]])) - [c0, r0]
    inside = np.zeros((r1 - r0, c1 - c0), np.uint8)
    cv2.fillPoly(inside, [np.round(uv * 16).astype(np.int32)], 1, cv2.LINE_8, 4)
    return _FoamCover(inside, cv2.morphologyEx(inside, cv2.MORPH_GRADIENT, _RING))


def _foam_hole(key: tuple, foam: Foam, cover: _FoamCover | None
               ) -> tuple[int, int, int, int] | None:
    """The largest block of rows (r0, r1, c0, c1, image pixels) over the rod's middle that
    the foam covers whole this frame: nothing under it needs drawing."""
    layer = _foam_layer(key, foam)
    a, b = layer.core_cols
    if cover is None or b <= a:
        return None
    solid = (cover.inside[:, a:b] > cover.ring[:, a:b]).all(axis=1)
    if not solid.any():
        return None
    edges = np.flatnonzero(np.diff(np.r_[0, solid.astype(np.int8), 0]))
    runs = edges.reshape(-1, 2)
    i0, i1 = runs[np.argmax(runs[:, 1] - runs[:, 0])]
    r0, _, c0, _ = layer.roi
    return (r0 + int(i0), r0 + int(i1), c0 + a, c0 + b)


def _draw_foam(img: np.ndarray, key: tuple, foam: Foam, drawn: Truth, cover: _FoamCover,
               colour: tuple[int, int, int] = FOAM_BGR) -> None:
    """The rod deformed to ``drawn``: ``cover``'s inside in the foam's colour, and the
    pixels within one of its outline with the coverage of a pixel of ramp across the
    signed distance to the rod's edges (anti-aliasing)."""
    layer = _foam_layer(key, foam, tuple(int(c) for c in colour))
    r0, r1, c0, c1 = layer.roi
    s_m = np.asarray(drawn.s_m, float)
    ey, ex = np.nonzero(cover.ring)
    region = img[r0:r1, c0:c1]
    cv2.copyTo(layer.bgr, cover.inside & (cover.ring == 0), region)
    s, t = layer.s[ey, ex], layer.t[ey, ex]
    sd = np.maximum(t - (foam.width_m - np.interp(s, s_m, np.asarray(drawn.delta_m, float))),
                    layer.fixed_sd[ey, ex])
    alpha = np.clip(0.5 - sd / layer.px_m, 0.0, 1.0)[:, None]
    mixed = region[ey, ex] * (1.0 - alpha) + layer.bgr[ey, ex] * alpha
    region[ey, ex] = np.clip(mixed + 0.5, 0, 255).astype(np.uint8)


def render(cam: Camera, foam: Foam, scene: Scene, truth: Truth | None = None
           ) -> tuple[np.ndarray, Truth]:
    """One BGR frame (H, W, 3) uint8 of the scene and its truth."""
    truth = truth if truth is not None else deform(foam, scene)
    key = _cam_key(cam)
    h, w = cam.height, cam.width
    drawn = truth
    if scene.edge_jitter_m > 0:
        # a porous foam's edge flickers from frame to frame, about every millimetre
        rng = np.random.default_rng(scene.seed + 7919)
        knots = np.linspace(truth.s_m[0], truth.s_m[-1], int(foam.length_m / 0.001) + 1)
        jitter = np.interp(truth.s_m, knots, rng.normal(0, scene.edge_jitter_m, len(knots)))
        drawn = Truth(truth.s_m, truth.delta_m + jitter)
    cover = _foam_cover(cam, key, foam, drawn)
    img = np.empty((h, w, 3), np.uint8)
    _draw_floor(img, key, foam, scene, _foam_hole(key, foam, cover))
    for k, obj in enumerate(scene.objects):
        _draw_object(img, cam, key, obj, k)
    (r0, r1, c0, c1), plate_px, plate_mask, _ = _plate(key, foam.length_m)
    if r1 > r0:
        cv2.copyTo(plate_px, plate_mask, img[r0:r1, c0:c1])
    if cover is not None:
        _draw_foam(img, key, foam, drawn, cover, scene.foam_colour)
    if scene.brightness != 1.0:
        img = cv2.convertScaleAbs(img, alpha=float(scene.brightness))
    if scene.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), scene.blur_sigma_px)
    if any(scene.shake_px):
        m = np.float32([[1, 0, scene.shake_px[0]], [0, 1, scene.shake_px[1]]])
        img = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REFLECT)
    if scene.noise_sigma > 0:
        textures.noise_bank(img.shape, float(scene.noise_sigma)).add(img, int(scene.seed))
    return img, truth


def _centre(shape: Circle | Polygon) -> tuple[float, float]:
    if isinstance(shape, Circle):
        return shape.x, shape.y
    v = np.asarray(shape.vertices)
    return float(v[:, 0].mean()), float(v[:, 1].mean())


def _outline(shape: Circle | Polygon, n: int = 72) -> np.ndarray:
    if isinstance(shape, Circle):
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.stack([shape.x + shape.r * np.cos(a), shape.y + shape.r * np.sin(a)], 1)
    return np.asarray(shape.vertices, dtype=float)


def _object_mask(cam: Camera, obj: SceneObject, pad: int = 0
                 ) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
    """The pixels covered by the object's prism, floor to top (convex hull of both rims):
    their bounding box (r0, r1, c0, c1) grown by ``pad`` px, and the mask there (uint8);
    None when it is out of sight."""
    rim = _outline(obj.shape)
    bottom = np.c_[rim, np.full(len(rim), -FLOOR_DROP_M)]
    top = np.c_[rim, np.full(len(rim), obj.height_m - FLOOR_DROP_M)]
    pts3 = np.vstack([bottom, top])
    cam_pts = cam.foam_to_camera(pts3)
    pts3 = pts3[cam_pts[:, 2] > 1e-3]           # only what is in front of the camera
    if len(pts3) < 3:
        return None
    uv = cam.plane_to_pixel(pts3)
    uv = np.clip(uv, -4 * cam.width, 5 * cam.width)
    hull = cv2.convexHull((uv * 16).astype(np.int32))
    c0, r0 = np.floor(hull.reshape(-1, 2).min(axis=0) / 16).astype(int) - pad
    c1, r1 = np.ceil(hull.reshape(-1, 2).max(axis=0) / 16).astype(int) + 1 + pad
    r0, r1 = max(int(r0), 0), min(int(r1), cam.height)
    c0, c1 = max(int(c0), 0), min(int(c1), cam.width)
    if r1 <= r0 or c1 <= c0:
        return None
    mask = np.zeros((r1 - r0, c1 - c0), np.uint8)
    cv2.fillConvexPoly(mask, hull - np.int32([c0 * 16, r0 * 16]), 1, cv2.LINE_8, 4)
    if not mask.any():
        return None
    return (r0, r1, c0, c1), mask


def _foam_band(cam: Camera, foam: Foam) -> tuple[int, int, int, int]:
    """Image rows/cols (r0, r1, c0, c1) that hold the rod, with a margin."""
    s = np.linspace(-foam.length_m / 2, foam.length_m / 2, 50)
    inner, normal = foam.inner_curve(s)
    pts = np.vstack([inner - 0.004 * normal, inner + (foam.width_m + 0.004) * normal])
    uv = cam.plane_to_pixel(pts)
    c0, r0 = np.floor(uv.min(axis=0)).astype(int) - 3
    c1, r1 = np.ceil(uv.max(axis=0)).astype(int) + 3
    r0, c0 = int(np.clip(r0, 0, cam.height)), int(np.clip(c0, 0, cam.width))
    # a rod out of sight has an empty band
    return (r0, int(np.clip(r1, r0, cam.height)), c0, int(np.clip(c1, c0, cam.width)))

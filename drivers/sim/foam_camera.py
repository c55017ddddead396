"""Camera renderer: what the robot's camera sees of the foam rod and the objects on it.

A scene (objects in the foam frame, floor, lighting, noise) is rendered through the
camera model of :mod:`robot_app.perception.camera`: the textured floor below the rod,
the objects as prisms standing on the floor, the mounting plate, and the foam rod
deformed by the contact (:mod:`drivers.sim.foam_rod`), then blur, brightness, sensor
noise and camera shake. Each frame comes with its ground truth: delta(s), the contact
regions and their forces by Eqn. 1 with the foam calibration, and the objects' shapes.

The scene file format is in :mod:`drivers.sim.scene_file`; coordinates in the foam frame (m).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from drivers.sim.foam_rod import (
    DEFAULT_TENSION_N,
    Circle,
    Polygon,
    intrusion,
    object_forces,
    solve_contour,
)
from robot_app.perception.camera import Camera
from robot_app.perception.foam import Foam, region_force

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
    floor_texture: str = "noise"
    floor_texture_scale_m: float = 0.004
    brightness: float = 1.0
    noise_sigma: float = 2.0           # sensor noise, gray levels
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


# --- textures ------------------------------------------------------------------------

TILE_PX = 512
TILE_PX_PER_SCALE = 24.0


@functools.lru_cache(maxsize=16)
def _noise_tile(seed: int) -> np.ndarray:
    """A periodic, smooth noise tile in [-1, 1] (white noise low-passed in Fourier)."""
    rng = np.random.default_rng(seed)
    f = np.fft.fft2(rng.normal(size=(TILE_PX, TILE_PX)))
    k = np.fft.fftfreq(TILE_PX)
    kk = np.hypot(*np.meshgrid(k, k))
    # a mix of scales, strongest around one texture scale (TILE_PX_PER_SCALE px)
    f *= np.exp(-(kk * TILE_PX_PER_SCALE / 2.0) ** 2) + 0.35 * np.exp(-(kk * 4.0) ** 2)
    t = np.real(np.fft.ifft2(f))
    return (t / (3 * t.std())).clip(-1, 1).astype(np.float32)


def _texture(kind: str, u: np.ndarray, v: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """A texture value in [-1, 1] at surface coordinates (m), fixed to the surface."""
    if kind == "none":
        return np.zeros(u.shape, np.float32)
    if kind == "stripes":
        return np.sign(np.sin(np.pi * u / scale)).astype(np.float32)
    if kind == "checker":
        return np.where((np.floor(u / scale) + np.floor(v / scale)) % 2 == 0, 1.0,
                        -1.0).astype(np.float32)
    if kind != "noise":
        raise ValueError(f"unknown texture {kind!r} (none, noise, stripes, checker)")
    k = np.float32(TILE_PX_PER_SCALE / scale)
    n = int(np.size(u))
    rows = max(1, -(-n // 1024))           # remap maps must stay below 32767 columns
    mu = np.zeros(rows * 1024, np.float32)
    mv = np.zeros(rows * 1024, np.float32)
    mu[:n] = np.ravel(u) * k
    mv[:n] = np.ravel(v) * k
    out = cv2.remap(_noise_tile(seed), mu.reshape(rows, 1024), mv.reshape(rows, 1024),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.ravel()[:n].reshape(np.shape(u))


@functools.lru_cache(maxsize=8)
def _floor_image(cam_key: tuple, colour: tuple, texture: str, scale: float) -> np.ndarray:
    xy = _plane_maps(cam_key, -FLOOR_DROP_M)
    tex = _texture(texture, xy[..., 0], xy[..., 1], scale, 11)
    return np.asarray(colour, np.float32)[None, None] * (1.0 + 0.25 * tex[..., None])


def _floor_in_world(cam: Camera, scene: Scene) -> np.ndarray:
    """The floor seen from ``scene.floor_pose``: its texture at world coordinates."""
    xy = _plane_maps(_cam_key(cam), -FLOOR_DROP_M)
    x0, y0, a = scene.floor_pose
    c, s = np.float32(np.cos(a)), np.float32(np.sin(a))
    wx = x0 + c * xy[..., 0] - s * xy[..., 1]
    wy = y0 + s * xy[..., 0] + c * xy[..., 1]
    tex = _texture(scene.floor_texture, wx, wy, scene.floor_texture_scale_m, 11)
    return np.asarray(scene.floor_colour, np.float32)[None, None] * (1.0 + 0.25 * tex[..., None])


@functools.lru_cache(maxsize=8)
def _plane_maps(cam_key: tuple, z_m: float) -> np.ndarray:
    cam = _CAMERAS[cam_key]
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1).astype(np.float64)
    return cam.pixel_to_plane(uv, z_m).reshape(cam.height, cam.width, 2).astype(np.float32)


_CAMERAS: dict[tuple, Camera] = {}


def _cam_key(cam: Camera) -> tuple:
    key = (cam.width, cam.height, cam.K.tobytes(), cam.dist.tobytes(), cam.P0.tobytes(),
           cam.R.tobytes())
    _CAMERAS[key] = cam
    return key


def plane_coords(cam: Camera, z_m: float) -> np.ndarray:
    """Foam-frame (x, y) of every pixel's ray on the plane z = ``z_m`` (H, W, 2), cached."""
    return _plane_maps(_cam_key(cam), float(z_m))


# --- rendering -----------------------------------------------------------------------

def _foam_signed_distance(foam: Foam, xy: np.ndarray, truth: Truth) -> np.ndarray:
    """Signed distance (m, negative inside) of plane points to the deformed foam top."""
    x, y = xy[..., 0], xy[..., 1]
    r = foam.mounting_radius_m
    if r == 0:
        s, t = y, x                                  # along the rod, along the normal
    else:
        cx = -r
        ang = np.arctan2(y, x - cx)
        s, t = ang * r, np.hypot(x - cx, y) - r
    outer = foam.width_m - np.interp(s, truth.s_m, truth.delta_m)
    half = foam.length_m / 2
    d_out = t - outer            # > 0 beyond the outer contour
    d_in = -t                    # > 0 behind the inner edge
    d_end = np.abs(s) - half     # > 0 past the rod's ends
    return np.maximum.reduce([d_out, d_in, d_end])


def render(cam: Camera, foam: Foam, scene: Scene, truth: Truth | None = None
           ) -> tuple[np.ndarray, Truth]:
    """One BGR frame (H, W, 3) uint8 of the scene and its truth."""
    truth = truth if truth is not None else deform(foam, scene)
    h, w = cam.height, cam.width
    px_m = float(np.median(np.abs(np.diff(plane_coords(cam, 0.0)[h // 2, ::max(1, w // 64), 1]
                                          )))) / max(1, w // 64)
    if any(scene.floor_pose):
        img = _floor_in_world(cam, scene)
    else:
        img = _floor_image(_cam_key(cam), tuple(scene.floor_colour), scene.floor_texture,
                           scene.floor_texture_scale_m).copy()

    top_xy = plane_coords(cam, 0.0)
    for k, obj in enumerate(scene.objects):
        mask = _object_mask(cam, obj)
        if not mask.any():
            continue
        pts = top_xy[mask]
        cx, cy, ca = obj.texture_pose or (*_centre(obj.shape), 0.0)
        c, s_ = np.cos(ca), np.sin(ca)
        u = c * (pts[:, 0] - cx) + s_ * (pts[:, 1] - cy)       # body frame
        v = -s_ * (pts[:, 0] - cx) + c * (pts[:, 1] - cy)
        t = _texture(obj.texture, u, v, obj.texture_scale_m, 100 + k)
        shade = 1.0 + 0.3 * t[:, None]
        painted = np.asarray(obj.colour, np.float32)[None] * shade.astype(np.float32)
        if obj.opacity >= 1.0 and obj.blur_px <= 0:
            img[mask] = painted
            continue
        layer = img.copy()
        layer[mask] = painted
        cover = mask.astype(np.float32) * float(np.clip(obj.opacity, 0.0, 1.0))
        if obj.blur_px > 0:
            layer = cv2.GaussianBlur(layer, (0, 0), obj.blur_px)
            cover = cv2.GaussianBlur(cover, (0, 0), obj.blur_px)
        img = img * (1 - cover[..., None]) + layer * cover[..., None]

    # mounting plate: behind the rod's inner edge, as wide as the rod
    plate, plate_px = _plate(_cam_key(cam), foam.length_m)
    img[plate] = plate_px

    # the foam: coverage from the signed distance, one pixel of ramp (anti-aliasing)
    band = _foam_band(cam, foam)
    sub = top_xy[band[0]:band[1], band[2]:band[3]]
    drawn = truth
    if scene.edge_jitter_m > 0:
        # a porous foam's edge flickers from frame to frame, about every millimetre
        rng = np.random.default_rng(scene.seed + 7919)
        knots = np.linspace(truth.s_m[0], truth.s_m[-1], int(foam.length_m / 0.001) + 1)
        jitter = np.interp(truth.s_m, knots, rng.normal(0, scene.edge_jitter_m, len(knots)))
        drawn = Truth(truth.s_m, truth.delta_m + jitter)
    sd = _foam_signed_distance(foam, sub, drawn) / px_m
    alpha = np.clip(0.5 - sd, 0.0, 1.0)[..., None].astype(np.float32)
    ftex = _texture("noise", sub[..., 0], sub[..., 1], 0.002, 7)[..., None]
    # the foam's top darkens slightly towards its free edge (rounded corner)
    edge = np.clip((foam.width_m - sub[..., 0:1]) / foam.width_m, 0, 1)
    foam_col = np.asarray(FOAM_BGR, np.float32)[None, None] * \
        (0.92 + 0.06 * ftex + 0.08 * edge).astype(np.float32)
    region = img[band[0]:band[1], band[2]:band[3]]
    img[band[0]:band[1], band[2]:band[3]] = region * (1 - alpha) + foam_col * alpha

    img *= scene.brightness
    if scene.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), scene.blur_sigma_px)
    if any(scene.shake_px):
        m = np.float32([[1, 0, scene.shake_px[0]], [0, 1, scene.shake_px[1]]])
        img = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REFLECT)
    if scene.noise_sigma > 0:
        noise = np.empty(img.shape, np.float32)
        cv2.setRNGSeed(int(scene.seed))            # deterministic per seed
        cv2.randn(noise, 0.0, float(scene.noise_sigma))
        img += noise
    return np.clip(img + 0.5, 0, 255).astype(np.uint8), truth


@functools.lru_cache(maxsize=8)
def _plate(cam_key: tuple, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The mounting plate's pixels and their colours (static in the camera)."""
    xy = _plane_maps(cam_key, 0.0)
    plate = (xy[..., 0] < 0) & (xy[..., 0] > -PLATE_DEPTH_M) & \
        (np.abs(xy[..., 1]) < length_m / 2 + 0.01)
    tex = _texture("noise", xy[..., 0][plate], xy[..., 1][plate], 0.003, 5)
    return plate, np.asarray(PLATE_BGR, np.float32)[None] * (1.0 + 0.15 * tex[:, None])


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


def _object_mask(cam: Camera, obj: SceneObject) -> np.ndarray:
    """Pixels covered by the object's prism, floor to top (convex hull of both rims)."""
    rim = _outline(obj.shape)
    bottom = np.c_[rim, np.full(len(rim), -FLOOR_DROP_M)]
    top = np.c_[rim, np.full(len(rim), obj.height_m - FLOOR_DROP_M)]
    pts3 = np.vstack([bottom, top])
    cam_pts = cam.foam_to_camera(pts3)
    pts3 = pts3[cam_pts[:, 2] > 1e-3]           # only what is in front of the camera
    mask = np.zeros((cam.height, cam.width), np.uint8)
    if len(pts3) < 3:
        return mask.astype(bool)
    uv = cam.plane_to_pixel(pts3)
    uv = np.clip(uv, -4 * cam.width, 5 * cam.width)
    hull = cv2.convexHull((uv * 16).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 1, cv2.LINE_8, 4)
    return mask.astype(bool)


def _foam_band(cam: Camera, foam: Foam) -> tuple[int, int, int, int]:
    """Image rows/cols (r0, r1, c0, c1) that hold the rod, with a margin."""
    s = np.linspace(-foam.length_m / 2, foam.length_m / 2, 50)
    inner, normal = foam.inner_curve(s)
    pts = np.vstack([inner - 0.004 * normal, inner + (foam.width_m + 0.004) * normal])
    uv = cam.plane_to_pixel(pts)
    c0, r0 = np.floor(uv.min(axis=0)).astype(int) - 3
    c1, r1 = np.ceil(uv.max(axis=0)).astype(int) + 3
    return (max(r0, 0), min(r1, cam.height), max(c0, 0), min(c1, cam.width))

"""A second, independent way of making the foam sensor's camera frames.

The rod, its mounting plate, the objects and the floor are lit 3-D meshes (small quads),
projected through the camera's lens with OpenCV's ``projectPoints`` (distortion
included), filled far to near (painter's order) at three times the resolution and
averaged down; the floor is ray-cast per pixel. Nothing here is shared with
:mod:`sim.foam_camera`: not its drawing, its textures, its rod physics nor its camera
code. The foam is its own too: where an object presses, the rod's face follows the
object's front, and beside it relaxes with an exponential skin (``Rig.skin_m``); the
pressure on the face is the rig's own polynomial in strain. So a tracker tuned on the
project's renderer meets here another camera pose, lens, image size, rod, foam curve,
edge (a rounded top), texture (pores) and an object that stands up in front of the rod
and hides part of it, as a real one does.

Foam frame as the camera file's: x out of the robot, y along the rod, z up, the origin
at the middle of the rod's inner edge on its top face. Lengths m, forces N, pressures Pa,
angles rad unless marked deg, colours BGR 0-255.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

#: rendering at this many times the image's resolution, then averaged down (anti-aliasing)
SUPERSAMPLE = 3
#: the rod's and plate's mesh spacing along the rod (m)
ROD_STEP_M = 0.001
#: objects' surfaces in tiles this big (m), each a little lighter or darker: their
#: texture, which the scene tracking follows
OBJECT_TILE_M = 0.005
OBJECT_GRAIN = 0.3
#: indentation profile samples along the rod (m): the force integral's step
PROFILE_STEP_M = 0.0002


@dataclass(frozen=True)
class Rig:
    """The camera and the rod: another robot than the project's default."""

    width: int = 1280
    height: int = 720
    hfov_deg: float = 80.0
    principal_offset_px: tuple[float, float] = (6.0, -4.0)
    cam_height_m: float = 0.18          # camera centre above the rod's top face
    cam_back_m: float = 0.012           # ... and behind its inner edge (-x)
    pitch_deg: float = 14.0             # the view tilted forwards from straight down
    roll_deg: float = 1.5               # and not quite level
    dist: tuple[float, ...] = (-0.09, 0.03, 0.0008, -0.0006, -0.004)
    rod_length_m: float = 0.27
    rod_width_m: float = 0.025
    rod_height_m: float = 0.012
    bevel_m: float = 0.0015             # the top's rounded outer edge
    #: pressure (Pa) on the rod's face as a polynomial in strain, lowest order first
    pressure_coeffs_pa: tuple[float, ...] = (0.0, 26000.0, 8000.0, 52000.0)
    strain_max: float = 0.75
    skin_m: float = 0.0035              # the face's relaxation length beside a press
    floor_drop_m: float = 0.03          # the floor below the rod's top face

    def K(self, scale: float = 1.0) -> np.ndarray:
        """Intrinsics (px) at ``scale`` times the resolution."""
        f = (self.width / 2) / math.tan(math.radians(self.hfov_deg / 2))
        cx = self.width / 2 + self.principal_offset_px[0]
        cy = self.height / 2 + self.principal_offset_px[1]
        return np.array([[f * scale, 0, (cx + 0.5) * scale - 0.5],
                         [0, f * scale, (cy + 0.5) * scale - 0.5], [0, 0, 1.0]])

    @property
    def centre(self) -> np.ndarray:
        """The camera's centre in the foam frame (m)."""
        return np.array([-self.cam_back_m, 0.0, self.cam_height_m])

    @property
    def R(self) -> np.ndarray:
        """Rows: the camera's x (image right), y (image down) and z (view) axes in the
        foam frame; equally, columns: the foam's axes in camera coordinates."""
        p, r = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        z = np.array([math.sin(p), 0.0, -math.cos(p)])       # looking down, a bit ahead
        x = np.array([0.0, -1.0, 0.0])                       # foam y to the image's left
        y = np.cross(z, x)
        xr = math.cos(r) * x + math.sin(r) * y
        yr = np.cross(z, xr)
        return np.stack([xr, yr, z])

    @property
    def P0(self) -> np.ndarray:
        """The foam frame's origin in camera coordinates (m)."""
        return -self.R @ self.centre

    def camera_toml(self) -> str:
        """The rig's camera file (the documented keys)."""
        return "\n".join([
            "# an independent renderer's camera (sim/mesh_camera.py)",
            f"image_width = {self.width}", f"image_height = {self.height}",
            f"K = {_toml(self.K())}", f"dist = {_toml(self.dist)}",
            f"foam_origin_m = {_toml(self.P0)}", f"foam_rotation = {_toml(self.R)}", ""])

    def foam_toml(self) -> str:
        """The rig's foam file: its geometry and its own pressure curve."""
        return "\n".join([
            "# an independent renderer's foam rod (sim/mesh_camera.py)",
            'material = "orange foam rod, mesh renderer"',
            f"length_m = {self.rod_length_m}", f"width_m = {self.rod_width_m}",
            f"height_m = {self.rod_height_m}", 'mounting = "straight"',
            f"pressure_coeffs_pa = {_toml(self.pressure_coeffs_pa)}",
            f"strain_range = [0.0, {self.strain_max}]", ""])

    def write_calibration(self, folder: str | Path) -> tuple[Path, Path]:
        """camera.toml and foam.toml into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "camera.toml").write_text(self.camera_toml())
        (folder / "foam.toml").write_text(self.foam_toml())
        return folder / "camera.toml", folder / "foam.toml"

    def pressure(self, strain: np.ndarray) -> np.ndarray:
        """Pressure (Pa) on the face at ``strain``; never negative."""
        return np.maximum(np.polyval(self.pressure_coeffs_pa[::-1], strain), 0.0)


def _toml(a) -> str:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        return "[" + ", ".join(repr(float(v)) for v in a) + "]"
    return "[" + ", ".join(_toml(r) for r in a) + "]"


# --- the scene --------------------------------------------------------------------------

@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder standing on the floor, its axis at (x, y) (m)."""

    x_m: float
    y_m: float
    radius_m: float
    height_m: float = 0.3
    colour: tuple[int, int, int] = (70, 150, 90)
    name: str = "cylinder"
    yaw_rad: float = 0.0                # how far it has turned about its axis

    def front_x(self, y: np.ndarray) -> np.ndarray:
        """The footprint's smallest x on each line y = const (inf where it misses)."""
        h = self.radius_m ** 2 - (y - self.y_m) ** 2
        return np.where(h >= 0, self.x_m - np.sqrt(np.maximum(h, 0.0)), np.inf)


@dataclass(frozen=True)
class Block:
    """A box standing on the floor: centre (x, y), ``depth_m`` along its own x (towards
    the robot at yaw 0), ``width_m`` along its y, turned by ``yaw_rad``."""

    x_m: float
    y_m: float
    depth_m: float
    width_m: float
    height_m: float = 0.3
    yaw_rad: float = 0.0
    colour: tuple[int, int, int] = (150, 120, 80)
    name: str = "block"

    def corners(self) -> np.ndarray:
        """Footprint corners (4, 2), counter-clockwise."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        hx, hy = self.depth_m / 2, self.width_m / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return local @ np.array([[c, s], [-s, c]]) + [self.x_m, self.y_m]

    def front_x(self, y: np.ndarray) -> np.ndarray:
        """The footprint's smallest x on each line y = const (inf where it misses)."""
        p = self.corners()
        out = np.full(len(y), np.inf)
        for a, b in zip(p, np.roll(p, -1, axis=0), strict=True):
            lo, hi = min(a[1], b[1]), max(a[1], b[1])
            if hi - lo < 1e-12:
                continue
            on = (y >= lo) & (y <= hi)
            x = a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            out = np.where(on, np.minimum(out, x), out)
        return out


Thing = Cylinder | Block


@dataclass(frozen=True)
class Look:
    """How the scene looks: colours, textures, light and the sensor."""

    foam_colour: tuple[int, int, int] = (40, 115, 235)      # orange
    pores: bool = True
    plate_colour: tuple[int, int, int] = (48, 46, 44)
    floor: str = "carpet"               # "carpet", "plain", "checker", "stripes"
    floor_colour: tuple[int, int, int] = (120, 124, 126)
    floor_scale_m: float = 0.01         # a checker square or a stripe's width
    floor_seed: int = 0                 # which carpet
    light_dir: tuple[float, float, float] = (-0.35, 0.3, 1.0)   # towards the sun lamp
    ambient: float = 0.45
    exposure: float = 1.0
    #: specular spots on the foam's top (wet or glossy patches mirroring a lamp): how
    #: many, each a saturated disc with a halo, where the seed puts them
    glints: int = 0
    #: a shadow band on everything: its axis through (x, y) at this heading, its width
    shadow: tuple[float, float, float, float] | None = None
    noise_sigma: float = 2.5
    blur_sigma_px: float = 0.6
    vignette: float = 0.2
    seed: int = 0
    #: the platform's travel since the floor was laid (m, foam frame): the floor's
    #: texture is fixed to the world, so it streams past as the robot drives
    floor_shift_m: tuple[float, float] = (0.0, 0.0)


@dataclass
class Truth:
    """What the frame really shows: the face's indentation delta (m) along y (m), the
    contact regions with their forces (N), the force each object takes."""

    y_m: np.ndarray
    delta_m: np.ndarray
    regions: list[dict] = field(default_factory=list)
    object_force_n: dict[str, float] = field(default_factory=dict)

    @property
    def force_n(self) -> float:
        return float(sum(r["force_n"] for r in self.regions))


def indentation(rig: Rig, things: tuple[Thing, ...]) -> Truth:
    """The rod's face under ``things``: delta follows each object's front where it
    presses past the idle face and relaxes with an exponential skin beside it; forces
    are h * integral of the pressure over the face, per region and per object."""
    n = int(round(rig.rod_length_m / PROFILE_STEP_M)) + 1
    y = np.linspace(-rig.rod_length_m / 2, rig.rod_length_m / 2, n)
    w = rig.rod_width_m
    per = []
    for t in things:
        press = np.clip(w - t.front_x(y), 0.0, rig.strain_max * w)
        per.append(_skin(press, PROFILE_STEP_M / rig.skin_m))
    delta = np.max(per, axis=0) if per else np.zeros(n)
    p = rig.pressure(delta / w)
    truth = Truth(y, delta)
    on = np.r_[False, delta > 1e-6, False]
    edges = np.flatnonzero(np.diff(on.astype(np.int8)))
    for a, b in edges.reshape(-1, 2):
        f = rig.rod_height_m * float(np.trapezoid(p[a:b], y[a:b])) if b - a > 1 else 0.0
        truth.regions.append({"y1_m": float(y[a]), "y2_m": float(y[b - 1]), "force_n": f,
                              "peak_delta_m": float(delta[a:b].max())})
    for t, d in zip(things, per, strict=True):
        # an object takes the pressure where its own press is the face's
        mine = (d >= delta - 1e-12) & (d > 1e-6)
        truth.object_force_n[t.name] = rig.rod_height_m * float(
            np.trapezoid(np.where(mine, p, 0.0), y))
    return truth


def depth_for_force(rig: Rig, make, force_n: float, deepest_m: float) -> float:
    """The depth d in [0, ``deepest_m``] (m) at which the object ``make(d)`` takes
    ``force_n`` (N) from the rod (bisection on :func:`indentation`)."""
    if indentation(rig, (make(deepest_m),)).force_n < force_n:
        raise ValueError(f"{force_n} N is beyond what the rig's rod takes within "
                         f"{deepest_m} m")
    lo, hi = 0.0, deepest_m
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if indentation(rig, (make(mid),)).force_n < force_n:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _skin(press: np.ndarray, step_over_skin: float) -> np.ndarray:
    """The face's shape: at least ``press`` everywhere, and beside a press never less
    than it times exp(-distance / skin) (a forward and a backward sweep)."""
    decay = math.exp(-step_over_skin)
    out = press.tolist()
    for i in range(1, len(out)):
        out[i] = max(out[i], out[i - 1] * decay)
    for i in range(len(out) - 2, -1, -1):
        out[i] = max(out[i], out[i + 1] * decay)
    return np.array(out)


# --- meshes -----------------------------------------------------------------------------

@dataclass
class _Mesh:
    quads: list[np.ndarray] = field(default_factory=list)       # (n, 4, 3)
    colours: list[np.ndarray] = field(default_factory=list)     # (n, 3)
    shiny: list[np.ndarray] = field(default_factory=list)       # (n,)
    bias: list[np.ndarray] = field(default_factory=list)        # (n,) drawn later by (m)

    def add(self, quads: np.ndarray, colours, outward, shiny: float = 0.0,
            bias: float = 0.0):
        """Quads (n, 4, 3) with their colours; each is wound so that its normal points
        to the ``outward`` side (a vector, or one per quad): the side it is seen from."""
        quads = np.asarray(quads, float).reshape(-1, 4, 3)
        out = np.broadcast_to(np.asarray(outward, float), (len(quads), 3))
        flip = np.einsum("ij,ij->i", _normals(quads), out) < 0
        quads = np.where(flip[:, None, None], quads[:, ::-1], quads)
        c = np.broadcast_to(np.asarray(colours, float), (len(quads), 3))
        self.quads.append(quads)
        self.colours.append(np.array(c))
        self.shiny.append(np.full(len(quads), shiny))
        self.bias.append(np.full(len(quads), bias))


def _grid_quads(p: np.ndarray) -> np.ndarray:
    """Quads (n, 4, 3) between neighbours of a point grid (nu, nv, 3)."""
    return np.stack([p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]], axis=2).reshape(-1, 4, 3)


def _texture(rng: np.random.Generator, n: int, amount: float) -> np.ndarray:
    """Per-quad brightness factors around 1 (a surface's grain)."""
    return 1.0 + amount * rng.uniform(-1.0, 1.0, (n, 1))


def _rod_mesh(rig: Rig, look: Look, truth: Truth, rng: np.random.Generator, m: _Mesh):
    w, h, b = rig.rod_width_m, rig.rod_height_m, rig.bevel_m
    n = int(round(rig.rod_length_m / ROD_STEP_M)) + 1
    y = np.linspace(-rig.rod_length_m / 2, rig.rod_length_m / 2, n)
    face = w - np.interp(y, truth.y_m, truth.delta_m)          # the free face's x
    colour = np.asarray(look.foam_colour, float)
    # the top, in strips across, up to the bevel
    fr = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    xs = fr[None, :] * (face - b)[:, None]
    top = np.stack([xs, np.broadcast_to(y[:, None], xs.shape), np.zeros_like(xs)], axis=-1)
    q = _grid_quads(top)
    m.add(q, colour * _texture(rng, len(q), 0.04), (0, 0, 1))
    # the rounded edge: a quarter round of radius b, in three facets
    ang = np.linspace(0.0, math.pi / 2, 4)
    ex = (face - b)[:, None] + b * np.sin(ang)[None, :]
    ez = np.broadcast_to(-b * (1 - np.cos(ang))[None, :], ex.shape)
    edge = np.stack([ex, np.broadcast_to(y[:, None], ex.shape), ez], axis=-1)
    q = _grid_quads(edge)
    m.add(q, colour * _texture(rng, len(q), 0.04), (1, 0, 1))
    # the free face, down to the rod's bottom
    zs = np.linspace(-b, -h, 4)
    fx = np.broadcast_to(face[:, None], (n, len(zs)))
    side = np.stack([fx, np.broadcast_to(y[:, None], fx.shape),
                     np.broadcast_to(zs[None, :], fx.shape)], axis=-1)
    q = _grid_quads(side)
    m.add(q, colour * _texture(rng, len(q), 0.04), (1, 0, 0))
    # the two ends
    for i, sgn in ((0, -1.0), (-1, 1.0)):
        x1 = face[i]
        q = np.array([[[0, y[i], 0], [x1, y[i], 0], [x1, y[i], -h], [0, y[i], -h]]])
        m.add(q, colour * 0.95, (0, sgn, 0))
    if look.pores:
        k = int(rig.rod_length_m * w * 4e4)              # about 4 per cm^2
        py = rng.uniform(y[0] + 0.001, y[-1] - 0.001, k)
        pf = rng.uniform(0.05, 0.92, k)
        pr = rng.uniform(0.00015, 0.0005, k)
        px = pf * (np.interp(py, y, face) - b)
        a = np.linspace(0, 2 * math.pi, 7)[:-1]
        # hexagons as two quads each, a hair above the top
        ring = np.stack([px[:, None] + pr[:, None] * np.cos(a), py[:, None] + pr[:, None]
                         * np.sin(a), np.full((k, 6), 2e-5)], axis=-1)
        quads = np.concatenate([ring[:, [0, 1, 2, 3]], ring[:, [3, 4, 5, 0]]])
        shade = rng.uniform(0.55, 0.8, (k, 1))
        m.add(quads, np.concatenate([colour * shade] * 2), (0, 0, 1), bias=-0.006)
    if look.glints:
        g = np.random.default_rng(look.seed + 500)
        gy = g.uniform(-0.4, 0.4, look.glints) * rig.rod_length_m
        gf = g.uniform(0.2, 0.8, look.glints)
        gr = g.uniform(0.0006, 0.0014, look.glints)
        gx = gf * (np.interp(gy, y, face) - b)
        a = np.linspace(0, 2 * math.pi, 13)[:-1]
        for scale, level, bias in ((1.8, 0.75, -0.007), (1.0, 1.0, -0.008)):
            r = scale * gr[:, None]
            ring = np.stack([gx[:, None] + r * np.cos(a), gy[:, None] + r * np.sin(a),
                             np.full((look.glints, 12), 3e-5)], axis=-1)
            # a 12-gon as five quads fanned from its first corner
            quads = np.concatenate([ring[:, [0, i, i + 1, i + 2]] for i in range(1, 11, 2)])
            m.add(quads, np.zeros(3), (0, 0, 1), shiny=level, bias=bias)


def _plate_mesh(rig: Rig, look: Look, rng: np.random.Generator, m: _Mesh):
    """The mounting plate behind the rod, flush with its top, and the bumper below it."""
    half = rig.rod_length_m / 2 + 0.12
    y = np.arange(-half, half + 1e-9, ROD_STEP_M * 4)
    x = np.array([-0.16, -0.08, -0.04, -0.02, -0.01, -0.004, 0.0])
    gx, gy = np.meshgrid(x, y)
    top = np.stack([gx, gy, np.zeros_like(gx)], axis=-1)
    q = _grid_quads(top)
    m.add(q, np.asarray(look.plate_colour, float) * _texture(rng, len(q), 0.08), (0, 0, 1))
    zs = np.linspace(0.0, -rig.rod_height_m - 0.004, 3)
    gy2, gz = np.meshgrid(y, zs, indexing="ij")
    front = np.stack([np.zeros_like(gy2), gy2, gz], axis=-1)
    m.add(_grid_quads(front), np.asarray(look.plate_colour, float) * 0.8, (1, 0, 0))


def _cylinder_mesh(rig: Rig, t: Cylinder, rng: np.random.Generator, m: _Mesh, z_top: float):
    a = t.yaw_rad + np.linspace(0, 2 * math.pi,
                                max(48, int(2 * math.pi * t.radius_m / OBJECT_TILE_M)) + 1)
    z = np.arange(-rig.floor_drop_m, z_top + 1e-9, OBJECT_TILE_M)
    if len(z) < 2:
        return
    ga, gz = np.meshgrid(a, z, indexing="ij")
    wall = np.stack([t.x_m + t.radius_m * np.cos(ga), t.y_m + t.radius_m * np.sin(ga), gz],
                    axis=-1)
    q = _grid_quads(wall)
    radial = q.mean(axis=1) - [t.x_m, t.y_m, 0.0]
    radial[:, 2] = 0.0
    m.add(q, np.asarray(t.colour, float) * _texture(rng, len(q), OBJECT_GRAIN), radial)
    if z_top >= t.height_m - rig.floor_drop_m - 1e-9:
        rr, aa = np.meshgrid(np.linspace(1e-3, t.radius_m, 6), a, indexing="ij")
        cap = np.stack([t.x_m + rr * np.cos(aa), t.y_m + rr * np.sin(aa),
                        np.full(rr.shape, z[-1])], axis=-1)
        q = _grid_quads(cap)
        m.add(q, np.asarray(t.colour, float) * _texture(rng, len(q), 0.1), (0, 0, 1))


def _block_mesh(rig: Rig, t: Block, rng: np.random.Generator, m: _Mesh, z_top: float):
    c = t.corners()
    z = np.arange(-rig.floor_drop_m, z_top + 1e-9, OBJECT_TILE_M)
    if len(z) < 2:
        return
    for a, b in zip(c, np.roll(c, -1, axis=0), strict=True):
        k = max(2, int(math.ceil(np.linalg.norm(b - a) / OBJECT_TILE_M)) + 1)
        s = np.linspace(0, 1, k)
        pts = a[None, :] + s[:, None] * (b - a)[None, :]
        gx, gz = np.meshgrid(pts[:, 0], z, indexing="ij")
        gy, _ = np.meshgrid(pts[:, 1], z, indexing="ij")
        q = _grid_quads(np.stack([gx, gy, gz], axis=-1))
        away = np.r_[0.5 * (a + b) - [t.x_m, t.y_m], 0.0]
        m.add(q, np.asarray(t.colour, float) * _texture(rng, len(q), OBJECT_GRAIN), away)
    if z_top >= t.height_m - rig.floor_drop_m - 1e-9:
        # the top in tiles of about a centimetre (a big quad near the camera would bend
        # through the lens past what straight edges can show)
        nu = max(2, int(math.ceil(t.depth_m / 0.01)) + 1)
        nv = max(2, int(math.ceil(t.width_m / 0.01)) + 1)
        u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
        pts = (c[0][None, None] + u[..., None] * (c[1] - c[0])[None, None]
               + v[..., None] * (c[3] - c[0])[None, None])
        top = np.concatenate([pts, np.full(u.shape + (1,), z[-1])], axis=-1)
        q = _grid_quads(top)
        m.add(q, np.asarray(t.colour, float) * _texture(rng, len(q), 0.1), (0, 0, 1))


def _normals(q: np.ndarray) -> np.ndarray:
    n = np.cross(q[:, 2] - q[:, 0], q[:, 3] - q[:, 1])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)


def _shade(rig: Rig, look: Look, centres: np.ndarray, normals: np.ndarray,
           colours: np.ndarray, shiny: np.ndarray) -> np.ndarray:
    light = np.asarray(look.light_dir, float)
    light /= np.linalg.norm(light)
    lit = np.clip(normals @ light, 0.0, None)
    gain = look.ambient + (1.0 - look.ambient) * lit
    out = colours * gain[:, None]
    # specular spots shine whatever the diffuse light
    return np.where(shiny[:, None] > 0, 255.0 * shiny[:, None], out)


#: a shadow's soft border (m): the penumbra of a lamp a metre up past an edge 5 cm above
PENUMBRA_M = 0.002


def _shadow_gain(look: Look, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The direct light's share at floor points (x, y) under the shadow band (1 outside,
    0 in the core, a smooth border)."""
    bx, by, heading, width = look.shadow
    d = np.abs(-(x - bx) * math.sin(heading) + (y - by) * math.cos(heading))
    return np.clip((d - width / 2) / PENUMBRA_M + 0.5, 0.0, 1.0).astype(np.float32)


def _plane_hit(rig: Rig, z: float, shift: tuple[float, float] = (0.0, 0.0)
               ) -> tuple[np.ndarray, np.ndarray]:
    """Where each pixel's ray meets the plane at height ``z`` (foam frame, m)."""
    rays = _floor_rays(rig)
    c = rig.centre
    t = (z - c[2]) / np.minimum(rays[..., 2], -1e-6)
    return c[0] + t * rays[..., 0] + shift[0], c[1] + t * rays[..., 1] + shift[1]


# --- the frame --------------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _view_radius(rig: Rig) -> float:
    """The largest undistorted normalised radius (tan of the angle off the axis) at the
    image's corners and edge midpoints."""
    w, h = rig.width - 1.0, rig.height - 1.0
    pts = np.array([[0, 0], [w, 0], [0, h], [w, h], [w / 2, 0], [w / 2, h], [0, h / 2],
                    [w, h / 2]], np.float64).reshape(-1, 1, 2)
    xy = _undistort(rig, pts)
    return float(np.hypot(xy[:, 0], xy[:, 1]).max())


def _undistort(rig: Rig, pts: np.ndarray) -> np.ndarray:
    """Pixels (n, 1, 2) to undistorted normalised image coordinates (n, 2)."""
    return cv2.undistortPointsIter(pts, rig.K(), np.asarray(rig.dist, float), None, None,
                                   (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40,
                                    1e-10)).reshape(-1, 2)


@functools.lru_cache(maxsize=8)
def _floor_rays(rig: Rig) -> np.ndarray:
    """Each pixel's viewing ray in the foam frame (h, w, 3), through the lens."""
    u, v = np.meshgrid(np.arange(rig.width, dtype=np.float64),
                       np.arange(rig.height, dtype=np.float64))
    pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    xy = _undistort(rig, pts)
    rays_cam = np.c_[xy, np.ones(len(xy))]
    return (rays_cam @ rig.R).reshape(rig.height, rig.width, 3).astype(np.float32)


def _floor(rig: Rig, look: Look) -> np.ndarray:
    """The floor as each pixel sees it (h, w, 3) float, lit, before the sensor (the
    frame's own parts of the look do not change it: one floor serves many frames)."""
    key = replace(look, seed=0, noise_sigma=0.0, blur_sigma_px=0.0, exposure=1.0,
                  foam_colour=(0, 0, 0), pores=False, glints=0)
    return _floor_cached(rig, key)


@functools.lru_cache(maxsize=4)
def _floor_cached(rig: Rig, look: Look) -> np.ndarray:
    x, y = _plane_hit(rig, -rig.floor_drop_m, look.floor_shift_m)
    base = np.asarray(look.floor_colour, np.float32)
    s = look.floor_scale_m
    if look.floor == "checker":
        on = (np.floor(x / s) + np.floor(y / s)) % 2
        val = 0.55 + 0.9 * on
    elif look.floor == "stripes":
        # stripes along x: they cross the rod's outer edge
        val = 0.55 + 0.9 * (np.floor(y / s) % 2)
    elif look.floor == "plain":
        val = np.ones_like(x)
    elif look.floor == "carpet":
        val = 1.0 + 0.22 * _carpet(x, y, look.floor_seed)
    else:
        raise ValueError(f"floor {look.floor!r}: must be carpet, plain, checker or stripes")
    light = np.asarray(look.light_dir, float)
    lit = look.ambient + (1 - look.ambient) * max(light[2], 0.0) / np.linalg.norm(light)
    gain = np.full(x.shape, lit, np.float32)
    if look.shadow is not None:
        # the occluder hangs over the rod: its shadow is fixed to the robot, not the floor
        xs, ys = _plane_hit(rig, -rig.floor_drop_m)
        gain = look.ambient + (lit - look.ambient) * _shadow_gain(look, xs, ys)
    return (val * gain).astype(np.float32)[..., None] * base[None, None, :]


def _carpet(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """A carpet's mottle in [-1, 1]: three octaves of value noise fixed to the floor."""
    out = np.zeros(x.shape, np.float32)
    for cell, amp, k in ((0.02, 0.5, 0), (0.006, 0.3, 1), (0.0015, 0.2, 2)):
        g = np.random.default_rng(1000 + 17 * seed + k).uniform(-1, 1, (256, 256))
        gi = np.floor(x / cell).astype(np.int64)
        gj = np.floor(y / cell).astype(np.int64)
        fx = (x / cell - gi).astype(np.float32)
        fy = (y / cell - gj).astype(np.float32)
        fx = fx * fx * (3 - 2 * fx)
        fy = fy * fy * (3 - 2 * fy)
        a, b = gi & 255, gj & 255
        a1, b1 = (gi + 1) & 255, (gj + 1) & 255
        v = (g[a, b] * (1 - fx) * (1 - fy) + g[a1, b] * fx * (1 - fy)
             + g[a, b1] * (1 - fx) * fy + g[a1, b1] * fx * fy)
        out += amp * v.astype(np.float32)
    return out


@functools.lru_cache(maxsize=4)
def _vignette(w: int, h: int, amount: float) -> np.ndarray:
    """The lens's fall-off of brightness towards the corners (h, w)."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / ((w / 2) ** 2 + (h / 2) ** 2)
    return 1.0 - amount * r2


def render(rig: Rig, things: tuple[Thing, ...] = (), look: Look = Look()
           ) -> tuple[np.ndarray, Truth]:
    """One camera frame (h, w, 3) uint8 BGR of the rod with ``things`` pressing it, and
    its truth."""
    rng = np.random.default_rng(look.seed)
    truth = indentation(rig, things)
    mesh = _Mesh()
    _plate_mesh(rig, look, np.random.default_rng(7), mesh)
    # the rod's texture is its own: the same pores and grain in every frame
    _rod_mesh(rig, look, truth, np.random.default_rng(11), mesh)
    z_top = rig.cam_height_m - 0.04           # what rises higher is out of view
    for i, t in enumerate(things):
        trng = np.random.default_rng(100 + i)
        top = min(t.height_m - rig.floor_drop_m, z_top)
        (_cylinder_mesh if isinstance(t, Cylinder) else _block_mesh)(rig, t, trng, mesh, top)
    q = np.concatenate(mesh.quads)
    colours = np.concatenate(mesh.colours)
    shiny = np.concatenate(mesh.shiny)
    bias = np.concatenate(mesh.bias)
    centres = q.mean(axis=1)
    normals = _normals(q)
    to_cam = rig.centre[None, :] - centres
    facing = np.einsum("ij,ij->i", normals, to_cam) > 0
    cam_pts = (q.reshape(-1, 3) - rig.centre) @ rig.R.T
    # only what the lens can take: in front of the camera, and inside a cone a little
    # wider than the image (far outside it a distortion polynomial folds back)
    z = cam_pts[:, 2]
    r = np.hypot(cam_pts[:, 0], cam_pts[:, 1]) / np.maximum(z, 1e-9)
    ok = (z > 0.02) & (r < 1.25 * _view_radius(rig))
    keep = facing & ok.reshape(-1, 4).all(axis=1)
    q, colours, shiny, bias, centres, normals = (a[keep] for a in
                                                 (q, colours, shiny, bias, centres, normals))
    shade = _shade(rig, look, centres, normals, colours, shiny) * look.exposure
    S = SUPERSAMPLE
    rvec, _ = cv2.Rodrigues(rig.R)
    uv, _ = cv2.projectPoints(q.reshape(-1, 1, 3), rvec, rig.P0, rig.K(S),
                              np.asarray(rig.dist, float))
    uv = uv.reshape(-1, 4, 2)
    order = np.argsort(-(np.linalg.norm(centres - rig.centre, axis=1) + bias))
    big = np.zeros((rig.height * S, rig.width * S, 3), np.uint8)
    cover = np.zeros((rig.height * S, rig.width * S), np.uint8)
    lim = 4.0 * max(rig.width, rig.height) * S
    fixed = np.round(np.clip(uv, -lim, lim) * 8).astype(np.int32)     # 3 fractional bits
    cols = np.clip(shade, 0, 255)
    for i in order:
        poly = fixed[i]
        cv2.fillConvexPoly(big, poly, cols[i].tolist(), cv2.LINE_8, 3)
        cv2.fillConvexPoly(cover, poly, 255, cv2.LINE_8, 3)
    small = cv2.resize(big, (rig.width, rig.height), interpolation=cv2.INTER_AREA)
    cov = cv2.resize(cover, (rig.width, rig.height), interpolation=cv2.INTER_AREA)
    floor = _floor(rig, look) * look.exposure
    a = cov.astype(np.float32)[..., None] / 255.0
    mesh = small.astype(np.float32)
    if look.shadow is not None:
        # on the rod and the plate (their top plane; objects' walls near it) the direct
        # light's share: the lit colour is ambient + diffuse, the shadowed ambient alone
        share = _shadow_gain(look, *_plane_hit(rig, 0.0))
        keep = look.ambient / (look.ambient + (1 - look.ambient) * 0.9)
        mesh *= (keep + (1 - keep) * share)[..., None]
    # the mesh was filled on black: its averaged colour is already weighted by coverage
    img = mesh + (1.0 - a) * floor
    if look.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), look.blur_sigma_px)
    if look.vignette:
        img *= _vignette(rig.width, rig.height, look.vignette)[..., None]
    if look.noise_sigma:
        # read noise plus shot noise (brighter pixels scatter more)
        sig = look.noise_sigma * np.sqrt(0.5 + img / 255.0)
        img += rng.standard_normal(img.shape, dtype=np.float32) * sig
    return np.clip(img + 0.5, 0, 255).astype(np.uint8), truth

"""The foam sensor's robustness matrix: conditions x force RMS, worst error, spurious
and missed contacts, contacts on idle frames; on two renderers that share no drawing
code, the project's (:mod:`sim.foam_camera`) and the mesh renderer
(:mod:`sim.mesh_camera`, its own camera, lens, rod and foam curve).

Each condition renders an idle frame for the tracker's start, idle frames that must read
no contact, and contacts from 0.5 to 7 N of a 4 cm cylinder and a 4 cm plate (a face
wider than the rod, or two objects, where the condition says so). Conditions of the
camera's own making (compression, motion blur) are applied to every rendered frame, idle
ones too, as a real camera would. The targets (``Row.ok``): an idle frame gives no
contact, force RMS <= 0.2 N over 0.5-7 N, the worst error on contacts of 1 N or more
<= 20 %, no spurious contact; a missed contact counts in the RMS with its whole force.
"""

from __future__ import annotations

import functools
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import cv2
import numpy as np

from robot_app.config import DEFAULT_CAMERA, DEFAULT_FOAM
from robot_app.perception.camera import Camera, load_camera, look_down_camera
from robot_app.perception.foam import Foam, load_foam
from robot_app.perception.snake import FoamTracker
from sim import mesh_camera as mc
from sim.foam_camera import FOAM_BGR, Scene, SceneObject, render
from sim.foam_objects import cylinder, depth_for_force, large_plate, small_plate

#: a cheap camera's pixel noise (gray levels per channel) and the foam's fuzzy edge on the
#: project's renderer: about 85 um of static point noise (the paper has about 70 um)
NOISE = {"noise_sigma": 6.0, "edge_jitter_m": 1e-4}
FORCES_N = (0.5, 1.0, 2.0, 3.0, 5.0, 7.0)
IDLE_FRAMES = 3
RMS_TARGET_N, WORST_TARGET = 0.2, 0.20
RENDERERS = ("project", "mesh")


def gray_of(bgr: tuple[int, int, int]) -> int:
    """A colour's gray level (ITU-R 601 weights)."""
    b, g, r = bgr
    return int(round(0.114 * b + 0.587 * g + 0.299 * r))


def jpeg(quality: int) -> Callable[[np.ndarray, int], np.ndarray]:
    """MJPG: each frame through JPEG at ``quality``."""
    def post(img: np.ndarray, _seed: int) -> np.ndarray:
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, quality])
        return cv2.imdecode(buf, cv2.IMREAD_COLOR)
    return post


def motion_blur(px: int) -> Callable[[np.ndarray, int], np.ndarray]:
    """A box blur ``px`` long along the image's rows (the robot turning)."""
    kernel = np.full((1, px), 1.0 / px, np.float32)
    return lambda img, _seed: cv2.filter2D(img, -1, kernel)


def shadow(img: np.ndarray, _seed: int) -> np.ndarray:
    """A soft-edged shadow band, half as bright, crossing the rod's middle obliquely."""
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    d = (xx - 0.45 * w) * 0.9 + (yy - 0.5 * h) * 0.45      # distance to the band's axis
    gain = 1.0 - 0.5 * np.clip(1.0 - (np.abs(d) - 0.06 * w) / (0.01 * w), 0.0, 1.0)
    return np.clip(img * gain[..., None], 0, 255).astype(np.uint8)


def specular(cam: Camera, f: Foam) -> Callable[[np.ndarray, int], np.ndarray]:
    """A few saturated highlights on the foam's top (a lamp's reflections)."""
    def post(img: np.ndarray, seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        out = img.copy()
        s = rng.uniform(-0.4, 0.4, 5) * f.length_m
        inner, n = f.inner_curve(s)
        pts = cam.plane_to_pixel(inner + (0.35 * f.width_m) * n)
        for (u, v), r in zip(pts, rng.uniform(3.0, 7.0, len(pts)), strict=True):
            cv2.circle(out, (int(u), int(v)), int(r), (255, 255, 255), -1, cv2.LINE_AA)
        return cv2.GaussianBlur(out, (0, 0), 0.8)
    return post


@dataclass
class Condition:
    """One cell row of the matrix: for the project's renderer Scene fields and another
    camera; for the mesh renderer Look and Rig fields; for both a camera effect and the
    objects ("single": a cylinder, then a plate; "wide plate"; "two")."""

    scene: dict = field(default_factory=dict)
    cam: Camera | None = None
    look: dict = field(default_factory=dict)
    rig: dict = field(default_factory=dict)
    post: Callable[[np.ndarray, int], np.ndarray] | None = None
    objects: str = "single"
    #: where along the rod the contact is (m): one the camera sees in every condition
    y_m: float = 0.0


def conditions(renderer: str) -> dict[str, Condition]:
    """The matrix's conditions, each made the renderer's own way."""
    if renderer == "project":
        return _project_conditions()
    if renderer == "mesh":
        return _mesh_conditions()
    raise ValueError(f"renderer {renderer!r}: must be one of {', '.join(RENDERERS)}")


def rig_overrides(items: list[str]) -> dict:
    """``NAME=VALUE`` items as overrides of the mesh renderer's rig (:class:`mc.Rig`),
    each value parsed as the field's type (a tuple as comma-separated numbers); a
    ValueError names the item and the rule."""
    kinds = {f.name: f.type for f in fields(mc.Rig)}
    out: dict = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or name not in kinds:
            raise ValueError(f"rig override {item!r}: must be NAME=VALUE with NAME one of "
                             f"{', '.join(kinds)}")
        kind = str(kinds[name])
        try:
            if kind.startswith("tuple"):
                out[name] = tuple(float(v) for v in value.split(","))
            else:
                out[name] = int(value) if kind == "int" else float(value)
        except ValueError:
            raise ValueError(f"rig override {item!r}: {value!r} is not a {kind}") from None
    return out


def on_rig(conds: dict[str, Condition], rig: dict) -> dict[str, Condition]:
    """The mesh renderer's conditions on a rig changed by ``rig`` (field overrides)."""
    return {k: replace(c, rig={**c.rig, **rig}) for k, c in conds.items()}


def _project_conditions() -> dict[str, Condition]:
    base = load_camera(DEFAULT_CAMERA)
    foam_gray = gray_of(FOAM_BGR)
    return {
        "baseline": Condition(),
        "white foam": Condition({"foam_colour": (235, 235, 235)}),
        "gray foam": Condition({"foam_colour": (128, 128, 128)}),
        "blue foam": Condition({"foam_colour": (200, 110, 40)}),
        "black foam": Condition({"foam_colour": (35, 35, 35)}),
        "floor gray = foam gray": Condition({"floor_colour": (foam_gray,) * 3}),
        "checker floor, 1 cm": Condition({"floor_texture": "checker",
                                          "floor_texture_scale_m": 0.01}),
        "striped floor, 5 mm": Condition({"floor_texture": "stripes",
                                          "floor_texture_scale_m": 0.005}),
        "shadow across the rod": Condition(post=shadow),
        "specular spots": Condition(post=specular(base, load_foam(DEFAULT_FOAM))),
        "MJPG q50": Condition(post=jpeg(50)),
        "MJPG q90": Condition(post=jpeg(90)),
        "motion blur 5 px": Condition(post=motion_blur(5)),
        "exposure +40 %": Condition({"brightness": 1.4}),
        "exposure -40 %": Condition({"brightness": 0.6}),
        "strong barrel distortion": Condition(cam=look_down_camera(
            width=1280, height=720, hfov_deg=90, dist=(-0.25, 0.07, 0.0, 0.0, -0.008))),
        "camera 70 deg from the plate": Condition(cam=look_down_camera(tilt_deg=20.0)),
        "camera 45 deg from the plate": Condition(cam=look_down_camera(
            tilt_deg=45.0, height_m=0.16, rod_row=0.8)),
        "camera 20 deg from the plate": Condition(cam=look_down_camera(
            tilt_deg=70.0, height_m=0.08, rod_row=0.9)),
        "rod partly out of the image": Condition(cam=replace(base, K=base.K + np.array(
            [[0, 0, -0.22 * base.width], [0, 0, 0], [0, 0, 0]])), y_m=0.05),
        "flat face wider than the rod": Condition(objects="wide plate"),
        "two objects at once": Condition(objects="two"),
    }


def _mesh_conditions() -> dict[str, Condition]:
    foam_gray = gray_of(mc.Look().foam_colour)
    return {
        "baseline": Condition(),
        "white foam": Condition(look={"foam_colour": (232, 236, 238)}),
        "gray foam": Condition(look={"foam_colour": (125, 125, 125)}),
        "blue foam": Condition(look={"foam_colour": (190, 100, 35)}),
        "black foam": Condition(look={"foam_colour": (38, 36, 36)}),
        "foam without pores": Condition(look={"pores": False}),
        "floor gray = foam gray": Condition(look={"floor": "plain",
                                                  "floor_colour": (foam_gray,) * 3}),
        "checker floor, 1 cm": Condition(look={"floor": "checker", "floor_scale_m": 0.01}),
        "striped floor, 5 mm": Condition(look={"floor": "stripes", "floor_scale_m": 0.005}),
        "shadow across the rod": Condition(look={"shadow": (0.012, 0.03, 0.9, 0.04)}),
        "specular spots": Condition(look={"glints": 6}),
        "MJPG q50": Condition(post=jpeg(50)),
        "MJPG q90": Condition(post=jpeg(90)),
        "motion blur 5 px": Condition(post=motion_blur(5)),
        "exposure +40 %": Condition(look={"exposure": 1.4}),
        "exposure -40 %": Condition(look={"exposure": 0.6}),
        "strong barrel distortion": Condition(rig={"hfov_deg": 96.0, "dist": (
            -0.28, 0.08, 0.0, 0.0, -0.01)}),
        "camera 70 deg from the plate": Condition(rig={"pitch_deg": 20.0}),
        "camera 45 deg from the plate": Condition(rig={
            "pitch_deg": 45.0, "cam_height_m": 0.12, "cam_back_m": 0.11}),
        "camera 20 deg from the plate": Condition(rig={
            "pitch_deg": 70.0, "cam_height_m": 0.06, "cam_back_m": 0.16}),
        # the rod's left end out of view; the contact where a tall object pressing in
        # hides none of the dent (seen from aside it hides some: README, "Limits")
        "rod partly out of the image": Condition(rig={"principal_offset_px": (-300.0, 0.0)}),
        "flat face wider than the rod": Condition(objects="wide plate"),
        "two objects at once": Condition(objects="two"),
    }


@dataclass
class Row:
    name: str
    renderer: str = "project"
    rms_n: float = math.nan
    worst: float = math.nan
    spurious: int = 0
    missed: int = 0
    idle_contacts: int = 0
    frames: int = 0
    error: str = ""

    @property
    def ok(self) -> bool:
        # a missed contact counts through the force RMS (its whole force is the error)
        return (not self.error and self.idle_contacts == 0 and self.spurious == 0
                and self.rms_n <= RMS_TARGET_N and self.worst <= WORST_TARGET)


# a contact shot: the frame and the true regions as (y1, y2, force N, force N in view),
# the last given a rod's stretches out of view [(s1, s2), ...] (m)
Shot = tuple[np.ndarray, list[tuple[float, float, float, Callable[[list], float]]]]


class _Project:
    """The project's renderer under one condition."""

    def __init__(self, cond: Condition) -> None:
        self.cond = cond
        self.cam = cond.cam or load_camera(DEFAULT_CAMERA)
        self.foam = load_foam(DEFAULT_FOAM)

    def shot(self, seed: int, kind: str | None = None, force_n: float = 0.0) -> Shot:
        objs = _project_objects(self.foam, kind, force_n, self.cond.y_m) if kind else ()
        img, truth = render(self.cam, self.foam, Scene(objects=objs, seed=seed,
                                                       **{**NOISE, **self.cond.scene}))
        # its conditions keep every contact in view
        return img, [(r["s1_m"], r["s2_m"], r["force_n"], lambda _u, f=r["force_n"]: f)
                     for r in truth.regions]


def _project_objects(f: Foam, kind: str, force_n: float, y_m: float
                     ) -> tuple[SceneObject, ...]:
    if kind == "wide plate":
        d = depth_for_force(f, lambda x: large_plate(f, x), force_n)
        return (SceneObject("plate", large_plate(f, d)),)
    if kind == "two":
        # each takes half the force, one either side of the middle
        da = depth_for_force(f, lambda x: cylinder(f, x, -0.06, 0.04), force_n / 2)
        db = depth_for_force(f, lambda x: small_plate(f, x, 0.07, 0.04), force_n / 2)
        return (SceneObject("bin", cylinder(f, da, -0.06, 0.04)),
                SceneObject("box", small_plate(f, db, 0.07, 0.04)))
    if kind == "cylinder":
        d = depth_for_force(f, lambda x: cylinder(f, x, y_m, 0.04), force_n)
        return (SceneObject("bin", cylinder(f, d, y_m, 0.04)),)
    d = depth_for_force(f, lambda x: small_plate(f, x, y_m, 0.04), force_n)
    return (SceneObject("box", small_plate(f, d, y_m, 0.04)),)


class _Mesh:
    """The mesh renderer under one condition; the tracker reads the rig's own camera
    and foam files, as a user's would."""

    def __init__(self, cond: Condition) -> None:
        self.cond = cond
        self.rig = replace(mc.Rig(), **cond.rig)
        self.cam, self.foam = _rig_files(self.rig)

    def shot(self, seed: int, kind: str | None = None, force_n: float = 0.0) -> Shot:
        things = mesh_objects(self.rig, kind, force_n, self.cond.y_m) if kind else ()
        img, truth = mc.render(self.rig, things, replace(mc.Look(seed=seed),
                                                         **self.cond.look))
        return img, [(r["y1_m"], r["y2_m"], r["force_n"],
                      functools.partial(_force_in_view, self.rig, truth, r))
                     for r in truth.regions]


def _force_in_view(rig: mc.Rig, truth: mc.Truth, region: dict,
                   unseen: list[tuple[float, float]]) -> float:
    """A region's true force (N) on the stretches of the rod the camera sees: a flat
    face wider than a wide lens's view presses parts the tracker marks unseen."""
    y = truth.y_m
    keep = (y >= region["y1_m"]) & (y <= region["y2_m"])
    for a, b in unseen:
        keep &= (y < a) | (y > b)
    p = np.where(keep, rig.pressure(truth.delta_m / rig.rod_width_m), 0.0)
    return rig.rod_height_m * float(np.trapezoid(p, y))


@functools.lru_cache(maxsize=32)
def _rig_files(rig: mc.Rig) -> tuple[Camera, Foam]:
    with tempfile.TemporaryDirectory() as tmp:
        cp, fp = rig.write_calibration(tmp)
        return load_camera(cp), load_foam(fp)


def place(rig: mc.Rig, make: Callable[[float], mc.Thing], force_n: float) -> mc.Thing:
    """``make(depth)`` at the depth (m) where the rod takes ``force_n``."""
    return make(mc.depth_for_force(rig, make, force_n, rig.strain_max * rig.rod_width_m))


def mesh_objects(rig: mc.Rig, kind: str, force_n: float, y_m: float = 0.0
                 ) -> tuple[mc.Thing, ...]:
    """The matrix's objects for the mesh renderer, pressing with ``force_n`` in all."""
    w = rig.rod_width_m

    def cyl(y: float):
        return lambda d: mc.Cylinder(w - d + 0.02, y, 0.02, 0.3, (70, 150, 90), "bin")

    def box(y: float, width: float = 0.04, name: str = "box"):
        return lambda d: mc.Block(w - d + 0.015, y, 0.03, width, 0.3, 0.0, (150, 120, 80),
                                  name)
    if kind == "cylinder":
        return (place(rig, cyl(y_m), force_n),)
    if kind == "plate":
        return (place(rig, box(y_m), force_n),)
    if kind == "wide plate":
        return (place(rig, box(0.0, 0.6, "plate"), force_n),)
    if kind == "two":
        return (place(rig, cyl(-0.06), force_n / 2), place(rig, box(0.07), force_n / 2))
    raise ValueError(f"objects {kind!r}")


def _overlaps(c, region: tuple[float, float, float]) -> bool:
    return c.s1_m <= region[1] and c.s2_m >= region[0]


def measure(name: str, cond: Condition, renderer: str = "project",
            forces: tuple[float, ...] = FORCES_N, idle_frames: int = IDLE_FRAMES) -> Row:
    """One row of the matrix: the tracker started on an idle frame, then
    ``idle_frames`` idle frames, then the contacts."""
    row = Row(name, renderer)
    try:
        src = _Project(cond) if renderer == "project" else _Mesh(cond)

        def shot(seed: int, kind: str | None = None, force_n: float = 0.0) -> Shot:
            img, regions = src.shot(seed, kind, force_n)
            return (cond.post(img, seed) if cond.post else img), regions

        tr = FoamTracker(src.cam, src.foam)
        tr.initialise(shot(1)[0])
        for k in range(idle_frames):
            row.idle_contacts += len(tr.track(shot(100 + k)[0]).contacts)
            row.frames += 1
        kinds = ["cylinder", "plate"] if cond.objects == "single" else [cond.objects]
        errs, rel = [], []
        for kind in kinds:
            for i, force in enumerate(forces):
                seed = 200 + 10 * i + len(kind)
                img, regions = shot(seed, kind, force)
                m = tr.track(img)
                row.frames += 1
                # what the camera sees of each: the tracker marks the rest unseen
                in_view = [r[3](m.unseen) for r in regions]
                true_n = sum(in_view)
                got_n = sum(c.force_n for c in m.contacts)
                errs.append(got_n - true_n)
                if true_n >= 1.0:
                    rel.append(abs(got_n - true_n) / true_n)
                row.spurious += sum(not any(_overlaps(c, r) for r in regions)
                                    for c in m.contacts)
                row.missed += sum(not any(_overlaps(c, r) for c in m.contacts)
                                  for r, f in zip(regions, in_view, strict=True) if f > 0.0)
        row.rms_n = float(np.sqrt(np.mean(np.square(errs))))
        row.worst = float(max(rel)) if rel else math.nan
    except Exception as exc:            # a condition the tracker refuses is a finding too
        row.error = f"{type(exc).__name__}: {exc}"
    return row


def figure(rows: list[Row], path: str | Path) -> None:
    """The matrix as a PNG: a line per condition, a cell per renderer with its RMS,
    worst error and counts, green where every target is met, red where not."""
    names = list(dict.fromkeys(r.name for r in rows))
    rends = list(dict.fromkeys(r.renderer for r in rows))
    cell = {(r.name, r.renderer): r for r in rows}
    lw, cw, rh, top = 300, 330, 26, 56
    img = np.full((top + rh * len(names) + 10, lw + cw * len(rends) + 10, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(img, f"foam sensor robustness: RMS <= {RMS_TARGET_N} N, worst >= 1 N <= "
                f"{WORST_TARGET:.0%}, no spurious, idle reads nothing (s spurious, m missed, "
                f"i idle contacts)", (8, 18), font,
                0.45, (0, 0, 0), 1, cv2.LINE_AA)
    for k, rd in enumerate(rends):
        cv2.putText(img, f"{rd} renderer", (lw + k * cw + 8, 44), font, 0.5, (0, 0, 0), 1,
                    cv2.LINE_AA)
    for i, name in enumerate(names):
        y = top + i * rh
        cv2.putText(img, name, (8, y + 18), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for k, rd in enumerate(rends):
            r = cell.get((name, rd))
            if r is None:
                continue
            x = lw + k * cw
            colour = (200, 235, 200) if r.ok else (200, 200, 245)
            cv2.rectangle(img, (x, y + 2), (x + cw - 6, y + rh - 2), colour, -1)
            text = (f"refused: {r.error[:30]}" if r.error else
                    f"RMS {r.rms_n:.3f} N  worst {r.worst:.1%}  s{r.spurious} m{r.missed} "
                    f"i{r.idle_contacts}")
            cv2.putText(img, text, (x + 6, y + 18), font, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.imwrite(str(path), img)

"""The foam sensor's robustness matrix: condition x force RMS, worst error, spurious and
missed contacts. Run: python bench/robustness.py [--quick]

Each condition renders, with the project's renderer (``sim/foam_camera.py``), an idle
frame for the tracker's start, idle frames that must read no contact, and contacts from
0.5 to 7 N of a 4 cm cylinder and a 4 cm plate (a plate wider than the rod, or two
objects, where the condition says so). Conditions of the camera's own making
(compression, blur, shadow, specular spots) are applied to the rendered frames, idle ones
too, as a real camera would. The targets: an idle frame gives no contact, force RMS
<= 0.2 N over 0.5-7 N, the worst error on contacts of 1 N or more <= 20 %, no spurious
contact. Prints figures, never asserts.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.perception.camera import Camera, look_down_camera  # noqa: E402
from robot_app.perception.snake import FoamTracker  # noqa: E402
from sim.foam_camera import FOAM_BGR, Scene, SceneObject, render  # noqa: E402
from sim.foam_objects import cylinder, depth_for_force, large_plate, small_plate  # noqa: E402
from tests.sensor_helpers import NOISE, camera, foam  # noqa: E402

FORCES_N = (0.5, 1.0, 2.0, 3.0, 5.0, 7.0)
IDLE_FRAMES = 3
RMS_TARGET_N, WORST_TARGET = 0.2, 0.20


def _gray_of(bgr: tuple[int, int, int]) -> int:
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


def specular(cam: Camera) -> Callable[[np.ndarray, int], np.ndarray]:
    """A few saturated highlights on the foam's top (a lamp's reflections)."""
    f = foam()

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
    scene: dict = field(default_factory=dict)       # Scene fields
    cam: Camera | None = None                         # another camera (and calibration)
    post: Callable[[np.ndarray, int], np.ndarray] | None = None
    objects: str = "single"                           # "single", "wide plate", "two"


def conditions() -> dict[str, Condition]:
    base = camera()
    foam_gray = _gray_of(FOAM_BGR)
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
        "specular spots": Condition(post=specular(base)),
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
            [[0, 0, -0.22 * base.width], [0, 0, 0], [0, 0, 0]]))),
        "flat face wider than the rod": Condition(objects="wide plate"),
        "two objects at once": Condition(objects="two"),
    }


@dataclass
class Row:
    name: str
    rms_n: float = math.nan
    worst: float = math.nan
    spurious: int = 0
    missed: int = 0
    idle_contacts: int = 0
    frames: int = 0
    error: str = ""

    @property
    def ok(self) -> bool:
        return (not self.error and self.idle_contacts == 0 and self.spurious == 0
                and self.missed == 0 and self.rms_n <= RMS_TARGET_N
                and self.worst <= WORST_TARGET)


def _objects(kind: str, force_n: float, y_m: float) -> tuple[SceneObject, ...]:
    f = foam()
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


def _overlaps(c, region: dict) -> bool:
    return c.s1_m <= region["s2_m"] and c.s2_m >= region["s1_m"]


def measure(name: str, cond: Condition, forces=FORCES_N) -> Row:
    row = Row(name)
    cam = cond.cam or camera()
    f = foam()
    # the contact's place along the rod: one the camera sees in every condition (a rod
    # partly out of the image keeps its left part in view)
    y_m = 0.05 if name == "rod partly out of the image" else 0.0

    def shot(scene: Scene, seed: int):
        img, truth = render(cam, f, scene)
        return (cond.post(img, seed) if cond.post else img), truth

    def scene(seed: int, objects=()) -> Scene:
        return Scene(objects=objects, seed=seed, **{**NOISE, **cond.scene})

    try:
        tr = FoamTracker(cam, f)
        tr.initialise(shot(scene(1), 1)[0])
        for k in range(IDLE_FRAMES):
            row.idle_contacts += len(tr.track(shot(scene(100 + k), 100 + k)[0]).contacts)
            row.frames += 1
        kinds = ["cylinder", "plate"] if cond.objects == "single" else [cond.objects]
        errs, rel = [], []
        for kind in kinds:
            for i, force in enumerate(forces):
                seed = 200 + 10 * i + len(kind)
                img, truth = shot(scene(seed, _objects(kind, force, y_m)), seed)
                m = tr.track(img)
                row.frames += 1
                true_n = sum(r["force_n"] for r in truth.regions)
                got_n = sum(c.force_n for c in m.contacts)
                errs.append(got_n - true_n)
                if true_n >= 1.0:
                    rel.append(abs(got_n - true_n) / true_n)
                row.spurious += sum(not any(_overlaps(c, r) for r in truth.regions)
                                    for c in m.contacts)
                row.missed += sum(not any(_overlaps(c, r) for c in m.contacts)
                                  for r in truth.regions)
        row.rms_n = float(np.sqrt(np.mean(np.square(errs))))
        row.worst = float(max(rel)) if rel else math.nan
    except Exception as exc:            # a condition the tracker refuses is a finding too
        row.error = f"{type(exc).__name__}: {exc}"
    return row


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="three forces instead of six")
    ap.add_argument("--only", help="conditions whose name contains this")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    forces = (0.5, 2.0, 7.0) if a.quick else FORCES_N
    conds = {k: v for k, v in conditions().items() if not a.only or a.only in k}
    print(f"foam sensor robustness, the project's renderer; forces {forces} N; targets: "
          f"idle no contact, RMS <= {RMS_TARGET_N} N, worst (>= 1 N) <= "
          f"{WORST_TARGET:.0%}, no spurious contact")
    print(f"  {'condition':32s} {'RMS N':>7s} {'worst':>7s} {'spur.':>5s} {'missed':>6s} "
          f"{'idle':>4s}  verdict")
    t0 = time.perf_counter()
    passed = 0
    for i, (name, cond) in enumerate(conds.items(), 1):
        r = measure(name, cond, forces)
        passed += r.ok
        if r.error:
            print(f"  {name:32s} refused: {r.error[:90]}")
        else:
            print(f"  {name:32s} {r.rms_n:7.3f} {r.worst:7.1%} {r.spurious:5d} {r.missed:6d} "
                  f"{r.idle_contacts:4d}  {'ok' if r.ok else 'MISSED'}", flush=True)
        print(f"    ({i}/{len(conds)}, {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    print(f"  conditions meeting every target: {passed} of {len(conds)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

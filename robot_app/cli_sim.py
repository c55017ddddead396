"""``robot-app sim`` and ``robot-app sim-probe``: the simulator from the command line.

``sim SCENE --drive "V W SECONDS; ..."`` drives the simulated robot by script and writes
its camera frames (frames/), its laser scans (scans.csv: t_s, the odometry pose, then the
682 ranges in m, empty for no return) and a top-down picture of the run (topdown.png).

``sim-probe SCENE OBJECT_ID`` drives straight at an object, pushes it until a stop
condition (densification, the push capability, farther than the rod's width past
contact), waits, backs off, and writes a probe recording (the folder ``robot-app tag``
replays, :mod:`robot_app.perception.probe`) with the physics' own values beside it
(true_tag.json).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pymunk

from drivers.interfaces import Pose2D
from robot_app.errors import RobotAppError
from robot_app.perception.camera import load_camera
from robot_app.perception.foam import load_foam
from robot_app.planning.mapio import load_map
from robot_app.render import write_png
from sim.foam_camera import Scene
from sim.provider import SimDrivers
from sim.sim_drivers import SimClock
from sim.sim_scene import SimScene, load_sim_scene
from sim.world import RobotSpec, World

CONTROL_S = 0.02            # the loop: commands at 50 Hz (the base's feedback rate)
#: the longest simulated run a --drive script may ask for (s): an hour's frames and scans
#: at the default rates are some GB already
MAX_DRIVE_S = 3600.0


def parse_drive(text: str) -> list[tuple[float, float, float]]:
    """``"V W SECONDS; ..."`` -> [(v m/s, omega rad/s, seconds)], errors naming the part."""
    out = []
    for i, part in enumerate(p for p in text.split(";") if p.strip()):
        f = part.split()
        try:
            v, w, secs = (float(x) for x in f)
        except ValueError:
            raise RobotAppError(f"--drive part {i + 1} {part.strip()!r}: must be three "
                                f"numbers V (m/s) W (rad/s) SECONDS") from None
        if not all(math.isfinite(x) for x in (v, w, secs)) or secs <= 0:
            raise RobotAppError(f"--drive part {i + 1} {part.strip()!r}: SECONDS must be "
                                f"above 0 and all finite")
        out.append((v, w, secs))
    if not out:
        raise RobotAppError("--drive: no segments (\"V W SECONDS; ...\")")
    total = sum(secs for _, _, secs in out)
    if total > MAX_DRIVE_S:
        raise RobotAppError(f"--drive: {total:g} s in all: at most {MAX_DRIVE_S:g} s of "
                            f"simulated time a run (its frames and scans are written)")
    return out


BUTTONS = ("B0", "B1", "B2")
PRESS_S = 0.2                   # how long an injected button press holds


def parse_presses(items: list[str]) -> list[tuple[str, float]]:
    """``--press NAME@SECONDS`` items: which of the base's buttons, pressed when (s)."""
    out = []
    for item in items:
        name, _, at = item.partition("@")
        try:
            t = float(at)
        except ValueError:
            t = float("nan")
        if name not in BUTTONS or not math.isfinite(t) or t < 0:
            raise RobotAppError(f"--press {item!r}: must be NAME@SECONDS with NAME one of "
                                f"{', '.join(BUTTONS)} and SECONDS at least 0")
        out.append((name, t))
    return out


def build(scene: SimScene, cfg, camera_path: str | None, seed: int, fps: float,
          start: Pose2D | None = None):
    """World, base, laser and camera of a scene, not yet open (the robot's radius and the
    drivers' sections from the configuration, the camera's rate from ``fps``, no camera
    when it is 0; the camera and foam files from the command line or the defaults)."""
    from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM
    foam = load_foam(DEFAULT_FOAM)
    world = World(foam, scene.objects, scene.walls,
                  RobotSpec(radius_m=cfg.robot.radius_m, rod_offset_m=cfg.robot.radius_m),
                  start or scene.start, drops=scene.drops)
    if scene.map_path is not None:
        world.add_map_walls(load_map(scene.map_path))
    sims = SimDrivers(world, load_camera(camera_path or DEFAULT_CAMERA), scene.looks,
                      seed=seed, fps=fps if fps > 0 else cfg.camera.fps,
                      scene=Scene(noise_sigma=4.0))
    cam = sims.camera(replace(cfg.camera, fps=fps)) if fps > 0 else None
    return world, sims.base(cfg.base), sims.laser(cfg.laser), cam


def topdown(world: World, path: list[Pose2D], scale_px_m: float = 100.0) -> np.ndarray:
    """A picture of the walls, the objects where they ended and the robot's path."""
    pts = [(p.x, p.y) for p in path] + [tuple(q) for d in world.drops for q in d]
    for sh in world.space.shapes:
        bb = sh.bb
        pts += [(bb.left, bb.bottom), (bb.right, bb.top)]
    a = np.array(pts)
    lo, hi = a.min(axis=0) - 0.3, a.max(axis=0) + 0.3
    w, h = (np.ceil((hi - lo) * scale_px_m).astype(int) + 1).tolist()
    img = np.full((h, w, 3), 255, np.uint8)

    def px(x, y):
        return int((x - lo[0]) * scale_px_m), int((hi[1] - y) * scale_px_m)

    for d in world.drops:
        poly = np.array([px(x, y) for x, y in d], np.int32)
        cv2.fillPoly(img, [poly], (190, 190, 255))
        cv2.polylines(img, [poly], True, (0, 0, 200), 1, cv2.LINE_AA)
    def fill(shape, body, colour):
        if isinstance(shape, pymunk.Circle):
            c = body.position
            cv2.circle(img, px(c.x, c.y), max(1, int(shape.radius * scale_px_m)), colour, -1)
        elif isinstance(shape, pymunk.Poly):
            poly = np.array([px(*body.local_to_world(v)) for v in shape.get_vertices()])
            cv2.fillPoly(img, [poly.astype(np.int32)], colour)
        elif isinstance(shape, pymunk.Segment):
            cv2.line(img, px(*shape.a), px(*shape.b), colour, 3)

    for sh in world.space.static_body.shapes:            # walls: segments, map boxes
        fill(sh, world.space.static_body, (0, 0, 0))
    for obj in world.objects.values():
        colour = (150, 150, 150) if obj.fallen else (40, 120, 200)
        fill(obj.shape, obj.body, colour)
        cv2.putText(img, obj.spec.id, px(obj.body.position.x, obj.body.position.y),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    line = np.array([px(p.x, p.y) for p in path], np.int32)
    if len(line) > 1:
        cv2.polylines(img, [line], False, (0, 160, 0), 2, cv2.LINE_AA)
    r = world.robot_pose
    cv2.circle(img, px(r.x, r.y), int(world.rspec.radius_m * scale_px_m), (0, 120, 0), 2)
    return img


def cmd_sim(args: argparse.Namespace, cfg) -> int:
    segments = parse_drive(args.drive)
    presses = parse_presses(args.press)
    scene = load_sim_scene(args.scene)
    world, base, laser, cam = build(scene, cfg, args.camera, args.seed, args.fps)
    clock = SimClock(world, real_time=args.real_time)
    out = Path(args.out)
    (out / "frames").mkdir(parents=True, exist_ok=True)

    def press(w: World) -> None:
        # before the base's own hook, so the feedback of that very step has the press
        base.buttons = {n for n, at in presses if at <= w.t + 1e-9 < at + PRESS_S}
    world.add_step_hook(press)
    for driver in (base, laser, cam):
        if driver is not None:
            driver.open()
    safety: dict[str, float] = {}            # the first time each safety flag came up
    total = sum(s for _, _, s in segments)
    path, rows, frames = [world.robot_pose], [], []       # scan times, frame indices
    last: dict[str, object] = {"scan": None, "frame": None}
    with open(out / "scans.csv", "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["t_s", "x_m", "y_m", "theta_rad"] + [f"r{k:03d}" for k in range(682)])

        def sample() -> None:
            """What the drivers hold now: safety flags, a new scan with the newest
            feedback (every fifth feedback is sampled in the scan's own step: 20 ms and
            0.1 s from the same start), a new frame."""
            fb = base.latest()
            for kind, names in (("bumper", fb.bumpers), ("cliff", fb.cliffs),
                                ("wheel drop", fb.wheel_drops), ("button", fb.buttons)):
                for n in names:
                    safety.setdefault(f"{kind} {n}", fb.t_s)
            s = laser.latest()
            if s is not last["scan"]:
                last["scan"] = s
                o = fb.odometry
                wr.writerow([f"{s.t_s:.3f}", f"{o.x:.4f}", f"{o.y:.4f}", f"{o.theta:.5f}"]
                            + ["" if not np.isfinite(r) else f"{r:.3f}" for r in s.ranges_m])
                rows.append(s.t_s)
            f = cam.latest() if cam is not None else None
            if f is not None and f is not last["frame"]:
                last["frame"] = f
                cv2.imwrite(str(out / "frames" / f"frame{len(frames):06d}.png"), f.image)
                frames.append(f.index)
                if sys.stderr.isatty():
                    sys.stderr.write(f"\rsim {world.t:5.1f}/{total:.1f} s")

        sample()
        t_end = 0.0
        for v, w, secs in segments:
            t_end += secs
            while world.t < t_end - 1e-9:
                base.drive(v, w)
                clock.advance(CONTROL_S)
                path.append(world.robot_pose)
                sample()
    n_frames = len(frames)
    write_png(out / "topdown.png", topdown(world, path))
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    r = world.robot_pose
    print(f"sim: {world.t:.1f} s simulated, {len(rows)} scans, {n_frames} frames; robot at "
          f"({r.x:.3f}, {r.y:.3f}, {r.theta:.3f}); wrote {out}/scans.csv, frames/, topdown.png")
    for name, t in sorted(safety.items(), key=lambda kv: kv[1]):
        print(f"sim: {name} at {t:.2f} s")
    if world.stuck:
        print("sim: a wheel fell into a drop: the robot is stuck")
    return 0


def cmd_sim_probe(args: argparse.Namespace, cfg) -> int:
    from robot_app.process.sim_probe import sim_probe
    for name, v in (("--fps", args.fps), ("--speed", args.speed), ("--max-s", args.max_s),
                    ("--capability", args.capability)):
        if not v > 0:
            raise RobotAppError(f"{name} {v:g}: must be above 0")
    for name, v in (("--gap", args.gap), ("--wait", args.wait)):
        if not v >= 0:
            raise RobotAppError(f"{name} {v:g}: must not be below 0")
    truth = sim_probe(args.scene, args.object, args.out, cfg, camera=args.camera,
                      speed_m_s=args.speed, gap_m=args.gap, capability_n=args.capability,
                      wait_s=args.wait, fps=args.fps, max_s=args.max_s, seed=args.seed)
    print(f"sim-probe: {args.object}: truth {json.dumps(truth)}; wrote {args.out}")
    return 0


def add_commands(sub) -> None:
    s = sub.add_parser("sim", help="drive the simulated robot by script")
    s.add_argument("scene", metavar="SCENE", help="simulator scene file (TOML)")
    s.add_argument("--drive", required=True, help='"V W SECONDS; ..." (m/s, rad/s, s)')
    s.add_argument("--out", default="sim-out", help="output folder (default: sim-out)")
    s.add_argument("--camera", help="camera file (default: config/camera.toml)")
    s.add_argument("--fps", type=float, default=10.0, help="camera frames per second "
                   "written (0: none; default 10)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--press", action="append", default=[], metavar="NAME@SECONDS",
                   help="press one of the base's buttons (B0, B1, B2) at that simulated "
                   "time, for 0.2 s; repeatable")
    s.add_argument("--real-time", action="store_true",
                   help="pace the simulation to the wall clock (default: as fast as it can)")
    s.set_defaults(func=cmd_sim)
    p = sub.add_parser("sim-probe", help="probe an object in the simulator with the "
                       "firmware's probe behaviour, write a probe recording")
    p.add_argument("scene", metavar="SCENE")
    p.add_argument("object", metavar="OBJECT_ID")
    p.add_argument("--out", default="probe-out", help="probe folder (default: probe-out)")
    p.add_argument("--camera", help="camera file (default: config/camera.toml)")
    p.add_argument("--speed", type=float, default=0.03, help="probe speed (m/s)")
    p.add_argument("--gap", type=float, default=0.03, help="start this far short (m)")
    p.add_argument("--capability", type=float, default=20.0, help="push capability (N)")
    p.add_argument("--wait", type=float, default=1.0, help="stand still after the push (s)")
    p.add_argument("--fps", type=float, default=20.0)
    p.add_argument("--max-s", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_sim_probe)

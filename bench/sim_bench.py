"""Benchmark of the simulator. Run: make bench.

Simulated seconds per wall-clock second on the office scene while the robot drives about
(physics at 240 Hz, base feedback at 50 Hz, the laser at 10 Hz), with the camera at 30 Hz
at 1600x896 and at 640x360, and without the camera; against the targets (2x real time
with the full camera, 20x without) and, in the same run, the physics alone. The camera's
static layers (built once per camera) are made before the clock starts; each figure is
the best of two runs (the machine is shared). Prints figures only.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM  # noqa: E402
from robot_app.perception.camera import load_camera  # noqa: E402
from robot_app.perception.foam import load_foam  # noqa: E402
from sim.foam_camera import Scene  # noqa: E402
from sim.sim_camera import SimCamera  # noqa: E402
from sim.sim_drivers import SimBase, SimClock, SimLaser  # noqa: E402
from sim.sim_scene import load_sim_scene  # noqa: E402
from sim.world import World  # noqa: E402

SCENE = REPO / "config" / "scenes" / "office.toml"
PASSES = 2


def run(seconds: float, camera_scale: float | None, laser: bool = True) -> float:
    scene = load_sim_scene(SCENE)
    world = World(load_foam(DEFAULT_FOAM), scene.objects, scene.walls, start=scene.start)
    base, las, clock = SimBase(world), SimLaser(world), SimClock(world)
    base.open()
    if laser:
        las.open()              # it scans every 0.1 s of simulated time from here
    cam = None
    if camera_scale is not None:
        cam = SimCamera(world, load_camera(DEFAULT_CAMERA).scaled(camera_scale), scene.looks,
                        Scene(noise_sigma=4.0), fps=30.0)
        cam.open()
        _ = cam.latest().image    # the static layers are built once per camera: untimed
    t0 = time.perf_counter()
    while world.t < seconds:
        base.drive(0.3, 0.4 * ((int(world.t) % 4) - 1.5))
        clock.advance(0.02)
        base.latest()
        las.latest()
        if cam is not None:
            _ = cam.latest().image  # drawn once per 1/30 s period, when first looked at
    return world.t / (time.perf_counter() - t0)


def main() -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    # the machine is shared: each figure is the best of PASSES runs
    physics = max(run(10.0, None, laser=False) for _ in range(PASSES))
    no_cam = max(run(10.0, None) for _ in range(PASSES))
    small = max(run(4.0, 0.4) for _ in range(PASSES))
    full = max(run(4.0, 1.0) for _ in range(PASSES))
    print(f"simulator, office scene: physics alone {physics:.1f}x real time")
    print(f"  base + laser, no camera: {no_cam:.1f}x real time (target 20x: "
          f"{'ok' if no_cam >= 20 else 'MISSED'})")
    print(f"  with the camera at 30 Hz, 640x360: {small:.2f}x real time")
    print(f"  with the camera at 30 Hz, 1600x896: {full:.2f}x real time (target 2x: "
          f"{'ok' if full >= 2 else 'MISSED'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

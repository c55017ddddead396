"""Benchmark of the scene tracking and of the whole perception (SPEC sections 6 and 7).
Run: make bench.

Per-frame time at 1600x896 on one core, over a rendered probe (the robot drives at a
stool and pushes it): the scene tracking alone (approach band with MOG2, floor features,
flow, RANSAC, the object's features and homography) and the whole perception as the robot
runs it (the approach band and ProbeSession: that plus the foam tracker, forces, the
primitive, the hidden floor and the tag segmenter), median and p95. In the same
run, a baseline: the same Shi-Tomasi + LK + RANSAC over the whole lower image instead of
the floor patches; and the paper's budget (33 ms at 30 Hz). Each figure is the best of
three passes over the same frames (the machine is shared). Prints figures only.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM  # noqa: E402
from robot_app.perception.camera import load_camera  # noqa: E402
from robot_app.perception.foam import load_foam  # noqa: E402
from robot_app.perception.probe import ProbeSession  # noqa: E402
from robot_app.perception.scene_tracking import (  # noqa: E402
    ApproachDetector,
    EgoMotion,
    ObjectMotion,
    SceneParams,
    _FeatureTrack,
    _rigid,
)
from robot_app.perception.snake import FoamTracker  # noqa: E402
from sim.foam_camera import Scene  # noqa: E402
from sim.probe_sequence import ProbeBody, box, simulate_probe, start_gap  # noqa: E402

BUDGET_MS = 1000.0 / 30.0
TARGET_MS = 7.0
PASSES = 3


def stats(ms: list[float]) -> str:
    a = np.array(ms)
    return f"median {np.median(a):.2f} ms, p95 {np.percentile(a, 95):.2f} ms"


def scene_pass(cam, foam, run) -> list[float]:
    """Per-frame times (ms) of the scene tracking alone over ``run``: the approach band,
    the ego-motion and, from the first contact, the object's motion."""
    frames = run.frames
    tracker = FoamTracker(cam, foam)
    tracker.initialise(frames[0])
    approach, ego, obj = ApproachDetector(cam.height), EgoMotion(cam, foam.length_m,
                                                                 rod_width_m=foam.width_m), \
        ObjectMotion(cam)
    scene_ms = []
    started = False
    for img in frames:
        m = tracker.track(img)
        if m.contacts and not started:
            c = max(m.contacts, key=lambda c: c.force_n)
            obj.start(foam.width_m, c.s1_m, c.s2_m)
            started = True
        t1 = time.perf_counter()
        approach.update(img)
        ego.update(img)
        if started:
            obj.update(img)
        scene_ms.append((time.perf_counter() - t1) * 1000)
    return scene_ms


def perception_pass(cam, foam, run) -> tuple[list[float], list[bool]]:
    """Per-frame times (ms) of the whole perception over ``run`` as the robot runs it:
    the approach band and the probe (:class:`ProbeSession`: the foam tracker, forces,
    the primitive, the platform's and the object's motion, the tag segmenter); and per
    frame whether the rod had been touched by then (the platform's and the object's
    motion run from the touch on)."""
    approach, session = ApproachDetector(cam.height), ProbeSession(cam, foam)
    whole_ms, touched = [], []
    for t, img, p in zip(run.t_s, run.frames, run.platform, strict=True):
        t0 = time.perf_counter()
        approach.update(img)
        step = session.step(t, img, (p[0], p[1]), p[2])
        whole_ms.append((time.perf_counter() - t0) * 1000)
        touched.append(bool(step.contacts) or bool(touched and touched[-1]))
    return whole_ms, touched


def baseline_pass(cam, frames) -> list[float]:
    """Per-frame times (ms) of features and flow over the whole image below the band, not
    the patches, with the same RANSAC."""
    p = SceneParams()
    full = np.zeros((cam.height, cam.width), np.uint8)
    full[int(0.3 * cam.height):] = 1
    track = _FeatureTrack(p, full)
    base_ms = []
    for img in frames:
        t0 = time.perf_counter()
        a, b, _ = track.step(img, full)
        if len(a) >= 3:
            _rigid(cam.pixel_to_plane(a, -p.floor_drop_m), cam.pixel_to_plane(b, -p.floor_drop_m),
                   p.ransac_m)
        base_ms.append((time.perf_counter() - t0) * 1000)
    return base_ms


def main() -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    cam, foam = load_camera(DEFAULT_CAMERA), load_foam(DEFAULT_FOAM)
    body = ProbeBody(box("stool", start_gap(foam), 0.0, 0.1, 0.12, height_m=0.12), 8.1, 7.5)
    print(f"rendering a probe at {cam.width}x{cam.height} ...", flush=True)
    run = simulate_probe(cam, foam, body, scene=Scene(noise_sigma=6.0, edge_jitter_m=1e-4),
                         settle_s=0.5)
    frames = run.frames
    # the machine is shared: each figure is the least-disturbed of PASSES passes over the
    # same frames (as timeit takes the best of its repeats)
    scene_ms = min((scene_pass(cam, foam, run) for _ in range(PASSES)), key=np.median)
    whole_ms, touched = min((perception_pass(cam, foam, run) for _ in range(PASSES)),
                            key=lambda r: np.median(r[0]))
    print(f"scene tracking per frame: {stats(scene_ms)} ({len(frames)} frames, best of "
          f"{PASSES} passes)")
    print(f"whole perception per frame: {stats(whole_ms)}; target <= {TARGET_MS} ms median: "
          f"{'ok' if np.median(whole_ms) <= TARGET_MS else 'MISSED'}")
    before = [ms for ms, k in zip(whole_ms, touched, strict=True) if not k]
    after = [ms for ms, k in zip(whole_ms, touched, strict=True) if k]
    if before and after:
        print(f"  before the touch ({len(before)} frames): {stats(before)}; from the touch on "
              f"({len(after)} frames, with the platform's and the object's motion): "
              f"{stats(after)}")
    base_ms = min((baseline_pass(cam, frames) for _ in range(PASSES)), key=np.median)
    med = float(np.median(whole_ms))
    print(f"baseline, features + flow + RANSAC over the whole lower image: {stats(base_ms)}")
    print(f"ratios: baseline / our scene tracking {np.median(base_ms) / np.median(scene_ms):.1f}x;"
          f" paper's budget {BUDGET_MS:.1f} ms (30 Hz) / our whole perception "
          f"{BUDGET_MS / med:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

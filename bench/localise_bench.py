"""Benchmark of localisation on a known map (robot_app.mapping.localise). Run by hand:
``.venv/bin/python bench/localise_bench.py [SEEDS]``.

The office scene's lap (tests/test_localise.py: about 60 s at 0.25 m/s, the simulated
base's odometry with its scale error and noise, the simulated URG-04LX) is driven once per
seed; its odometry and scans are then replayed, on one core, through the localiser (the
narrow tracking window, as it runs), through one searching every scan in the wide
acquisition window (the cost after a POSE or a lost track), and through dead reckoning
alone (the odometry's motion composed onto the start). Each is replayed five times: ms
per scan (p50, p99, max) of the first replay as it came, and of the fastest of the five
per scan (what is left once other processes' preemptions are taken out; the load average
is printed), the RMS and largest errors against the world's true pose, and the one-off
cost of building the map's field. Figures only.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from drivers.interfaces import Pose2D, between, compose  # noqa: E402
from robot_app.mapping.localise import LocaliseConfig, Localiser  # noqa: E402
from tests.test_localise import drive_office, errors, office_map, rms  # noqa: E402

MOUNT_X_M, MAX_RANGE_M = 0.1, 5.6
REPLAYS = 5


def replay(run, make) -> tuple[list[Pose2D], np.ndarray, Localiser | None]:
    """Feed the run's odometry and scans in time order to ``make()`` (a Localiser, or
    None for dead reckoning): the pose at each scan and the ms each scan took."""
    loc = make()
    odo = iter(run.odometry)
    pending = next(odo, None)
    start, first = run.truth[0], run.odometry[0][1]
    newest: Pose2D | None = None
    poses, ms = [], []
    for scan in run.scans:
        while pending is not None and pending[0] <= scan.t_s:
            if loc is not None:
                loc.add_odometry(*pending)
            newest = pending[1]
            pending = next(odo, None)
        t0 = time.perf_counter()
        if loc is not None:
            p = loc.add_scan(scan).pose
        else:
            p = compose(start, between(first, newest))
        ms.append(1e3 * (time.perf_counter() - t0))
        poses.append(p)
    return poses, np.array(ms), loc


def line(name: str, poses, truth, runs: list[np.ndarray], loc: Localiser | None) -> str:
    pos, head = errors(poses, truth)
    counts = (f"  matched {loc.matched}/{len(poses)}, rejected {loc.rejected}"
              if loc is not None else "")
    unit, k = ("ms", 1.0) if loc is not None else ("us", 1e3)

    def stats(ms: np.ndarray) -> str:
        return " ".join(f"{k * v:6.3f}" for v in (np.percentile(ms, 50),
                                                   np.percentile(ms, 99), ms.max()))
    return (f"  {name:<15} {stats(runs[0])} | {stats(np.min(runs, axis=0))} {unit}/scan"
            f"   RMS {100 * rms(pos):5.2f} cm {math.degrees(rms(head)):5.2f} deg"
            f"   max {100 * pos.max():5.2f} cm{counts}")


def main(seeds: int = 3) -> int:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})      # one core
    grid = office_map()
    t0 = time.perf_counter()
    Localiser(grid, Pose2D(), MOUNT_X_M, MAX_RANGE_M)
    print(f"office map {grid.width}x{grid.height} cells of {grid.resolution} m; "
          f"field and line reference built once in "
          f"{1e3 * (time.perf_counter() - t0):.1f} ms")
    cfg = LocaliseConfig()
    wide = LocaliseConfig(track=cfg.acquire)
    for seed in range(seeds):
        run = drive_office(seed=seed)
        start = run.truth[0]
        print(f"seed {seed}: {run.sim_s:.1f} s simulated, {len(run.scans)} scans; load "
              f"average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n"
              f"  {'':<15} p50    p99    max    | fastest of 5: p50 p99 max")
        for name, c in (("localise", cfg), ("wide window", wide), ("dead reckoning", None)):
            runs = []
            for _ in range(REPLAYS):
                poses, ms, loc = replay(run, lambda c=c, p=start: c and Localiser(
                    grid, p, MOUNT_X_M, MAX_RANGE_M, c))
                runs.append(ms)
            print(line(name, poses, run.truth, runs, loc))
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 3))

"""Benchmark of the mapping front end (scan matching, graph SLAM). Run: make bench.

Correlative scan matching of every scan on both real logs, against the log's own duration
(real time) and against dead-reckoning mapping alone (ray casting without matching), both
measured in the same run, and the full graph SLAM (iSAM2, loop closures). Prints figures only.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from robot_app.mapping.logs import read_carmen, read_rover  # noqa: E402
from robot_app.mapping.occupancy import build_map  # noqa: E402
from robot_app.mapping.scan_match import ScanMatcher  # noqa: E402
from robot_app.mapping.slam import Slam  # noqa: E402

SHARED = Path(os.environ.get("ROBOT_APP_SHARED", REPO.parent / "shared"))


def run(name: str, scans) -> None:
    t0 = time.perf_counter()
    fe = ScanMatcher()
    matches = [fe.add(s) for s in scans]
    t_match = time.perf_counter() - t0
    t0 = time.perf_counter()
    build_map(scans, [m.pose for m in matches], free_range_m=5.0)
    t_map = time.perf_counter() - t0
    t0 = time.perf_counter()
    slam = Slam()
    for s in scans:
        slam.add(s)
    t_slam = time.perf_counter() - t0
    span = scans[-1].t_s - scans[0].t_s
    accepted = sum(m.accepted for m in matches)
    closed = sum(c.accepted for c in slam.closures)
    print(f"{name}: graph SLAM {t_slam:.1f} s ({1000 * t_slam / len(scans):.1f} ms/scan, "
          f"{span / t_slam:.1f}x real time; target 10x), {len(slam.keyframes)} keyframes, "
          f"{closed}/{len(slam.closures)} closures accepted")
    print(f"{name}: {len(scans)} scans over {span:.0f} s; matching {t_match:.1f} s "
          f"({1000 * t_match / len(scans):.1f} ms/scan, {span / t_match:.1f}x real time), "
          f"{accepted} accepted; ray casting the map {t_map:.1f} s "
          f"(matching costs {t_match / t_map:.1f}x the mapping alone)")


def main() -> int:
    intel = SHARED / "logs/intel-corrected.log.gz"
    rover = SHARED / "logs/breezyslam_exp2.dat"
    if not intel.exists() or not rover.exists():
        print(f"mapping_bench: skipped, logs not found under {SHARED / 'logs'}")
        return 0
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    run("rover (breezyslam_exp2)", read_rover(rover))
    run("intel (corrected)", read_carmen(intel))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

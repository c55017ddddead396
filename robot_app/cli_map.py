"""``robot-app map-log``: a laser log through graph SLAM to a map_server map, the optimised
trajectory and a picture of the pose graph."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from robot_app.mapping.export import write_mapping
from robot_app.mapping.logs import read_carmen, read_rover
from robot_app.mapping.slam import Slam

READERS = {"carmen": read_carmen, "rover": read_rover}


def _progress(done: int, total: int, width: int = 30) -> None:
    """A bar redrawn in place on a terminal; ten lines in a log file."""
    tty = sys.stderr.isatty()
    if not tty and done != total and done % max(1, total // 10):
        return
    fill = width * done // max(1, total)
    start, end = ("\r", "\n" if done == total else "") if tty else ("", "\n")
    sys.stderr.write(f"{start}map-log [{'#' * fill}{' ' * (width - fill)}] "
                     f"{done}/{total} scans{end}")
    sys.stderr.flush()


def cmd_map_log(args: argparse.Namespace, cfg) -> int:
    scans = READERS[args.format](args.log)
    out = Path(args.out)
    t0 = time.perf_counter()
    slam = Slam()
    for i, s in enumerate(scans, 1):
        slam.add(s)
        _progress(i, len(scans))
    seconds = time.perf_counter() - t0
    write_mapping(out, slam, scans, args.free_range)
    total = time.perf_counter() - t0
    accepted = sum(c.accepted for c in slam.closures)
    rejected = len(slam.closures) - accepted
    kfs = len(slam.keyframes)
    print(f"map-log: {len(scans)} scans, {kfs} keyframes, closures {accepted} "
          f"accepted / {rejected} rejected, {seconds:.1f} s ({seconds / len(scans):.4f} s/scan)"
          f", {total:.1f} s with the map; wrote {out / 'map.yaml'}, trajectory.csv, posegraph.png")
    return 0


def add_commands(sub) -> None:
    m = sub.add_parser("map-log", help="build a map from a laser log (graph SLAM)")
    m.add_argument("log", metavar="LOG", help="CARMEN log (.log or .log.gz) or rover .dat")
    m.add_argument("--format", required=True, choices=sorted(READERS))
    m.add_argument("--out", default="map-out", help="output folder (default: map-out)")
    m.add_argument("--free-range", type=float, default=8.0,
                   help="beams without a return clear this far (m; default 8)")
    m.set_defaults(func=cmd_map_log)

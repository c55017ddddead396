"""``robot-app map-log``: a laser log through graph SLAM to a map_server map, the optimised
trajectory and a picture of the pose graph."""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from robot_app.errors import RobotAppError
from robot_app.mapping.logs import read_carmen, read_rover
from robot_app.mapping.occupancy import build_map
from robot_app.mapping.slam import Slam
from robot_app.planning.mapio import save_map
from robot_app.render import write_png
from robot_app.render_posegraph import posegraph_picture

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


def write_trajectory(path: Path, rows) -> None:
    """``t_s,x_m,y_m,theta_rad``, one row per scan."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "x_m", "y_m", "theta_rad"])
            for t, p in rows:
                w.writerow([f"{t:.6f}", f"{p.x:.4f}", f"{p.y:.4f}", f"{p.theta:.5f}"])
        tmp.replace(path)
    except OSError as exc:
        raise RobotAppError(f"{path}: cannot write trajectory ({exc})") from None


def cmd_map_log(args: argparse.Namespace, cfg) -> int:
    scans = READERS[args.format](args.log)
    out = Path(args.out)
    t0 = time.perf_counter()
    slam = Slam()
    for i, s in enumerate(scans, 1):
        slam.add(s)
        _progress(i, len(scans))
    traj = slam.trajectory()
    seconds = time.perf_counter() - t0
    grid = build_map(scans, [p for _, p in traj], free_range_m=args.free_range)
    out.mkdir(parents=True, exist_ok=True)
    save_map(grid, out / "map.yaml")
    write_trajectory(out / "trajectory.csv", traj)
    accepted = [(c.old, c.new) for c in slam.closures if c.accepted]
    rejected = sum(not c.accepted for c in slam.closures)
    kfs = [slam.pose(k) for k in range(len(slam.keyframes))]
    write_png(out / "posegraph.png", posegraph_picture(grid, kfs, slam.edges, accepted, rejected))
    print(f"map-log: {len(scans)} scans, {len(kfs)} keyframes, closures {len(accepted)} "
          f"accepted / {rejected} rejected, {seconds:.1f} s ({seconds / len(scans):.4f} s/scan)"
          f"; wrote {out / 'map.yaml'}, trajectory.csv, posegraph.png")
    return 0


def add_commands(sub) -> None:
    m = sub.add_parser("map-log", help="build a map from a laser log (graph SLAM)")
    m.add_argument("log", metavar="LOG", help="CARMEN log (.log or .log.gz) or rover .dat")
    m.add_argument("--format", required=True, choices=sorted(READERS))
    m.add_argument("--out", default="map-out", help="output folder (default: map-out)")
    m.add_argument("--free-range", type=float, default=8.0,
                   help="beams without a return clear this far (m; default 8)")
    m.set_defaults(func=cmd_map_log)

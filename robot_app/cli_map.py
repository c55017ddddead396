"""``robot-app map-log``: a laser log (CARMEN, the rover's, or a ROS 1 / ROS 2 bag) through
graph SLAM to a map_server map, the optimised trajectory and a picture of the pose graph."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from robot_app.mapping.export import write_mapping
from robot_app.mapping.logs import LogError, LogScan, read_carmen, read_rover
from robot_app.mapping.slam import Slam

if TYPE_CHECKING:
    from robot_app.mapping.bags import BagLog

READERS = {"carmen": read_carmen, "rover": read_rover}
FORMATS = sorted([*READERS, "bag"])

BAG_HELP = """\
ROS bags (ROS 1 .bag; ROS 2 folder with metadata.yaml, .mcap or .db3; --format bag
or recognised by the name):
  scans     a sensor_msgs/LaserScan topic: --scan-topic, else the bag's only one
  odometry  a nav_msgs/Odometry topic, or the odom -> base_link (or base_footprint)
            transform on /tf: --odom-topic (--odom-topic /tf for tf), else the
            bag's only Odometry topic, else /tf
  laser     its mounting (offset ahead, yaw) from /tf_static: base_link -> the
            scan's frame_id (else the first such /tf transform, else the laser
            at the robot's origin)
Each scan takes the odometry interpolated at its header stamp; ranges that are
NaN, infinite or outside [range_min, range_max) read as no return."""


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


def _bag_summary(bag: BagLog) -> str:
    """One line on where a bag's scans came from, for stderr."""
    odom, base = bag.odom_frames
    lasers = []
    for frame, m in bag.mounts.items():
        if m.source is None:
            lasers.append(f"laser {frame!r}: no transform from {base}, taken at the robot's "
                          f"origin")
        else:
            side = f", {m.y_m:.3f} m left" if abs(m.y_m) >= 5e-4 else ""
            lasers.append(f"laser {frame!r} {m.x_m:.3f} m ahead{side}, yaw "
                          f"{math.degrees(m.yaw_rad):.1f} deg ({m.source})")
    dropped = f" ({bag.dropped} dropped: no odometry around them or no beams)" \
        if bag.dropped else ""
    return (f"map-log: {len(bag.scans)} scans from {bag.scan_topic}{dropped}, odometry "
            f"{odom} -> {base} from {bag.odom_topic}; {'; '.join(lasers)}")


def read_scans(args: argparse.Namespace) -> list[LogScan]:
    """The scans of ``args.log`` in ``args.format`` (a bag is recognised by its name)."""
    from robot_app.mapping.bags import is_bag, read_bag_log

    fmt = args.format
    if fmt is None:
        if not Path(args.log).exists():
            raise LogError(f"{args.log}: no such log file")
        if not is_bag(args.log):
            raise LogError(f"{args.log}: give --format ({', '.join(FORMATS)}): only a ROS bag "
                           f"(.bag, .mcap, .db3 or a bag folder) is recognised without it")
        fmt = "bag"
    if fmt != "bag":
        given = [o for o, v in (("--scan-topic", args.scan_topic),
                                ("--odom-topic", args.odom_topic)) if v is not None]
        if given:
            raise LogError(f"{' and '.join(given)}: for ROS bags (--format bag), not "
                           f"--format {fmt}")
        return READERS[fmt](args.log)
    bag = read_bag_log(args.log, args.scan_topic, args.odom_topic)
    print(_bag_summary(bag), file=sys.stderr)
    return bag.scans


def cmd_map_log(args: argparse.Namespace, cfg) -> int:
    scans = read_scans(args)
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
    m = sub.add_parser("map-log", help="build a map from a laser log (graph SLAM)",
                       description="Build a map from a laser log by graph SLAM.",
                       epilog=BAG_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    m.add_argument("log", metavar="LOG", help="CARMEN log (.log or .log.gz), rover .dat, or "
                   "a ROS bag: ROS 1 .bag, ROS 2 bag folder, .mcap or .db3")
    m.add_argument("--format", choices=FORMATS,
                   help="the log's format; a ROS bag is recognised by its name without it")
    m.add_argument("--scan-topic", metavar="TOPIC",
                   help="ROS bags: the sensor_msgs/LaserScan topic (default: the only one)")
    m.add_argument("--odom-topic", metavar="TOPIC",
                   help="ROS bags: a nav_msgs/Odometry topic, or /tf for the odom -> base_link "
                   "transform (default: the only Odometry topic, else /tf)")
    m.add_argument("--out", default="map-out", help="output folder (default: map-out)")
    m.add_argument("--free-range", type=float, default=8.0,
                   help="beams without a return clear this far (m; default 8)")
    m.set_defaults(func=cmd_map_log)

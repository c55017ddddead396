"""A mapping run's files: the map_server map, the optimised trajectory and the picture of
the pose graph, the same for a log and for a live run."""

from __future__ import annotations

import csv
from pathlib import Path

from robot_app.errors import RobotAppError
from robot_app.mapping.logs import LogScan
from robot_app.mapping.occupancy import build_map
from robot_app.mapping.slam import Slam
from robot_app.planning.grid import OccupancyGrid
from robot_app.planning.mapio import save_map
from robot_app.render import write_png
from robot_app.render_posegraph import posegraph_picture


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


def write_mapping(out: Path, slam: Slam, scans: list[LogScan],
                  free_range_m: float) -> OccupancyGrid:
    """Ray-cast ``scans`` from ``slam``'s optimised poses and write ``out``/map.yaml (+ pgm),
    trajectory.csv and posegraph.png; returns the grid."""
    traj = slam.trajectory()
    grid = build_map(scans, [p for _, p in traj], free_range_m=free_range_m)
    out.mkdir(parents=True, exist_ok=True)
    save_map(grid, out / "map.yaml")
    write_trajectory(out / "trajectory.csv", traj)
    accepted = [(c.old, c.new) for c in slam.closures if c.accepted]
    rejected = sum(not c.accepted for c in slam.closures)
    kfs = [slam.pose(k) for k in range(len(slam.keyframes))]
    write_png(out / "posegraph.png", posegraph_picture(grid, kfs, slam.edges, accepted, rejected))
    return grid

"""``robot-app map-log`` end to end on a CARMEN log written here (a simulated room driven
twice round with drifting odometry), and its errors."""

import csv
import math
import re

import cv2
import numpy as np
import pytest

from drivers.interfaces import Pose2D
from robot_app.cli import main
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import load_map
from tests.test_scan_match import ROOM, add_drift, ray_cast


def loop_poses(laps: int = 2, step: float = 0.15) -> list[Pose2D]:
    corners = [(-1.0, -0.8), (3.2, -0.8), (3.2, 2.0), (-1.0, 2.0)]
    out = []
    for _ in range(laps):
        for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
            th = math.atan2(y1 - y0, x1 - x0)
            n = int(math.hypot(x1 - x0, y1 - y0) / step)
            out += [Pose2D(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n, th)
                    for i in range(n)]
    return out


def write_carmen(path, truth, odom):
    with open(path, "w") as fh:
        fh.write("# simulated room, two laps\n")
        for i, (p, o) in enumerate(zip(truth, odom, strict=True)):
            r = np.nan_to_num(ray_cast(p, ROOM).ranges_m, posinf=81.9)
            fh.write(f"ODOM {o.x:.4f} {o.y:.4f} {o.theta:.5f} 0 0 0 {i * 0.5:.3f} sim 0\n")
            fh.write(f"FLASER {len(r)} " + " ".join(f"{v:.3f}" for v in r)
                     + f" {p.x:.4f} {p.y:.4f} {p.theta:.5f} {o.x:.4f} {o.y:.4f} {o.theta:.5f}"
                     f" {i * 0.5:.3f} sim {i * 0.5:.3f}\n")


def test_map_log_writes_map_trajectory_and_graph(tmp_path, capsys):
    truth = loop_poses()
    odom = add_drift(truth, scale=1.04, deg_per_m=2.0)
    log = tmp_path / "room.log"
    write_carmen(log, truth, odom)
    out = tmp_path / "out"
    assert main(["map-log", str(log), "--format", "carmen", "--out", str(out)]) == 0
    summary = capsys.readouterr()
    assert f"{len(truth)} scans" in summary.out and "accepted" in summary.out
    assert f"{len(truth)}/{len(truth)} scans" in summary.err          # the progress bar
    with open(out / "trajectory.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t_s", "x_m", "y_m", "theta_rad"] and len(rows) == len(truth) + 1
    est = np.array(rows[1:], float)
    err = np.hypot(est[:, 1] - [p.x for p in truth], est[:, 2] - [p.y for p in truth])
    drift = np.hypot(np.array([p.x for p in odom]) - [p.x for p in truth],
                     np.array([p.y for p in odom]) - [p.y for p in truth])
    assert drift.max() > 0.5 and err.max() < 0.1
    grid = load_map(out / "map.yaml")                    # the planner's loader reads it
    x, y = 1.4, 0.8                                      # the box's lower wall is mapped
    r, c = grid.world_to_cell(x, y)
    assert (grid.state[r - 2:r + 3, c - 2:c + 3] == CellState.OCCUPIED).any()
    assert grid.state[grid.world_to_cell(0.0, 0.5)] == CellState.FREE
    pic = cv2.imread(str(out / "posegraph.png"))
    assert pic is not None and pic.shape[1] >= 800
    closed = re.search(r"closures (\d+) accepted / (\d+) rejected", summary.out)
    assert closed and int(closed.group(1)) >= 5          # the second lap closes the loop


def test_map_log_bad_log_is_a_clear_error(tmp_path, capsys):
    log = tmp_path / "bad.log"
    log.write_text("FLASER 2 1.0 2.0 0 0 0 0 0 0 7.5 host 7.5\nFLASER 3 1 2\n")
    out = tmp_path / "out"
    assert main(["map-log", str(log), "--format", "carmen", "--out", str(out)]) == 2
    assert "bad.log: line 2: FLASER with 3 beams needs 14 fields" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("fmt", ["carmen", "rover"])
def test_map_log_missing_file(tmp_path, capsys, fmt):
    assert main(["map-log", str(tmp_path / "none"), "--format", fmt]) == 2
    assert "no such log file" in capsys.readouterr().err

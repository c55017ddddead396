"""Graph SLAM on the real logs: loops closed, drift taken out, wrong closures absorbed."""

from dataclasses import replace

import pytest

from drivers.interfaces import Pose2D
from robot_app.mapping.logs import read_carmen, read_rover
from robot_app.mapping.occupancy import build_map, hit_cells
from robot_app.mapping.slam import Slam
from tests.conftest import shared_path
from tests.test_scan_match import add_drift, ate


def run(scans):
    slam = Slam()
    for s in scans:
        slam.add(s)
    return slam, [p for _, p in slam.trajectory()]


@pytest.fixture(scope="module")
def intel():
    return read_carmen(shared_path("logs", "intel-corrected.log.gz"))


def test_intel_with_drift_closes_loops_within_15_cm(intel):
    truth = [s.odometry for s in intel]
    drifted = add_drift(truth)              # 5 % scale, 1 degree of heading per metre
    slam, est = run([replace(s, odometry=o) for s, o in zip(intel, drifted, strict=True)])
    assert len(est) == len(intel)
    assert ate(drifted, truth) > 20.0
    assert ate(est, truth) <= 0.15
    accepted = [c for c in slam.closures if c.accepted]
    assert len(accepted) > 50 and any(c.new - c.old > 200 for c in accepted)


def test_a_wrong_closure_is_absorbed(intel):
    scans = intel[:300]
    truth = [s.odometry for s in scans]
    slam, est = run(scans)
    before = ate(est, truth)
    # keyframe 250 claimed 3 m ahead of keyframe 20 and turned: false. Without the robust
    # kernel (a plain Gaussian) this one edge moves the trajectory by about 4 cm of ATE.
    slam.add_closure(20, 250, Pose2D(3.0, 0.0, 1.5))
    after = ate([p for _, p in slam.trajectory()], truth)
    assert after < before + 0.01


def test_rover_loop_closed_and_sharper_than_dead_reckoning():
    scans = read_rover(shared_path("logs", "breezyslam_exp2.dat"))
    slam, est = run(scans)
    assert sum(c.accepted for c in slam.closures) >= 1
    dead = [s.odometry for s in scans]
    grid = build_map(scans, dead, free_range_m=5.0)
    assert hit_cells(grid, scans, est) < 0.6 * hit_cells(grid, scans, dead)

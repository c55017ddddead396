"""Graph SLAM on the real logs: loops closed, drift taken out, wrong closures absorbed."""

from dataclasses import replace

import pytest

from drivers.fakes import FakeBase, FakeLaser
from drivers.interfaces import Pose2D
from robot_app.mapping.live import LiveMapper
from robot_app.mapping.logs import read_carmen, read_rover
from robot_app.mapping.occupancy import build_map, hit_cells
from robot_app.mapping.scan_match import between, compose
from robot_app.mapping.slam import Closure, Slam
from tests.conftest import shared_path
from tests.test_live_mapping import Clock, drive_room, lap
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


def room_run(laps):
    """Live mapping of the simulated room with true odometry: (mapper, base, laser, clock)."""
    clock = Clock()
    base, laser = FakeBase(clock), FakeLaser(clock)
    mapper = LiveMapper(laser, base, mount_x_m=0.1, max_range_m=5.6)
    truth = drive_room(mapper, base, laser, clock, laps)
    return mapper, base, laser, clock, truth


def shifted(slam, j, k, by: Pose2D) -> Pose2D:
    """What a closure would measure if keyframe ``k`` really sat at ``by`` ∘ its estimate."""
    return between(slam.pose(j), compose(by, slam.pose(k)))


def test_a_closure_that_disagrees_with_the_estimate_waits_and_is_dropped():
    mapper, base, laser, clock, _ = room_run(lap())
    slam = mapper.slam
    k = len(slam.keyframes) - 1
    before = [slam.pose(i) for i in range(k + 1)]
    wrong = Closure(2, k, 0.95, shifted(slam, 2, k, Pose2D(1.0, 0.3, 0.2)))
    slam.consider_closure(wrong)
    assert wrong.status == "pending"
    assert [slam.pose(i) for i in range(k + 1)] == before        # not in the graph
    drive_room(mapper, base, laser, clock, lap()[:3])              # more keyframes, more loops
    assert wrong.status == "inconsistent"
    assert any(c.accepted for c in slam.closures)                 # the true ones were taken


def test_two_closures_telling_the_same_story_are_both_taken():
    mapper, *_ = room_run(lap())
    slam = mapper.slam
    k = len(slam.keyframes) - 1
    moved = Pose2D(0.6, -0.2, 0.15)          # beyond the drift bound of one lap
    before = slam.pose(k)
    a = Closure(1, k - 1, 0.9, shifted(slam, 1, k - 1, moved))
    slam.consider_closure(a)
    assert a.status == "pending"
    b = Closure(3, k, 0.9, shifted(slam, 3, k, moved))
    slam.consider_closure(b)
    assert a.accepted and b.accepted
    assert slam.pose(k) != before             # and they went into the graph

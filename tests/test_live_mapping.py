"""Live mapping through the drivers' interfaces: a fake base with drifting odometry and a
fake laser ray-cast in a simulated room, polled every 20 ms on a manual clock (the
base's feedback each time, a scan when the laser has a new one)."""

import math

import numpy as np
import pytest

from drivers.fakes import LASER_PERIOD_S, URG_ANGLES, FakeBase, FakeLaser
from drivers.interfaces import Pose2D
from robot_app.errors import RobotAppError
from robot_app.mapping.live import LiveMapper, OdometryTrack
from robot_app.mapping.scan_match import between, compose
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import load_map
from tests.test_scan_match import ROOM, ate, ray_cast

START = Pose2D(-1.0, -0.8, 0.0)        # the base's odometry origin in the room
MOUNT = 0.1


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class DriftingBase(FakeBase):
    """Odometry 4 % long and turning 2° per metre more than the wheels really did."""

    def __init__(self, clock) -> None:
        super().__init__(clock)
        self._true_last = Pose2D()
        self._odom = Pose2D()

    def latest(self):
        fb = super().latest()
        d = between(self._true_last, self.pose)
        step = math.hypot(d.x, d.y)
        self._odom = compose(self._odom, Pose2D(1.04 * d.x, 1.04 * d.y,
                                                d.theta + math.radians(2.0) * step))
        self._true_last = self.pose
        return fb.__class__(**{**fb.__dict__, "odometry": self._odom})


def drive_room(mapper: LiveMapper, base: FakeBase, laser: FakeLaser, clock: Clock,
               segments: list[tuple[float, float, float]]) -> list[Pose2D]:
    """Run (v m/s, omega rad/s, seconds) segments, polling at 50 Hz; the laser's view is
    ray-cast as each of its 10 Hz periods begins. The true pose of every mapped scan."""
    truth, period = [], None
    for v, w, secs in segments:
        for _ in range(int(round(secs / 0.02))):
            base.drive(v, w)
            clock.t += 0.02
            began = math.floor(clock.t / LASER_PERIOD_S + 1e-6) != period
            if began:
                period = math.floor(clock.t / LASER_PERIOD_S + 1e-6)
                laser_pose = compose(compose(START, base.pose), Pose2D(MOUNT, 0, 0))
                laser.ranges = ray_cast(laser_pose, ROOM, angles=URG_ANGLES).ranges_m
                laser.ranges[laser.ranges > 5.6] = np.nan
            if mapper.poll():
                assert began                        # one scan per laser period, mapped once
                truth.append(base.pose)
    return truth


def lap(v: float = 0.5, w: float = 1.0) -> list[tuple[float, float, float]]:
    turn = (0.0, w, (math.pi / 2) / w)
    return [(v, 0.0, 4.2 / v), turn, (v, 0.0, 2.8 / v), turn,
            (v, 0.0, 4.2 / v), turn, (v, 0.0, 2.8 / v), turn]


def test_live_mapping_takes_out_drifting_odometry_and_saves_a_map(tmp_path):
    clock = Clock()
    base, laser = DriftingBase(clock), FakeLaser(clock)
    mapper = LiveMapper(laser, base, mount_x_m=MOUNT, max_range_m=5.6)
    truth = drive_room(mapper, base, laser, clock, lap() + lap()[:2])
    est = [p for _, p in mapper.slam.trajectory()]
    assert len(est) == len(truth) == len(mapper.scans) > 400
    odom = [s.odometry for s in mapper.scans]
    assert ate(odom, truth) > 0.4
    assert ate(est, truth) < 0.03          # a cell is 5 cm: ICP places scans finer
    assert mapper.pose() == est[-1]
    grid = mapper.save(tmp_path / "live")
    loaded = load_map(tmp_path / "live" / "map.yaml")
    assert loaded.shape == grid.shape
    for ax, ay in [(4.0, 0.5), (-2.0, 0.5), (1.0, 2.5), (1.4, 0.8)]:    # walls and the box
        bx, by = ax - START.x, ay - START.y                            # in odometry frame
        rr, cc = loaded.world_to_cell(np.array([bx]), np.array([by]))
        win = loaded.state[int(rr[0]) - 2:int(rr[0]) + 3, int(cc[0]) - 2:int(cc[0]) + 3]
        assert (win == CellState.OCCUPIED).any(), (ax, ay)
    assert (tmp_path / "live" / "trajectory.csv").exists()
    assert (tmp_path / "live" / "posegraph.png").exists()


def test_laser_faults_and_scans_without_odometry_are_skipped():
    clock = Clock()
    base, laser = FakeBase(clock), FakeLaser(clock)
    base.fault = "silent"
    mapper = LiveMapper(laser, base, mount_x_m=MOUNT, max_range_m=5.6)
    assert not mapper.poll() and mapper.dropped == 1          # no odometry yet
    assert not mapper.poll() and mapper.dropped == 1          # the same scan: counted once
    base.fault = None
    laser.fault = "stalled"
    assert not mapper.poll() and mapper.dropped == 2          # the laser failed
    assert not mapper.poll() and mapper.dropped == 2          # the same fault: counted once
    laser.fault = None
    assert mapper.poll() and len(mapper.scans) == 1           # odometry covers it now
    assert not mapper.poll() and len(mapper.scans) == 1       # nothing newer: not again
    clock.t = 0.1
    assert mapper.poll() and len(mapper.scans) == 2           # the next period's scan
    with pytest.raises(RobotAppError, match="no scan yet"):
        LiveMapper(laser, base, MOUNT, 5.6).save("/tmp/never")


def test_ranges_beyond_the_lasers_reach_count_as_no_return():
    clock = Clock()
    base, laser = FakeBase(clock), FakeLaser(clock, np.full(len(URG_ANGLES), 30.0))
    mapper = LiveMapper(laser, base, mount_x_m=MOUNT, max_range_m=5.6)
    assert mapper.poll()
    assert np.isnan(mapper.scans[0].ranges_m).all()
    assert mapper.scans[0].laser_offset_m == MOUNT


def test_odometry_track_interpolates_across_the_angle_wrap():
    track = OdometryTrack(horizon_s=1.0, max_extrapolation_s=0.05)
    assert track.at(0.0) is None
    track.add(0.0, Pose2D(0.0, 0.0, math.pi - 0.1))
    track.add(0.1, Pose2D(1.0, 2.0, -math.pi + 0.1))
    track.add(0.05, Pose2D(9.0, 9.0, 0.0))                     # out of order: ignored
    p = track.at(0.05)
    assert (p.x, p.y) == pytest.approx((0.5, 1.0))
    assert abs(abs(p.theta) - math.pi) < 1e-9                  # through pi, not through 0
    assert track.at(0.14) == Pose2D(1.0, 2.0, -math.pi + 0.1)  # a little past the newest
    assert track.at(0.2) is None and track.at(-0.01) is None
    track.add(2.0, Pose2D())
    assert track.at(0.05) is None                              # beyond the horizon


def test_a_caller_holding_the_feedback_feeds_it_and_maps_a_scan_it_holds():
    clock = Clock()
    base, laser = FakeBase(clock), FakeLaser(clock)
    mapper = LiveMapper(laser, base, mount_x_m=MOUNT, max_range_m=5.6)
    mapper.add_feedback(base.latest())
    assert mapper.odometry.at(0.0) == Pose2D()
    assert mapper.add(laser.latest()) and len(mapper.scans) == 1

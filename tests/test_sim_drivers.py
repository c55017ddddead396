"""The simulated base and laser: laser ranges against known geometry and a map's walls,
odometry with its errors, bumpers, the command timeout, data that follows simulated time
and reading that changes nothing, and determinism under a seed."""

import math

import numpy as np
import pytest

from drivers.fakes import URG_ANGLES
from drivers.interfaces import Pose2D
from robot_app.planning.grid import CellState, OccupancyGrid
from sim.sim_drivers import BaseNoise, SimBase, SimClock, SimLaser
from sim.world import ObjectSpec, World
from tests.sensor_helpers import foam

WALL = [(2.0, -3.0, 2.0, 3.0)]


def beam(angle_deg):
    return int(np.argmin(np.abs(URG_ANGLES - math.radians(angle_deg))))


def test_laser_ranges_against_a_wall_and_a_post():
    post = ObjectSpec("post", Pose2D(1.0, 0.5, 0.0), radius_m=0.1, fixed=True)
    w = World(foam(), [post], walls=WALL)
    laser = SimLaser(w, mount_x_m=0.1, noise_m=0.0)
    laser.open()
    r = laser.ranges_at(w.robot_pose)
    face = 2.0 - 0.01 - 0.1                 # a wall segment is 2 cm thick; the mount 0.1 m
    assert r[beam(0)] == pytest.approx(face, abs=1e-3)
    a = URG_ANGLES[beam(-30)]
    assert r[beam(-30)] == pytest.approx(face / math.cos(a), abs=1e-3)
    bearing = math.atan2(0.5, 0.9)
    k = beam(math.degrees(bearing))
    assert r[k] == pytest.approx(math.hypot(0.9, 0.5) - 0.1, abs=0.01)
    scan = laser.latest()
    assert len(scan.ranges_m) == 682
    assert scan.angles_rad[0] == pytest.approx(math.radians(-119.5), abs=0.01)
    assert np.isnan(scan.ranges_m[beam(119)])                     # nothing within 5.6 m behind


def test_laser_sees_a_maps_walls():
    state = np.full((60, 60), CellState.FREE, np.uint8)           # 3 m x 3 m at 5 cm
    state[:, 50] = CellState.OCCUPIED                              # a wall at x = 2.5 m
    grid = OccupancyGrid.from_state(state, 0.05, (0.0, 0.0, 0.0))
    w = World(foam(), [], start=Pose2D(0.5, 1.5, 0.0))
    assert w.add_map_walls(grid) == 60
    r = SimLaser(w, mount_x_m=0.0, noise_m=0.0).ranges_at(w.robot_pose)
    assert r[beam(0)] == pytest.approx(2.5 - 0.5, abs=0.03)


def test_laser_ranges_are_those_of_pymunks_own_segment_query():
    """The scan's C-level query gives what pymunk's public query gives, beam by beam, on
    walls, circles, polygons turned any way and a map's boxes, from poses all over."""
    rng = np.random.default_rng(3)
    objs = [ObjectSpec(f"c{i}", Pose2D(*rng.uniform(0.5, 3.5, 2), 0.0),
                       radius_m=float(rng.uniform(0.05, 0.3))) for i in range(4)]
    objs += [ObjectSpec(f"p{i}", Pose2D(*rng.uniform(0.5, 3.5, 2), float(rng.uniform(-3, 3))),
                        vertices=[(-0.2, -0.1), (0.25, -0.15), (0.2, 0.2), (-0.1, 0.15)],
                        mass_kg=2.0) for i in range(4)]
    state = np.full((80, 80), CellState.FREE, np.uint8)
    state[10:14, 30:70] = CellState.OCCUPIED
    grid = OccupancyGrid.from_state(state, 0.05, (0.0, 0.0, 0.0))
    w = World(foam(), objs, walls=[(0, 0, 4, 0), (4, 0, 4, 4), (4, 4, 0, 4), (0, 4, 0, 0)],
              start=Pose2D(2.0, 2.0, 0.3))
    w.add_map_walls(grid)
    laser = SimLaser(w, mount_x_m=0.1, noise_m=0.0)
    hits = 0
    for _ in range(12):
        pose = Pose2D(*rng.uniform(0.3, 3.7, 2), float(rng.uniform(-math.pi, math.pi)))
        got = laser.ranges_at(pose)
        ox, oy = pose.x + 0.1 * math.cos(pose.theta), pose.y + 0.1 * math.sin(pose.theta)
        want = np.full(len(URG_ANGLES), np.inf)
        for k, a in enumerate(pose.theta + URG_ANGLES):
            end = (ox + laser.max_range_m * math.cos(a), oy + laser.max_range_m * math.sin(a))
            hit = w.space.segment_query_first((ox, oy), end, 0.0, laser._filter)
            if hit is not None:
                want[k] = hit.alpha * laser.max_range_m
        assert np.array_equal(got, want)
        hits += int(np.isfinite(got).sum())
    assert hits > 12 * 600                     # a closed room: nearly every beam returns


def test_odometry_follows_the_wheels_with_its_errors():
    w = World(foam(), [])
    base = SimBase(w, BaseNoise(scale=0.02, per_m=0.0, per_rad=0.0), seed=1)
    base.open()
    clock = SimClock(w)
    for _ in range(40):
        base.drive(0.25, 0.0)
        clock.advance(0.1)
        fb = base.latest()
    true = w.robot_pose.x
    assert true > 0.8
    # the scale error (the body lags its wheels by a millimetre as it sets off)
    assert fb.odometry.x == pytest.approx(1.02 * true, rel=3e-3)
    assert fb.t_s == pytest.approx(4.0, abs=w.dt)


def test_a_wall_presses_the_centre_bumper_and_a_stale_command_stops():
    w = World(foam(), [], walls=WALL)
    base, clock = SimBase(w, seed=2), SimClock(w)
    base.open()
    for _ in range(80):
        base.drive(0.3, 0.0)
        clock.advance(0.1)
    assert "centre" in base.latest().bumpers
    w2 = World(foam(), [])
    b2, c2 = SimBase(w2), SimClock(w2)
    b2.open()
    b2.drive(0.3, 0.0)
    c2.advance(0.5)
    assert w2.cmd == (0.3, 0.0)       # within the timeout the command holds
    c2.advance(0.5)                   # 1 s without a command: the base stops, unread
    c2.advance(1.0)
    assert abs(w2.vel[0]) < 1e-6


def test_same_seed_same_scans_other_seed_other_noise():
    def scans(seed):
        w = World(foam(), [], walls=WALL)
        laser = SimLaser(w, seed=seed)
        laser.open()
        return laser.latest().ranges_m
    a, b, c = scans(5), scans(5), scans(6)
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, c, equal_nan=True)


def test_the_base_reports_cliffs_and_wheel_drops():
    w = World(foam(), [], drops=[[(0.3, -0.5), (1.0, -0.5), (1.0, 0.5), (0.3, 0.5)]])
    base, clock = SimBase(w), SimClock(w)
    base.open()
    seen = []
    while w.t < 4.0:
        base.drive(0.2, 0.0)
        clock.advance(0.02)
        fb = base.latest()
        seen.append((fb.cliffs, fb.wheel_drops, fb.safety_stop))
    first = next(k for k, s in enumerate(seen) if s[0])
    dropped = next(k for k, s in enumerate(seen) if s[1])
    assert first < dropped and seen[first][2] and seen[-1][1] == {"left", "right"}


class FakeWall:
    """A wall clock for the pacing tests, shaped like the ``time`` module: only sleeping
    (and the test) moves it on."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t
        self.slept: list[float] = []

    def monotonic(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.t += s


def test_real_time_pacing_waits_for_the_wall_clock_and_headless_never_waits():
    wall = FakeWall(100.0)
    paced = SimClock(World(foam(), []), real_time=True, now=wall.monotonic,
                     sleep=wall.sleep)
    for _ in range(50):
        wall.t += 0.005                     # the host takes 5 ms a 20 ms step
        paced.advance(0.02)
    assert wall.t - 100.0 == pytest.approx(paced(), abs=0.01)
    assert all(s == pytest.approx(0.015, abs=0.005) for s in wall.slept[1:])
    # a host slower than real time is not raced to catch up, nor made to wait
    wall.slept.clear()
    for _ in range(20):
        wall.t += 0.05
        paced.advance(0.02)
    assert not wall.slept
    headless = SimClock(World(foam(), []), now=wall.monotonic, sleep=wall.sleep)
    headless.advance(1.0)
    assert not wall.slept and headless() == pytest.approx(1.0, abs=0.01)


def test_wheels_slip_against_a_wall_and_odometry_runs_on():
    w = World(foam(), [], walls=[(0.5, -1.0, 0.5, 1.0)])
    base = SimBase(w, BaseNoise(scale=0.0, per_m=0.0, per_rad=0.0, gyro_drift_rad_s=0.0))
    base.open()
    clock = SimClock(w)
    for _ in range(100):                       # 2 s at 0.3 m/s: a wall after about 0.3 m
        base.drive(0.3, 0.0)
        clock.advance(0.02)
        fb = base.latest()
    assert w.robot_pose.x == pytest.approx(0.5 - 0.01 - 0.18, abs=0.01)
    assert fb.odometry.x > w.robot_pose.x + 0.2               # the wheels spun on
    assert fb.gyro_heading_rad == pytest.approx(w.robot_pose.theta, abs=1e-3)


def test_feedback_and_scans_follow_simulated_time_and_reading_changes_nothing():
    w = World(foam(), [], walls=WALL)
    base, laser = SimBase(w, seed=4), SimLaser(w, seed=4)
    assert base.latest() is None and laser.latest() is None     # not open yet
    base.open()
    laser.open()
    feedback, scans = [], []

    def record(world):
        fb, s = base.latest(), laser.latest()
        if not feedback or fb is not feedback[-1]:
            feedback.append(fb)
        if not scans or s is not scans[-1]:
            scans.append(s)
    w.add_step_hook(record)
    base.drive(0.2, 0.1)
    SimClock(w).advance(1.0)
    # 50 Hz feedback and 10 Hz scans in simulated time, from t = 0
    assert [round(f.t_s / 0.02) for f in feedback] == list(range(51))
    assert [round(s.t_s / 0.1) for s in scans] == list(range(11))
    assert all(abs(f.t_s - round(f.t_s / 0.02) * 0.02) < w.dt for f in feedback)
    # reading, however often, draws no noise and moves no odometry
    state = (base.rng.bit_generator.state, laser.rng.bit_generator.state, base.odometry)
    for _ in range(100):
        assert base.latest() is feedback[-1] and laser.latest() is scans[-1]
    assert (base.rng.bit_generator.state, laser.rng.bit_generator.state,
            base.odometry) == state


def test_same_commands_same_data_however_often_it_is_read():
    def run(reads_per_tick):
        w = World(foam(), [], walls=WALL)
        base, laser = SimBase(w, seed=9), SimLaser(w, seed=9)
        base.open()
        laser.open()
        clock = SimClock(w)
        out = []
        for k in range(60):
            base.drive(0.25, 0.3 * (k % 3 - 1))
            clock.advance(0.02)
            for _ in range(reads_per_tick):
                fb, s = base.latest(), laser.latest()
            out.append((fb.odometry, fb.gyro_heading_rad, s.ranges_m.tobytes()))
        return out
    assert run(1) == run(7)


def test_drive_and_stop_from_another_thread_while_the_world_steps():
    import threading
    w = World(foam(), [])
    base = SimBase(w)
    base.open()
    clock = SimClock(w)
    done = threading.Event()

    def commands():
        while not done.is_set():
            base.drive(0.2, 0.0)
        base.stop()
    t = threading.Thread(target=commands)
    t.start()
    for _ in range(50):
        clock.advance(0.02)
    done.set()
    t.join()
    assert w.robot_pose.x > 0.05 and w.cmd == (0.0, 0.0)


def test_the_base_records_sounds_and_leds_and_close_stops_it():
    w = World(foam(), [])
    base = SimBase(w)
    base.open()
    base.sound("error")
    base.led("led1", "red")
    assert base.sounds == ["error"] and base.leds == {"led1": "red"}
    with pytest.raises(ValueError):
        base.led("led1", "blue")
    base.drive(0.3, 0.0)
    base.close()
    base.close()
    assert w.cmd == (0.0, 0.0)
    last = base.latest()
    SimClock(w).advance(0.1)
    assert base.latest() is last                                   # no longer sampled

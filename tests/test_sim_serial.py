"""The real Kobuki and URG-04LX drivers drive the simulated robot through the protocol
emulators over pseudo-terminals."""

import math
import threading
import time

import numpy as np
import pytest

from drivers.hokuyo.driver import HokuyoLaser
from drivers.kobuki.driver import KobukiBase
from drivers.sections import BaseSection, LaserSection
from sim.sim_serial import SimHokuyoEmulator, SimKobukiEmulator
from sim.world import World
from tests.sensor_helpers import foam
from tests.test_kobuki_driver import wait_for


def test_real_drivers_drive_the_simulated_robot_to_a_wall(tmp_path):
    world = World(foam(), [], walls=[(0.6, -2.0, 0.6, 2.0)])
    lock = threading.Lock()
    kob = SimKobukiEmulator(str(tmp_path / "kobuki"), world, lock).start()
    urg = SimHokuyoEmulator(str(tmp_path / "hokuyo"), world, lock).start()
    base = KobukiBase(BaseSection(port=kob.path))
    laser = HokuyoLaser(LaserSection(port=urg.path))
    base.open()
    laser.open()
    try:
        assert wait_for(lambda: base.connected and base.latest() is not None)
        assert wait_for(lambda: laser.latest() is not None)
        scan = laser.latest()
        ahead = scan.ranges_m[np.argmin(np.abs(scan.angles_rad))]
        assert ahead == pytest.approx(0.6 - 0.01 - 0.1, abs=0.01)     # wall face, mount
        # drive until the bumper: the wheels stop where the wall is
        assert wait_for(lambda: (base.drive(0.2, 0.0), "centre" in base.latest().bumpers)[1],
                        timeout=8.0)
        base.stop()
        fb = base.latest()
        assert world.robot_pose.x == pytest.approx(0.6 - 0.01 - 0.18, abs=0.02)
        assert fb.odometry.x == pytest.approx(world.robot_pose.x, abs=0.02)
        stopped = time.monotonic()
        assert wait_for(lambda: laser.latest().t_s > stopped)        # a scan from there
        later = laser.latest()
        near = later.ranges_m[np.argmin(np.abs(later.angles_rad))]
        assert near < ahead - 0.3 and math.isfinite(near)
    finally:
        laser.close()
        base.close()
        urg.stop()
        kob.stop()


def test_the_real_driver_reads_the_simulated_cliffs_and_wheel_drops(tmp_path):
    """Driving at a drop: the front cliff sensor stops the base at its edge and holds it
    there; over the edge, both wheels drop."""
    world = World(foam(), [], drops=[[(0.35, -1.0), (1.5, -1.0), (1.5, 1.0), (0.35, 1.0)]])
    lock = threading.Lock()
    kob = SimKobukiEmulator(str(tmp_path / "kobuki"), world, lock).start()
    base = KobukiBase(BaseSection(port=kob.path))
    base.open()
    try:
        assert wait_for(lambda: base.connected and base.latest() is not None)
        assert wait_for(lambda: (base.drive(0.2, 0.0), "centre" in base.latest().cliffs)[1],
                        timeout=8.0)
        assert world.robot_pose.x == pytest.approx(0.35 - 0.85 * 0.18, abs=0.03)
        # while the cliff sensor sees no floor the driver holds the stop: driving on is
        # refused on the wire (the base only coasts to a halt)
        still, last, end = 0, None, time.monotonic() + 10.0
        while still < 10 and time.monotonic() < end:      # until it has coasted to rest
            base.drive(0.2, 0.0)
            time.sleep(0.02)
            x = world.robot_pose.x
            still = still + 1 if last is not None and abs(x - last) < 1e-4 else 0
            last = x
        at_edge = world.robot_pose.x
        for _ in range(15):
            base.drive(0.2, 0.0)
            time.sleep(0.02)
        assert kob.state.speed_mm_s == 0
        assert world.robot_pose.x == pytest.approx(at_edge, abs=0.002)
        assert at_edge < 0.35 - 0.18 / 2            # the wheels are still on the floor
        # pushed over the edge by hand, the wheels drop in and the base reports it
        with lock:
            world.robot.position = world.control.position = (0.7, 0.0)
        assert wait_for(lambda: base.latest().wheel_drops == {"left", "right"}, timeout=8.0)
        assert world.stuck
    finally:
        base.close()
        kob.stop()

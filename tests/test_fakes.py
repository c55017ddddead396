import math

import numpy as np
import pytest

from drivers.camera.driver import CameraError
from drivers.fakes import FakeBase, FakeCamera, FakeLaser
from drivers.hokuyo.driver import LaserError


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_fake_base_drives_times_out_and_stops_on_bumper():
    c = Clock()
    b = FakeBase(c)
    b.drive(0.2, 0.0)
    c.t = 0.5
    assert b.feedback().odometry.x == pytest.approx(0.1)
    c.t = 1.5                                     # it stopped 0.6 s after the command
    assert b.feedback().odometry.x == pytest.approx(0.12)
    b.drive(0.0, math.pi / 2)
    c.t = 2.5
    assert b.feedback().odometry.theta == pytest.approx(math.pi / 2 * 0.6)
    assert b.feedback().odometry.x == pytest.approx(0.12)
    b.drive(0.2, 0.0)
    b.bumpers.add("left")
    c.t = 3.0
    fb = b.feedback()
    assert fb.safety_stop and fb.wheel_speed_m_s == (0.0, 0.0)
    b.fault = "unplugged"
    assert b.feedback() is None


def test_fake_laser_and_camera_faults():
    c = Clock()
    r = np.full(682, 2.0)
    r[10] = 0.005
    las = FakeLaser(c, r)
    s = las.scan()
    assert len(s.angles_rad) == 682 and not s.valid[10] and np.isnan(s.ranges_m[10])
    las.fault = "stalled"
    with pytest.raises(LaserError, match="stalled"):
        las.scan()
    cam = FakeCamera(c, [np.zeros((2, 2, 3), np.uint8)])
    assert cam.read().index == 1
    with pytest.raises(CameraError, match="no more frames"):
        cam.read()

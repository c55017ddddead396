import math

import numpy as np
import pytest

from drivers.fakes import FakeBase, FakeCamera, FakeLaser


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
    assert b.latest().odometry.x == pytest.approx(0.1)
    c.t = 1.5                                     # it stopped 0.6 s after the command
    assert b.latest().odometry.x == pytest.approx(0.12)
    b.drive(0.0, math.pi / 2)
    c.t = 2.5
    assert b.latest().odometry.theta == pytest.approx(math.pi / 2 * 0.6)
    assert b.latest().odometry.x == pytest.approx(0.12)
    b.drive(0.2, 0.0)
    b.bumpers.add("left")
    c.t = 3.0
    fb = b.latest()
    assert fb.safety_stop and fb.wheel_speed_m_s == (0.0, 0.0)
    b.fault = "unplugged"
    assert b.latest() is None


def test_fake_base_records_sounds_and_leds_and_closing_stops_it():
    c = Clock()
    b = FakeBase(c)
    b.open()
    b.sound("button")
    b.led("led1", "green")
    b.led("led2", "orange")
    assert b.sounds == ["button"] and b.leds == {"led1": "green", "led2": "orange"}
    with pytest.raises(ValueError, match="sound sequence 'beep'"):
        b.sound("beep")
    with pytest.raises(ValueError, match="led3"):
        b.led("led3", "red")
    b.drive(0.2, 0.0)
    b.close()
    b.close()                                     # idempotent
    assert b.cmd == (0.0, 0.0) and b.closed


def test_fake_laser_scans_at_10_hz_and_goes_silent_on_a_fault():
    c = Clock()
    r = np.full(682, 2.0)
    r[10] = 0.005
    las = FakeLaser(c, r)
    las.open()
    s = las.latest()
    assert len(s.angles_rad) == 682 and not s.valid[10] and np.isnan(s.ranges_m[10])
    c.t = 0.09
    assert las.latest() is s                      # the same period: the same scan
    c.t = 0.1 - 1e-12                             # a clock summed in steps: still 0.1
    assert las.latest().t_s == pytest.approx(0.1) and las.latest() is not s
    c.t = 0.35
    assert las.latest().t_s == 0.35               # made when first read in its period
    c.t = 0.39
    assert las.latest().t_s == 0.35
    las.fault = "stalled"
    assert las.latest() is None


def test_fake_camera_moves_on_one_frame_per_period_and_reports_the_end():
    c = Clock()
    frames = [np.full((2, 2, 3), i, np.uint8) for i in range(4)]
    cam = FakeCamera(c, frames, fps=10.0)
    cam.open()
    first = cam.latest()
    assert first.index == 1 and cam.latest() is first
    c.t = 0.1
    assert cam.latest().index == 2
    c.t = 0.35                                    # a slow reader: one frame skipped
    f = cam.latest()
    assert f.index == 4 and int(f.image[0, 0, 0]) == 3 and f.t_s == 0.35
    c.t = 0.4
    assert cam.latest() is None and cam.fault == "fake camera: no more frames"

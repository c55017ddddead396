"""Drivers built from their config sections; real, fake and emulated ones are
interchangeable because they implement the same interfaces."""

from __future__ import annotations

import time
from collections.abc import Callable

from drivers.camera.driver import CameraConfig, UsbCamera
from drivers.fakes import FakeBase, FakeCamera, FakeLaser
from drivers.hokuyo.driver import HokuyoConfig, HokuyoLaser
from drivers.kobuki.driver import KobukiBase, KobukiConfig
from robot_app.config import BaseSection, CameraSection, LaserSection


def make_base(sec: BaseSection, clock: Callable[[], float] = time.monotonic):
    if sec.driver == "fake":
        return FakeBase(clock, sec.cmd_timeout_s)
    return KobukiBase(KobukiConfig(port=sec.port, cmd_timeout_s=sec.cmd_timeout_s,
                                   feedback_timeout_s=sec.feedback_timeout_s,
                                   reconnect_s=sec.reconnect_s), clock)


def make_laser(sec: LaserSection, clock: Callable[[], float] = time.monotonic):
    if sec.driver == "fake":
        return FakeLaser(clock)
    return HokuyoLaser(HokuyoConfig(port=sec.port, first_step=sec.first_step,
                                    last_step=sec.last_step, stall_s=sec.stall_s), clock)


def make_camera(sec: CameraSection, clock: Callable[[], float] = time.monotonic,
                frames=()):
    if sec.driver == "fake":
        return FakeCamera(clock, frames)
    return UsbCamera(CameraConfig(device=sec.device, width=sec.width, height=sec.height,
                                  fps=sec.fps, focus=None if sec.focus < 0 else sec.focus,
                                  exposure=None if sec.exposure < 0 else sec.exposure,
                                  timeout_s=sec.timeout_s), clock)

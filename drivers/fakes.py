"""In-process fakes of the base, the laser and the camera, for behaviour tests: they
implement the interfaces, run on an injectable clock and take faults on request."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from drivers.camera.driver import CameraError
from drivers.hokuyo.driver import LaserError
from drivers.interfaces import BaseFeedback, CameraFrame, LaserScan, Pose2D, advance
from drivers.kobuki.protocol import WHEEL_BASE_M

URG_STEPS = np.arange(44, 726)
URG_ANGLES = (URG_STEPS - 384) * (2 * math.pi / 1024)


class FakeBase:
    """A unicycle following (v, omega) with the host-side command timeout; bumpers,
    cliffs, wheel drops and buttons are set by the test; ``fault`` makes it silent."""

    def __init__(self, clock: Callable[[], float], cmd_timeout_s: float = 0.6) -> None:
        self.clock = clock
        self.cmd_timeout_s = cmd_timeout_s
        self.pose = Pose2D()
        self.cmd = (0.0, 0.0)
        self.cmd_t = -1e9
        self.t = clock()
        self.bumpers: set[str] = set()
        self.cliffs: set[str] = set()
        self.wheel_drops: set[str] = set()
        self.buttons: set[str] = set()
        self.battery_v = 16.0
        self.fault: str | None = None
        self.log: list[tuple[float, float, float]] = []

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        self._advance()
        self.cmd, self.cmd_t = (float(v_m_s), float(omega_rad_s)), self.clock()
        self.log.append((self.cmd_t, *self.cmd))

    def stop(self) -> None:
        self.drive(0.0, 0.0)

    def _advance(self) -> None:
        now = self.clock()
        start, self.t = self.t, now
        # the command holds until its timeout, then the wheels stop
        expire = self.cmd_t + self.cmd_timeout_s
        moving_until = min(now, max(start, expire))
        dt = max(0.0, moving_until - start)
        v, w = (0.0, 0.0) if self.bumpers or self.cliffs or self.wheel_drops else self.cmd
        self.pose = advance(self.pose, v * dt, w * dt)

    def current(self) -> tuple[float, float]:
        """What the wheels do: the command, unless stale or a safety input is active."""
        if self.bumpers or self.cliffs or self.wheel_drops:
            return 0.0, 0.0
        if self.clock() - self.cmd_t > self.cmd_timeout_s:
            return 0.0, 0.0
        return self.cmd

    def feedback(self) -> BaseFeedback | None:
        if self.fault:
            return None
        self._advance()
        v, w = self.current()
        half = 0.5 * WHEEL_BASE_M * w
        return BaseFeedback(t_s=self.t, stamp_s=self.t % 65.536, odometry=self.pose,
                            wheel_speed_m_s=(v - half, v + half),
                            gyro_heading_rad=self.pose.theta, gyro_rate_rad_s=w,
                            bumpers=frozenset(self.bumpers), cliffs=frozenset(self.cliffs),
                            wheel_drops=frozenset(self.wheel_drops),
                            buttons=frozenset(self.buttons), battery_v=self.battery_v)


class FakeLaser:
    """Scans of a fixed profile (m per beam, URG-04LX geometry); ``fault`` makes scan()
    fail as a stalled scanner would."""

    def __init__(self, clock: Callable[[], float], ranges_m: np.ndarray | None = None) -> None:
        self.clock = clock
        self.ranges = np.full(len(URG_STEPS), 3.0) if ranges_m is None else np.asarray(
            ranges_m, dtype=float)
        self.fault: str | None = None

    def scan(self) -> LaserScan:
        if self.fault:
            raise LaserError(f"fake laser: {self.fault}")
        valid = np.isfinite(self.ranges) & (self.ranges >= 0.02)
        t = self.clock()
        return LaserScan(ranges_m=np.where(valid, self.ranges, np.nan), angles_rad=URG_ANGLES,
                         t_s=t, stamp_s=t, valid=valid)


class FakeCamera:
    """Frames from a list or an iterator; ``fault`` makes read() time out."""

    def __init__(self, clock: Callable[[], float], frames: list[np.ndarray] | Iterator) -> None:
        self.clock = clock
        self._frames = iter(frames)
        self._n = 0
        self.fault: str | None = None

    def read(self) -> CameraFrame:
        if self.fault:
            raise CameraError(f"fake camera: {self.fault}")
        try:
            img = next(self._frames)
        except StopIteration:
            raise CameraError("fake camera: no more frames") from None
        self._n += 1
        return CameraFrame(image=img, t_s=self.clock(), index=self._n)


__all__ = ["FakeBase", "FakeLaser", "FakeCamera"]

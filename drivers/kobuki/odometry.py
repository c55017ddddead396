"""Odometry from Kobuki encoder ticks (16-bit, wrapping) and heading from its gyro."""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.interfaces import Pose2D, wrap_angle
from drivers.kobuki.protocol import WHEEL_BASE_M

TICK_TO_RAD = 0.002436916871363930      # wheel rad per encoder tick
WHEEL_RADIUS_M = 0.035


def tick_delta(now: int, before: int) -> int:
    """Signed tick difference across the 16-bit wrap."""
    d = (now - before) & 0xFFFF
    return d - 0x10000 if d >= 0x8000 else d


@dataclass
class Odometry:
    """Integrates wheel travel; the heading comes from the gyro when it is available
    (as the reference driver does), else from the wheel difference."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    use_gyro: bool = True
    _left: int | None = None
    _right: int | None = None
    _stamp_ms: int | None = None
    _gyro0: float | None = None
    speeds: tuple[float, float] = (0.0, 0.0)

    def update(self, left_ticks: int, right_ticks: int, stamp_ms: int,
               gyro_rad: float | None = None) -> Pose2D:
        """Advance by one feedback packet; returns the pose (m, rad)."""
        if self._left is None:
            self._left, self._right, self._stamp_ms = left_ticks, right_ticks, stamp_ms
            self._gyro0 = gyro_rad
            return self.pose()
        dl = tick_delta(left_ticks, self._left) * TICK_TO_RAD * WHEEL_RADIUS_M
        dr = tick_delta(right_ticks, self._right) * TICK_TO_RAD * WHEEL_RADIUS_M
        dt = tick_delta(stamp_ms, self._stamp_ms) / 1000.0
        self._left, self._right, self._stamp_ms = left_ticks, right_ticks, stamp_ms
        ds = 0.5 * (dl + dr)
        if self.use_gyro and gyro_rad is not None and self._gyro0 is not None:
            new_theta = wrap_angle(gyro_rad - self._gyro0)
        else:
            new_theta = wrap_angle(self.theta + (dr - dl) / WHEEL_BASE_M)
        mid = self.theta + 0.5 * wrap_angle(new_theta - self.theta)
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.theta = new_theta
        if dt > 0:
            self.speeds = (dl / dt, dr / dt)
        return self.pose()

    def pose(self) -> Pose2D:
        return Pose2D(self.x, self.y, self.theta)


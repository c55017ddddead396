"""What behaviors use: small typed interfaces that real drivers, fakes and the simulator
all implement. SI units and ROS REP-103 frames (x forward, y left, z up,
counter-clockwise positive) inside; conversions happen at the driver edge."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class DriverError(RuntimeError):
    """A driver cannot be built or cannot deliver as configured; the message names the
    device or the config section and says what is wrong."""


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: x, y (m), theta (rad)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


def wrap_angle(a):
    """An angle (rad, float or array) folded into [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """a ⊕ b: ``b`` expressed in ``a``'s frame, taken to the world."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y,
                  wrap_angle(a.theta + b.theta))


def between(a: Pose2D, b: Pose2D) -> Pose2D:
    """⊖a ⊕ b: the motion from ``a`` to ``b`` in ``a``'s frame."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    dx, dy = b.x - a.x, b.y - a.y
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap_angle(b.theta - a.theta))


def advance(pose: Pose2D, ds: float, dtheta: float) -> Pose2D:
    """``pose`` driven ``ds`` (m) along an arc turning ``dtheta`` (rad), taken at its
    mid heading (the usual dead-reckoning step)."""
    mid = pose.theta + 0.5 * dtheta
    return Pose2D(pose.x + ds * math.cos(mid), pose.y + ds * math.sin(mid),
                  wrap_angle(pose.theta + dtheta))


@dataclass(frozen=True)
class BaseFeedback:
    """The base's latest state. ``t_s`` is the host's monotonic receive time, ``stamp_s``
    the base's own clock (wraps)."""

    t_s: float
    stamp_s: float
    odometry: Pose2D
    wheel_speed_m_s: tuple[float, float]          # left, right
    gyro_heading_rad: float
    gyro_rate_rad_s: float
    bumpers: frozenset[str] = frozenset()         # "left", "centre", "right"
    cliffs: frozenset[str] = frozenset()          # "left", "centre", "right"
    wheel_drops: frozenset[str] = frozenset()     # "left", "right"
    buttons: frozenset[str] = frozenset()         # "B0", "B1", "B2"
    battery_v: float = 0.0
    charger: str = "discharging"
    charging_source: str = "none"                 # "none", "dock", "adapter"

    @property
    def safety_stop(self) -> bool:
        """A bumper, a cliff or a lifted wheel: the base must stop at once."""
        return bool(self.bumpers or self.cliffs or self.wheel_drops)


@dataclass(frozen=True)
class LaserScan:
    """One scan: ranges (m, NaN where invalid), beam angles (rad, CCW from the front),
    host receive time and the sensor's timestamp (s)."""

    ranges_m: np.ndarray
    angles_rad: np.ndarray
    t_s: float
    stamp_s: float
    valid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))


@dataclass(frozen=True)
class CameraFrame:
    """The newest frame (H, W, 3) BGR uint8 and its capture time (monotonic s)."""

    image: np.ndarray
    t_s: float
    index: int = 0


class Base(Protocol):
    def drive(self, v_m_s: float, omega_rad_s: float) -> None: ...
    def stop(self) -> None: ...
    def feedback(self) -> BaseFeedback | None: ...


class Laser(Protocol):
    def scan(self) -> LaserScan: ...


class Camera(Protocol):
    def read(self) -> CameraFrame: ...

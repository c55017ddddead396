"""What behaviors use: small typed interfaces that real drivers, fakes and the simulator
all implement. SI units and ROS REP-103 frames (x forward, y left, z up,
counter-clockwise positive) inside; conversions happen at the driver edge.

Every driver has one life cycle, made for a single-threaded event loop: ``open()``
starts it, ``latest()`` hands out the newest data and never blocks, ``fault`` says what
is wrong (None while data flows), ``close()`` stops it and may be called again. The
real drivers read in a thread of their own and connect and reconnect by themselves, so
a missing device is a fault to report, not an exception to catch."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


class DriverError(RuntimeError):
    """A driver cannot be built or cannot deliver as configured; the message names the
    device or the config section and says what is wrong."""


class BaseError(DriverError):
    """The base cannot be built or driven as configured."""


class LaserError(DriverError):
    """The scanner cannot deliver (not connected, error status, timeout)."""


class CameraError(DriverError):
    """The camera cannot deliver as configured (no such device, file or folder)."""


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
    """A frame (H, W, 3) BGR uint8, its capture time (monotonic s) and its number in the
    stream (increasing; a gap is frames the reader skipped)."""

    image: np.ndarray
    t_s: float
    index: int = 0


class Driver(Protocol):
    """What every driver shares (see the module's docstring)."""

    #: what is wrong, in words naming the device; None while data flows
    fault: str | None

    def open(self) -> None:
        """Start delivering: the reader thread, the connection (retried by itself)."""

    def close(self) -> None:
        """Stop delivering and release the device; idempotent."""


class Base(Driver, Protocol):
    """The mobile base. ``drive`` and ``stop`` may be called from any thread (an
    emergency stop comes from a reader thread); a command holds for the base's command
    timeout, so a caller refreshes it faster than that."""

    def drive(self, v_m_s: float, omega_rad_s: float) -> None: ...
    def stop(self) -> None: ...

    def latest(self) -> BaseFeedback | None:
        """The newest feedback (None before the first); never blocks."""

    def sound(self, name: str) -> None:
        """Play one of ``drivers.kobuki.protocol.SOUND_SEQUENCES``."""

    def led(self, which: str, colour: str) -> None:
        """Set ``led1`` or ``led2`` to off, red, green or orange."""


class Laser(Driver, Protocol):
    def latest(self) -> LaserScan | None:
        """The newest scan (None before the first); never blocks. A reader compares
        ``t_s`` to tell a new scan from one it has seen."""


class Camera(Driver, Protocol):
    def latest(self) -> CameraFrame | None:
        """The newest frame (None before the first); never blocks. Frames carry an
        increasing ``index``, so a reader counts the frames it skipped."""

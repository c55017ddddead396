"""In-process fakes of the base, the laser and the camera, for behaviour tests: they
implement the interfaces (open, close, latest, fault), run on an injectable clock and
take faults on request: while a test sets ``fault``, ``latest()`` gives None."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable

import numpy as np

from drivers.interfaces import BaseFeedback, CameraFrame, LaserScan, Pose2D, advance
from drivers.kobuki import protocol as kp

URG_STEPS = np.arange(44, 726)
URG_ANGLES = (URG_STEPS - 384) * (2 * math.pi / 1024)
LASER_PERIOD_S = 0.1             # the URG-04LX scans at 10 Hz
_EPS = 1e-6                      # clock readings a hair short of a period count as in it


class SignalRecorder:
    """The base's sounds and LEDs, checked against the protocol and kept in ``sounds``
    and ``leds`` for a test to read (the fake base and the simulated one)."""

    sounds: list[str]
    leds: dict[str, str]

    def sound(self, name: str) -> None:
        kp.sound_sequence(name)                  # ValueError for a name the base lacks
        self.sounds.append(name)

    def led(self, which: str, colour: str) -> None:
        kp.check_led(which, colour)
        self.leds[which] = colour


class FakeBase(SignalRecorder):
    """A unicycle following (v, omega) with the host-side command timeout; bumpers,
    cliffs, wheel drops and buttons are set by the test; ``fault`` makes it silent.
    Sounds played and LED colours set are recorded in ``sounds`` and ``leds``; every
    command in ``log``."""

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
        self.sounds: list[str] = []
        self.leds: dict[str, str] = {}
        self.opened = self.closed = False
        self._lock = threading.Lock()        # drive() and stop() come from any thread

    def open(self) -> None:
        self.opened = True

    def close(self) -> None:
        """Zero velocity; idempotent."""
        if not self.closed:
            self.stop()
            self.closed = True

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        with self._lock:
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

    def latest(self) -> BaseFeedback | None:
        """The base's state at the clock's time (its motion integrated up to now)."""
        if self.fault:
            return None
        with self._lock:
            self._advance()
            v, w = self.current()
            pose, t = self.pose, self.t
        half = 0.5 * kp.WHEEL_BASE_M * w
        return BaseFeedback(t_s=t, stamp_s=t % 65.536, odometry=pose,
                            wheel_speed_m_s=(v - half, v + half),
                            gyro_heading_rad=pose.theta, gyro_rate_rad_s=w,
                            bumpers=frozenset(self.bumpers), cliffs=frozenset(self.cliffs),
                            wheel_drops=frozenset(self.wheel_drops),
                            buttons=frozenset(self.buttons), battery_v=self.battery_v)


class FakeLaser:
    """Scans of a fixed profile (m per beam, URG-04LX geometry), a new one in each 0.1 s
    period of the clock, made when first read in it: stamped with the clock then and
    holding the profile of that moment. ``fault`` silences it as a stalled scanner
    would."""

    def __init__(self, clock: Callable[[], float], ranges_m: np.ndarray | None = None) -> None:
        self.clock = clock
        self.ranges = np.full(len(URG_STEPS), 3.0) if ranges_m is None else np.asarray(
            ranges_m, dtype=float)
        self.fault: str | None = None
        self.opened = self.closed = False
        self._scan: LaserScan | None = None
        self._period: int | None = None

    def open(self) -> None:
        self.opened = True

    def close(self) -> None:
        self.closed = True

    def latest(self) -> LaserScan | None:
        if self.fault:
            return None
        k = math.floor(self.clock() / LASER_PERIOD_S + _EPS)
        if k != self._period:
            r = np.array(self.ranges, dtype=float)
            valid = np.isfinite(r) & (r >= 0.02)
            t = self.clock()
            self._scan = LaserScan(ranges_m=np.where(valid, r, np.nan), angles_rad=URG_ANGLES,
                                   t_s=t, stamp_s=t, valid=valid)
            self._period = k
        return self._scan


class FakeCamera:
    """Frames from a list or an iterator, moving on one frame per 1/fps of the clock
    from when it was opened (a reader that waits skips frames, and ``index`` shows it),
    stamped with the clock when read; at the end of the frames ``fault`` says so.
    ``fault`` set by a test silences it."""

    def __init__(self, clock: Callable[[], float], frames: Iterable[np.ndarray],
                 fps: float = 30.0) -> None:
        self.clock = clock
        self.fps = fps
        self._frames = iter(frames)
        self._t0 = clock()
        self._n = 0
        self._frame: CameraFrame | None = None
        self.fault: str | None = None
        self.opened = self.closed = False

    def open(self) -> None:
        if not self.opened:
            self.opened = True
            self._t0 = self.clock()

    def close(self) -> None:
        self.closed = True

    def latest(self) -> CameraFrame | None:
        if self.fault:
            return None
        due = math.floor((self.clock() - self._t0) * self.fps + _EPS) + 1
        while self._n < due:
            try:
                img = next(self._frames)
            except StopIteration:
                self.fault = "fake camera: no more frames"
                return None
            self._n += 1
            self._frame = CameraFrame(image=img, t_s=self.clock(), index=self._n)
        return self._frame


__all__ = ["FakeBase", "FakeLaser", "FakeCamera"]

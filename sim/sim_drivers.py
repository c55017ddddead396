"""Simulated drivers on a :class:`~sim.world.World`: the base and the laser implement
the drivers' interfaces, so behaviours cannot tell them from the Kobuki and the
URG-04LX. Time is a simulated clock stepped deterministically; every random number
comes from one seeded generator per driver.

Both sample the world in a step hook once opened, at the real devices' rates in
simulated time: feedback every 20 ms, a scan every 0.1 s. ``latest()`` only hands out
what was sampled, so reading is free of side effects and the same scene, seed and
commands give the same data however often it is read. ``drive`` and ``stop`` may come
from another thread while the main thread steps the world: they only set its command.

- :class:`SimBase`: odometry from the wheels' rolling (which slips where the body cannot
  follow their traction) with a scale error and noise per metre, a gyro with a slow
  drift, bumpers from the ring's contacts (left, centre, right by where the contact is),
  cliffs and wheel drops from the world's drops (and wheels lifted by a test), buttons
  injected by tests or the CLI, a slowly falling battery, and the host-side command
  timeout of the real driver.
- :class:`SimLaser`: URG-04LX geometry (682 beams over 240 deg, 20 mm to 5.6 m) ray-cast
  against the walls and objects, with range noise.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pymunk
from pymunk._chipmunk import ffi as _ffi
from pymunk._chipmunk import lib as _lib

from drivers.fakes import URG_ANGLES, SignalRecorder
from drivers.interfaces import BaseFeedback, LaserScan, Pose2D, advance, wrap_angle
from sim.world import WHEEL_Y_M, World

FEEDBACK_S = 0.02        # the Kobuki's feedback period (50 Hz)
SCAN_S = 0.1             # the URG-04LX's scan period (10 Hz)
_EPS = 1e-9              # a step this close to a period's start counts as in it


class SimClock:
    """Simulated seconds; :meth:`advance` steps the world in fixed physics steps. Headless
    it runs as fast as it can; with ``real_time`` it waits until the wall clock (``now``,
    s) has caught up with the simulated one, so a person or a real driver sees it at its
    own pace. A host that falls more than 0.25 s behind is paced from there on, not raced
    to catch up."""

    def __init__(self, world: World, real_time: bool = False,
                 now: Callable[[], float] | None = None,
                 sleep: Callable[[float], None] | None = None) -> None:
        self.world = world
        self.real_time = real_time
        self._now = now or (lambda: time.monotonic())
        self._sleep = sleep or (lambda s: time.sleep(s))
        self._origin: tuple[float, float] | None = None     # (wall, simulated) at start

    def __call__(self) -> float:
        return self.world.t

    def advance(self, seconds: float) -> None:
        if self.real_time and self._origin is None:
            self._origin = (self._now(), self.world.t)
        self.world.run(seconds)
        if self.real_time:
            wall0, sim0 = self._origin
            ahead = (self.world.t - sim0) - (self._now() - wall0)
            if ahead > 0:
                self._sleep(ahead)
            elif ahead < -0.25:
                # far behind (a slow host): start counting again from here
                self._origin = (self._now(), self.world.t)


@dataclass(frozen=True)
class BaseNoise:
    """Odometry and gyro errors: scale error (fraction), noise per metre and per radian
    driven (m per sqrt(m), rad per sqrt(rad)), gyro drift (rad/s)."""

    scale: float = 0.01
    per_m: float = 0.005
    per_rad: float = 0.01
    gyro_drift_rad_s: float = 0.0005


def bumpers(world: World) -> frozenset[str]:
    """Which of the Kobuki's three bumper segments the ring touches (by the contact's
    bearing from the front: centre within 30 deg, left and right to 100 deg)."""
    hit: set[str] = set()
    r = world.robot_pose
    for info in world.space.shape_query(world.ring):
        for p in info.contact_point_set.points:
            b = wrap_angle(math.atan2(p.point_a.y - r.y, p.point_a.x - r.x) - r.theta)
            if abs(b) <= math.radians(30):
                hit.add("centre")
            elif math.radians(30) < b <= math.radians(100):
                hit.add("left")
            elif -math.radians(100) <= b < -math.radians(30):
                hit.add("right")
    return frozenset(hit)


class _Periodic:
    """Due times ``start + k period`` in simulated time, counted (not summed) so they do
    not drift."""

    def __init__(self, start: float, period: float) -> None:
        self.start, self.period, self.k = start, period, 0

    def due(self, t: float) -> bool:
        """True once for each period whose start ``t`` has reached."""
        if t < self.start + self.k * self.period - _EPS:
            return False
        while self.start + self.k * self.period <= t + _EPS:
            self.k += 1
        return True


class SimBase(SignalRecorder):
    """The Kobuki's interface on the simulated robot. Sounds played and LED colours set
    are recorded in ``sounds`` and ``leds``; ``buttons`` is set by a test or the CLI."""

    def __init__(self, world: World, noise: BaseNoise | None = None, seed: int = 0,
                 cmd_timeout_s: float = 0.6) -> None:
        self.world = world
        self.noise = noise or BaseNoise()
        self.rng = np.random.default_rng(seed)
        self.cmd_timeout_s = cmd_timeout_s
        self.cmd_t = -1e9
        self.buttons: set[str] = set()
        self.battery_v = 16.5
        self.odometry = Pose2D()
        self.fault: str | None = "not open"
        self.sounds: list[str] = []
        self.leds: dict[str, str] = {}
        self._latest: BaseFeedback | None = None
        self._wheels_last = world.wheel_m
        self._gyro_bias = 0.0
        self._t_last = world.t
        self._clock: _Periodic | None = None
        self._lock = threading.Lock()          # the command against the timeout
        self._closed = False

    # --- the Base interface -------------------------------------------------------------

    def open(self) -> None:
        """Start sampling (the first feedback at once, then every 20 ms)."""
        if self._clock is not None or self._closed:
            return
        w = self.world
        self._wheels_last, self._t_last = w.wheel_m, w.t
        self._clock = _Periodic(w.t, FEEDBACK_S)
        w.add_step_hook(self._on_step)
        self._on_step(w)
        self.fault = None

    def close(self) -> None:
        """Zero velocity, stop sampling; idempotent."""
        if self._closed:
            return
        self.stop()
        self.world.remove_step_hook(self._on_step)
        self._closed = True

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        with self._lock:
            self.cmd_t = self.world.t
            self.world.drive(v_m_s, omega_rad_s)

    def stop(self) -> None:
        self.drive(0.0, 0.0)

    def latest(self) -> BaseFeedback | None:
        """The newest feedback (None before :meth:`open`); reading changes nothing."""
        return self._latest


    def bumpers(self) -> frozenset[str]:
        """Which of the three bumper segments the ring touches now."""
        return bumpers(self.world)

    # --- simulated time -------------------------------------------------------------------

    def _on_step(self, w: World) -> None:
        with self._lock:
            if w.t - self.cmd_t > self.cmd_timeout_s and w.cmd != (0.0, 0.0):
                w.drive(0.0, 0.0)                # the base stops on a stale command
        if self._clock.due(w.t):
            self._latest = self._measure(w)

    def _measure(self, w: World) -> BaseFeedback:
        now = w.robot_pose
        # odometry counts the wheels: where they slip (a wall, a heavy push past their
        # traction) it runs on while the robot stands
        (l0, r0), (l1, r1) = self._wheels_last, w.wheel_m
        self._wheels_last = w.wheel_m
        ds = 0.5 * ((l1 - l0) + (r1 - r0))
        dth = ((r1 - r0) - (l1 - l0)) / (2 * WHEEL_Y_M)
        n = self.noise
        ds_o = ds * (1 + n.scale) + self.rng.normal(0, n.per_m * math.sqrt(abs(ds)))
        dth_o = dth + self.rng.normal(0, n.per_rad * math.sqrt(abs(dth)))
        self.odometry = advance(self.odometry, ds_o, dth_o)
        dt = w.t - self._t_last
        self._t_last = w.t
        self._gyro_bias += n.gyro_drift_rad_s * dt
        self.battery_v = max(13.0, self.battery_v - 2e-5 * dt)
        v, om = w.vel
        half = WHEEL_Y_M * om
        return BaseFeedback(t_s=w.t, stamp_s=w.t % 65.536, odometry=self.odometry,
                            wheel_speed_m_s=(v - half, v + half),
                            gyro_heading_rad=wrap_angle(now.theta + self._gyro_bias),
                            gyro_rate_rad_s=om, bumpers=bumpers(w), cliffs=w.cliffs(),
                            wheel_drops=w.wheel_drops(), buttons=frozenset(self.buttons),
                            battery_v=self.battery_v)


class SimLaser:
    """The URG-04LX's interface: a scan of the world from the laser's mount, every 0.1 s
    of simulated time once opened."""

    MIN_M = 0.02

    def __init__(self, world: World, mount_x_m: float = 0.1, noise_m: float = 0.01,
                 seed: int = 0, max_range_m: float = 5.6) -> None:
        self.world = world
        self.mount_x_m = mount_x_m
        self.max_range_m = max_range_m
        self.noise_m = noise_m
        self.rng = np.random.default_rng(seed)
        self.fault: str | None = "not open"
        self._filter = pymunk.ShapeFilter(group=1)
        self._info = _ffi.new("cpSegmentQueryInfo *")
        self._latest: LaserScan | None = None
        self._clock: _Periodic | None = None
        self._closed = False

    def open(self) -> None:
        """Start scanning (the first scan at once, then every 0.1 s)."""
        if self._clock is not None or self._closed:
            return
        self._clock = _Periodic(self.world.t, SCAN_S)
        self.world.add_step_hook(self._on_step)
        self._on_step(self.world)
        self.fault = None

    def close(self) -> None:
        """Stop scanning; idempotent."""
        self.world.remove_step_hook(self._on_step)
        self._closed = True

    def latest(self) -> LaserScan | None:
        """The newest scan (None before :meth:`open`); reading changes nothing."""
        return self._latest

    def _on_step(self, w: World) -> None:
        if self._clock.due(w.t):
            self._latest = self._measure()

    def ranges_at(self, pose: Pose2D) -> np.ndarray:
        """True ranges (m, inf for no return) from a robot pose."""
        ox = pose.x + self.mount_x_m * math.cos(pose.theta)
        oy = pose.y + self.mount_x_m * math.sin(pose.theta)
        reach = self.max_range_m
        out = np.full(len(URG_ANGLES), np.inf)
        # the C query itself: pymunk's segment_query_first builds three Python objects
        # per call, which was most of a scan's cost (682 rays, ten scans a second)
        space, info, start, null = self.world.space._space, self._info, (ox, oy), _ffi.NULL
        a = pose.theta + URG_ANGLES
        ex, ey = (ox + reach * np.cos(a)).tolist(), (oy + reach * np.sin(a)).tolist()
        for k in range(len(a)):
            if _lib.cpSpaceSegmentQueryFirst(space, start, (ex[k], ey[k]), 0.0,
                                             self._filter, info) != null:
                out[k] = info.alpha * reach
        return out

    def _measure(self) -> LaserScan:
        r = self.ranges_at(self.world.robot_pose)
        r = r + self.rng.normal(0, self.noise_m, len(r))
        valid = np.isfinite(r) & (r >= self.MIN_M) & (r <= self.max_range_m)
        t = self.world.t
        return LaserScan(ranges_m=np.where(valid, r, np.nan), angles_rad=URG_ANGLES, t_s=t,
                         stamp_s=t, valid=valid)

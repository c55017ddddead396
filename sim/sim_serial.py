"""The simulated base and laser served through the protocol emulators over a pty, so the
real Kobuki and URG-04LX drivers drive the simulated robot.

The Kobuki emulator's own integration is replaced by the world: each 20 ms period the
Base Control command (speed, radius) becomes (v, omega) for the physics, the world steps,
and the encoders (the wheels' rolling, slip and all), bumpers, cliffs, wheel drops and
gyro report what the simulated robot did. The laser emulator's profile is ray-cast from
the world before each scan it sends.

Both pace the simulated clock: the Kobuki emulator's period advances the world (in real
time or as fast as it can); the laser reads it.
"""

from __future__ import annotations

import threading

import numpy as np

from drivers.hokuyo.emulator import STEPS, HokuyoEmulator
from drivers.kobuki.emulator import KobukiEmulator, wheel_speeds
from drivers.kobuki.odometry import WHEEL_BASE_M
from drivers.kobuki.protocol import BUMPER_BITS, CLIFF_BITS, WHEEL_DROP_BITS, bits_of
from sim.sim_drivers import SimLaser, bumpers
from sim.world import World

FIRST_STEP = 44                   # URG-04LX: steps 44 .. 725 measure


class SimKobukiEmulator(KobukiEmulator):
    """The Kobuki protocol on a simulated world (one shared lock with the laser)."""

    def __init__(self, path: str, world: World, lock: threading.Lock,
                 real_time: bool = True, command_timeout_s: float | None = None) -> None:
        super().__init__(path, real_time, command_timeout_s)
        self.world = world
        self.world_lock = lock
        self._wheels = world.wheel_m

    def _integrate(self, dt: float) -> None:
        st = self.state
        vl, vr = wheel_speeds(st.speed_mm_s, st.radius_mm)
        v, w = 0.5 * (vl + vr), (vr - vl) / WHEEL_BASE_M
        with self.world_lock:
            self.world.drive(v, w)
            self.world.run(dt)
            now = self.world.robot_pose
            touched = bumpers(self.world)
            cliffs, drops = self.world.cliffs(), self.world.wheel_drops()
        # the encoders count the wheels' rolling, which slips where the robot cannot follow
        (l0, r0), (l1, r1) = self._wheels, self.world.wheel_m
        self._wheels = (l1, r1)
        st.left_m += l1 - l0
        st.right_m += r1 - r0
        st.wheel_speeds = ((l1 - l0) / dt, (r1 - r0) / dt)
        st.x, st.y, st.theta = now.x, now.y, now.theta
        st.bumper = bits_of(touched, BUMPER_BITS)
        st.cliff = bits_of(cliffs, CLIFF_BITS)
        st.wheel_drop = bits_of(drops, WHEEL_DROP_BITS)
        st.stamp_ms = (st.stamp_ms + int(round(dt * 1000))) & 0xFFFF


class SimHokuyoEmulator(HokuyoEmulator):
    """The SCIP 2.0 protocol with scans of the simulated world."""

    def __init__(self, path: str, world: World, lock: threading.Lock,
                 mount_x_m: float = 0.1) -> None:
        super().__init__(path)
        self.world_lock = lock
        self.laser = SimLaser(world, mount_x_m, noise_m=0.0)

    def _refresh(self) -> None:
        with self.world_lock:
            r = self.laser.ranges_at(self.laser.world.robot_pose)
        mm = np.where(np.isfinite(r), np.round(r * 1000), 0).astype(np.int64)   # 0: no echo
        profile = np.zeros(STEPS, np.int64)
        profile[FIRST_STEP:FIRST_STEP + len(mm)] = mm
        self.profile = profile

    def _scan_command(self, cmd: str) -> None:
        self._refresh()
        super()._scan_command(cmd)

    def _stream_frame(self) -> None:
        self._refresh()
        super()._stream_frame()




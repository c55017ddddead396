"""A Kobuki emulator that speaks the real bytes over a pseudo-terminal.

It streams feedback every 20 ms (basic sensor data, docking IR, inertial, cliff ADC,
current, raw gyro, GP input), integrates the wheels kinematically from the last Base
Control, answers Request Extra and Get Controller Gain in the next frame, and validates
every incoming frame. Faults on request: garbage bytes, a bad checksum, a truncated
frame, a stall (no feedback), unplug (the port disappears) and replug.

Whether the real firmware stops the wheels when Base Control commands stop coming, no
source documents (kobuki_node does it on the host, after 0.6 s). So the emulator keeps the
last command by default, the worst case, and models a firmware command timeout only when
given one (``command_timeout_s``), counted in its own 20 ms periods.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

from drivers.interfaces import wrap_angle
from drivers.kobuki import protocol as kp
from drivers.kobuki.odometry import TICK_TO_RAD, WHEEL_BASE_M, WHEEL_RADIUS_M
from drivers.pty_link import PtyEmulator

PERIOD_S = 0.02
TICKS_PER_M = 1.0 / (TICK_TO_RAD * WHEEL_RADIUS_M)


@dataclass
class RobotState:
    """What the emulated robot is doing: pose (m, rad), encoders, inputs."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0
    left_m: float = 0.0
    right_m: float = 0.0
    wheel_speeds: tuple[float, float] = (0.0, 0.0)
    speed_mm_s: int = 0
    radius_mm: int = 0
    stamp_ms: int = 0
    bumper: int = 0
    cliff: int = 0
    wheel_drop: int = 0
    buttons: int = 0
    battery_dv: int = 157
    charger: int = 0
    commands: list[bytes] = field(default_factory=list)
    bad_frames: int = 0
    last_command_ms: int = 0          # emulated time of the last Base Control (ms, unwrapped)
    clock_ms: int = 0                 # emulated time since start (ms, unwrapped)
    timeout_stops: list[int] = field(default_factory=list)   # clock_ms of each timeout stop


def wheel_speeds(speed_mm_s: int, radius_mm: int) -> tuple[float, float]:
    """Rim speeds (m/s) of the left and right wheels for a Base Control command."""
    s = speed_mm_s / 1000.0
    b = WHEEL_BASE_M * 1000.0
    if radius_mm == 0:
        return s, s
    if radius_mm == 1:
        return -s, s
    r = float(radius_mm)
    if r > 1:
        return s * (r - b / 2) / (r + b / 2), s
    return s, s * (r + b / 2) / (r - b / 2)


class KobukiEmulator(PtyEmulator):
    """Run with :meth:`start`; the driver opens :attr:`path`."""

    STREAM_FAULTS = ("garbage", "bad_checksum", "truncated")
    NAME = "kobuki-emulator"

    def __init__(self, path: str, real_time: bool = True,
                 command_timeout_s: float | None = None) -> None:
        super().__init__(path)
        if command_timeout_s is not None and not command_timeout_s > 0:
            raise ValueError(f"kobuki emulator: command_timeout_s must be > 0 s, "
                             f"got {command_timeout_s}")
        self.state = RobotState()
        self.real_time = real_time
        self.command_timeout_ms = None if command_timeout_s is None \
            else int(round(command_timeout_s * 1000))
        self._finder = kp.PacketFinder(plausible=kp.plausible_command)
        self._pending: list[bytes] = []
        self._gyro_frame = 0

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            self.step()
            next_t += PERIOD_S
            if self.real_time:
                time.sleep(max(0.0, next_t - time.monotonic()))

    def step(self) -> None:
        """One 20 ms period: read commands, move, send a feedback frame."""
        with self._lock:
            for payload in self._finder.feed(self.link.read()):
                self._command(payload)
            self.state.bad_frames = self._finder.bad_checksums
            self._command_timeout()
            self._integrate(PERIOD_S)
            self.state.clock_ms += int(round(PERIOD_S * 1000))
            if self._stalled or self.link.master is None:
                return
            out = kp.frame(self._feedback())
            for f in self._faults:
                if f == "garbage":
                    out = bytes([0x55, 0xAA, 0x12, 0x00, 0xAA, 0x01, 0x99]) + out
                elif f == "bad_checksum":
                    out = out[:-1] + bytes([out[-1] ^ 0x5A]) + kp.frame(self._feedback())
                elif f == "truncated":
                    out = out[:len(out) // 2] + kp.frame(self._feedback())
            self._faults.clear()
            self.link.write(out)

    def _command(self, payload: bytes) -> None:
        i = 0
        while i + 2 <= len(payload):
            sid, n = payload[i], payload[i + 1]
            data = payload[i + 2:i + 2 + n]
            self.state.commands.append(payload[i:i + 2 + n])
            if sid == 0x01 and n == 4:
                self.state.speed_mm_s, self.state.radius_mm = struct.unpack("<hh", data)
                self.state.last_command_ms = self.state.clock_ms
            elif sid == 0x09 and n == 2:
                flags = struct.unpack("<H", data)[0]
                if flags & 0x01:
                    self._pending.append(kp.sub(0x0A, bytes([4, 0, 1, 0])))
                if flags & 0x02:
                    self._pending.append(kp.sub(0x0B, bytes([0, 2, 1, 0])))
                if flags & 0x08:
                    self._pending.append(kp.sub(0x13, struct.pack("<III", 97713968,
                                                                  842422349, 1361404194)))
            elif sid == 0x0E:
                self._pending.append(kp.sub(0x15, struct.pack("<BIII", 0, 100000, 100, 2000)))
            i += 2 + n

    def _command_timeout(self) -> None:
        st = self.state
        if self.command_timeout_ms is None or (st.speed_mm_s == 0 and st.radius_mm == 0):
            return
        if st.clock_ms - st.last_command_ms >= self.command_timeout_ms:
            st.speed_mm_s = st.radius_mm = 0
            st.timeout_stops.append(st.clock_ms)

    def _integrate(self, dt: float) -> None:
        st = self.state
        vl, vr = wheel_speeds(st.speed_mm_s, st.radius_mm)
        st.wheel_speeds = (vl, vr)
        st.left_m += vl * dt
        st.right_m += vr * dt
        v, w = 0.5 * (vl + vr), (vr - vl) / WHEEL_BASE_M
        st.x += v * math.cos(st.theta + 0.5 * w * dt) * dt
        st.y += v * math.sin(st.theta + 0.5 * w * dt) * dt
        st.theta = wrap_angle(st.theta + w * dt)
        st.stamp_ms = (st.stamp_ms + int(round(dt * 1000))) & 0xFFFF

    def _feedback(self) -> bytes:
        st = self.state
        le = int(round(st.left_m * TICKS_PER_M)) & 0xFFFF
        re = int(round(st.right_m * TICKS_PER_M)) & 0xFFFF
        basic = struct.pack("<HBBBHHbbBBBB", st.stamp_ms, st.bumper, st.wheel_drop, st.cliff,
                            le, re, 0, 0, st.buttons, st.charger, st.battery_dv, 0)
        w = (st.wheel_speeds[1] - st.wheel_speeds[0]) / WHEEL_BASE_M
        angle = int(round(math.degrees(st.theta) * 100))
        rate = max(-32768, min(32767, int(round(math.degrees(w) * 100))))
        self._gyro_frame = (self._gyro_frame + 1) & 0xFF
        gz = max(-32768, min(32767, int(round(math.degrees(w) / 0.00875))))
        gyro = bytes([self._gyro_frame, 6]) + struct.pack("<6h", 0, 0, gz, 0, 0, gz)
        payload = (kp.sub(0x01, basic) + kp.sub(0x03, b"\x00\x00\x00")
                   + kp.sub(0x04, struct.pack("<hh3x", angle, rate))
                   + kp.sub(0x05, struct.pack("<HHH", 1673, 1965, 1609))
                   + kp.sub(0x06, b"\x00\x00") + kp.sub(0x0D, gyro)
                   + kp.sub(0x10, struct.pack("<8H", 0, 4095, 4095, 4095, 4095, 0x0FF0, 0, 0)))
        while self._pending:
            payload += self._pending.pop(0)
        return payload

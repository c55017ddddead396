"""Kobuki serial protocol: framing, checksum, a resynchronising packet finder, every
documented feedback sub-payload, and the commands (``../shared/protocols/README.md``).

Frame: ``AA 55 <len> <sub-payloads> <cs>``, ``cs`` the XOR of ``len`` and the payload;
sub-payload ``[id][len][data]``; little-endian fields.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

HEADER = b"\xaa\x55"
WHEEL_BASE_M = 0.230
EPS = 1e-4


def checksum(body: bytes) -> int:
    """XOR of the length byte and the payload."""
    c = 0
    for b in body:
        c ^= b
    return c


def frame(payload: bytes) -> bytes:
    """Wrap sub-payloads into a frame (header, length, checksum)."""
    if not 1 <= len(payload) <= 255:
        raise ValueError(f"kobuki payload must be 1..255 bytes, got {len(payload)}")
    body = bytes([len(payload)]) + payload
    return HEADER + body + bytes([checksum(body)])


def sub(sub_id: int, data: bytes) -> bytes:
    return bytes([sub_id, len(data)]) + data


# --- commands (host -> robot) --------------------------------------------------------

def _i16(v: float) -> int:
    return max(-32768, min(32767, int(v)))          # truncation toward zero, as the driver


def speed_radius(v_m_s: float, omega_rad_s: float) -> tuple[int, int]:
    """(speed mm/s, radius mm) for a (v, omega) command, with the straight (radius 0)
    and turn-in-place (radius 1) special cases of the reference driver."""
    if abs(omega_rad_s) < EPS:
        return _i16(1000.0 * v_m_s), 0
    radius = 1000.0 * v_m_s / omega_rad_s
    if abs(v_m_s) < EPS or abs(radius) <= 1.0:
        return _i16(1000.0 * WHEEL_BASE_M * omega_rad_s / 2.0), 1
    half = 1000.0 * WHEEL_BASE_M / 2.0
    speed = (radius + half) * omega_rad_s if radius > 0 else (radius - half) * omega_rad_s
    return _i16(speed), _i16(radius)


def base_control_raw(speed_mm_s: int, radius_mm: int) -> bytes:
    """Sub-payload 0x01 Base Control as the firmware takes it (mm/s, mm)."""
    return sub(0x01, struct.pack("<hh", _i16(speed_mm_s), _i16(radius_mm)))


def base_control(v_m_s: float, omega_rad_s: float) -> bytes:
    """Sub-payload 0x01 Base Control for (v m/s, omega rad/s)."""
    return base_control_raw(*speed_radius(v_m_s, omega_rad_s))


def sound(frequency_hz: float, duration_ms: int) -> bytes:
    """Sub-payload 0x03: a note of ``frequency_hz`` for ``duration_ms`` (0-255 ms)."""
    if not frequency_hz > 0 or not 0 <= duration_ms <= 255:
        raise ValueError("sound: frequency must be above 0 Hz and duration 0-255 ms")
    note = int(round(1.0 / (frequency_hz * 0.00000275)))
    return sub(0x03, struct.pack("<HB", min(note, 0xFFFF), duration_ms))


SOUND_SEQUENCES = {"on": 0, "off": 1, "recharge": 2, "button": 3, "error": 4,
                   "cleaning_start": 5, "cleaning_end": 6}


def sound_sequence(name: str) -> bytes:
    """Sub-payload 0x04: one of the firmware's sound sequences."""
    if name not in SOUND_SEQUENCES:
        raise ValueError(f"sound sequence {name!r}: one of {', '.join(SOUND_SEQUENCES)}")
    return sub(0x04, bytes([SOUND_SEQUENCES[name]]))


EXTRA = {"hardware": 0x01, "firmware": 0x02, "udid": 0x08}


def request_extra(*what: str) -> bytes:
    """Sub-payload 0x09: ask for hardware / firmware versions and the unique id."""
    flags = 0
    for w in what or ("hardware", "firmware", "udid"):
        flags |= EXTRA[w]
    return sub(0x09, struct.pack("<H", flags))


LED_BITS = {("led1", "red"): 0x0100, ("led1", "green"): 0x0200, ("led2", "red"): 0x0400,
            ("led2", "green"): 0x0800}
LEDS = ("led1", "led2")
LED_COLOURS = ("off", "red", "green", "orange")
POWER_RAILS = 0x00F0


def check_led(which: str, colour: str) -> None:
    """Raise ValueError unless ``which`` is one of :data:`LEDS` and ``colour`` one of
    :data:`LED_COLOURS`."""
    if which not in LEDS:
        raise ValueError(f"led {which!r}: one of {', '.join(LEDS)}")
    if colour not in LED_COLOURS:
        raise ValueError(f"{which} colour {colour!r}: off, red, green or orange")


def outputs(digital: int = 0, power: int = POWER_RAILS, led1: str = "off",
            led2: str = "off") -> bytes:
    """Sub-payload 0x0C General Purpose Output: the whole 16-bit register (digital outs
    0-3, the four external power rails, two LEDs off/red/green/orange)."""
    if not 0 <= digital <= 0x0F or power & ~0x00F0:
        raise ValueError("outputs: digital is 0-15, power a mask of 0x10..0x80")
    bits = digital | power
    for led, colour in (("led1", led1), ("led2", led2)):
        check_led(led, colour)
        if colour in ("red", "orange"):
            bits |= LED_BITS[led, "red"]
        if colour in ("green", "orange"):
            bits |= LED_BITS[led, "green"]
    return sub(0x0C, struct.pack("<H", bits))


def set_gains(p: float, i: float, d: float, user: bool = True) -> bytes:
    """Sub-payload 0x0D: wheel controller gains (each sent as gain x 1000)."""
    vals = [int(round(g * 1000)) for g in (p, i, d)]
    if any(not 0 <= v <= 0xFFFFFFFF for v in vals):
        raise ValueError("controller gains must be 0 .. 4.29e6")
    return sub(0x0D, struct.pack("<BIII", 1 if user else 0, *vals))


def get_gains() -> bytes:
    """Sub-payload 0x0E: ask for the controller gains (answered by feedback 0x15)."""
    return sub(0x0E, b"\x00")


# --- feedback (robot -> host) ------------------------------------------------------

def _bits(v: int, names: dict[int, str]) -> list[str]:
    return [n for b, n in names.items() if v & b]


def bits_of(names, table: dict[int, str]) -> int:
    """The flag byte with the bits of ``names`` set (the inverse of a decoded list)."""
    return sum(b for b, n in table.items() if n in names)


#: Basic Sensor Data's flag bits (Kobuki protocol guide)
BUMPER_BITS = {1: "right", 2: "centre", 4: "left"}
WHEEL_DROP_BITS = {1: "right", 2: "left"}
CLIFF_BITS = {1: "right", 2: "centre", 4: "left"}


CHARGER = {0: "discharging", 2: "charged", 6: "charging"}


def _basic(d: bytes) -> dict:
    (ts, bump, drop, cliff, le, re, lp, rp, btn, chg, bat, oc) = struct.unpack(
        "<HBBBHHbbBBBB", d)
    return {"timestamp_s": ts / 1000.0,
            "bumpers": _bits(bump, BUMPER_BITS),
            "wheel_drops": _bits(drop, WHEEL_DROP_BITS),
            "cliffs": _bits(cliff, CLIFF_BITS),
            "left_encoder": le, "right_encoder": re, "left_pwm": lp, "right_pwm": rp,
            "buttons": _bits(btn, {1: "B0", 2: "B1", 4: "B2"}),
            "charger": CHARGER.get(chg & 0x0F, f"unknown({chg & 0x0F})"),
            "charging_source": ("adapter" if chg & 0x10 else "dock") if chg & 0x0F else "none",
            "battery_v": bat / 10.0,
            "overcurrent": _bits(oc, {1: "left", 2: "right"})}


IR = {1: "near_left", 2: "near_centre", 4: "near_right", 8: "far_centre", 16: "far_left",
      32: "far_right"}


def _docking(d: bytes) -> dict:
    r, c, left = d
    return {"right": _bits(r, IR), "central": _bits(c, IR), "left": _bits(left, IR)}


def _inertial(d: bytes) -> dict:
    angle, rate = struct.unpack("<hh", d[:4])
    return {"angle_rad": math.radians(angle / 100.0),
            "angle_rate_rad_s": math.radians(rate / 100.0)}


def _cliff_adc(d: bytes) -> dict:
    r, c, left = struct.unpack("<HHH", d)
    return {"right": r, "central": c, "left": left}


def _current(d: bytes) -> dict:
    return {"left_a": d[0] * 0.01, "right_a": d[1] * 0.01}


def _version(d: bytes) -> dict:
    if len(d) == 2:                 # very old firmware: a plain number, 104 = 1.0.4
        v = struct.unpack("<H", d)[0]
        return {"version": f"{v // 100}.{v // 10 % 10}.{v % 10}"}
    patch, minor, major, _ = d
    return {"version": f"{major}.{minor}.{patch}"}


def _gyro(d: bytes) -> dict:
    fid, n3 = d[0], d[1]
    vals = struct.unpack(f"<{n3}h", d[2:2 + 2 * n3])
    dps = 0.00875
    samples = [(-vals[k + 1] * dps, vals[k] * dps, vals[k + 2] * dps)
               for k in range(0, n3, 3)]
    return {"frame_id": fid, "samples_rad_s": [[round(math.radians(v), 6) for v in s]
                                               for s in samples]}


def _gp_input(d: bytes) -> dict:
    digital, *analog = struct.unpack("<HHHHHHHH", d)
    return {"digital": digital, "analog_v": [round(a * 3.3 / 4095, 4) for a in analog[:4]]}


def _udid(d: bytes) -> dict:
    a, b, c = struct.unpack("<III", d)
    return {"udid": f"{a}-{b}-{c}"}


def _controller(d: bytes) -> dict:
    t, p, i, dd = struct.unpack("<BIII", d)
    return {"type": "user" if t else "factory", "p": p / 1000, "i": i / 1000, "d": dd / 1000}


@dataclass(frozen=True)
class SubPayloadSpec:
    name: str
    lengths: tuple[int, ...] | None          # None: any (checked by the decoder)
    decode: Any


FEEDBACK = {
    0x01: SubPayloadSpec("basic_sensor_data", (15,), _basic),
    0x03: SubPayloadSpec("docking_ir", (3,), _docking),
    0x04: SubPayloadSpec("inertial", (7,), _inertial),
    0x05: SubPayloadSpec("cliff_adc", (6,), _cliff_adc),
    0x06: SubPayloadSpec("current", (2,), _current),
    0x0A: SubPayloadSpec("hardware_version", (2, 4), _version),
    0x0B: SubPayloadSpec("firmware_version", (2, 4), _version),
    0x0D: SubPayloadSpec("raw_gyro", None, _gyro),
    0x0F: SubPayloadSpec("eeprom", (17,), lambda d: {"frame_id": d[0], "data": d[1:].hex()}),
    0x10: SubPayloadSpec("gp_input", (16,), _gp_input),
    0x13: SubPayloadSpec("unique_id", (12,), _udid),
    0x15: SubPayloadSpec("controller_info", (13,), _controller),
}


class FrameError(ValueError):
    """A frame or sub-payload that breaks the protocol."""


def decode_payload(payload: bytes) -> tuple[dict[str, dict], list[int]]:
    """Sub-payloads of a frame's payload by name; unknown ids are skipped by their length
    (returned in the second list). A sub-payload running past the end, or of a wrong
    length, is a :class:`FrameError`."""
    out: dict[str, dict] = {}
    unknown: list[int] = []
    i = 0
    while i < len(payload):
        if i + 2 > len(payload):
            raise FrameError(f"sub-payload header cut off at payload byte {i}")
        sid, n = payload[i], payload[i + 1]
        data = payload[i + 2:i + 2 + n]
        if len(data) < n:
            raise FrameError(f"sub-payload 0x{sid:02X} at payload byte {i} claims {n} bytes,"
                             f" {len(data)} left")
        spec = FEEDBACK.get(sid)
        if spec is None:
            unknown.append(sid)
        else:
            if spec.lengths is not None and n not in spec.lengths:
                raise FrameError(f"sub-payload 0x{sid:02X} ({spec.name}) has length {n}, "
                                 f"expected {' or '.join(map(str, spec.lengths))}")
            if sid == 0x0D and (n < 2 or data[1] % 3 or n != 2 + 2 * data[1]):
                raise FrameError(f"sub-payload 0x0D (raw_gyro) length {n} does not match "
                                 f"its sample count")
            out[spec.name] = spec.decode(data)
        i += 2 + n
    return out, unknown


#: the command sub-payloads the base takes: id -> data length (bytes)
COMMAND_LENGTHS = {0x01: 4, 0x03: 3, 0x04: 1, 0x09: 2, 0x0C: 2, 0x0D: 13, 0x0E: 1}


def plausible_start(length: int, first_id: int, first_length: int) -> bool:
    """Whether a feedback payload of ``length`` bytes may begin with a sub-payload
    ``first_id`` of ``first_length`` bytes: a feedback id the protocol defines, of a
    length it allows, that fits in the payload."""
    spec = FEEDBACK.get(first_id)
    if spec is None or 2 + first_length > length:
        return False
    return spec.lengths is None or first_length in spec.lengths


def plausible_command(length: int, first_id: int, first_length: int) -> bool:
    """The same for a command payload (what the base, or its emulator, reads)."""
    return COMMAND_LENGTHS.get(first_id) == first_length and 2 + first_length <= length


@dataclass
class PacketFinder:
    """Feed bytes as they arrive; complete, checksummed payloads come out.

    Bytes before a header are garbage (counted); after a bad checksum the hunt restarts
    at the byte after the header's 0xAA, since 0xAA 0x55 can occur inside data. A header
    is judged as soon as its first sub-payload's id and length have arrived: one the
    protocol does not have is a false header (0xAA 0x55 in data), passed over at once
    rather than waited behind for up to 255 bytes (a bumper frame must not wait)."""

    buf: bytearray = field(default_factory=bytearray)
    garbage: int = 0
    bad_checksums: int = 0
    false_headers: int = 0
    frames: int = 0
    #: which payloads may start how: feedback (the default) or commands
    plausible: Callable[[int, int, int], bool] = plausible_start

    def feed(self, data: bytes) -> list[bytes]:
        self.buf += data
        out = []
        while True:
            k = self.buf.find(HEADER)
            if k < 0:
                # keep a trailing 0xAA: it may start the next header
                keep = 1 if self.buf[-1:] == b"\xaa" else 0
                self.garbage += len(self.buf) - keep
                del self.buf[:len(self.buf) - keep]
                return out
            if k:
                self.garbage += k
                del self.buf[:k]
            if len(self.buf) < 5:
                return out
            n = self.buf[2]
            if not self.plausible(n, self.buf[3], self.buf[4]):
                self.false_headers += 1
                self.garbage += 1
                del self.buf[:1]
                continue
            if len(self.buf) < 3 + n + 1:
                return out
            body = bytes(self.buf[2:3 + n])
            if n < 1 or checksum(body) != self.buf[3 + n]:
                self.bad_checksums += 1
                self.garbage += 1
                del self.buf[:1]
                continue
            out.append(body[1:])
            self.frames += 1
            del self.buf[:4 + n]

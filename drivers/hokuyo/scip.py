"""SCIP 2.0 (Hokuyo URG-04LX): check characters, the 2/3/4-character encodings, reply
parsing with the check character verified on every line, multi-line data joined,
status codes as errors, beam angles from PP (``../shared/protocols/README.md``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MIN_RANGE_MM = 20          # below this a reading is an error code, not a distance


class ScipError(ValueError):
    """A reply that breaks SCIP 2.0, or a status that is not a success."""


def check_char(data: bytes | str) -> str:
    """The check character of a line: ((sum of bytes) & 0x3F) + 0x30."""
    b = data.encode("latin-1") if isinstance(data, str) else data
    return chr((sum(b) & 0x3F) + 0x30)


def encode(value: int, chars: int) -> str:
    """SCIP encoding of ``value`` in ``chars`` 6-bit characters."""
    if not 0 <= value < 1 << (6 * chars):
        raise ValueError(f"{value} does not fit in {chars} SCIP characters")
    return "".join(chr(((value >> (6 * (chars - 1 - k))) & 0x3F) + 0x30) for k in range(chars))


def decode(text: str) -> int:
    """Value of SCIP-encoded characters (most significant first)."""
    v = 0
    for ch in text:
        c = ord(ch) - 0x30
        if not 0 <= c < 64:
            raise ScipError(f"character {ch!r} is not SCIP-encoded")
        v = (v << 6) | c
    return v


def decode_array(text: str, chars: int) -> np.ndarray:
    """Decode a joined data block of ``chars``-character values (vectorised)."""
    if len(text) % chars:
        raise ScipError(f"data of {len(text)} characters is not a multiple of {chars}")
    a = np.frombuffer(text.encode("latin-1"), dtype=np.uint8).astype(np.int64) - 0x30
    if np.any((a < 0) | (a > 63)):
        raise ScipError("data holds characters that are not SCIP-encoded")
    a = a.reshape(-1, chars)
    out = np.zeros(len(a), dtype=np.int64)
    for k in range(chars):
        out = (out << 6) | a[:, k]
    return out


STATUS = {
    "00": "ok", "99": "scan data follows",
    "01": "starting step has a non-numeric value", "02": "end step has a non-numeric value",
    "03": "cluster count has a non-numeric value", "04": "end step is out of range",
    "05": "end step is smaller than the starting step",
    "06": "scan interval has a non-numeric value", "07": "number of scans has a non-numeric value",
    "0E": "the command is not valid in the sensor's present state",
    "10": "the laser is off (or the sensor is malfunctioning)",
}
COMMAND_STATUS = {"BM": {"02": "laser already on"}, "QT": {}, "RS": {}, "SS": {
    "03": "baud rate is already set", "04": "baud rate not supported"}}


@dataclass
class Reply:
    """One parsed reply: the echoed command line, its status and the payload lines
    (check characters already verified and stripped)."""

    echo: str
    status: str
    lines: list[str] = field(default_factory=list)

    @property
    def command(self) -> str:
        return self.echo[:2]

    def values(self) -> dict[str, str]:
        """KEY:VALUE lines (VV, PP, II); a value may itself hold ';'."""
        out = {}
        for line in self.lines:
            if ":" not in line:
                raise ScipError(f"{self.command} reply line {line!r} is not KEY:VALUE")
            k, v = line.split(":", 1)
            out[k] = v
        return out

    def ok(self) -> bool:
        return self.status in ("00", "99") or self.status in COMMAND_STATUS.get(
            self.command, {})


def parse_reply(block: bytes) -> Reply:
    """Parse one reply (its lines without the closing empty line).

    KEY:VALUE lines carry ';c' (check over KEY:VALUE), the status line 'SSc', data lines
    a trailing check character over the rest of the line."""
    text = block.decode("latin-1")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines = lines[:-1]
    if len(lines) < 2:
        raise ScipError(f"reply {text[:20]!r} has no status line")
    echo, st = lines[0], lines[1]
    if echo == "SCIP2.0" and len(st) == 1:
        return Reply(echo=echo, status="0" + st, lines=[])   # the SCIP 1.1 switch reply
    if len(st) != 3:
        raise ScipError(f"{echo[:2]} status line {st!r} must be two characters and a check")
    if check_char(st[:2]) != st[2]:
        raise ScipError(f"{echo[:2]} status line {st!r}: check character mismatch")
    body = []
    for n, line in enumerate(lines[2:], start=3):
        if len(line) < 2:
            raise ScipError(f"{echo[:2]} reply line {n} {line!r} is too short")
        if echo[:2] in ("VV", "PP", "II"):
            if len(line) < 3 or line[-2] != ";":
                raise ScipError(f"{echo[:2]} reply line {n} {line!r} lacks ';' and a check")
            payload, c = line[:-2], line[-1]
        else:
            payload, c = line[:-1], line[-1]
        if check_char(payload) != c:
            raise ScipError(f"{echo[:2]} reply line {n} {line!r}: check character mismatch")
        body.append(payload)
    return Reply(echo=echo, status=st[:2], lines=body)


def split_replies(buf: bytearray) -> list[bytes]:
    """Cut complete replies (ended by an empty line) off the front of ``buf``."""
    out = []
    while True:
        k = buf.find(b"\n\n")
        if k < 0:
            return out
        out.append(bytes(buf[:k + 1]))
        del buf[:k + 2]


@dataclass(frozen=True)
class SensorSpec:
    """From PP: range limits (m), step numbers and angular resolution."""

    model: str
    dmin_m: float
    dmax_m: float
    ares: int
    amin: int
    amax: int
    afrt: int
    scan_rpm: int

    @classmethod
    def from_pp(cls, values: dict[str, str]) -> SensorSpec:
        try:
            return cls(model=values.get("MODL", ""), dmin_m=int(values["DMIN"]) / 1000,
                       dmax_m=int(values["DMAX"]) / 1000, ares=int(values["ARES"]),
                       amin=int(values["AMIN"]), amax=int(values["AMAX"]),
                       afrt=int(values["AFRT"]), scan_rpm=int(values["SCAN"]))
        except (KeyError, ValueError) as exc:
            raise ScipError(f"PP reply lacks or garbles {exc}") from None

    def angle(self, step: np.ndarray | int) -> np.ndarray:
        """Beam angle (rad, CCW positive, 0 ahead) of a step number."""
        return (np.asarray(step, dtype=float) - self.afrt) * (2 * math.pi / self.ares)


@dataclass(frozen=True)
class ScanData:
    """A GD/MD scan: first and last step, cluster count, timestamp (ms), ranges (mm)."""

    start: int
    end: int
    cluster: int
    timestamp_ms: int
    ranges_mm: np.ndarray
    remaining: int | None = None     # MD: scans still to come


def parse_scan(reply: Reply) -> ScanData:
    """GD/GS/MD/MS data: the timestamp line, then joined data lines (3-char for GD/MD,
    2-char for GS/MS)."""
    cmd = reply.command
    if cmd not in ("GD", "GS", "MD", "MS"):
        raise ScipError(f"{cmd} is not a scan command")
    if reply.status not in ("00", "99"):
        raise ScipError(f"{cmd} status {reply.status}: {STATUS.get(reply.status, 'error')}")
    e = reply.echo
    try:
        start, end, cluster = int(e[2:6]), int(e[6:10]), int(e[10:12])
        remaining = int(e[13:15]) if cmd in ("MD", "MS") and len(e) >= 15 else None
    except ValueError:
        raise ScipError(f"{cmd} echo {e!r} has a malformed step range") from None
    if not reply.lines:
        raise ScipError(f"{cmd} reply has no timestamp line")
    ts = decode(reply.lines[0])
    chars = 3 if cmd in ("GD", "MD") else 2
    data = "".join(reply.lines[1:])
    ranges = decode_array(data, chars)
    expect = (end - start) // max(cluster, 1) + 1
    if len(ranges) != expect:
        raise ScipError(f"{cmd} data holds {len(ranges)} values, the step range "
                        f"{start}-{end} / {max(cluster, 1)} needs {expect}")
    return ScanData(start, end, cluster, ts, ranges, remaining)


def command_line(cmd: str) -> bytes:
    return (cmd + "\n").encode("ascii")


def scan_command(kind: str, start: int, end: int, cluster: int = 1, interval: int = 0,
                 count: int = 0) -> bytes:
    """GD/GS (single scan) or MD/MS (``count`` scans, 0 = endless) command bytes."""
    if kind in ("GD", "GS"):
        return command_line(f"{kind}{start:04d}{end:04d}{cluster:02d}")
    return command_line(f"{kind}{start:04d}{end:04d}{cluster:02d}{interval:01d}{count:02d}")


def ranges_m(scan: ScanData) -> tuple[np.ndarray, np.ndarray]:
    """Ranges (m, NaN where the value is an error code below 20 mm) and validity."""
    valid = scan.ranges_mm >= MIN_RANGE_MM
    return np.where(valid, scan.ranges_mm / 1000.0, np.nan), valid

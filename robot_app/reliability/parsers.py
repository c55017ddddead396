"""Fuzzing the protocol parsers with random bytes, bit-flipped real frames and frames
spliced into garbage: the Kobuki packet finder (live, fed in random pieces) and the
offline decoders for Kobuki and SCIP 2.0 must never raise, and must find every valid
frame the stream holds intact; the time per byte must stay flat as streams grow."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from drivers import decode
from drivers.kobuki import protocol as kp

#: SCIP replies as a URG-04LX sends them (status, a short scan, the version block)
SCIP_REPLIES = [b"QT\n00P\n", b"BM\n02R\n", b"GD0384038701\n00P\n018dm\n0?X0CB1Dh007`\n",
                b"VV\n00P\nPROT:SCIP 2.0;N\n"]


def kobuki_frames(rng: np.random.Generator, n: int) -> list[bytes]:
    """``n`` valid feedback frames (basic sensor data, inertial, current) with random
    field values."""
    out = []
    for _ in range(n):
        basic = kp.sub(0x01, rng.integers(0, 256, 15, dtype=np.uint8).tobytes())
        inertial = kp.sub(0x04, rng.integers(0, 256, 7, dtype=np.uint8).tobytes())
        current = kp.sub(0x06, rng.integers(0, 256, 2, dtype=np.uint8).tobytes())
        out.append(kp.frame(basic + inertial + current))
    return out


@dataclass
class FuzzResult:
    bytes_fed: int = 0
    frames_planted: int = 0
    frames_found: int = 0
    lost: int = 0
    seconds: float = 0.0

    @property
    def us_per_byte(self) -> float:
        return 1e6 * self.seconds / max(self.bytes_fed, 1)


def _garbage(rng: np.random.Generator, size: int) -> bytes:
    g = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
    # false headers on purpose: 0xAA 0x55 with any length after them
    for k in rng.integers(0, max(size - 3, 1), max(1, size // 40)):
        g[int(k):int(k) + 3] = bytes([0xAA, 0x55, int(rng.integers(0, 256))])[:size - int(k)]
    return bytes(g)


def fuzz_kobuki(total_bytes: int, seed: int = 0) -> FuzzResult:
    """Valid frames planted in garbage full of false headers, some frames bit-flipped,
    fed to a live :class:`PacketFinder` in random pieces and decoded offline. ``lost``
    counts planted (intact) frames either of them missed."""
    rng = np.random.default_rng(seed)
    res = FuzzResult()
    stream = bytearray()
    planted: list[tuple[int, bytes]] = []          # (offset, payload) of intact frames
    while len(stream) < total_bytes:
        stream += _garbage(rng, int(rng.integers(0, 120)))
        (f,) = kobuki_frames(rng, 1)
        if rng.random() < 0.2:                     # a damaged frame: not counted
            b = bytearray(f)
            i = int(rng.integers(0, len(b)))
            b[i] ^= 1 << int(rng.integers(0, 8))
            stream += b
        else:
            planted.append((len(stream), f[3:-1]))
            stream += f
    data = bytes(stream)
    t0 = time.perf_counter()
    pf = kp.PacketFinder()
    got: list[bytes] = []
    i = 0
    while i < len(data):
        n = int(rng.integers(1, 200))
        got += pf.feed(data[i:i + n])
        i += n
    offline = decode.kobuki(data)
    res.seconds = time.perf_counter() - t0
    res.bytes_fed = len(data)
    res.frames_planted = len(planted)
    live = set(got)
    starts = {f["offset"] for f in offline["frames"]}
    res.frames_found = sum(p in live and off in starts for off, p in planted)
    res.lost = res.frames_planted - res.frames_found
    return res


def fuzz_scip(total_bytes: int, seed: int = 0) -> FuzzResult:
    """SCIP replies between random lines (no LF inside a junk line, as a reply ends at an
    empty line) and random byte runs with LFs: the decoder never raises and returns
    every planted reply that a junk run did not touch."""
    rng = np.random.default_rng(seed)
    res = FuzzResult()
    stream = bytearray()
    planted = []
    while len(stream) < total_bytes:
        junk = rng.integers(0, 256, int(rng.integers(0, 60)), dtype=np.uint8).tobytes()
        if rng.random() < 0.5:
            junk = junk.replace(b"\n", b"x")
            stream += (junk + b"\n\n") if junk else b""
        else:
            stream += junk + b"\n\n"
        k = int(rng.integers(0, len(SCIP_REPLIES)))
        planted.append(SCIP_REPLIES[k].split(b"\n")[0].decode())
        stream += SCIP_REPLIES[k] + b"\n"
    data = bytes(stream)
    t0 = time.perf_counter()
    out = decode.scip(data)
    res.seconds = time.perf_counter() - t0
    res.bytes_fed = len(data)
    res.frames_planted = len(planted)
    echoes = [r["echo"] for r in out["replies"]]
    # each planted reply in order (junk may add replies of its own between them)
    j = 0
    for e in echoes:
        if j < len(planted) and e == planted[j]:
            j += 1
    res.frames_found = j
    res.lost = len(planted) - j
    return res


def random_bytes_never_raise(total_bytes: int, seed: int = 0) -> int:
    """Pure random bytes through every parser (live finder, both offline decoders);
    returns the bytes fed. Any exception propagates: that is the defect."""
    rng = np.random.default_rng(seed)
    data = rng.integers(0, 256, total_bytes, dtype=np.uint8).tobytes()
    pf = kp.PacketFinder()
    for i in range(0, len(data), 4096):
        for payload in pf.feed(data[i:i + 4096]):
            try:
                kp.decode_payload(payload)
            except kp.FrameError:
                pass
    decode.kobuki(data)
    decode.scip(data)
    return len(data)

"""Benchmark of the protocol decoders (Kobuki frames, SCIP 2.0 scans). Run: make bench.

Kobuki feedback frames found and decoded per second, against the 50 Hz the base
streams; a full URG-04LX scan (682 steps, the 2134-byte GD reply) checked and decoded,
against the 100 ms between scans at 10 Hz. Prints figures only.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drivers.hokuyo.emulator import data_lines  # noqa: E402
from drivers.hokuyo.scip import check_char, encode, parse_reply, parse_scan  # noqa: E402
from drivers.kobuki import protocol as kp  # noqa: E402

FEEDBACK = bytes.fromhex(
    "AA 55 4D 01 0F A8 0B 00 00 00 FC FF EF F3 00 00 00 00 9D 00 03 03 00 00 00 04 07 9B E7 00"
    " 00 00 00 00 05 06 89 06 AD 07 49 06 06 02 00 00 0D 0E EE 06 2A 00 92 FF BC FF 23 00 98 FF"
    " B9 FF 10 10 00 00 FF 0F FF 0F FF 0F FF 0F F0 0F 00 00 00 00 62")   # the real packet A


def bench_kobuki(n: int = 20000) -> None:
    stream = FEEDBACK * n
    t0 = time.perf_counter()
    pf = kp.PacketFinder()
    frames = 0
    for i in range(0, len(stream), 4096):
        for payload in pf.feed(stream[i:i + 4096]):
            kp.decode_payload(payload)
            frames += 1
    dt = time.perf_counter() - t0
    rate = frames / dt
    print(f"kobuki: {frames} feedback frames found and decoded in {dt:.2f} s: {rate:,.0f} "
          f"frames/s = {rate / 50:,.0f}x the base's 50 Hz ({1e6 / rate:.1f} us per frame)")


def full_scan_reply() -> bytes:
    i = np.arange(682)
    vals = 500 + (i % 200) * 10
    text = "".join(encode(int(v), 3) for v in vals)
    ts = encode(16000000, 4)
    return f"GD0044072500\n00P\n{ts}{check_char(ts)}\n{data_lines(text)}".encode()


def bench_scip(n: int = 2000) -> None:
    reply = full_scan_reply()
    t0 = time.perf_counter()
    for _ in range(n):
        parse_scan(parse_reply(reply))
    dt = (time.perf_counter() - t0) / n
    print(f"scip: full 682-step scan ({len(reply)} bytes) checked and decoded in "
          f"{dt * 1e6:.0f} us = {0.1 / dt:,.0f}x faster than the 100 ms between scans")


if __name__ == "__main__":
    assert kp.PacketFinder().feed(FEEDBACK), "benchmark frame must be valid"
    bench_kobuki()
    bench_scip()

"""Benchmarks of the robot's process (``robot-app run``), pinned to one core. Run: make bench.

1. Loop latency in the simulator with the camera at 30 Hz: the process in-process on the
   simulated clock, driven around the office; against the same run without a camera.
2. STOP: from the command's last byte on the pty to the zero-velocity Base Control the
   base receives, over the ptys with the real Kobuki and Hokuyo drivers; against a
   DRIVE's round trip to the base through the same path.
3. Bumper to zero velocity, in feedback frames (the frame that shows the bumper, until
   the base receives zero velocity).
4. STATUS round trip on the pty; against a bare pty echo.
5. RSS growth over 10 simulated minutes of driving and STATUS queries.
Prints figures and ratios only; targets are stated beside them.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import select
import sys
import threading
import time
from pathlib import Path

import numpy as np
import serial

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from drivers.pty_link import PtyLink  # noqa: E402
from robot_app.config import load_config  # noqa: E402
from robot_app.process.run import Process  # noqa: E402
from robot_app.process.sim_setup import SimSetup  # noqa: E402
from sim.sim_serial import SimKobukiEmulator  # noqa: E402

OFFICE = REPO / "config" / "scenes" / "office.toml"


def config(**drivers: dict):
    cfg = load_config()
    for name, kv in drivers.items():
        cfg = dataclasses.replace(cfg, **{name: dataclasses.replace(getattr(cfg, name), **kv)})
    return cfg


def line(proc: Process, text: str) -> str:
    return proc.robot.handle_line(proc.reactor.monotonic(), text.encode())


def drive_around(proc: Process, sim_seconds: float, status_every_s: float = 1.0) -> None:
    """Circles at 0.2 m/s, a fresh DRIVE and a STATUS each second (simulated)."""
    r = proc.reactor
    end = r.monotonic() + sim_seconds
    nxt = r.monotonic()
    k = 0
    while r.monotonic() < end:
        if r.monotonic() >= nxt:
            w = 0.6 if (k // 10) % 2 == 0 else -0.6
            line(proc, f"DRIVE V=0.15 W={w} T=1.5")
            line(proc, "STATUS")
            nxt += status_every_s
            k += 1
        r.run_once()


def sim_process(tmp: Path, camera: bool):
    drivers = {"base": {"driver": "sim"}, "laser": {"driver": "sim"},
               "camera": {"driver": "sim" if camera else "fake", "fps": 30.0}}
    cfg = config(**drivers)
    sim = SimSetup(str(OFFICE), cfg)
    proc = Process(cfg, tmp, sim=sim, env={})
    proc.robot.start()
    while proc.robot.state != "idle":
        proc.reactor.run_once()
    line(proc, "POSE X=1.0 Y=2.4 A=0")
    return proc


def bench_loop(tmp: Path) -> None:
    out = {}
    for camera in (False, True):
        proc = sim_process(tmp / f"loop-{camera}", camera)
        proc.reactor.stats.lateness.clear()
        t0 = time.perf_counter()
        drive_around(proc, 20.0)
        wall = time.perf_counter() - t0
        pct = proc.reactor.stats.percentiles_ms()
        frames = proc.robot.counters["frames"]
        out[camera] = pct["p99_ms"]
        print(f"loop, sim, camera {'30 Hz' if camera else 'off  '}: latency p50 "
              f"{pct['p50_ms']:.2f} ms, p99 {pct['p99_ms']:.2f} ms (target p99 <= 20 ms); "
              f"{20.0 / wall:.1f}x real time; {frames} frames, "
              f"{proc.robot.counters['frames_dropped']} dropped")
        proc.close()
    print(f"loop: camera at 30 Hz costs {out[True] / max(out[False], 1e-6):.2f}x the p99 of "
          f"the run without it")


class TimedKobuki(SimKobukiEmulator):
    """The simulated Kobuki that reads its port as bytes arrive (as the base's UART does)
    and stamps each Base Control; ``force_bumper`` presses the centre bumper."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.controls: list[tuple[float, int]] = []
        self.bumper_frames: list[float] = []
        self.force_bumper = False

    def _command(self, payload: bytes) -> None:
        i = 0
        while i + 2 <= len(payload):
            sid, n = payload[i], payload[i + 1]
            if sid == 0x01 and n == 4:
                speed = int.from_bytes(payload[i + 2:i + 4], "little", signed=True)
                self.controls.append((time.monotonic(), speed))
            i += 2 + n
        super()._command(payload)

    def _integrate(self, dt: float) -> None:
        super()._integrate(dt)
        if self.force_bumper:
            self.state.bumper = 0x02
            self.bumper_frames.append(time.monotonic())

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            master = self.link.master
            wait = max(0.0, next_t - time.monotonic())
            if master is not None and select.select([master], [], [], wait)[0]:
                with self._lock:
                    for payload in self._finder.feed(self.link.read()):
                        self._command(payload)
            if time.monotonic() >= next_t:
                self.step()
                next_t += 0.02


def pty_process(tmp: Path):
    cfg = config(base={"driver": "kobuki"}, laser={"driver": "hokuyo"},
                 camera={"driver": "fake"})
    sim = SimSetup(str(OFFICE), cfg, real_time=True)
    sim.kobuki_emulator = TimedKobuki
    proc = Process(cfg, tmp / "pty", sim=sim, env={})
    threading.Thread(target=proc.serve, daemon=True).start()
    return proc, sim.emulators[0]


def client(path: str) -> serial.Serial:
    s = serial.Serial(path, 115200, timeout=0)
    s.reset_input_buffer()
    return s


def ask(s: serial.Serial, text: str, timeout: float = 5.0) -> tuple[str, float, float]:
    """(reply, time the last byte was written, time the reply arrived)."""
    s.write(text.encode() + b"\n")
    s.flush()
    t_sent = time.monotonic()
    buf = b""
    end = t_sent + timeout
    while time.monotonic() < end:
        if select.select([s.fileno()], [], [], 0.05)[0]:
            buf += s.read(4096)
        while b"\n" in buf:
            raw, _, buf = buf.partition(b"\n")
            if raw.startswith(b"ok") or raw.startswith(b"!!"):
                return raw.decode(), t_sent, time.monotonic()
    raise RuntimeError(f"no reply to {text!r}")


def first_after(controls, t0: float, zero: bool, timeout: float = 1.0) -> float | None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for t, speed in list(controls):
            if t >= t0 and (speed == 0) == zero:
                return t
        time.sleep(0.0005)
    return None


def pct(a) -> str:
    a = np.asarray(a) * 1000.0
    return f"p50 {np.percentile(a, 50):.2f} ms, p99 {np.percentile(a, 99):.2f} ms"


def bench_pty(tmp: Path) -> None:
    proc, emu = pty_process(tmp)
    try:
        s = client(str(proc.state.tty))
        end = time.monotonic() + 20
        while '"state":"idle"' not in ask(s, "STATUS")[0]:
            if time.monotonic() > end:
                raise RuntimeError("the process did not reach idle")
            time.sleep(0.1)
        stops, drives = [], []
        for _ in range(40):
            _, t_sent, _ = ask(s, "DRIVE V=0.05 W=0.5 T=5")
            t = first_after(emu.controls, t_sent, zero=False)
            if t is not None:
                drives.append(t - t_sent)
            time.sleep(0.05)
            s.write(b"STOP\n")
            s.flush()
            t_sent = time.monotonic()
            t = first_after(emu.controls, t_sent, zero=True)
            if t is not None:
                stops.append(t - t_sent)
            time.sleep(0.03)
            ask(s, "RESET")
        print(f"STOP last byte -> zero velocity at the base: {pct(stops)} (target p99 <= "
              f"20 ms), {len(stops)} stops")
        print(f"DRIVE last byte -> its velocity at the base (through the loop): {pct(drives)}; "
              f"STOP is {np.median(drives) / max(np.median(stops), 1e-9):.1f}x faster")
        frames = []
        for _ in range(10):
            ask(s, "DRIVE V=0.05 W=0.5 T=5")
            time.sleep(0.1)
            emu.bumper_frames.clear()
            emu.force_bumper = True
            end = time.monotonic() + 1.0
            while not emu.bumper_frames and time.monotonic() < end:
                time.sleep(0.001)
            t_bump = emu.bumper_frames[0]
            t_zero = first_after(emu.controls, t_bump, zero=True)
            emu.force_bumper = False
            emu.state.bumper = 0
            if t_zero is not None:
                frames.append((t_zero - t_bump) / 0.02)
            time.sleep(0.1)
            ask(s, "RESET")
        print(f"bumper frame -> zero velocity at the base: worst {max(frames):.2f} feedback "
              f"frames, median {np.median(frames):.2f} (target: within 1)")
        rtt = []
        for _ in range(200):
            _, t0, t1 = ask(s, "STATUS")
            rtt.append(t1 - t0)
        echo = bare_echo(tmp)
        print(f"STATUS round trip: median {1000 * np.median(rtt):.2f} ms (target <= 5 ms); "
              f"a bare pty echo {1000 * np.median(echo):.3f} ms "
              f"({np.median(rtt) / np.median(echo):.0f}x)")
        s.close()
    finally:
        proc.reactor.post(lambda now: proc.robot.fire("shutdown"))
        time.sleep(0.5)
        proc.close()


def bare_echo(tmp: Path) -> list[float]:
    link = PtyLink(tmp / "echo.tty")
    stop = threading.Event()

    def echo() -> None:
        while not stop.is_set():
            if select.select([link.master], [], [], 0.1)[0]:
                data = link.read()
                if data:
                    link.write(b"ok " + data)
    threading.Thread(target=echo, daemon=True).start()
    s = client(str(link.path))
    out = []
    for _ in range(200):
        _, t0, t1 = ask(s, "STATUS")
        out.append(t1 - t0)
    stop.set()
    s.close()
    link.close()
    return out


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for row in fh:
            if row.startswith("VmRSS:"):
                return int(row.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_rss(tmp: Path) -> None:
    proc = sim_process(tmp / "rss", camera=False)
    drive_around(proc, 60.0)                         # warm-up: caches, first allocations
    before = rss_mb()
    t0 = time.perf_counter()
    drive_around(proc, 600.0)
    wall = time.perf_counter() - t0
    after = rss_mb()
    print(f"RSS over 10 simulated minutes ({wall:.0f} s wall): {before:.1f} -> {after:.1f} MB, "
          f"growth {after - before:+.2f} MB (target <= 5 MB)")
    proc.close()


def main() -> None:
    import tempfile
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    with tempfile.TemporaryDirectory(prefix="process-bench-") as d:
        tmp = Path(d)
        bench_loop(tmp)
        bench_pty(tmp)
        bench_rss(tmp)


if __name__ == "__main__":
    main()

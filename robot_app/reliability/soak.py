"""The soak: repeated explore and navigate cycles in the office, in one process on the
simulator's clock (as fast as the machine goes), the objects put back between cycles.
Samples the process's RSS, its open file descriptors and the loop's p99 lateness."""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import math
import os
import resource
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent.parent
SAMPLE_S = 30.0       # RSS, fds and loop p99 are sampled this often (simulated s)
OFFICE = REPO / "config" / "scenes" / "office.toml"


def rss_mb() -> float:
    """Resident set size now (MB), from /proc (the peak where there is none)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def settled_rss_mb() -> float:
    """RSS (MB) with the garbage collected and the C heap's free pages handed back to the
    system (glibc's ``malloc_trim``, where there is one): what the process holds, without
    the freed memory an allocator keeps around, which depends on the moment."""
    gc.collect()
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.malloc_trim(0)
    except (OSError, AttributeError):
        pass
    return rss_mb()


def open_fds() -> int:
    try:
        return len(os.listdir("/proc/self/fd"))
    except OSError:
        return -1


@dataclass
class SoakReport:
    simulated_s: float = 0.0
    cycles: int = 0
    samples: list[tuple[float, float, int, float]] = field(default_factory=list)
    faults: list[str] = field(default_factory=list)
    first_cycle_s: float | None = None    # when the first cycle (the warm-up) ended
    #: (simulated s, settled RSS MB) at the end of every cycle, the same point of each
    settled: list[tuple[float, float]] = field(default_factory=list)

    def summary(self) -> dict:
        """The figures. RSS swings by tens of MB within a cycle (frames queued for the
        disk, planner caches rebuilt), so growth compares the median of the samples of the
        first 10 minutes (the first cycle's warm-up left out) with the median of the last
        10 minutes', and the fitted slope over the whole soak says whether it climbs."""
        s = np.array([(t, r, f, p) for t, r, f, p in self.samples]) if self.samples \
            else np.zeros((0, 4))
        # after the first cycle's warm-up (caches, graphs, the camera's static layers)
        cut = self.first_cycle_s if self.first_cycle_s is not None else -math.inf
        warm = s[s[:, 0] >= cut] if len(s) else s
        early = warm[warm[:, 0] <= warm[0, 0] + 600] if len(warm) else warm
        late = warm[warm[:, 0] >= warm[-1, 0] - 600] if len(warm) else warm
        slope = None
        if len(warm) >= 3 and np.ptp(warm[:, 0]) > 0:
            slope = round(float(np.polyfit(warm[:, 0] / 3600.0, warm[:, 1], 1)[0]), 2)
        p99_early = s[s[:, 0] <= 600] if len(s) else s
        p99_late = s[s[:, 0] >= s[-1, 0] - 600] if len(s) else s

        def med(rows, col: int) -> float | None:
            return None if not len(rows) else round(float(np.median(rows[:, col])), 3)
        # the settled RSS of the cycles after the warm-up: its growth over the soak by a
        # straight line fitted to every cycle (cycle to cycle it scatters by some 20 MB,
        # which a few cycles at either end cannot see through), and the fit's standard
        # error over the same span
        st = np.array([(t, r) for t, r in self.settled if t > cut]).reshape(-1, 2)
        settled = settled_se = None
        if len(st) >= 6 and np.ptp(st[:, 0]) > 0:
            (k, _), cov = np.polyfit(st[:, 0], st[:, 1], 1, cov=True)
            span = float(np.ptp(st[:, 0]))
            settled = round(float(k) * span, 1)
            settled_se = round(float(np.sqrt(cov[0, 0])) * span, 1)
        return {"simulated_s": round(self.simulated_s, 1), "cycles": self.cycles,
                "rss_mb_start": med(early, 1), "rss_mb_end": med(late, 1),
                "rss_growth_mb": None if not len(warm)
                else round(med(late, 1) - med(early, 1), 1),
                "rss_slope_mb_per_h": slope,
                "settled_rss_mb": [round(r, 1) for _, r in self.settled],
                "settled_rss_growth_mb": settled,
                "settled_rss_growth_se_mb": settled_se,
                "fds_start": None if not len(warm) else int(warm[0, 2]),
                "fds_end": None if not len(s) else int(s[-1, 2]),
                "loop_p99_ms_first_10min": med(p99_early, 3),
                "loop_p99_ms_last_10min": med(p99_late, 3),
                "faults": self.faults}


def soak(simulated_s: float, progress: Callable[[str], None] | None = None) -> SoakReport:
    """Cycles of EXPLORE AGAIN=1, a haptic GOTO across the stool's door and a visual one
    back, until ``simulated_s`` of simulated time have passed."""
    from robot_app.config import load_config
    from robot_app.experiment import experiment_map
    from robot_app.process.run import Process, replace_section
    from robot_app.process.sim_setup import SimSetup, on_simulator
    from robot_app.statedir import StateDir
    cfg = replace_section(on_simulator(load_config()), "viewer", enabled=False)
    cfg = replace_section(cfg, "recording", enabled=False)
    rep = SoakReport()
    with tempfile.TemporaryDirectory(prefix="robot-app-soak-") as tmp:
        cfg = replace_section(cfg, "process", probes_max_mb=500.0)
        sim = SimSetup(str(OFFICE), cfg)
        grid = experiment_map(sim, None)
        StateDir(Path(tmp)).save_map(grid, "office")
        proc = Process(cfg, Path(tmp), sim=sim, env={})
        robot, reactor = proc.robot, proc.reactor

        t0 = reactor.monotonic()        # simulated time counts from boot
        last_sample = -math.inf

        def sample() -> None:
            nonlocal last_sample
            now = reactor.monotonic()
            last_sample = now
            p99 = reactor.stats.percentiles_ms()["p99_ms"] or math.nan
            rep.samples.append((now - t0, rss_mb(), open_fds(), p99))

        def until_idle(limit_s: float) -> bool:
            end = reactor.monotonic() + limit_s
            while reactor.monotonic() < end:
                reactor.run_once()
                if reactor.monotonic() - last_sample >= SAMPLE_S:
                    sample()
                if robot.state in ("idle", "fault"):
                    return robot.state == "idle"
            return False

        def send(line: str) -> str:
            return robot.handle_line(reactor.monotonic(), line.encode())

        try:
            robot.start()
            until_idle(10.0)
            start = sim.scene.start
            send("MAP LOAD NAME=office")
            send(f"POSE X={start.x} Y={start.y} A={start.theta}")
            legs = [(4.2, 1.6, "haptic"), (2.0, 2.4, "visual")]
            while reactor.monotonic() - t0 < simulated_s:
                sim.world.put_back()            # the robot keeps its own pose estimate
                for line in ["EXPLORE AGAIN=1"] + [f"GOTO X={x} Y={y} MODE={m}"
                                                  for x, y, m in legs]:
                    reply = send(line)
                    if not reply.startswith("ok"):
                        rep.faults.append(f"cycle {rep.cycles}: {line}: {reply}")
                        continue
                    if not until_idle(600.0):
                        rep.faults += [f"cycle {rep.cycles}: {line}: {f['kind']}: "
                                       f"{f['message']}" for f in robot.status()["faults"]]
                        send("STOP")
                        send("RESET")
                        until_idle(5.0)
                rep.cycles += 1
                sample()
                rep.settled.append((reactor.monotonic() - t0, settled_rss_mb()))
                t, rss, fds, p99 = rep.samples[-1]
                if rep.first_cycle_s is None:
                    rep.first_cycle_s = t
                if progress is not None:
                    progress(f"soak: {t / 60:.0f}/{simulated_s / 60:.0f} min simulated, "
                             f"cycle {rep.cycles}, RSS {rss:.0f} MB, fds {fds}, loop p99 "
                             f"{p99:.2f} ms")
            rep.simulated_s = reactor.monotonic() - t0
        finally:
            proc.close()
            sim.close()
    return rep

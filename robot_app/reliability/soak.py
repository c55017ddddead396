"""The soak: repeated explore and navigate cycles in the office, in one process on the
simulator's clock (as fast as the machine goes), the objects put back between cycles.
Samples the process's RSS, its open file descriptors and the loop's p99 lateness."""

from __future__ import annotations

import math
import os
import resource
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent.parent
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

    def summary(self) -> dict:
        s = np.array([(t, r, f, p) for t, r, f, p in self.samples]) if self.samples \
            else np.zeros((0, 4))
        early = s[s[:, 0] <= 600] if len(s) else s
        late = s[s[:, 0] >= s[-1, 0] - 600] if len(s) else s
        first = s[min(1, len(s) - 1)] if len(s) else None     # after the first cycle's warm-up
        return {"simulated_s": round(self.simulated_s, 1), "cycles": self.cycles,
                "rss_mb_start": None if first is None else round(float(first[1]), 1),
                "rss_mb_end": None if not len(s) else round(float(s[-1, 1]), 1),
                "rss_growth_mb": None if first is None else round(float(s[-1, 1] - first[1]), 1),
                "fds_start": None if first is None else int(first[2]),
                "fds_end": None if not len(s) else int(s[-1, 2]),
                "loop_p99_ms_first_10min": None if not len(early)
                else round(float(np.median(early[:, 3])), 3),
                "loop_p99_ms_last_10min": None if not len(late)
                else round(float(np.median(late[:, 3])), 3),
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

        def until_idle(limit_s: float) -> bool:
            end = reactor.monotonic() + limit_s
            while reactor.monotonic() < end:
                reactor.run_once()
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
            t0 = reactor.monotonic()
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
                t = reactor.monotonic() - t0
                p99 = reactor.stats.percentiles_ms()["p99_ms"] or math.nan
                rep.samples.append((t, rss_mb(), open_fds(), p99))
                if progress is not None:
                    progress(f"soak: {t / 60:.0f}/{simulated_s / 60:.0f} min simulated, "
                             f"cycle {rep.cycles}, RSS {rep.samples[-1][1]:.0f} MB, "
                             f"fds {rep.samples[-1][2]}, loop p99 {p99:.2f} ms")
            rep.simulated_s = reactor.monotonic() - t0
        finally:
            proc.close()
            sim.close()
    return rep

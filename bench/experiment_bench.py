"""Benchmark of the office experiment (``robot-app experiment``, ``make demo``). Run:
make bench.

1. Wall time and real-time factor (simulated s per wall s) of the whole experiment;
   against the simulator alone stepping the same simulated time with the robot still.
2. The longest synchronous planner calls inside a tick (G build, G_H build, a plan
   query), from the planner's own build times and a wrapper around ``Planner.plan``.
3. The loop's p99 over the run (the reactor's own statistics).
Prints figures and ratios only.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import robot_app.planning.planner as planner_mod  # noqa: E402
from robot_app.config import DEFAULT_FOAM, load_config  # noqa: E402
from robot_app.experiment import run_experiment  # noqa: E402
from robot_app.perception.foam import load_foam  # noqa: E402
from sim.sim_scene import load_sim_scene  # noqa: E402
from sim.world import RobotSpec, World  # noqa: E402

OFFICE = REPO / "config" / "scenes" / "office.toml"


def main() -> None:
    calls: list[float] = []
    original = planner_mod.Planner.plan

    def timed(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return original(self, *a, **k)
        finally:
            calls.append(time.perf_counter() - t0)

    planner_mod.Planner.plan = timed
    builds: dict[str, list[float]] = {"G": [], "G_H": []}

    def timing(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                builds[name].append(time.perf_counter() - t0)
        return wrapper

    planner_mod.build_nav_graph = timing("G", planner_mod.build_nav_graph)
    planner_mod.build_haptic_graph = timing("G_H", planner_mod.build_haptic_graph)
    loops: list[dict] = []
    import robot_app.process.run as run_mod
    close = run_mod.Process.close

    def keep_stats(self):
        loops.append(self.reactor.stats.percentiles_ms())
        close(self)

    run_mod.Process.close = keep_stats
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as state:     # recorded, as every run
        e = run_experiment(OFFICE, (2.0, 2.4), (4.2, 1.6), state, progress=lambda _: None)
    wall = time.perf_counter() - t0
    sim_s = e.trace.t_s[-1] - e.trace.t_s[0]
    sc = load_sim_scene(str(OFFICE))
    cfg = load_config()
    world = World(load_foam(DEFAULT_FOAM), sc.objects, sc.walls,
                  RobotSpec(radius_m=cfg.robot.radius_m), sc.start)
    t1 = time.perf_counter()
    world.run(min(sim_s, 60.0))
    physics = (time.perf_counter() - t1) / min(sim_s, 60.0) * sim_s
    print("experiment (office, visual + explore + haptic)")
    print(f"  wall {wall:.1f} s for {sim_s:.1f} s simulated: real-time factor "
          f"{sim_s / wall:.2f}")
    print(f"  baseline, the physics alone for the same simulated time: {physics:.1f} s "
          f"(the firmware, sensors and rendering cost {wall / physics:.1f}x it)")
    def longest(xs: list[float]) -> str:
        return f"{max(xs) * 1e3:.0f} ms (of {len(xs)})" if xs else "none"

    print(f"  longest synchronous planner calls in a tick: G build {longest(builds['G'])}, "
          f"G_H build {longest(builds['G_H'])}, plan query {longest(calls)}")
    if loops:
        st = loops[-1]
        print(f"  loop p50 {st.get('p50_ms')} ms, p99 {st.get('p99_ms')} ms "
              f"(budget 20 ms per base tick)")
    h, v = e.doc["haptic"], e.doc["visual"]
    if h and v:
        ratio = h["executed"]["time_s"] / v["executed"]["time_s"]
        print(f"  executed time haptic / visual: {ratio:.2f}")


if __name__ == "__main__":
    main()

"""Benchmark of the office experiment (``robot-app experiment``, ``make demo``). Run:
make bench.

1. Wall time and real-time factor (simulated s per wall s) of the whole experiment;
   against the simulator alone stepping the same simulated time with the robot still.
2. The planner's work inside the loop's ticks: the graph-building slices
   (``Planner.warm_step``), the plan-query slices (``Sliced.step``), the queries made
   in one call, and the builds a query had to finish at once (none, when every graph
   was built ahead a slice per tick), against the 20 ms tick budget.
3. The perception inside the loop's ticks: each camera frame's step of a probe or a push
   (the foam tracker, the object's tracking, the tag segmenter), its one-offs included
   (the rod's start on the idle frame, the object's mask and corners at the contact).
4. The loop's p99 over the run (the reactor's own statistics).
Prints figures and ratios only.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import robot_app.perception.probe as probe_mod  # noqa: E402
import robot_app.planning.planner as planner_mod  # noqa: E402
import robot_app.planning.steps as steps_mod  # noqa: E402
from robot_app.config import DEFAULT_FOAM, load_config  # noqa: E402
from robot_app.experiment import run_experiment  # noqa: E402
from robot_app.perception.foam import load_foam  # noqa: E402
from sim.sim_scene import load_sim_scene  # noqa: E402
from sim.world import RobotSpec, World  # noqa: E402

OFFICE = REPO / "config" / "scenes" / "office.toml"


def main() -> None:
    # the planner's work inside the loop's ticks: graph-building slices, query slices,
    # whole queries made at once (visual plans), and builds a query had to finish at once
    slices: dict[str, list[float]] = {"build": [], "query": [], "plan": [], "frame": []}

    def timing(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                slices[name].append(time.perf_counter() - t0)
        return wrapper

    planner_mod.Planner.warm_step = timing("build", planner_mod.Planner.warm_step)
    steps_mod.Sliced.step = timing("query", steps_mod.Sliced.step)
    planner_mod.Planner.plan = timing("plan", planner_mod.Planner.plan)
    # a frame's perception also by the loop thread's own CPU time: what the step costs
    # where the robot's computer is not shared, as the wall time is on this machine
    cpu: list[float] = []
    session_step = timing("frame", probe_mod.ProbeSession.step)

    def frame_cpu(*a, **k):
        t0 = time.thread_time()
        try:
            return session_step(*a, **k)
        finally:
            cpu.append(time.thread_time() - t0)
    probe_mod.ProbeSession.step = frame_cpu
    sync = []
    finish = planner_mod.Planner._finish

    def counted(self, need):
        before = self.sync_builds
        finish(self, need)
        if self.sync_builds > before:
            sync.append(need)

    planner_mod.Planner._finish = counted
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
    def spread(xs: list[float]) -> str:
        if not xs:
            return "none"
        xs = sorted(xs)
        return (f"{len(xs)}, median {xs[len(xs) // 2] * 1e3:.1f} ms, p99 "
                f"{xs[min(len(xs) - 1, int(0.99 * len(xs)))] * 1e3:.1f} ms, longest "
                f"{xs[-1] * 1e3:.1f} ms")

    print(f"  planner work inside a tick: graph-building slices {spread(slices['build'])}")
    print(f"    plan-query slices {spread(slices['query'])}")
    print(f"    queries made at once (visual plans, and the experiment's own) "
          f"{spread(slices['plan'])}")
    print(f"    builds a query had to finish at once: {len(sync)} ({', '.join(sync) or '-'})")
    print(f"  perception inside a tick, per camera frame of a probe or push: "
          f"{spread(slices['frame'])}; over the 20 ms tick: "
          f"{sum(x > 0.020 for x in slices['frame'])}")
    print(f"    the same by the loop thread's CPU time: {spread(cpu)}; over the 20 ms "
          f"tick: {sum(x > 0.020 for x in cpu)}")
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

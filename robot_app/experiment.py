"""The paper's experiment (SPEC section 11) run by the firmware itself in the simulator.

:func:`run_experiment` builds the robot's process on a scene's simulated drivers (the
same machine, behaviours, drivers and safety as on the robot), gives it a map and a
pose, and drives it with the lines an operator would send over the command port:

1. ``visual``: ``GOTO`` the goal with ``MODE=visual`` (every object fixed);
2. ``explore``: ``EXPLORE`` (every candidate of the map probed, tags stored);
3. ``haptic``: ``GOTO`` the start (visual), the simulator puts every object back where
   the scene has it, then ``GOTO`` the goal with ``MODE=haptic`` on the learned tags.

While it runs it watches the simulator's truth: the localisation error of the robot's
own pose over the two runs, the robot's body touching what it was not probing or pushing
(collisions), the states and the measured foam force (the timeline). The result is the
documented JSON; :mod:`robot_app.render_experiment` draws the pictures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robot_app.config import Config, load_config
from robot_app.errors import RobotAppError
from robot_app.mapping.localise import grid_from_segments
from robot_app.planning.costmap import distance_map
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.haptic_graph import ManipulationParams, Obstacle
from robot_app.planning.mapio import load_map
from robot_app.planning.navgraph import GraphParams
from robot_app.planning.planner import Planner
from robot_app.process.run import Process
from robot_app.process.sim_setup import SimSetup, on_simulator
from robot_app.statedir import StateDir

#: a phase's goal counts as reached within this distance of the simulator's truth (m)
REACHED_M = 0.2
#: simulated seconds a phase may take before it is given up (s)
PHASE_LIMIT_S = {"visual": 300.0, "explore": 1800.0, "return": 300.0, "haptic": 300.0}
#: states in which the robot's body may touch an object: the one probed or pushed
TOUCHING_STATES = ("explore.probe", "navigate.push")
MAP_NAME = "experiment"


class _Stuck(Exception):
    """The robot stays in fault after a phase (RESET refused): the rest is skipped."""


class ExperimentError(RobotAppError):
    """The experiment could not be set up (a scene, map or point that does not work)."""


@dataclass
class Trace:
    """What the simulator saw over a run, sampled once per loop iteration."""

    t_s: list[float] = field(default_factory=list)
    state: list[str] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    truth: list[tuple[float, float, float]] = field(default_factory=list)
    estimate: list[tuple[float, float, float] | None] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)


@dataclass
class Experiment:
    """The documented JSON (``doc``), the trace, the map and the phases' routes
    (executed: simulator truth, planned: the first plan), for the pictures."""

    doc: dict
    trace: Trace
    grid: OccupancyGrid
    scene_objects: list
    objects_before: dict[str, tuple[float, float, float]]
    objects_after: dict[str, tuple[float, float, float]]
    planned: dict[str, list[np.ndarray]]
    planner: Planner | None = None


def experiment_map(sim: SimSetup, map_path: str | None) -> OccupancyGrid:
    """The map the robot plans on: ``map_path``, else the scene's own map, else its walls
    and objects rasterised at 0.05 m (what a mapping run would show)."""
    if map_path is not None:
        return load_map(map_path)
    if sim.scene.map_path is not None:
        return load_map(sim.scene.map_path)
    return grid_from_segments(sim.scene.walls, sim.scene.objects, 0.05,
                              source=str(sim.scene.path))


class _Runner:
    def __init__(self, proc: Process, sim: SimSetup, progress: Callable[[str], None]):
        self.proc, self.sim, self.progress = proc, sim, progress
        self.trace = Trace()
        self.collisions = 0
        self._touching: set[tuple[str, str]] = set()
        self.phase = "setup"
        self.lines: list[str] = []
        proc.robot.listeners.append(self._line)

    def _line(self, text: str) -> None:
        self.lines.append(text)
        if text.startswith("// plan") or text.startswith("// push") or \
                text.startswith("// pushed") or text.startswith("// recorded") or \
                text.startswith("// arrived") or text.startswith("// fault"):
            self.progress(f"  [{self.phase}] {text[3:]}")

    def send(self, line: str) -> str:
        reply = self.proc.robot.handle_line(self.proc.reactor.monotonic(), line.encode())
        if not reply.startswith("ok"):
            raise ExperimentError(f"the robot refused {line!r}: {reply}")
        return reply

    def _excused(self) -> str | None:
        """The simulator object the robot is probing or pushing now, if any."""
        robot = self.proc.robot
        if not robot.state.startswith(TOUCHING_STATES):
            return None
        extra = robot.ctx.extra
        target = extra.get("probe_target")
        if robot.state.startswith("navigate.push") and "push" in extra:
            run = extra["push"]     # the object where the push began, else nearest its contact
            centre = np.asarray(run.pushed_from or run.step.contact_xy, float)
        elif target is not None:
            centre = np.asarray(target.footprint, float).mean(axis=0)
        else:
            return None
        objs = self.sim.world.objects
        return min(objs, key=lambda oid: math.dist(objs[oid].body.position, centre),
                   default=None)

    def _sample(self) -> None:
        robot, world = self.proc.robot, self.sim.world
        t = world.robot_pose
        est = robot.pose()
        extra = robot.ctx.extra
        force = 0.0
        for key in ("probe", "push"):
            run = extra.get(key)
            last = getattr(getattr(run, "session", None), "last", None)
            if last is not None:
                force = float(last.force_n)
        tr = self.trace
        tr.t_s.append(self.proc.reactor.monotonic())
        tr.state.append(robot.state)
        tr.force_n.append(force)
        tr.truth.append((t.x, t.y, t.theta))
        tr.estimate.append(None if est is None else (est.x, est.y, est.theta))
        tr.phase.append(self.phase)
        now = set(world.touching())
        excused = self._excused()
        for what in now - self._touching:
            if what[0] == "object" and what[1] == excused:
                continue
            self.collisions += 1
            self.progress(f"  [{self.phase}] collision: the robot's body touched "
                          f"{'a wall' if what[0] == 'wall' else what[1]}")
        self._touching = now

    def until_idle(self, limit_s: float) -> bool:
        proc = self.proc
        end = proc.reactor.monotonic() + limit_s
        while True:
            proc.reactor.run_once()
            self._sample()
            if proc.robot.state in ("idle", "fault"):
                # one more pass: a state that left for idle may fire on the next tick
                return proc.robot.state == "idle"
            if proc.reactor.monotonic() > end:
                return False


def _navigation(proc: Process) -> dict | None:
    done = proc.robot.ctx.extra.get("navigations") or []
    return done[-1] if done else None


def _run_summary(nav: dict | None, reached: bool) -> dict | None:
    if nav is None or nav["planned"] is None:
        return None
    ex = nav["executed"]
    return {"planned": {"length_m": nav["planned"]["length_m"],
                        "time_s": nav["planned"]["time_s"]},
            "executed": {"length_m": ex["length_m"], "time_s": ex["time_s"],
                         "reached": bool(reached and ex["reached"])}}


def _rms(trace: Trace, phases: tuple[str, ...]) -> dict:
    dx, dth = [], []
    for ph, tru, est in zip(trace.phase, trace.truth, trace.estimate, strict=True):
        if ph in phases and est is not None:
            dx.append(math.hypot(est[0] - tru[0], est[1] - tru[1]))
            dth.append(math.remainder(est[2] - tru[2], math.tau))
    if not dx:
        return {"rms_m": None, "rms_rad": None}
    return {"rms_m": round(float(np.sqrt(np.mean(np.square(dx)))), 4),
            "rms_rad": round(float(np.sqrt(np.mean(np.square(dth)))), 4)}


def _object_poses(sim: SimSetup) -> dict[str, tuple[float, float, float]]:
    return {oid: (float(o.body.position.x), float(o.body.position.y), float(o.body.angle))
            for oid, o in sim.world.objects.items()}


def _heading(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def run_experiment(scene: str | Path, start: tuple[float, float], goal: tuple[float, float],
                   state_dir: str | Path, map_path: str | None = None,
                   real_time: bool = False, cfg: Config | None = None,
                   progress: Callable[[str], None] = print) -> Experiment:
    """Run the three phases on ``scene`` from ``start`` to ``goal`` (map m) with the
    process's state in ``state_dir`` (a fresh directory: tags, probes, map). Raises
    :class:`ExperimentError` when it cannot start (an unusable scene, map or point)."""
    cfg = on_simulator(cfg or load_config())
    try:
        sim = SimSetup(str(scene), cfg, real_time=real_time)
    except RobotAppError as exc:
        raise ExperimentError(str(exc)) from None
    grid = experiment_map(sim, map_path)
    for name, p in (("--from", start), ("--to", goal)):
        r, c = grid.world_to_cell(*p)
        if not grid.contains(r, c):
            x0, y0, x1, y1 = grid.extent()
            raise ExperimentError(f"{name} {p[0]:g} {p[1]:g} is outside the map "
                                  f"{grid.source} (x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m)")
    r, c = (int(v) for v in grid.world_to_cell(*start))
    clearance = float(distance_map(grid.state, grid.resolution, edge_occupied=True)[r, c])
    if grid.state[r, c] != CellState.FREE or clearance < cfg.robot.radius_m:
        raise ExperimentError(f"--from {start[0]:g} {start[1]:g}: the robot (radius "
                              f"{cfg.robot.radius_m:g} m) cannot stand there, "
                              f"{clearance:.2f} m from an obstacle in {grid.source}")
    theta = _heading(start, goal)
    sim.world.robot.position = start
    sim.world.robot.angle = theta
    sim.world.control.position = start
    sim.world.control.angle = theta
    state = StateDir(Path(state_dir))
    state.save_map(grid, MAP_NAME)
    proc = Process(cfg, Path(state_dir), sim=sim, env={})
    runner = _Runner(proc, sim, progress)
    scene_objects = list(sim.scene.objects)
    before = _object_poses(sim)
    wall0 = time.monotonic()
    try:
        proc.robot.start()
        if not runner.until_idle(10.0):
            raise ExperimentError(f"the robot did not come up: {proc.robot.status()}")
        runner.send(f"MAP LOAD NAME={MAP_NAME}")
        runner.send(f"POSE X={start[0]} Y={start[1]} A={theta}")
        doc: dict = {"visual": None, "haptic": None,
                     "exploration": {"probed": [], "time_s": 0.0, "tags": {}},
                     "faults": []}
        planned: dict[str, list[np.ndarray]] = {}
        planner: Planner | None = None

        def reset(phase: str) -> None:
            reply = proc.robot.handle_line(proc.reactor.monotonic(), b"RESET")
            if not reply.startswith("ok"):
                doc["faults"].append(f"{phase}: the robot stays in fault ({reply})")
                raise _Stuck(phase)

        def goto(phase: str, to: tuple[float, float], mode: str,
                 facing: float | None = None) -> dict | None:
            runner.phase = phase
            progress(f"{phase}: GOTO ({to[0]:g}, {to[1]:g}) MODE={mode}")
            a = "" if facing is None else f" A={facing}"
            runner.send(f"GOTO X={to[0]} Y={to[1]}{a} MODE={mode}")
            ok = runner.until_idle(PHASE_LIMIT_S[phase])
            if proc.robot.state == "fault":
                doc["faults"] += [f"{phase}: {f}" for f in proc.robot.status()["faults"]]
                reset(phase)
            elif not ok:
                doc["faults"].append(f"{phase}: not done within "
                                     f"{PHASE_LIMIT_S[phase]:g} s of simulated time")
                runner.send("STOP")
                runner.until_idle(1.0)
                reset(phase)
            truth = sim.world.robot_pose
            reached = math.dist((truth.x, truth.y), to) <= REACHED_M
            nav = _navigation(proc)
            plan = proc.robot.ctx.extra.get("last_plan")
            if plan is not None:
                planned[phase] = [s.route_xy for s in plan.steps if s.kind == "navigate"]
            return _run_summary(nav, reached)

        try:
            doc["visual"] = goto("visual", goal, "visual")
            runner.phase = "explore"
            progress("explore: EXPLORE")
            t0 = proc.reactor.monotonic()
            runner.send("EXPLORE")
            if not runner.until_idle(PHASE_LIMIT_S["explore"]):
                doc["faults"].append("explore: did not finish")
            if proc.robot.state == "fault":
                doc["faults"] += [f"explore: {f}" for f in proc.robot.status()["faults"]]
                reset("explore")
            store = proc.robot.ctx.extra["store"]
            probed = list(proc.robot.ctx.extra.get("explored", []))
            doc["exploration"] = {
                "probed": probed, "time_s": round(proc.reactor.monotonic() - t0, 3),
                "tags": {o.id: o.tag.to_json() for o in store.objects() if o.tag is not None}}
            # the visuo-haptic graph the haptic run plans on: the map, every tag learned
            planner = Planner(grid, [Obstacle(o.id, np.asarray(o.footprint, float), o.tag)
                                     for o in store.objects()], GraphParams.from_config(cfg),
                              ManipulationParams(push_capability_n=cfg.robot.push_capability_n))
            # back where the visual run began, facing as it did: both runs start alike
            goto("return", start, "visual", facing=theta)
            sim.world.put_back()
            # the robot keeps its own pose estimate and what it learned
            n_pushes = len(proc.robot.ctx.extra.get("pushes", []))
            doc["haptic"] = goto("haptic", goal, "haptic")
            if doc["haptic"] is not None:
                doc["haptic"]["pushes"] = proc.robot.ctx.extra.get("pushes", [])[n_pushes:]
        except _Stuck as stuck:      # the later phases stay null
            progress(f"{stuck}: the robot stays in fault; the later phases are skipped")
        doc["localisation"] = _rms(runner.trace, ("visual", "haptic"))
        doc["collisions"] = runner.collisions
        after = _object_poses(sim)
        progress(f"done in {time.monotonic() - wall0:.1f} s wall time "
                 f"({runner.trace.t_s[-1] if runner.trace.t_s else 0:.1f} s simulated)")
        return Experiment(doc, runner.trace, grid, scene_objects, before, after, planned,
                          planner)
    finally:
        proc.close()
        sim.close()

"""The operator's commands on the port: what each does, in which states, and its reply.

HELP, STATUS and TAGS answer in every state; STOP is obeyed in every state (the port's
reader has zeroed the motors before the line gets here). Commands that move the machine
are refused, with the reason, where the machine's table refuses their event.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from behaviors.context import DriveRequest
from behaviors.mapping import live_grid
from behaviors.navigate import NavGoal, Navigation
from behaviors.probe import ProbeTarget
from drivers.interfaces import Pose2D
from robot_app.errors import RobotAppError
from robot_app.planning.candidates import candidate_id, find_candidates
from robot_app.planning.planner import MODES, OBJECTIVES
from robot_app.process.commands import Command, CommandError, Dispatcher
from robot_app.statedir import check_name

if TYPE_CHECKING:
    from robot_app.process.robot import Robot


def _not_in(cmd: Command, robot: Robot, applies: str, why: str = "") -> CommandError:
    extra = f"; {why}" if why else ""
    return CommandError(f"{cmd.name}: not in state {robot.state} (applies in {applies}{extra})")


def build_dispatcher(robot: Robot) -> Dispatcher:
    d = Dispatcher()
    cfg = robot.cfg
    ctx = robot.ctx

    def help_(cmd: Command):
        cmd.no_words()
        return d.help()

    def status(cmd: Command):
        cmd.no_words()
        return robot.status()

    def stop(cmd: Command):
        robot.emergency_stop("command port")
        return "stopped: motors at zero; RESET to go on"

    def reset(cmd: Command):
        cmd.no_words()
        done, why = robot.try_reset()
        if not done:
            raise CommandError(f"RESET: {why}")
        return "reset"

    def drive(cmd: Command):
        cmd.no_words()
        t = cfg.teleop
        v = cmd.get_float("V", minval=-t.max_v_m_s, maxval=t.max_v_m_s)
        w = cmd.get_float("W", minval=-t.max_omega_rad_s, maxval=t.max_omega_rad_s)
        secs = cmd.get_float("T", None, above=0.0, maxval=t.max_t_s)
        if "drive" not in robot.machine.get_triggers(robot.state):
            raise _not_in(cmd, robot, "idle and teleop", robot.refusal("drive"))
        now = robot.reactor.monotonic()
        hold = cfg.base.cmd_timeout_s if secs is None else secs
        ctx.drive = DriveRequest(v, w, now + hold)
        robot.fire("drive")
        return f"driving v={v:g} m/s w={w:g} rad/s for {hold:g} s"

    def mapping(cmd: Command):
        word = cmd.word(("START", "STOP"))
        event = "mapping_start" if word == "START" else "mapping_stop"
        if not robot.fire(event):
            applies = "idle and teleop.manual" if word == "START" else "teleop.mapping"
            raise _not_in(cmd, robot, applies, robot.refusal(event))
        return f"mapping {'started' if word == 'START' else 'stopped'}"

    def map_(cmd: Command):
        word = cmd.word(("SAVE", "LOAD"))
        name = cmd.get_str("NAME")
        try:
            check_name("map", name)
            if word == "SAVE":
                grid = live_grid(ctx.mapper) if ctx.mapper is not None and ctx.mapper.scans \
                    else ctx.current_map
                if grid is None:
                    raise CommandError("MAP SAVE: no map yet (MAPPING START, drive, then "
                                       "MAP SAVE NAME=...)")
                path = ctx.state_dir.save_map(grid, name)
                if ctx.mapper is None:
                    ctx.current_map_name = name
                return {"map": name, "path": str(path), "cells": [grid.shape[1], grid.shape[0]],
                        "resolution_m": grid.resolution}
            if robot.state not in ("idle", "fault"):
                raise _not_in(cmd, robot, "idle and fault")
            grid = ctx.state_dir.load_map(name)
        except RobotAppError as exc:
            raise CommandError(f"MAP {word}: {exc}") from None
        robot.use_map(grid, name)
        return {"map": name, "cells": [grid.shape[1], grid.shape[0]],
                "resolution_m": grid.resolution, "localising": ctx.localiser is not None}

    def pose(cmd: Command):
        cmd.no_words()
        x = cmd.get_float("X", minval=-1e4, maxval=1e4)
        y = cmd.get_float("Y", minval=-1e4, maxval=1e4)
        a = cmd.get_float("A", minval=-2 * math.pi, maxval=2 * math.pi)
        if robot.state not in ("idle", "fault"):
            raise _not_in(cmd, robot, "idle and fault", "the mapper owns the pose while "
                          "mapping" if robot.state == "teleop.mapping" else "")
        robot.set_pose(Pose2D(x, y, a))
        return f"pose x={x:g} y={y:g} a={a:g}"

    def tags(cmd: Command):
        cmd.no_words()
        oid = cmd.get_str("ID", None)
        store = ctx.extra.get("store")
        if store is None:
            raise CommandError("TAGS: the tag store is not open (STATUS shows why)")
        try:
            objects = [store.object(oid)] if oid is not None else store.objects()
        except RobotAppError as exc:
            raise CommandError(f"TAGS: {exc}") from None
        return [{"id": o.id, "footprint": [list(p) for p in o.footprint],
                 "visual_class": o.visual_class,
                 "tag": None if o.tag is None else o.tag.to_json()} for o in objects]

    def goto(cmd: Command):
        cmd.no_words()
        x = cmd.get_float("X", minval=-1e4, maxval=1e4)
        y = cmd.get_float("Y", minval=-1e4, maxval=1e4)
        a = cmd.get_float("A", None, minval=-2 * math.pi, maxval=2 * math.pi)
        mode = (cmd.get_str("MODE", "haptic") or "haptic").lower()
        objective = (cmd.get_str("OBJECTIVE", "time") or "time").lower()
        if mode not in MODES:
            raise CommandError(f"GOTO: MODE={mode}: one of {', '.join(MODES)}")
        if objective not in OBJECTIVES:
            raise CommandError(f"GOTO: OBJECTIVE={objective}: one of {', '.join(OBJECTIVES)}")
        if "goto" not in robot.machine.get_triggers(robot.state):
            raise _not_in(cmd, robot, "idle", robot.refusal("goto"))
        if ctx.current_map is None:
            raise CommandError("GOTO: no map (MAP LOAD NAME=..., or MAPPING START, drive, "
                               "MAPPING STOP)")
        ctx.extra["navigation"] = Navigation(NavGoal(x, y, mode, objective, a))
        robot.fire("goto")
        facing = "" if a is None else f", then facing {a:g} rad"
        return f"navigating to ({x:g}, {y:g}){facing}, {mode}, {objective}"

    def explore_targets() -> dict[str, ProbeTarget]:
        """The current map's candidate objects (ids by their centre, so the same map gives
        the same ids after a restart) and the store's objects."""
        out: dict[str, ProbeTarget] = {}
        cand = cfg.candidates
        for c in find_candidates(ctx.current_map, cand.min_size_m, cand.max_size_m):
            oid = candidate_id(c.centre)
            out[oid] = ProbeTarget(oid, [tuple(map(float, p)) for p in c.footprint])
        store = ctx.extra.get("store")
        for o in store.objects() if store is not None else ():
            out.setdefault(o.id, ProbeTarget(o.id, list(o.footprint)))
        return out

    def exploration_queue(targets: dict[str, ProbeTarget]) -> list[ProbeTarget]:
        """The targets, for ``explore.select`` to order by Eqn. 6's benefit against the
        drive there once the planner's graphs are built (unexplored objects taken as
        light and movable). The store learns the map's candidates it did not know,
        untagged, so the planner has them all."""
        store = ctx.extra["store"]
        known = {o.id for o in store.objects()}
        new = [t for t in targets.values() if t.object_id not in known]
        for t in new:
            store.add_object(t.object_id, t.footprint)
        if new:
            ctx.extra.pop("planner", None)
        return list(targets.values())

    def start_exploring(cmd: Command, ids: list[str] | None, again: bool) -> str:
        if "explore" not in robot.machine.get_triggers(robot.state):
            raise _not_in(cmd, robot, "idle", robot.refusal("explore"))
        if ctx.current_map is None:
            raise CommandError(f"{cmd.name}: no map (MAP LOAD NAME=..., or map a run first)")
        if ctx.extra.get("battery_low") is not None:
            raise CommandError(f"{cmd.name}: the battery is low "
                               f"({ctx.extra['battery_low']:.2f} V, below [process] "
                               f"battery_low_v {ctx.config.process.battery_low_v:g} V): "
                               f"charge it first")
        if ctx.extra.get("store") is None:
            raise CommandError(f"{cmd.name}: the tag store is not open (STATUS shows why)")
        targets = explore_targets()
        if ids is not None:
            unknown = [i for i in ids if i not in targets]
            if unknown:
                raise CommandError(f"{cmd.name}: no object {', '.join(unknown)} (objects: "
                                   f"{', '.join(targets) or 'none in this map'})")
            queue = [targets[i] for i in ids]
        else:
            queue = exploration_queue(targets)
        ctx.extra["explore_queue"] = queue
        ctx.extra["explore_again"] = again
        ctx.extra["explore_unordered"] = ids is None
        robot.fire("explore")
        order = ", by benefit" if ids is None else ""
        return f"exploring {len(queue)}{order}: {', '.join(t.object_id for t in queue)}"

    def explore(cmd: Command):
        cmd.no_words()
        ids = cmd.get_str("IDS", None)
        again = cmd.get_float("AGAIN", 0.0, minval=0, maxval=1) == 1.0
        return start_exploring(cmd, None if ids is None else ids.split(","), again)

    def probe(cmd: Command):
        cmd.no_words()
        again = cmd.get_float("AGAIN", 1.0, minval=0, maxval=1) == 1.0
        return start_exploring(cmd, [cmd.get_str("ID")], again)

    def shutdown(cmd: Command):
        cmd.no_words()
        if not robot.fire("shutdown"):
            raise _not_in(cmd, robot, "every state but shutdown", robot.refusal("shutdown"))
        return "shutting down"

    d.register("HELP", help_, "HELP", "this list")
    d.register("STATUS", status, "STATUS", "state, pose, battery, faults, loop latency, "
               "counts of maps, tags and probes (JSON)")
    d.register("STOP", stop, "STOP", "emergency stop: motors to zero at once, then fault")
    d.register("RESET", reset, "RESET", "leave fault once every cause is gone")
    d.register("DRIVE", drive, "DRIVE V= W= [T=]", "drive at V m/s and W rad/s for T s "
               "(default: the base's command timeout; repeat to keep going)", ("V", "W", "T"))
    d.register("MAPPING", mapping, "MAPPING START|STOP", "start or stop the live mapper")
    d.register("MAP", map_, "MAP SAVE|LOAD NAME=", "save the current map to, or load it "
               "from, the state directory's maps/NAME.yaml", ("NAME",))
    d.register("POSE", pose, "POSE X= Y= A=", "set the robot's pose in the map (m, m, rad)",
               ("X", "Y", "A"))
    d.register("TAGS", tags, "TAGS [ID=]", "stored objects and their haptic tags (JSON)",
               ("ID",))
    d.register("GOTO", goto, "GOTO X= Y= [A=] [MODE=visual|haptic] [OBJECTIVE=time|"
               "fewest_pushes|most_reliable]", "plan on the current map and drive to (X, Y) m "
               "(then turn to face A rad); visual treats every object as fixed",
               ("X", "Y", "A", "MODE", "OBJECTIVE"))
    d.register("EXPLORE", explore, "EXPLORE [IDS=a,b] [AGAIN=1]", "probe the current map's "
               "candidate objects (or these), by Eqn. 6 benefit and nearness, skipping "
               "those with a tag unless AGAIN=1", ("IDS", "AGAIN"))
    d.register("PROBE", probe, "PROBE ID= [AGAIN=0]", "go to one object and probe it (again, "
               "unless AGAIN=0)", ("ID", "AGAIN"))
    d.register("SHUTDOWN", shutdown, "SHUTDOWN", "stop the motors, close the store, exit 0")
    return d

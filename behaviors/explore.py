"""``explore`` and its children ``select``, ``goto`` and ``record`` (``probe`` is
:mod:`behaviors.probe`): probing the map's candidate objects one by one (SPEC section 11).

- ``select`` takes the next target of the queue (EXPLORE's candidates, ordered by Eqn. 6's
  benefit against the drive there, or PROBE's one object), skipping objects the store
  already has a tag for unless asked to probe again.
- ``goto`` plans to the probe's start pose (facing the object, the rod a few cm short of
  it) on the current map, follows the route and turns to face the object.
- ``record`` stores the exploration (a failed probe as a failure, never as a tag), and the
  visuo-haptic graph takes the new tag.

Every store write is one transaction, so an exploration killed at any moment continues
from the store on the next EXPLORE: what was acknowledged is never probed again.
"""

from __future__ import annotations

import math

import numpy as np

from behaviors.base import Behavior
from behaviors.context import Context, Inputs
from behaviors.navigate import planner_for, robot_pose, turn_towards
from behaviors.probe import ProbeRun, ProbeTarget, probe_settings, probe_start, sensor_models
from robot_app.control.pursuit import PurePursuit, PursuitParams
from robot_app.errors import RobotAppError
from robot_app.haptic_tag import HapticTag
from robot_app.planning.planner import Unreachable
from robot_app.planning.route import check_point

#: a probe meets a flat face square when the rod's two ends reach it within this (m): a
#: few mm is the whole compression before the push capability, so a rod a few degrees
#: off meets the face with one end and reads its strain, not the object's give
SQUARE_M = 0.002


class Explore(Behavior):
    def exit(self, now: float) -> None:
        self.ctx.motors.stop()
        if "probe" in self.ctx.extra:
            # a probe cut short on its way out (a fault, STOP): a failure, never a tag
            try:
                record_probe(self.ctx, now)
            except RobotAppError as exc:          # the store refused it: say so, go on
                self.ctx.emit(f"the cut-short probe was not stored: {exc}")
        self.ctx.extra.pop("probe_target", None)


class Select(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        queue: list[ProbeTarget] = self.ctx.extra.setdefault("explore_queue", [])
        store = self.ctx.extra.get("store")
        again = self.ctx.extra.get("explore_again", False)
        low = self.ctx.extra.get("battery_low")
        if low is not None and queue:
            self.ctx.emit(f"explore: stopped for a low battery ({low:.2f} V); "
                          f"{len(queue)} not probed: {', '.join(t.object_id for t in queue)}")
            queue.clear()
            return "explored"
        if self.ctx.extra.get("explore_unordered") and queue:
            if not self._order(queue, inputs):
                return None
        while queue:
            target = queue.pop(0)
            tag = store.tag_for(target.object_id) if store is not None else None
            if tag is not None and tag.measured and not again:
                self.ctx.emit(f"explore: {target.object_id} has a tag already, skipped")
                continue
            self.ctx.extra["probe_target"] = target
            self.ctx.emit(f"explore: next {target.object_id} ({len(queue)} after it)")
            return "selected"
        self.ctx.emit("explore: done")
        return "explored"


    def _order(self, queue: list[ProbeTarget], inputs: Inputs) -> bool:
        """Order ``queue`` in place by the planner's exploration order (Eqn. 6's benefit
        against the drive there) from the robot's pose, once the planner's graphs are
        built (the loop builds them a slice per tick; the robot waits, still); nearest
        first on a map the planner cannot use. False while waiting."""
        ctx = self.ctx
        pose = robot_pose(ctx, inputs)
        if pose is None:
            return False
        try:
            planner = planner_for(ctx)
            if not planner.ready("prior"):
                ctx.motors.stop()
                return False
            order = planner.exploration_order((pose.x, pose.y),
                                              [t.object_id for t in queue])
        except (RobotAppError, ValueError) as exc:   # a map the planner cannot use
            ctx.emit(f"explore: nearest first ({exc})")
            order = sorted((t.object_id for t in queue),
                           key=lambda i: math.dist(self._centre(queue, i), (pose.x, pose.y)))
        by_id = {t.object_id: t for t in queue}
        queue[:] = [by_id[i] for i in order]
        ctx.extra["explore_unordered"] = False
        ctx.emit(f"explore: order {', '.join(order)}")
        return True

    @staticmethod
    def _centre(queue: list[ProbeTarget], object_id: str) -> tuple[float, float]:
        return next(t.centre for t in queue if t.object_id == object_id)


class Goto(Behavior):
    def enter(self, now: float) -> None:
        self.pursuit: PurePursuit | None = None
        self.goal = None

    def tick(self, now: float, inputs: Inputs) -> str | None:
        ctx = self.ctx
        pose = robot_pose(ctx, inputs)
        if pose is None:
            return None
        target: ProbeTarget = ctx.extra["probe_target"]
        if self.pursuit is None:
            planner = planner_for(ctx)
            if not planner.ready("nav"):       # built a slice per tick; waiting, still
                ctx.motors.stop()
                return None
            nav = planner.nav

            def free(x: float, y: float) -> bool:
                try:
                    check_point(nav, "probe start", x, y)
                except Unreachable:
                    return False
                return True

            self.goal = probe_start(target, pose, ctx.config.robot.radius_m,
                                    probe_settings(ctx).gap_m, free=free)
            try:
                plan = planner_for(ctx).plan((pose.x, pose.y), (self.goal.x, self.goal.y),
                                             "visual")
            except Unreachable as exc:
                ctx.extra["probe_failed"] = f"its probe start is not reachable: {exc}"
                return "unreachable"
            cfg = ctx.config
            route = [s.route_xy for s in plan.steps]
            self.pursuit = PurePursuit(np.vstack(route), PursuitParams(
                v_max_m_s=cfg.robot.v_max_m_s, v_min_m_s=cfg.robot.v_min_m_s,
                radius_m=cfg.robot.radius_m, laser_mount_x_m=cfg.laser.mount_x_m,
                goal_tolerance_m=0.03, stop_zone_m=0.0))
        cmd = self.pursuit.step(pose)
        if not cmd.done:
            ctx.motors.drive(cmd.v_m_s, cmd.omega_rad_s)
            return None
        _cam, foam = sensor_models(ctx)
        align = math.atan2(SQUARE_M, foam.length_m)
        return "at_start" if turn_towards(ctx, pose, self.goal.theta, align) else None


class Record(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        record_probe(self.ctx, now)
        return "recorded"


def record_probe(ctx: Context, now: float) -> None:
    """Store the probe under way (``ctx.extra["probe"]``, taken out): its tag, or a
    failure when it gave none (failed, aborted, or never ran), and say so."""
    run: ProbeRun | None = ctx.extra.pop("probe", None)
    target: ProbeTarget = ctx.extra["probe_target"]
    store = ctx.extra.get("store")
    # a probe that ran to its end may still give no tag (no contact, too little evidence)
    failed = run is None or run.result is None or not run.result.tag.measured
    why = ctx.extra.pop("probe_failed", None) or (run.failed if run is not None else None) \
        or (run.result.refused if run is not None and run.result is not None else None)
    tag = HapticTag() if failed else run.result.tag
    if store is None:
        return
    store.add_object(target.object_id, target.footprint)
    refined = store.record_exploration(target.object_id, tag, failed=failed, t_s=now)
    planner_for(ctx)           # takes the new tag now, so the loop rebuilds G_H ahead
    ctx.extra.setdefault("explored", []).append(target.object_id)
    ctx.emit(f"recorded {target.object_id}: "
             + (f"failed ({why})" if failed else f"tag {refined.to_json()}"))

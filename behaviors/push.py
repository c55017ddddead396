"""``navigate.push`` and its phases ``goto_contact``, ``align``, ``push`` and ``clear``:
carrying out a plan's push step (SPEC section 10).

- ``goto_contact``: to a point a little short of the planned contact, on the push line.
- ``align``: turning to face along the push line.
- ``push``: straight, at the plan's push speed (the one its manipulation time assumed)
  but slowly from just short of where the rod may meet the object and over the first few
  cm after, while the foam's force is watched (the
  probe's session reads every frame): at the platform's push capability the push has
  failed, and so it has when the object turns out of bounds or slides off the rod; once
  the robot has driven the planned push length past where the rod met the object, its
  centre is at the target.
- ``clear``: backing off. A push that succeeded moves the object in the map and the store
  (its footprint at the target) and the graphs follow, rebuilt a slice per tick while
  the robot backs; a failed one sets its edges to infinity. After a success the way on
  is planned once the graphs are built, and when it leads back along
  the push line the robot backs along it (a stretch it has just swept) instead of
  turning round; ``navigate.plan`` then follows that plan, or plans again from where the
  robot stands.
"""

from __future__ import annotations

import math

import numpy as np

from behaviors.base import Behavior
from behaviors.context import Inputs
from behaviors.navigate import (
    KEEP_SUMMARIES,
    QUERY_UNITS,
    Navigation,
    needs,
    planner_for,
    robot_pose,
    scan_into_map,
    turn_towards,
)
from behaviors.probe import sensor_models
from drivers.interfaces import wrap_angle
from robot_app.control.pursuit import PurePursuit, PursuitParams
from robot_app.perception.probe import ProbeSession
from robot_app.perception.tag_acquisition import ProbeParams
from robot_app.planning.planner import WARM_UNITS, NavigateStep, Plan, PushStep, Unreachable
from robot_app.planning.steps import Sliced

STANDOFF_M = 0.06             # goto_contact stops this far short of the contact
SLOW_START_M = 0.03           # slowly until the object has moved this far with the rod
SLOW_START_M_S = 0.05
MEET_M_S = 0.1                # towards the object until the rod meets it
MEET_ZONE_M = 0.05            # that slowly from this far short of where it may meet it
TOUCH_N = 0.5                 # the rod has met the object at this force
MAX_TURN_RAD = 1.0            # an object turning more is out of the push's bounds
OFF_ROD_S = 0.5               # no force this long after the touch: it slid off the rod
UNMET_M = 0.3                 # driven this far past the push length without a touch: over
CLEAR_M = 0.1                 # backing off this far frees the rod of the object
CLEAR_FAILED_M = 0.35
CLEAR_M_S = 0.1
CLEAR_MAX_M = 0.5             # backing further along the push line, when the way on does
BACK_ALONG_TOL_M = 0.05       # a route point this near the push line lies along it
BACK_MAX_M_S = 0.2            # backing along it no faster than this (the laser looks ahead)
ALIGN_RAD = 0.04
OVER_CAPABILITY_S = 0.3       # the force held at the capability this long: the push fails


def meet_along(polygon: np.ndarray, push_line, front_m: float) -> float:
    """How far along ``push_line`` (m from its start, the planned contact) the rod's
    outer edge, ``front_m`` ahead of the robot's centre, may first meet the footprint
    ``polygon`` (world m), less :data:`MEET_ZONE_M`; 0 when that is behind the start.
    The contact lies on the circle round the footprint, and a side can be nearer than
    that; a wide rod meets whatever lies furthest back towards it first."""
    (x0, y0), (x1, y1) = push_line
    u = np.array([x1 - x0, y1 - y0], float)
    u /= max(float(np.hypot(*u)), 1e-12)
    centre = polygon.mean(axis=0)
    stand = float((centre - (x0, y0)) @ u)          # contact to centre along the line
    reach = float(((centre - polygon) @ u).max())
    return max(0.0, stand - reach - front_m - MEET_ZONE_M)


def back_along(route_xy: np.ndarray, at: tuple[float, float], behind: tuple[float, float],
               limit_m: float) -> float:
    """How far (m, at most ``limit_m``) a route from ``at`` runs straight back along the
    unit direction ``behind``: its points up to the first that leaves the line by more
    than :data:`BACK_ALONG_TOL_M` (or goes forward of ``at``)."""
    b = np.asarray(behind, float)
    rel = np.asarray(route_xy, float) - np.asarray(at, float)
    along = rel @ b
    off = np.abs(rel[:, 0] * b[1] - rel[:, 1] * b[0])
    bad = (off > BACK_ALONG_TOL_M) | (along < -BACK_ALONG_TOL_M)
    upto = len(rel) if not bad.any() else int(np.argmax(bad))
    if upto < 2:
        return 0.0
    return float(np.clip(along[:upto].max(), 0.0, limit_m))


def pushed_footprint(polygon: np.ndarray, target_xy) -> np.ndarray:
    """The footprint ``polygon`` (world m) moved so its centre is at ``target_xy``."""
    poly = np.asarray(polygon, float)
    return poly - poly.mean(axis=0) + np.asarray(target_xy, float)


class PushRun:
    """One push step's state across the phases."""

    def __init__(self, step: PushStep, session: ProbeSession) -> None:
        self.step = step
        self.session = session
        (x0, y0), (x1, y1) = step.push_line
        n = math.hypot(x1 - x0, y1 - y0) or 1.0
        self.direction = ((x1 - x0) / n, (y1 - y0) / n)
        self.heading = math.atan2(self.direction[1], self.direction[0])
        self.peak_force_n = 0.0
        self.touched_at: float | None = None     # how far along the line the rod met it
        self.off_since: float | None = None      # the rod has felt nothing since
        self.failed: str | None = None
        self.pushed_from: tuple[float, float] | None = None
        self.over_since: float | None = None
        #: along the line (m) from where the rod may meet the object: slowly from here
        self.meet_along = 0.0


class Push(Behavior):
    def enter(self, now: float) -> None:
        nav: Navigation = self.ctx.extra["navigation"]
        step = nav.plan.steps[nav.step]
        cam, foam = sensor_models(self.ctx)
        params = ProbeParams(push_capability_n=self.ctx.config.robot.push_capability_n,
                             width_m=foam.width_m)
        run = PushRun(step, ProbeSession(cam, foam, params))
        run.meet_along = self._meet_along(run, foam.width_m)
        self.ctx.extra["push"] = run
        # the world after the push, its graphs built by the loop while the push goes on,
        # so the way on is planned without a wait once it is done
        planner = planner_for(self.ctx)
        ob = next((o for o in planner.obstacles if o.id == step.object_id), None)
        if ob is not None:
            self.ctx.extra["next_planner"] = planner.after_moving(
                step.object_id, pushed_footprint(ob.polygon, step.target_xy))
        # the object moves with the robot and the laser sees it where the map has it not:
        # localise on odometry alone until the push is over
        self.ctx.extra["odometry_only"] = True
        self.ctx.emit(f"push {step.object_id}: {step.push_length_m:.2f} m, expected "
                      f"{step.expected_force_n:.1f} N")

    def _meet_along(self, run: PushRun, foam_width_m: float) -> float:
        ob = next((o for o in planner_for(self.ctx).obstacles
                   if o.id == run.step.object_id), None)
        if ob is None:
            return 0.0
        return meet_along(np.asarray(ob.polygon, float), run.step.push_line,
                          self.ctx.config.robot.radius_m + foam_width_m)

    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: PushRun = self.ctx.extra["push"]
        fb = inputs.feedback
        if self.ctx.extra.get("push_reading") and inputs.frame is not None and fb is not None:
            s = run.session.step(inputs.frame.t_s, inputs.frame.image,
                                 (fb.odometry.x, fb.odometry.y), fb.odometry.theta)
            run.peak_force_n = max(run.peak_force_n, s.force_n)
        return None

    def exit(self, now: float) -> None:
        self.ctx.motors.stop()
        run: PushRun = self.ctx.extra.pop("push", None)
        self.ctx.extra.pop("push_reading", None)
        self.ctx.extra.pop("odometry_only", None)
        self.ctx.extra.pop("next_planner", None)
        if run is not None:
            done = self.ctx.extra.setdefault("pushes", [])
            del done[:-KEEP_SUMMARIES]
            done.append({
                "object": run.step.object_id, "from": list(run.pushed_from or ()),
                "to": list(run.step.target_xy), "peak_force_n": round(run.peak_force_n, 2),
                "ok": run.failed is None and run.pushed_from is not None})


class GotoContact(Behavior):
    def enter(self, now: float) -> None:
        run: PushRun = self.ctx.extra["push"]
        cx, cy = run.step.contact_xy
        dx, dy = run.direction
        self.goal = (cx - STANDOFF_M * dx, cy - STANDOFF_M * dy)
        self.pursuit: PurePursuit | None = None

    def tick(self, now: float, inputs: Inputs) -> str | None:
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            return None
        if self.pursuit is None:
            cfg = self.ctx.config
            self.pursuit = PurePursuit(np.array([[pose.x, pose.y], self.goal]), PursuitParams(
                v_max_m_s=min(0.15, cfg.robot.v_max_m_s), v_min_m_s=cfg.robot.v_min_m_s,
                radius_m=cfg.robot.radius_m, goal_tolerance_m=0.03, stop_zone_m=0.0))
        cmd = self.pursuit.step(pose)
        if cmd.done:
            self.ctx.motors.stop()
            return "at_contact"
        self.ctx.motors.drive(cmd.v_m_s, cmd.omega_rad_s)
        return None


class Align(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: PushRun = self.ctx.extra["push"]
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            return None
        return "aligned" if turn_towards(self.ctx, pose, run.heading, ALIGN_RAD) else None


class Pushing(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: PushRun = self.ctx.extra["push"]
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            return None
        if run.pushed_from is None:
            run.pushed_from = tuple(float(v) for v in self._object_centre(run))
            # the rod is read from here on: its idle shape is the one it has now, aligned
            # and standing just short of the object
            self.ctx.extra["push_reading"] = True
        last = run.session.last
        cap = self.ctx.config.robot.push_capability_n
        # a jammed or too heavy object holds the force up; one frame's misreading does not
        if last is not None and last.force_n >= cap:
            run.over_since = now if run.over_since is None else run.over_since
            if now - run.over_since >= OVER_CAPABILITY_S:
                run.failed = f"the force stayed at the push capability ({last.force_n:.1f} N)"
                self.ctx.motors.stop()
                return "push_failed"
        else:
            run.over_since = None
        (x0, y0), _ = run.step.push_line
        along = (pose.x - x0) * run.direction[0] + (pose.y - y0) * run.direction[1]
        if run.touched_at is None and last is not None and last.force_n >= TOUCH_N:
            run.touched_at = along
        lost = self._lost(run, now, last)
        if lost is not None:
            run.failed = lost
            self.ctx.motors.stop()
            return "push_failed"
        # the object moves once the rod meets it: a face may lie nearer the centre than
        # the planned contact's circle, so the push is counted from the touch
        pushed = along - run.touched_at if run.touched_at is not None else 0.0
        if pushed >= run.step.push_length_m or along >= run.step.push_length_m + UNMET_M:
            self.ctx.motors.stop()
            return "pushed"
        lateral = -(pose.x - x0) * run.direction[1] + (pose.y - y0) * run.direction[0]
        err = wrap_angle(run.heading - pose.theta)
        # hold the line: steer back onto it, gently, without lateral control of the object
        w = float(np.clip(1.5 * err - 2.0 * lateral, -0.3, 0.3))
        # slowly until the object has given way, so an object heavier than its tag is
        # stopped at the capability before it moves; then at the plan's speed
        v = run.step.push_speed_m_s
        if run.touched_at is None:
            if along >= run.meet_along:
                v = min(v, MEET_M_S)        # the rod is about to meet it
        elif pushed < SLOW_START_M:
            v = min(v, SLOW_START_M_S)
        self.ctx.motors.drive(v, w)
        return None

    @staticmethod
    def _lost(run: PushRun, now: float, last) -> str | None:
        """Why the push is out of bounds, or None: the object turned more than
        :data:`MAX_TURN_RAD` (it will not end where planned) or slid off the rod (no
        force for :data:`OFF_ROD_S` after the touch)."""
        if run.touched_at is None:
            return None
        samples = run.session.segmenter.samples
        turned = samples[-1].turned if samples else None
        if turned is not None and abs(turned) > MAX_TURN_RAD:
            return f"the object turned {math.degrees(turned):.0f} degrees"
        if last is not None and last.force_n < TOUCH_N:
            run.off_since = now if run.off_since is None else run.off_since
            if now - run.off_since >= OFF_ROD_S:
                return "the object slid off the rod"
        else:
            run.off_since = None
        return None

    def _object_centre(self, run: PushRun) -> np.ndarray:
        for ob in planner_for(self.ctx).obstacles:
            if ob.id == run.step.object_id:
                return np.asarray(ob.polygon, float).mean(axis=0)
        return np.asarray(run.step.contact_xy, float)


class Clear(Behavior):
    def enter(self, now: float) -> None:
        self.start = None
        self.back_m: float | None = None     # set once the way on is planned
        self.query: Sliced[Plan] | None = None
        self.no_way_on = False

    def exit(self, now: float) -> None:
        self.query = None

    def tick(self, now: float, inputs: Inputs) -> str | None:
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            return None
        run: PushRun = self.ctx.extra["push"]
        if self.start is None:
            self.start = (pose.x, pose.y)
            # at once, so the graphs are rebuilt (a slice per tick) while the robot backs
            self._update_map(pose)
        # after a failed push the object is where it was: room to turn away from it
        back = self.back_m if self.back_m is not None else \
            CLEAR_M if run.failed is None else CLEAR_FAILED_M
        backed = math.dist(self.start, (pose.x, pose.y))
        if backed >= back and self.back_m is None:
            more = self._way_back(pose, run)
            if more is None:
                self.ctx.motors.stop()        # the way on is still being planned
                return None
            self.back_m = back + more
            back = self.back_m
        elif self.back_m is None:
            self._plan_way_on(run, WARM_UNITS)    # while the rod comes free
        if backed < back:
            # the rod comes free slowly; further back, along the corridor the push has just
            # swept (the laser saw it clear, and every step leaves the object further
            # behind), as fast as backing is allowed, without a stop between the two
            v = CLEAR_M_S if self.back_m is None else BACK_MAX_M_S
            self.ctx.motors.drive(-v, 0.0)
            return None
        self.ctx.motors.stop()
        return "cleared"

    def _plan_way_on(self, run: PushRun, units: float) -> None:
        """Start, or go on with, the query of the way on after a push that succeeded:
        from where the robot stands once the rod is free (:data:`CLEAR_M` back along
        the push line), ``units`` work units of it, once the graphs are built."""
        if run.failed is not None or self.no_way_on or self.start is None:
            return
        if self.query is None:
            nav: Navigation = self.ctx.extra["navigation"]
            planner = planner_for(self.ctx)
            if not planner.ready(needs(nav.goal.mode)):
                return
            frm = (self.start[0] - CLEAR_M * run.direction[0],
                   self.start[1] - CLEAR_M * run.direction[1])
            self.query = Sliced(planner.plan_steps(frm, (nav.goal.x, nav.goal.y),
                                                   nav.goal.mode, nav.goal.objective))
        if not self.query.done:
            try:
                self.query.step(units)
            except Unreachable:
                self.no_way_on = True      # navigate.plan finds it so and says why

    def _way_back(self, pose, run: PushRun) -> float | None:
        """How much further (m) to back off: as far as the way on leads straight back
        along the push line (the robot swept it, so backing along it is safe where the
        laser, looking ahead, sees nothing), at most to where the push began and
        :data:`CLEAR_MAX_M` in all. Backing there beats turning round to drive it.
        Plans the way on (kept for ``navigate.plan``); 0 when it does not lead back or
        there is none; None while it is still being planned."""
        nav: Navigation = self.ctx.extra["navigation"]
        if run.failed is not None:
            return 0.0
        self._plan_way_on(run, QUERY_UNITS)
        if self.no_way_on:
            return 0.0
        if self.query is None or not self.query.done:
            return None
        nav.plan = self.query.result
        nav.step = 0
        first = nav.plan.steps[0]
        if not isinstance(first, NavigateStep):
            return 0.0
        (x0, y0), _ = run.step.push_line
        swept = (pose.x - x0) * run.direction[0] + (pose.y - y0) * run.direction[1] \
            + STANDOFF_M
        return back_along(first.route_xy, (pose.x, pose.y),
                          (-run.direction[0], -run.direction[1]),
                          min(swept, CLEAR_MAX_M - CLEAR_M))

    def _update_map(self, pose) -> None:
        ctx = self.ctx
        nav: Navigation = ctx.extra["navigation"]
        run: PushRun = ctx.extra["push"]
        planner = planner_for(ctx)
        oid = run.step.object_id
        after = ctx.extra.pop("next_planner", None)
        if run.failed is not None:
            planner.failed_push(oid)
            ctx.emit(f"push {oid} failed: {run.failed}; planning without it")
        else:
            ob = next(o for o in planner.obstacles if o.id == oid)
            moved = pushed_footprint(ob.polygon, run.step.target_xy)
            if after is not None:           # built while pushing: the same world
                ctx.extra["planner"] = planner = after
            else:
                planner.moved(oid, moved)
                planner.hold(oid)           # out of the way now: this trip goes round it
            # a pushed object seldom ends exactly at its planned target: the next plan
            # passes where the laser sees it
            scan_into_map(ctx, planner, pose)
            store = ctx.extra.get("store")
            if store is not None:
                store.add_object(oid, [tuple(map(float, p)) for p in moved])
            ctx.extra["obstacles"] = list(planner.obstacles)
            ctx.emit(f"pushed {oid} to ({run.step.target_xy[0]:.2f}, "
                     f"{run.step.target_xy[1]:.2f}), peak {run.peak_force_n:.1f} N")
        ctx.extra["planner_map"] = ctx.current_map
        nav.plan = None                 # plan again from here

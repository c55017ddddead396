"""``navigate`` and its children ``plan``, ``follow`` and ``recover``: going to a goal
on the current map.

- ``plan`` asks the planner (graphs built once per map and tag change, a slice per tick
  by the process's loop while the robot waits) for a route from the localised pose; an
  unreachable goal goes to ``recover``.
- ``follow`` drives the route's navigate steps by pure pursuit at the cost map's speed
  (on the way to a push, the cost map without the object to be pushed, which the robot
  drives up to), with a laser stop zone ahead. Something in the zone for ``BLOCKED_S``
  (an obstacle the map does not have) goes to ``recover``.
- ``recover`` runs one recovery action of a fixed rotation (back up, turn, wait), as
  Nav2's recovery behaviours do, adds what the laser sees around the robot to the map as
  a dynamic layer, and plans again; after ``MAX_RECOVERIES`` the robot goes to fault
  with a reason a person can act on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from behaviors.base import Behavior
from behaviors.context import Context, Inputs
from drivers.interfaces import Pose2D, compose, wrap_angle
from robot_app.control.pursuit import PurePursuit, PursuitParams, speed_limit
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.haptic_graph import ManipulationParams, Obstacle
from robot_app.planning.navgraph import GraphParams
from robot_app.planning.planner import NavigateStep, Plan, Planner, Unreachable
from robot_app.planning.steps import Sliced

BLOCKED_S = 1.5               # something in the stop zone this long: recover
FACING_RAD = 0.05             # a goal's heading is reached within this
PUSH_APPROACH_M = 0.6         # near a push's contact the stop zone sees the object itself
MAX_RECOVERIES = 4
#: work units (robot_app.planning.steps) of a plan query per tick: the robot stands
#: still meanwhile, so the query may take most of the tick's budget
QUERY_UNITS = 15.0
KEEP_SUMMARIES = 100          # the last GOTOs kept for a report; older ones are dropped
DYNAMIC_RANGE_M = 2.0         # laser returns this near go into the dynamic layer
RECOVERY_ACTIONS = (("back_up", -0.1, 0.0, 2.0), ("turn", 0.0, 0.8, 2.0),
                    ("wait", 0.0, 0.0, 2.0), ("back_up", -0.1, 0.0, 2.0))


@dataclass
class NavGoal:
    """Where to go (map m) and how to plan there."""

    x: float
    y: float
    mode: str = "haptic"
    objective: str = "time"
    theta: float | None = None          # the heading to turn to there (rad); None: any


@dataclass
class Navigation:
    """One GOTO's state across the navigate states."""

    goal: NavGoal
    plan: Plan | None = None
    step: int = 0
    recoveries: int = 0
    why: str = ""
    travelled_m: float = 0.0
    started_s: float = 0.0
    first_plan: Plan | None = None      # the plan made at the start, before any change
    reached: bool = False

    def summary(self, now: float) -> dict:
        """What this GOTO did: its goal, the first plan, the drive (m, s), reached."""
        p = self.first_plan
        return {"goal": [self.goal.x, self.goal.y], "mode": self.goal.mode,
                "planned": None if p is None else {
                    "length_m": round(p.length_m, 3), "time_s": round(p.time_s, 3),
                    "pushes": p.pushes},
                "executed": {"length_m": round(self.travelled_m, 3),
                             "time_s": round(now - self.started_s, 3),
                             "reached": self.reached},
                "why": self.why or None}


def robot_pose(ctx: Context, inputs: Inputs) -> Pose2D | None:
    """The robot's pose in the map frame (m, rad)."""
    fb = inputs.feedback
    return None if fb is None else compose(ctx.pose_offset, fb.odometry)


def turn_towards(ctx: Context, pose: Pose2D, heading: float, tolerance_rad: float) -> bool:
    """Turn in place towards ``heading`` (rad); True, the motors stopped, once within
    ``tolerance_rad``."""
    err = wrap_angle(heading - pose.theta)
    if abs(err) <= tolerance_rad:
        ctx.motors.stop()
        return True
    # proportional, with a floor so the last degrees do not creep
    ctx.motors.drive(0.0, math.copysign(min(0.8, max(0.2, 2.5 * abs(err))), err))
    return False


def needs(mode: str) -> str:
    """What a plan in ``mode`` needs built (see ``Planner.ready``)."""
    return "haptic" if mode == "haptic" else "nav"


def store_obstacles(ctx: Context) -> list[Obstacle]:
    """The store's objects with their tags, as the planner takes them: an object whose
    explorations all failed is as unknown as one never explored."""
    store = ctx.extra.get("store")
    if store is None:
        return []
    return [Obstacle(o.id, o.footprint, o.tag if o.tag is not None and o.tag.measured
                     else None) for o in store.objects()]


def _store_revision(ctx: Context) -> int | None:
    store = ctx.extra.get("store")
    return store.revision if store is not None else None


def planner_for(ctx: Context) -> Planner:
    """The planner of the current map and the store's objects, built once and kept until
    the map changes or the store's set of objects (or a footprint) does; new tags reach
    it through ``update_tags``, so the graphs they do not touch are kept."""
    p = ctx.extra.get("planner")
    grid = ctx.current_map
    if p is not None and ctx.extra.get("planner_map") is grid:
        if ctx.extra.get("planner_store") == _store_revision(ctx):
            return p
        here = _on_map(grid, store_obstacles(ctx))
        try:
            if {o.id for o in here} != {o.id for o in p.obstacles}:
                raise ValueError("the set of objects changed")
            p.update_tags(here)
            ctx.extra["planner_store"] = _store_revision(ctx)
            return p
        except ValueError:
            pass                               # a new or moved object: a new planner
    p = Planner(grid, _on_map(grid, store_obstacles(ctx)),
                GraphParams.from_config(ctx.config),
                ManipulationParams(push_capability_n=ctx.config.robot.push_capability_n))
    # one cache for the process's planners: it is keyed by all a push plan depends on
    p.push_cache = ctx.extra.setdefault("push_cache", p.push_cache)
    ctx.extra["planner"], ctx.extra["planner_map"] = p, grid
    ctx.extra["planner_store"] = _store_revision(ctx)
    return p


def _on_map(grid: OccupancyGrid, obstacles: list[Obstacle]) -> list[Obstacle]:
    """The objects whose centre lies on ``grid``: those stored on another map's ground
    are not this map's."""
    return [o for o in obstacles if grid.contains(*(
        int(v) for v in grid.world_to_cell(*np.asarray(o.polygon, float).mean(axis=0))))]


#: a laser return within this many cells of an occupied cell of the map is the map's own
#: obstacle, seen with the laser's noise, not a new one
EXPLAINED_CELLS = 1


def with_scan(grid: OccupancyGrid, pose: Pose2D, ranges: np.ndarray, angles: np.ndarray,
              mount_x_m: float) -> OccupancyGrid:
    """``grid`` with the scan's near returns (within :data:`DYNAMIC_RANGE_M`) occupied,
    those the map does not explain (no occupied cell within :data:`EXPLAINED_CELLS`):
    the dynamic layer of obstacles the map does not have. ``grid`` itself when every
    return is explained."""
    r = np.asarray(ranges, float)
    a = np.asarray(angles, float)
    ok = np.isfinite(r) & (r < DYNAMIC_RANGE_M)
    ox = pose.x + mount_x_m * math.cos(pose.theta)
    oy = pose.y + mount_x_m * math.sin(pose.theta)
    xs = ox + r[ok] * np.cos(pose.theta + a[ok])
    ys = oy + r[ok] * np.sin(pose.theta + a[ok])
    rows, cols = grid.world_to_cell(xs, ys)
    inside = grid.contains(rows, cols)
    rows, cols = rows[inside], cols[inside]
    k = EXPLAINED_CELLS
    occupied = np.pad(grid.state == CellState.OCCUPIED, k, constant_values=False)
    explained = np.zeros(len(rows), bool)
    for dr in range(-k, k + 1):
        for dc in range(-k, k + 1):
            explained |= occupied[rows + k + dr, cols + k + dc]
    if explained.all():
        return grid
    state = grid.state.copy()
    state[rows[~explained], cols[~explained]] = CellState.OCCUPIED
    return OccupancyGrid.from_state(state, grid.resolution, grid.origin,
                                    source=f"{grid.source} + laser")


def scan_into_map(ctx: Context, planner: Planner, pose: Pose2D) -> None:
    """The laser's near returns the map does not explain into the planner's map, the
    dynamic layer (kept until the navigation ends): on the planner's own grid, where
    objects pushed since the map was made stand at their new places. Nothing without a
    scan, and nothing (the graphs kept) when the map explains every return."""
    scan = ctx.laser.latest()
    if scan is None:
        return
    dyn = with_scan(planner.grid, pose, scan.ranges_m, scan.angles_rad,
                    ctx.config.laser.mount_x_m)
    if dyn is planner.grid:
        return
    ctx.extra["dynamic_map"] = dyn
    planner.update_map(dyn)


class Navigate(Behavior):
    def enter(self, now: float) -> None:
        nav = self.ctx.extra.get("navigation")
        if nav is not None:
            nav.started_s = now

    def exit(self, now: float) -> None:
        self.ctx.motors.stop()
        nav = self.ctx.extra.pop("navigation", None)
        if nav is not None:
            self.ctx.extra["last_plan"] = nav.first_plan
            done = self.ctx.extra.setdefault("navigations", [])
            done.append(nav.summary(now))
            del done[:-KEEP_SUMMARIES]
        planner = self.ctx.extra.get("planner")
        if planner is not None:
            planner.release()                 # a new trip may push what this one did
        if nav is not None and self.ctx.extra.get("dynamic_map") is not None:
            self.ctx.extra.pop("dynamic_map")
            self.ctx.extra.pop("planner", None)        # plan on the map itself next time


class PlanRoute(Behavior):
    def enter(self, now: float) -> None:
        self.query: Sliced[Plan] | None = None

    def exit(self, now: float) -> None:
        self.query = None

    def tick(self, now: float, inputs: Inputs) -> str | None:
        nav: Navigation = self.ctx.extra["navigation"]
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            return None
        if nav.plan is not None and nav.step < len(nav.plan.steps):
            return self._dispatch(nav)     # the next step of a plan already made
        self.ctx.motors.stop()             # still while planning
        try:
            if self.query is None:
                planner = planner_for(self.ctx)
                if not planner.ready(needs(nav.goal.mode)):
                    return None            # the loop builds the graphs a slice per tick
                self.query = Sliced(planner.plan_steps(
                    (pose.x, pose.y), (nav.goal.x, nav.goal.y), nav.goal.mode,
                    nav.goal.objective))
            if not self.query.step(QUERY_UNITS):
                return None                # the query goes on next tick
            nav.plan, self.query = self.query.result, None
        except Unreachable as exc:
            self.query = None
            nav.why = str(exc)
            return "plan_failed"
        nav.step = 0
        p = nav.plan
        if nav.first_plan is None:
            nav.first_plan = p
        self.ctx.emit(f"plan ({p.mode}, {p.objective}): {p.length_m:.2f} m, {p.time_s:.1f} s, "
                      f"{p.pushes} pushes")
        return self._dispatch(nav)

    @staticmethod
    def _dispatch(nav: Navigation) -> str:
        return "follow" if isinstance(nav.plan.steps[nav.step], NavigateStep) else "start_push"


class Follow(Behavior):
    def enter(self, now: float) -> None:
        nav: Navigation = self.ctx.extra["navigation"]
        step = nav.plan.steps[nav.step]
        cfg = self.ctx.config
        self.pursuit = PurePursuit(step.route_xy, PursuitParams(
            v_max_m_s=cfg.robot.v_max_m_s, v_min_m_s=cfg.robot.v_min_m_s,
            radius_m=cfg.robot.radius_m, laser_mount_x_m=cfg.laser.mount_x_m))
        self.blocked_since: float | None = None
        self.last: Pose2D | None = None

    @staticmethod
    def _to_push(nav: Navigation) -> bool:
        """Whether this leg ends at a push's contact."""
        nxt = nav.step + 1
        return nxt < len(nav.plan.steps) and not isinstance(nav.plan.steps[nxt], NavigateStep)

    def _speed_limit(self, planner: Planner, nav: Navigation, pose: Pose2D) -> float | None:
        """The cost map's speed (m/s) at ``pose``; on the way to a push, the object to be
        pushed does not slow the robot (it drives up to it to touch it, as the plan's
        time for this leg assumes)."""
        if self._to_push(nav) and planner.ready("haptic"):
            mn = planner.haptic_graph.manipulation.get(nav.plan.steps[nav.step + 1].object_id)
            reach = mn.reach if mn is not None else None
            if reach is not None and reach.mc is not None and reach.window is not None:
                limit = speed_limit(reach.mc, reach.window, pose)
                if limit is not None:
                    return limit
        if not planner.ready("nav"):           # a map changed under way: crawl
            return self.ctx.config.robot.v_min_m_s
        return speed_limit(planner.nav.mc, planner.grid, pose)

    def tick(self, now: float, inputs: Inputs) -> str | None:
        nav: Navigation = self.ctx.extra["navigation"]
        pose = robot_pose(self.ctx, inputs)
        if pose is None:
            self.ctx.motors.stop()
            return None
        if self.last is not None:
            nav.travelled_m += math.hypot(pose.x - self.last.x, pose.y - self.last.y)
        self.last = pose
        planner = planner_for(self.ctx)
        limit = self._speed_limit(planner, nav, pose)
        scan = self.ctx.laser.latest()
        cmd = self.pursuit.step(pose, limit, *(scan.ranges_m, scan.angles_rad)
                                if scan is not None else (None, None))
        if cmd.blocked and self._to_push(nav) and \
                self.pursuit.length_m - cmd.progress_m < PUSH_APPROACH_M:
            cmd = self.pursuit.step(pose, limit)    # what stands ahead is what we push
        if cmd.done and nav.step + 1 >= len(nav.plan.steps) and nav.goal.theta is not None \
                and not turn_towards(self.ctx, pose, nav.goal.theta, FACING_RAD):
            return None                     # there: turning to the heading asked for
        if cmd.done:
            self.ctx.motors.stop()
            nav.step += 1
            if nav.step >= len(nav.plan.steps):
                nav.reached = True
                self.ctx.emit(f"arrived at ({nav.goal.x:g}, {nav.goal.y:g}): "
                              f"{nav.travelled_m:.2f} m in {now - nav.started_s:.1f} s")
                return "arrived"
            return "next_step"
        if cmd.blocked:
            self.ctx.motors.stop()
            self.blocked_since = self.blocked_since if self.blocked_since is not None else now
            if now - self.blocked_since >= BLOCKED_S:
                nav.why = "something not in the map blocks the route"
                return "blocked"
            return None
        self.blocked_since = None
        self.ctx.motors.drive(cmd.v_m_s, cmd.omega_rad_s)
        return None


class Recover(Behavior):
    def enter(self, now: float) -> None:
        nav: Navigation = self.ctx.extra["navigation"]
        nav.recoveries += 1
        self.t0 = now
        self.action = RECOVERY_ACTIONS[(nav.recoveries - 1) % len(RECOVERY_ACTIONS)]
        if nav.recoveries <= MAX_RECOVERIES:
            self.ctx.emit(f"recovery {nav.recoveries}/{MAX_RECOVERIES}: {self.action[0]} "
                          f"({nav.why})")

    def tick(self, now: float, inputs: Inputs) -> str | None:
        nav: Navigation = self.ctx.extra["navigation"]
        if nav.recoveries > MAX_RECOVERIES:
            self.ctx.faults.add("navigation", f"goal ({nav.goal.x:g}, {nav.goal.y:g}) not "
                                f"reached after {MAX_RECOVERIES} recoveries: {nav.why}", now)
            return "fault"
        _, v, w, secs = self.action
        if now - self.t0 < secs:
            self.ctx.motors.drive(v, w)
            return None
        self.ctx.motors.stop()
        pose = robot_pose(self.ctx, inputs)
        if pose is not None and self.ctx.current_map is not None:
            scan_into_map(self.ctx, planner_for(self.ctx), pose)
            self.ctx.extra["planner_map"] = self.ctx.current_map
        nav.plan = None
        return "retry"

"""Planning for a running robot (SPEC sections 8-11): typed plans from graphs built once.

A :class:`Planner` holds one map and its objects, builds the navigation graph G and the
visuo-haptic graph G_H when first needed, and answers :meth:`Planner.plan` queries from
them until the map or the tags change. A behaviour calls it synchronously each tick, so
queries never rebuild a graph; the calls that change the world say what they rebuild.

A :class:`Plan` is a tuple of steps, each a frozen dataclass: :class:`NavigateStep`
(drive along a polyline) and :class:`PushStep` (push an object from a contact point to a
target). ``Plan.to_json()`` is the documented ``robot-app plan`` form. A start or goal
outside the reachable area, or a goal that no path (with or without pushes) reaches,
raises :class:`~robot_app.planning.route.Unreachable`.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass

import networkx as nx
import numpy as np

from robot_app.errors import PlanningError
from robot_app.haptic_tag import HapticTag
from robot_app.planning.grid import CellState, OccupancyGrid, distance_to_segment
from robot_app.planning.haptic_graph import (
    OBJECTIVES,
    HapticGraph,
    ManipulationNode,
    ManipulationParams,
    Obstacle,
    PushCache,
    after_failed_push,
    after_push,
    exploration_order,
    haptic_graph_steps,
    node_path,
    objective_extra_s,
    push_speed,
    t_mani,
    weighted,
)
from robot_app.planning.navgraph import GraphParams, NavGraph, nav_graph_steps
from robot_app.planning.push import PushPlan, footprint_mask
from robot_app.planning.route import Route, Unreachable, check_point, no_path_message, route
from robot_app.planning.steps import Steps, run_steps

__all__ = ["MODES", "OBJECTIVES", "PRIOR", "NavigateStep", "Plan", "Planner", "PushStep",
           "Step", "Unreachable", "with_objects"]

MODES = ("haptic", "visual")
#: what :meth:`Planner.ready` can be asked about, in the order the graphs are built
NEEDS = ("nav", "haptic", "prior")
#: work units (see :mod:`robot_app.planning.steps`) :meth:`Planner.warm_step` does by
#: default: under half of a 20 ms control tick on the reference machine
WARM_UNITS = 8.0

#: what an unexplored object is assumed to be when ranking it for exploration: a light,
#: movable object probed once (Eqn. 6 then says what pushing it could gain)
PRIOR = HapticTag(static_friction_n=5.0, dynamic_friction_n=4.5, fixed=False, fall=False,
                  explorations=1)


def _r(v: float) -> float:
    return round(float(v), 3)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class NavigateStep:
    """Drive along ``route_xy`` (N, 2), world m, read-only: ``length_m`` long, taking
    ``time_s`` (cost map time, s). ``nodes`` are the navigation-graph nodes it passes
    (the high-level tasks for a local planner), in order."""

    route_xy: np.ndarray
    length_m: float
    time_s: float
    nodes: tuple[int, ...] = ()

    kind = "navigate"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, NavigateStep):
            return NotImplemented
        return (np.array_equal(self.route_xy, other.route_xy)
                and (self.length_m, self.time_s, self.nodes)
                == (other.length_m, other.time_s, other.nodes))

    __hash__ = None  # type: ignore[assignment]

    def to_json(self) -> dict:
        return {"kind": "navigate", "polyline": [[_r(x), _r(y)] for x, y in self.route_xy]}


@dataclass(frozen=True)
class PushStep:
    """Push ``object_id`` (SPEC section 10): stand at ``contact_xy`` (m), drive straight
    along ``push_line`` (start = the contact, end = where the robot stops; the line runs
    through the object's centre) for ``push_length_m`` until the object's centre is at
    ``target_xy`` (m). ``expected_force_n`` is the tag's dynamic friction, else its static
    friction; ``t_mani_s`` the manipulation time (setup + push + failure penalty),
    reckoned at ``push_speed_m_s`` (m/s), the speed to push at."""

    object_id: str
    contact_xy: tuple[float, float]
    target_xy: tuple[float, float]
    push_line: tuple[tuple[float, float], tuple[float, float]]
    push_length_m: float
    expected_force_n: float
    t_mani_s: float
    push_speed_m_s: float = 0.05

    kind = "push"

    @property
    def time_s(self) -> float:
        return self.t_mani_s

    def to_json(self) -> dict:
        # contact and target unrounded, as the CLI has always printed them
        return {"kind": "push", "object": self.object_id,
                "contact": [float(v) for v in self.contact_xy],
                "target": [float(v) for v in self.target_xy], "t_mani_s": _r(self.t_mani_s)}


Step = NavigateStep | PushStep


@dataclass(frozen=True)
class Plan:
    """A plan: its steps in order; ``length_m`` is the drive along the navigate steps plus,
    per push, contact -> target; ``time_s`` the sum of the steps' times (s); ``pushes``
    the number of push steps; ``mode`` the mode asked for ("haptic" plans may push,
    "visual" ones never do; a haptic plan without a push means the detour is better);
    ``objective`` the side condition ("time", "fewest_pushes", "most_reliable");
    ``nodes`` the node path (G_H ids; manipulation nodes included)."""

    steps: tuple[Step, ...]
    length_m: float
    time_s: float
    pushes: int
    mode: str
    objective: str
    nodes: tuple[int, ...] = ()

    @property
    def push_steps(self) -> tuple[PushStep, ...]:
        return tuple(s for s in self.steps if isinstance(s, PushStep))

    def to_json(self) -> dict:
        """The documented JSON (``robot-app plan``'s "haptic" entry): length_m, time_s
        and the steps (navigate: polyline; push: object, contact, target, t_mani_s);
        lengths, times and polyline points rounded to mm and ms."""
        return {"length_m": _r(self.length_m), "time_s": _r(self.time_s),
                "steps": [s.to_json() for s in self.steps]}


def with_objects(grid: OccupancyGrid, obstacles: Iterable[Obstacle]) -> OccupancyGrid:
    """The map with every object's footprint occupied."""
    state = grid.state.copy()
    for ob in obstacles:
        state[footprint_mask(grid, ob.polygon)] = CellState.OCCUPIED
    return OccupancyGrid.from_state(state, grid.resolution, grid.origin, grid.source)


def _world(nav: NavGraph, cells: np.ndarray) -> np.ndarray:
    xs, ys = nav.grid.cell_to_world(cells[:, 0], cells[:, 1])
    return np.stack([xs, ys], axis=1).reshape(-1, 2)


def _navigate(pieces: list[np.ndarray], time_s: float, nodes: list[int]) -> NavigateStep:
    pts = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in pieces])
    keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]   # no repeated points
    pts = pts[keep]
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    return NavigateStep(_readonly(pts), length, float(time_s), tuple(int(n) for n in nodes))


def _push_step(mn: ManipulationNode, push: PushPlan, v_max: float, mp: ManipulationParams
               ) -> PushStep:
    tag = mn.obstacle.tag
    force = tag.dynamic_friction_n if tag.dynamic_friction_n is not None \
        else tag.static_friction_n
    c, u, length = push.contact, push.direction, push.push_length_m
    end = (c[0] + length * u[0], c[1] + length * u[1])
    return PushStep(mn.obstacle.id, tuple(c), tuple(push.target), (tuple(c), end),
                    float(length), float(force), t_mani(tag, length, v_max, mp),
                    push_speed(float(force), v_max, mp))


def _plan_of(steps: list[Step], mode: str, objective: str, nodes) -> Plan:
    length = sum(s.length_m if isinstance(s, NavigateStep)
                 else math.dist(s.contact_xy, s.target_xy) for s in steps)
    return Plan(tuple(steps), float(length), float(sum(s.time_s for s in steps)),
                sum(isinstance(s, PushStep) for s in steps), mode, objective,
                tuple(int(n) for n in nodes))


def _visual_plan(r: Route, mode: str, objective: str) -> Plan:
    step = NavigateStep(_readonly(r.polyline), float(r.length_m), float(r.time_s),
                        tuple(r.nodes))
    return _plan_of([step], mode, objective, r.nodes)


START, GOAL = "start", "goal"     # the query's ends, as temporary nodes of G_H
LINE_UP_M = 0.25                  # a drive to a push's contact ends on its line this long


def _with_ends(gh: HapticGraph, g: nx.Graph, ends, objective: str) -> nx.Graph:
    """``g`` (G_H, weighted or not) with the start and goal as nodes: each joined to its
    region's node down the potential MP, and straight to every manipulation node (the
    object's local search plus t_mani / 2) and every pushed object's node (the search
    alone) whose local search reaches it. ``g`` is changed in place: remove the two
    nodes after use."""
    nav = gh.nav
    for name, (r, c) in zip((START, GOAL), ends, strict=True):
        g.add_edge(name, int(nav.regions.region[r, c]),
                   cost_s=float(nav.regions.potential[r, c]))
        for mn, pushable in [(m, True) for m in gh.manipulation.values()] + \
                [(m, False) for m in gh.pushed.values()]:
            cost = mn.reach.cost_to(r, c) if mn.reach is not None else math.inf
            if not math.isfinite(cost):
                continue
            extra = {"manipulation": mn.obstacle.id} if pushable else {}
            g.add_edge(name, mn.id, reach=mn.reach, **extra,
                       cost_s=cost + (0.5 * mn.t_mani_s + objective_extra_s(mn, objective)
                                      if pushable else 0.0))
    return g


def _leg(nav: NavGraph, g: nx.Graph, by_node: dict[int, ManipulationNode], start, goal,
         ends, leg: list, push: PushPlan | None) -> NavigateStep:
    """One navigate step along ``leg``, a G_H node path (``g`` with the ends, unweighted)
    from START or a pushed object's node to the next push's node or GOAL. Its time is the
    edges' costs without the t_mani / 2 terms (the push steps carry them). A drive from
    the start to ``push``'s contact is G's own route, smoothed (the object is still
    there)."""
    a, b = leg[0], leg[-1]
    (sr, sc), (gr, gc) = ends
    if a == START and b in by_node and push is not None:
        # arrive on the push line, a little before the contact, so the robot meets the
        # contact facing along the push (no turn on the spot there)
        before = (push.contact[0] - LINE_UP_M * push.direction[0],
                  push.contact[1] - LINE_UP_M * push.direction[1])
        for via, tail in ((before, [push.contact]), (push.contact, [])):
            try:
                r = route(nav, start, via)
            except Unreachable:
                continue
            pts = np.vstack([r.polyline, np.asarray(tail, float).reshape(-1, 2)])
            extra = float(np.hypot(*(pts[-1] - r.polyline[-1]))) / nav.params.v_max_m_s
            return NavigateStep(_readonly(pts), float(r.length_m) + extra * nav.params.v_max_m_s,
                                float(r.time_s) + extra, tuple(r.nodes))
    pieces = [np.array([start], dtype=float) if a == START
              else by_node[a].obstacle.polygon.mean(axis=0)[None]]
    t = 0.0
    for u, v in zip(leg[:-1], leg[1:], strict=True):
        e = g.edges[u, v]
        for m in (u, v):
            if m in by_node:
                t -= 0.5 * by_node[m].t_mani_s
        t += float(e["cost_s"])
        if "reach" in e:                       # an end straight to or from an object
            end = ends[0] if START in (u, v) else ends[1]
            cells = e["reach"].path_to(*end)
            pieces.append(_world(nav, cells[::-1] if u == START else cells))
        elif u == START:
            pieces.append(_world(nav, nav.regions.descend(sr, sc)))
        elif v == GOAL:
            pieces.append(_world(nav, nav.regions.descend(gr, gc)[::-1]))
        elif nav.graph.has_edge(u, v):
            pieces.append(_world(nav, nav.edge_cells(u, v))[1:])
        else:       # to or from a node G does not have (a manipulation or pushed one)
            pieces.append(np.array([[g.nodes[v]["x"], g.nodes[v]["y"]]]))
    if b in by_node:
        pieces[-1] = np.array([(push or by_node[b].push).contact], dtype=float)
    else:
        pieces.append(np.array([goal], dtype=float))
    return _navigate(pieces, t, [n for n in leg if n in nav.graph])


#: what leaving a pushed object on the straight way on to the goal is reckoned to cost (s),
#: when the goal is too far for the drive on to be searched
IN_THE_WAY_S = 10.0


#: nominal costs of a query's parts (work units, see :mod:`robot_app.planning.steps`):
#: a route on G, and a search of the drive on round an object left at a push's target
ROUTE_UNITS = 4.0
DRIVE_ON_UNITS = 6.0


def _push_from(nav: NavGraph, mn: ManipulationNode, start, goal, v_max: float,
               mp: ManipulationParams) -> Steps[PushPlan | None]:
    """Of the object's valid pushes, the one quickest from ``start`` to ``goal``: the
    drive to its contact (G's route, the object in place), its manipulation time, and the
    drive on round the object where it leaves it (searched in the object's window; when
    the goal is beyond it, :data:`IN_THE_WAY_S` for leaving the object on the straight
    way there). Never one that leaves the object where the robot could not stand at
    ``goal``. None when no contact is reachable from there."""
    poly = mn.obstacle.polygon
    r_obj = float(np.max(np.hypot(*(poly - poly.mean(axis=0)).T)))
    best, best_t = None, math.inf
    centre = poly.mean(axis=0)
    clear = r_obj + nav.params.radius_m
    gp = nav.params
    scored = []
    to_contact: dict[tuple[float, float], float] = {}    # a side's pushes share a contact
    for push in mn.pushes or (mn.push,):
        if math.dist(push.target, goal) < clear:
            continue
        if push.contact not in to_contact:
            try:
                to_contact[push.contact] = route(nav, start, push.contact).time_s
            except Unreachable:
                to_contact[push.contact] = math.inf
            yield ROUTE_UNITS
        t = to_contact[push.contact]
        if not math.isfinite(t):
            continue
        scored.append((t + t_mani(mn.obstacle.tag, push.push_length_m, v_max, mp), push))
    scored.sort(key=lambda tp: tp[0])
    for t, push in scored:
        if t >= best_t:
            break                     # the drive on costs no less than nothing
        # the drive on from where the push leaves the robot, round the object where the
        # push leaves it (in the object's window; else: is it on the straight way on?)
        u = np.asarray(push.direction)
        end = np.asarray(push.contact) + (push.push_length_m - 0.1) * u
        on = mn.reach.cost_with_object_at(poly - centre + push.target, tuple(end), goal,
                                          gp.radius_m, gp.v_min_m_s, gp.v_max_m_s) \
            if mn.reach is not None else math.inf
        yield DRIVE_ON_UNITS
        if math.isfinite(on):
            t += on
        else:
            t += mn.reach.cost_to(*nav.grid.world_to_cell(*goal)) \
                if mn.reach is not None else 0.0
            if distance_to_segment(push.target, centre, goal) < clear:
                t += IN_THE_WAY_S
        if t < best_t:
            best, best_t = push, t
    return best


def _haptic_plan(gh: HapticGraph, g: nx.Graph, start, goal, ends, path: list,
                 objective: str, mp: ManipulationParams) -> Steps[Plan]:
    """Steps along a G_H path from START to GOAL (``g``: G_H with the ends, unweighted):
    drive to a contact, push, carry on from the object's old place."""
    by_node = {mn.id: mn for mn in gh.manipulation.values()}
    v_max = gh.nav.params.v_max_m_s
    steps: list[Step] = []
    leg = [path[0]]
    for v in path[1:]:
        leg.append(v)
        if v in by_node or v == GOAL:
            push = (yield from _push_from(gh.nav, by_node[v], start, goal, v_max, mp)) \
                if v in by_node and leg[0] == START else None
            steps.append(_leg(gh.nav, g, by_node, start, goal, ends, leg, push))
            yield ROUTE_UNITS
            if v in by_node:
                steps.append(_push_step(by_node[v], push or by_node[v].push, v_max, mp))
            leg = [v]
    nodes = [n for n in path if n not in (START, GOAL)]
    return _plan_of(steps, "haptic", objective, nodes)


def _check_inside(grid: OccupancyGrid, ob: Obstacle) -> None:
    """:class:`PlanningError` for an object whose footprint is not finite or whose centre
    lies outside the map: nothing could be planned round it there."""
    poly = ob.polygon
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.isfinite(poly).all():
        raise PlanningError(f"object {ob.id!r}: its footprint must be 3 or more finite "
                            f"[x, y] points (m)")
    cx, cy = poly.mean(axis=0)
    r, c = grid.world_to_cell(cx, cy)
    if not grid.contains(int(r), int(c)):
        x0, y0, x1, y1 = grid.extent()
        raise PlanningError(f"object {ob.id!r} at ({cx:.6g}, {cy:.6g}) lies outside the map "
                            f"{grid.source} (x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m)")


class Planner:
    """Plans over one map and its objects, with G and G_H built once and reused.

    ``Planner(grid, obstacles, params, mp=None)``: ``grid`` is the map (the objects need
    not be drawn in it: their footprints are made occupied), ``obstacles`` the objects
    with their tags (None = unexplored, never pushed), ``params`` the graph parameters,
    ``mp`` the manipulation constants. Not thread-safe: one owner calls it.

    What each call costs (G = :func:`build_nav_graph`: distance map, cost map, skeleton,
    graph, simplification, regions -- the expensive part, seconds on a building's map;
    G_H = :func:`build_haptic_graph`: per movable object a push plan and local searches
    in a window around it, tens of ms each). Graphs are built lazily, on the first call
    that needs them, and ``builds`` counts the builds. A running robot builds them a
    slice at a time instead: :meth:`warm_step` each tick, until :meth:`ready` says a
    query will not build (``sync_builds`` counts the builds a query had to finish at
    once). A push plan, most of an object's cost in G_H, is kept by what it depends on
    (:class:`~robot_app.planning.haptic_graph.PushCache`), so G_H is rebuilt without
    planning again the pushes of objects whose surroundings did not change:

    - ``Planner(...)``: draws the footprints into a copy of the map; builds nothing.
    - :meth:`warm`: builds whatever is missing (G, G_H, the prior graph) at once;
      :meth:`warm_step`: a budget of work units of that build.
    - :meth:`plan` ``mode="visual"``: G only: two point checks, one Dijkstra over G's
      cost matrix, line-of-sight shortcutting. Never rebuilds.
    - :meth:`plan` ``mode="haptic"``: the visual query plus one Dijkstra over G_H; the
      re-weighted copy of G_H for "fewest_pushes" / "most_reliable" is made once per
      change of G_H. Never rebuilds.
    - :meth:`benefits`, :meth:`exploration_order`: read G_H's manipulation nodes; for
      unexplored objects one extra G_H build over those objects only, with
      :data:`PRIOR` tags, cached like G_H.
    - :meth:`update_tags`: keeps the map and G; G_H (and the prior graph when the set of
      unexplored objects changed) is rebuilt on next use. No tag changed: nothing.
    - :meth:`pushed`: keeps the map and G; G_H is edited (:func:`after_push`: a graph
      copy, no search): the object's node becomes a navigation node without t_mani.
    - :meth:`failed_push`: keeps the map and G; G_H is edited (:func:`after_failed_push`:
      the object's edges cost infinity) and stays so across rebuilds until
      :meth:`forget_failures` or :meth:`moved` of that object.
    - :meth:`moved`: the map changes (the object's old cells free, its new ones
      occupied), so G, G_H and the prior graph are all rebuilt on next use.
    - :meth:`update_map`: a new map (say from SLAM): everything rebuilt on next use.
    - :meth:`forget_failures`: G_H rebuilt on next use (G kept).
    """

    def __init__(self, grid: OccupancyGrid, obstacles: Iterable[Obstacle],
                 params: GraphParams, mp: ManipulationParams | None = None):
        self.params = params
        self.mp = mp or ManipulationParams()
        self._obstacles = self._by_id(obstacles)
        for ob in self._obstacles.values():
            _check_inside(grid, ob)
        self._grid = with_objects(grid, self._obstacles.values())
        self._nav: NavGraph | None = None
        self._gh: HapticGraph | None = None
        self._prior: dict[str, ManipulationNode] | None = None
        self._weighted: dict[str, nx.Graph] = {}
        self._pushed: list[str] = []          # pushed, the map not yet updated (moved)
        self._failed: set[str] = set()
        self._held: set[str] = set()          # pushed once already: left where they are
        #: how many times each graph was built (G, G_H, the prior G_H for benefits)
        self.builds = {"nav": 0, "haptic": 0, "prior": 0}
        #: seconds of computing the last build of each took (its slices summed)
        self.build_s = {"nav": 0.0, "haptic": 0.0, "prior": 0.0}
        #: how many times a query had to finish a build at once (none once warm)
        self.sync_builds = 0
        self.push_cache = PushCache()
        self._work: Steps[None] | None = None
        self._error: Exception | None = None

    @staticmethod
    def _by_id(obstacles: Iterable[Obstacle]) -> dict[str, Obstacle]:
        out: dict[str, Obstacle] = {}
        for ob in obstacles:
            if ob.id in out:
                raise ValueError(f"object id {ob.id!r} is used twice")
            out[ob.id] = Obstacle(ob.id, np.asarray(ob.polygon, dtype=float), ob.tag)
        return out

    def _object(self, object_id: str) -> Obstacle:
        try:
            return self._obstacles[object_id]
        except KeyError:
            raise ValueError(f"no object {object_id!r} (known: "
                             f"{', '.join(self._obstacles) or 'none'})") from None

    # --- the cached state --------------------------------------------------------------

    @property
    def grid(self) -> OccupancyGrid:
        """The current map, every object's footprint occupied (what G is built from)."""
        return self._grid

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The objects at their current places with their current tags."""
        return tuple(self._obstacles.values())

    @property
    def nav(self) -> NavGraph:
        """G, the navigation graph of :attr:`grid` (built on first use)."""
        self._finish("nav")
        return self._nav

    @property
    def haptic_graph(self) -> HapticGraph:
        """G_H with the pushes and failed pushes so far applied (built on first use)."""
        self._finish("haptic")
        return self._gh

    def _prior_graph(self) -> dict[str, ManipulationNode]:
        self._finish("prior")
        return self._prior

    # --- building, at once or a slice at a time ------------------------------------------

    def ready(self, need: str = "prior") -> bool:
        """Whether ``need`` ("nav": G; "haptic": G and G_H; "prior": those and the prior
        graph of the unexplored objects) is built, so a query needing it builds nothing;
        also True when building it failed (the query raises that error)."""
        return self._error is not None or self._built(need)

    def _built(self, need: str) -> bool:
        if need not in NEEDS:
            raise ValueError(f"need {need!r}: one of {', '.join(NEEDS)}")
        return all(g is not None for g in (self._nav, self._gh, self._prior)
                   [:NEEDS.index(need) + 1])

    def warm_step(self, units: float = WARM_UNITS) -> bool:
        """Build the missing graphs for about ``units`` work units (see
        :mod:`robot_app.planning.steps`; the slice that crosses the budget is finished,
        so a little more), then return; True once everything is built. Raises what the
        build raised, once (then :meth:`ready` is True and the queries raise it)."""
        done = 0.0
        while done < units and not self.ready("prior"):
            done += self._step()
        return self.ready("prior")

    def warm(self) -> Planner:
        """Build G, G_H and the prior graph now if they are missing (say while the robot
        rests)."""
        while not self.ready("prior"):
            self._step()
        self._raise_error()
        return self

    def _finish(self, need: str) -> None:
        if not self.ready(need):
            self.sync_builds += 1
            while not self.ready(need):
                self._step()
        if not self._built(need):     # a later stage's failure leaves what was built usable
            self._raise_error()

    def _raise_error(self) -> None:
        if self._error is not None:
            raise self._error

    def _step(self) -> float:
        """One slice of the build; its nominal cost (work units)."""
        if self._work is None:
            self._work = self._build()
        try:
            return next(self._work)
        except StopIteration:
            self._work = None
            return 0.0
        except Exception as exc:     # kept, so the build is not tried again every tick
            self._work = None
            self._error = exc
            raise

    def _timed(self, name: str, steps: Steps):
        """``steps`` with the computing time of its slices summed into ``build_s``."""
        spent = 0.0
        while True:
            t0 = time.perf_counter()
            try:
                units = next(steps)
            except StopIteration as stop:
                self.build_s[name] = spent + time.perf_counter() - t0
                self.builds[name] += 1
                return stop.value
            spent += time.perf_counter() - t0
            yield units

    def _build(self) -> Steps[None]:
        """What is missing, in order: G, G_H (the pushes and failed pushes so far applied
        to it when it is done), the prior graph. Dropped by :meth:`_invalidate`: a new
        build starts from the changed state (the push plans found so far are cached)."""
        if self._nav is None:
            self._nav = yield from self._timed("nav", nav_graph_steps(self._grid,
                                                                      self.params))
        if self._gh is None:
            gh = yield from self._timed("haptic", haptic_graph_steps(
                self._nav, list(self._obstacles.values()), self.mp, self.push_cache))
            for oid in self._pushed:
                if oid in gh.manipulation:
                    gh = after_push(gh, oid)
            for oid in sorted(self._failed | self._held):
                if oid in gh.manipulation:
                    gh = after_failed_push(gh, oid)
            self._gh = gh
            self._weighted.clear()
        if self._prior is None:
            unknown = [Obstacle(o.id, o.polygon, PRIOR) for o in self._obstacles.values()
                       if o.tag is None]
            prior: dict[str, ManipulationNode] = {}
            if unknown:
                prior = (yield from self._timed("prior", haptic_graph_steps(
                    self._nav, unknown, self.mp, self.push_cache))).manipulation
            self._prior = prior

    @property
    def failed(self) -> frozenset[str]:
        """Objects whose push failed (never pushed again until :meth:`forget_failures`)."""
        return frozenset(self._failed)

    def _invalidate(self, nav: bool) -> None:
        if nav:
            self._nav = None
            self._prior = None
        self._gh = None
        self._weighted.clear()
        self._work = None
        self._error = None

    # --- queries -------------------------------------------------------------------------

    def plan(self, start: tuple[float, float], goal: tuple[float, float],
             mode: str = "haptic", objective: str = "time") -> Plan:
        """Plan from ``start`` to ``goal`` (world m); see :meth:`plan_steps`, which this
        runs to the end."""
        return run_steps(self.plan_steps(start, goal, mode, objective))

    def plan_steps(self, start: tuple[float, float], goal: tuple[float, float],
                   mode: str = "haptic", objective: str = "time") -> Steps[Plan]:
        """Plan from ``start`` to ``goal`` (world m).

        ``visual``: on G, every object fixed. ``haptic``: on G_H, cheapest by
        ``objective`` (``time``; ``fewest_pushes``: any number of drive seconds before
        one push more; ``most_reliable``: pushes also cost their failure chance); the
        visual route is the plan when no push pays off by that measure.

        Raises :class:`Unreachable` (``point`` "start"/"goal": that end is outside the
        reachable area; None: no path joins them, in haptic mode not even by pushing)
        and :class:`~robot_app.errors.PlanningError` for non-finite coordinates;
        ``ValueError`` for an unknown mode or objective.

        A steps generator (:mod:`robot_app.planning.steps`): yields the nominal cost of
        each route and search (:data:`ROUTE_UNITS`, :data:`DRIVE_ON_UNITS`) and returns
        the plan, so a robot can spread one query over its ticks. The graphs it uses are
        those of when it started; it builds them at once if they are missing (ask
        :meth:`ready` first).
        """
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: one of {', '.join(MODES)}")
        if objective not in OBJECTIVES:
            raise ValueError(f"objective {objective!r}: one of {', '.join(OBJECTIVES)}")
        start = (float(start[0]), float(start[1]))
        goal = (float(goal[0]), float(goal[1]))
        nav = self.nav
        # the haptic graphs are taken now, before the first yield: a change of the map
        # between slices must not mix them with this query's G
        gh = self.haptic_graph if mode != "visual" else None
        g = self._weighted_graph(objective) if gh is not None else None
        ends = check_point(nav, "start", *start), check_point(nav, "goal", *goal)
        try:
            visual: Route | None = route(nav, start, goal)
        except Unreachable as exc:
            if exc.point is not None:
                raise
            visual = None
        yield ROUTE_UNITS
        if mode == "visual":
            if visual is None:
                raise Unreachable(no_path_message(start, goal, " (every object fixed)"))
            return _visual_plan(visual, mode, objective)
        if not gh.manipulation and not gh.pushed \
                and gh.graph.number_of_nodes() == nav.graph.number_of_nodes():
            found = None                       # G_H adds nothing to G
        else:
            g = _with_ends(gh, g, ends, objective)
            try:
                found = node_path(g, START, GOAL)
            finally:
                g.remove_nodes_from((START, GOAL))
            if found is not None and not math.isfinite(found[1]):
                found = None                   # only through failed pushes
        if found is None:
            if visual is None:
                raise Unreachable(no_path_message(
                    start, goal, ", and no push of a movable object joins them"))
            return _visual_plan(visual, mode, objective)
        path, _cost = found
        # G_H holds G, so its cheapest path passes a manipulation node only where the push
        # beats every drive on the same graph
        if visual is not None and all(n in nav.graph or n in (START, GOAL) for n in path):
            return _visual_plan(visual, mode, objective)     # no push pays off
        # a copy: the query may be spread over ticks, and G_H is shared meanwhile
        g = _with_ends(gh, gh.graph.copy(), ends, "time")
        plan = yield from _haptic_plan(gh, g, start, goal, ends, path, objective, self.mp)
        # the graph's detours are over-estimates; the smoothed visual route is not, so a
        # push that saves time on the graph may still lose against it
        if visual is not None and objective == "time" and plan.time_s >= visual.time_s:
            return _visual_plan(visual, mode, objective)
        return plan

    def _weighted_graph(self, objective: str) -> nx.Graph:
        gh = self.haptic_graph
        if objective == "time":
            return gh.graph
        if objective not in self._weighted:
            self._weighted[objective] = weighted(gh, objective)
        return self._weighted[objective]

    def benefits(self) -> dict[str, float]:
        """Eqn. 6 per object (s), from the cached graphs: from G_H for movable ones, with
        :data:`PRIOR` for unexplored ones (what probing them could gain), 0 for the rest
        (fixed, falling, pushed, failed, or pushing them shortens nothing). ``inf`` is an
        unbounded gain: a blockade only a push opens."""
        gh = self.haptic_graph
        prior = self._prior_graph()
        out: dict[str, float] = {}
        for o in self._obstacles.values():
            m = gh.manipulation.get(o.id) or prior.get(o.id)
            out[o.id] = float(m.benefit_s) if m is not None else 0.0
        return out

    def exploration_order(self, robot_xy: tuple[float, float],
                          candidates: Iterable[str] | None = None) -> list[str]:
        """Which objects to probe first (SPEC section 11), by Eqn.-6 benefit and
        proximity from ``robot_xy``; ``candidates`` are object ids (default: the
        unexplored objects)."""
        ids = [o.id for o in self._obstacles.values() if o.tag is None] \
            if candidates is None else list(candidates)
        return exploration_order(self.nav, robot_xy, [self._object(i) for i in ids],
                                 self.benefits())

    # --- changes -------------------------------------------------------------------------

    def update_tags(self, obstacles: Iterable[Obstacle]) -> None:
        """New tags for some or all objects (same ids and footprints; a moved object goes
        through :meth:`moved`, new objects through :meth:`update_map`). Keeps the map and
        G; G_H is rebuilt on next use, the prior graph only when the set of unexplored
        objects changed; nothing is rebuilt when no tag changed."""
        changed = {}
        for ob in obstacles:
            old = self._object(ob.id)
            poly = np.asarray(ob.polygon, dtype=float)
            if poly.shape != old.polygon.shape or not np.allclose(poly, old.polygon):
                raise ValueError(f"update_tags: the footprint of {ob.id!r} changed; use "
                                 f"moved() or update_map()")
            if ob.tag != old.tag:
                changed[ob.id] = Obstacle(ob.id, old.polygon, ob.tag)
        if not changed:
            return
        unknown_before = {o.id for o in self._obstacles.values() if o.tag is None}
        self._obstacles.update(changed)
        if {o.id for o in self._obstacles.values() if o.tag is None} != unknown_before:
            self._prior = None
        self._invalidate(nav=False)

    def pushed(self, object_id: str) -> None:
        """The push of ``object_id`` succeeded (:func:`after_push`): its manipulation
        node becomes a navigation node without t_mani, so plans pass where it stood.
        Keeps the map and G (call :meth:`moved` once its new place is known); edits G_H
        (a graph copy). ``ValueError`` when the object has no manipulation node."""
        self._object(object_id)
        gh = self.haptic_graph
        if object_id not in gh.manipulation:
            raise ValueError(f"{object_id!r} has no manipulation node to push ("
                             f"{gh.skipped.get(object_id, 'already pushed')})")
        self._pushed.append(object_id)
        self._gh = after_push(gh, object_id)
        self._weighted.clear()

    def failed_push(self, object_id: str) -> None:
        """Pushing ``object_id`` failed (:func:`after_failed_push`): its G_H edges cost
        infinity, so the next haptic plan does not push it (it stays so across G_H
        rebuilds until :meth:`forget_failures` or :meth:`moved`). Keeps the map and G;
        edits G_H (a graph copy) when it is built."""
        self._object(object_id)
        self._failed.add(object_id)
        if self._gh is not None and object_id in self._gh.manipulation:
            self._gh = after_failed_push(self._gh, object_id)
            self._weighted.clear()

    def hold(self, object_id: str) -> None:
        """Plan as if ``object_id`` could not be pushed (say it was pushed once on this
        trip already: pushing it on and on is not what a person would expect), until
        :meth:`release`. G kept; G_H rebuilt on next use."""
        self._object(object_id)
        if object_id not in self._held:
            self._held.add(object_id)
            self._invalidate(nav=False)

    def release(self) -> None:
        """Every held object may be pushed again."""
        if self._held:
            self._held.clear()
            self._invalidate(nav=False)

    def forget_failures(self) -> None:
        """Allow pushing the objects whose push failed again (say after probing them
        anew). G kept; G_H rebuilt on next use."""
        if self._failed:
            self._failed.clear()
            self._invalidate(nav=False)

    def moved(self, object_id: str, new_footprint: np.ndarray) -> None:
        """``object_id`` now stands at ``new_footprint`` (world polygon (k, 2), m), after
        a push: the cells of its old footprint become free, those of the new one (and of
        every other object, should they overlap) occupied. Its pushed and failed marks are
        dropped. The map changed, so G, G_H and the prior graph are all rebuilt on next
        use (the cost of a new map)."""
        old = self._object(object_id)
        poly = np.asarray(new_footprint, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 \
                or not np.isfinite(poly).all():
            raise ValueError(f"moved({object_id!r}): the footprint must be 3 or more "
                             f"finite [x, y] points")
        grid = self._grid
        state = grid.state.copy()
        state[footprint_mask(grid, old.polygon)] = CellState.FREE
        self._obstacles[object_id] = Obstacle(object_id, poly, old.tag)
        for ob in self._obstacles.values():
            state[footprint_mask(grid, ob.polygon)] = CellState.OCCUPIED
        self._grid = OccupancyGrid.from_state(state, grid.resolution, grid.origin,
                                              grid.source)
        self._pushed = [o for o in self._pushed if o != object_id]
        self._failed.discard(object_id)
        self._invalidate(nav=True)

    def after_moving(self, object_id: str, new_footprint: np.ndarray) -> Planner:
        """A new planner for the world after ``object_id`` is pushed to
        ``new_footprint`` (as :meth:`moved`, then :meth:`hold`), with this one's marks and
        push plans; this one is unchanged. Built ahead (its :meth:`warm_step`s) while the
        push is under way, it has its graphs ready once the push is done."""
        other = copy.copy(self)
        other._obstacles = dict(self._obstacles)
        other._pushed = list(self._pushed)
        other._failed = set(self._failed)
        other._held = set(self._held)
        other._weighted = {}
        other.builds = dict.fromkeys(self.builds, 0)
        other.build_s = dict.fromkeys(self.build_s, 0.0)
        other.sync_builds = 0
        other.moved(object_id, new_footprint)
        other.hold(object_id)
        return other

    def update_map(self, grid: OccupancyGrid,
                   obstacles: Iterable[Obstacle] | None = None) -> None:
        """A new map (and objects, if given; else the current ones are drawn into it).
        Pushed marks are dropped (the map knows where things are), failed marks kept for
        the objects still there. Everything is rebuilt on next use."""
        if obstacles is not None:
            self._obstacles = self._by_id(obstacles)
        self._grid = with_objects(grid, self._obstacles.values())
        self._pushed = []
        self._failed &= set(self._obstacles)
        self._invalidate(nav=True)

"""Plans over the visuo-haptic graph: objects from a JSON file, the visual route, and the
haptic route as steps (navigate, push, navigate, ...). Their pictures are drawn by
:mod:`robot_app.render_plan`.

OBJECTS.json is a list of ``{"id": str, "polygon": [[x, y], ...]}`` or ``{"id": str,
"circle": {"x", "y", "r"}}`` in world metres with an optional ``"tag"`` (the tag's JSON
form; without it the object is unknown and never planned as movable). The objects are
drawn into the map as obstacles, so it does not matter whether the map image shows them.
"""

from __future__ import annotations

import math
import os

import numpy as np

from robot_app.errors import PlanningError, RobotAppError
from robot_app.files import read_json
from robot_app.haptic_tag import HapticTag
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.haptic_graph import (
    HapticGraph,
    ManipulationParams,
    Obstacle,
    build_haptic_graph,
    node_path,
)
from robot_app.planning.navgraph import GraphParams, NavGraph, build_nav_graph
from robot_app.planning.push import footprint_mask
from robot_app.planning.route import check_point, route


class ObjectsError(RobotAppError):
    """An OBJECTS.json file is malformed."""


def _num(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ObjectsError(f"{where} = {v!r}: must be a finite number (m)")
    return float(v)


def load_objects(path: str | os.PathLike[str]) -> list[Obstacle]:
    """Read OBJECTS.json; errors name the file and the entry."""
    where = str(path)
    doc = read_json(path, ObjectsError, "objects file")
    if not isinstance(doc, list):
        raise ObjectsError(f"{where}: must be a list of objects")
    out, ids = [], set()
    for i, o in enumerate(doc):
        w = f"{where}: objects[{i}]"
        if not isinstance(o, dict) or not isinstance(o.get("id"), str) or not o["id"]:
            raise ObjectsError(f"{w}: must be an object with a string \"id\"")
        w = f"{w} ({o['id']})"
        if o["id"] in ids:
            raise ObjectsError(f"{w}: the id is used twice")
        ids.add(o["id"])
        extra = set(o) - {"id", "polygon", "circle", "tag"}
        if extra:
            raise ObjectsError(f"{w}: unknown key(s) {', '.join(sorted(extra))}")
        if ("polygon" in o) == ("circle" in o):
            raise ObjectsError(f"{w}: needs exactly one of \"polygon\" or \"circle\"")
        if "circle" in o:
            c = o["circle"]
            if not isinstance(c, dict) or set(c) != {"x", "y", "r"}:
                raise ObjectsError(f"{w}.circle: must be {{\"x\", \"y\", \"r\"}}")
            r = _num(f"{w}.circle.r", c["r"])
            if r <= 0:
                raise ObjectsError(f"{w}.circle.r = {r}: must be above 0")
            a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
            poly = np.stack([_num(f"{w}.circle.x", c["x"]) + r * np.cos(a),
                             _num(f"{w}.circle.y", c["y"]) + r * np.sin(a)], axis=1)
        else:
            pts = o["polygon"]
            if not isinstance(pts, list) or len(pts) < 3 or not all(
                    isinstance(p, list) and len(p) == 2 for p in pts):
                raise ObjectsError(f"{w}.polygon: must be 3 or more [x, y] points")
            poly = np.array([[_num(f"{w}.polygon[{k}]", p[0]), _num(f"{w}.polygon[{k}]", p[1])]
                             for k, p in enumerate(pts)])
        tag = HapticTag.from_json(o["tag"], f"{w}.tag") if "tag" in o else None
        out.append(Obstacle(o["id"], poly, tag))
    return out


def with_objects(grid: OccupancyGrid, obstacles: list[Obstacle]) -> OccupancyGrid:
    """The map with every object's footprint occupied."""
    state = grid.state.copy()
    for ob in obstacles:
        state[footprint_mask(grid, ob.polygon)] = CellState.OCCUPIED
    return OccupancyGrid.from_state(state, grid.resolution, grid.origin, grid.source)


def _xy(nav: NavGraph, cells: np.ndarray) -> list[list[float]]:
    xs, ys = nav.grid.cell_to_world(cells[:, 0], cells[:, 1])
    return [[round(float(x), 3), round(float(y), 3)] for x, y in zip(xs, ys, strict=True)]


def haptic_route(gh: HapticGraph, start, goal) -> dict | None:
    """The cheapest route through G_H as steps, or None when there is none."""
    nav = gh.nav
    sr, sc = check_point(nav, "start", *start)
    gr, gc = check_point(nav, "goal", *goal)
    ns, ng = int(nav.regions.region[sr, sc]), int(nav.regions.region[gr, gc])
    found = node_path(gh.graph, ns, ng)
    if found is None:
        return None
    path, cost = found
    by_node = {mn.id: mn for mn in gh.manipulation.values()}
    steps: list[dict] = []
    pts = [list(start)] + _xy(nav, nav.regions.descend(sr, sc))
    for u, v in zip(path[:-1], path[1:], strict=True):
        if v in by_node:                      # drive to the contact, push, carry on
            mn = by_node[v]
            pts.append([round(mn.push.contact[0], 3), round(mn.push.contact[1], 3)])
            steps.append({"kind": "navigate", "polyline": pts})
            steps.append({"kind": "push", "object": mn.obstacle.id,
                          "contact": list(mn.push.contact), "target": list(mn.push.target),
                          "t_mani_s": round(mn.t_mani_s, 3)})
            pts = [[round(mn.obstacle.polygon[:, 0].mean(), 3),
                    round(mn.obstacle.polygon[:, 1].mean(), 3)]]
        elif u in by_node:
            pts.append([nav.graph.nodes[v]["x"], nav.graph.nodes[v]["y"]])
        else:
            pts += _xy(nav, nav.edge_cells(u, v))[1:]
    pts += _xy(nav, nav.regions.descend(gr, gc)[::-1]) + [list(goal)]
    steps.append({"kind": "navigate", "polyline": pts})
    length = 0.0
    for st in steps:
        if st["kind"] == "navigate":
            p = np.array(st["polyline"], dtype=float)
            length += float(np.hypot(*np.diff(p, axis=0).T).sum())
        else:
            length += float(np.hypot(*np.subtract(st["target"], st["contact"])))
    time_s = float(nav.regions.potential[sr, sc] + cost + nav.regions.potential[gr, gc])
    return {"length_m": round(length, 3), "time_s": round(time_s, 3), "steps": steps,
            "nodes": [int(n) for n in path]}


def plan(grid: OccupancyGrid, obstacles: list[Obstacle], start, goal,
         params: GraphParams, mp: ManipulationParams | None = None
         ) -> tuple[dict, NavGraph, HapticGraph]:
    """The documented plan JSON: visual route (or None), haptic route, benefits."""
    nav = build_nav_graph(with_objects(grid, obstacles), params)
    gh = build_haptic_graph(nav, obstacles, mp)
    try:
        v = route(nav, start, goal)
        visual = {"length_m": round(v.length_m, 3), "time_s": round(v.time_s, 3)}
    except PlanningError as exc:
        if "not reachable" not in str(exc):
            raise
        visual = None
    haptic = haptic_route(gh, start, goal)
    doc = {"visual": visual, "haptic": haptic, "benefit_s": benefits(nav, gh, obstacles, mp)}
    if visual is not None and haptic is not None and haptic["time_s"] >= visual["time_s"]:
        # the visual route is the plan: no push pays off
        doc["haptic"] = {**visual, "steps": [{"kind": "navigate", "polyline": [
            [round(float(x), 3), round(float(y), 3)] for x, y in v.polyline]}],
            "nodes": v.nodes}
    return doc, nav, gh


#: what an unexplored object is assumed to be when ranking it for exploration: a light,
#: movable object probed once (Eqn. 6 then says what pushing it could gain)
PRIOR = HapticTag(static_friction_n=5.0, dynamic_friction_n=4.5, fixed=False, fall=False,
                  explorations=1)


def benefits(nav: NavGraph, gh: HapticGraph, obstacles: list[Obstacle],
             mp: ManipulationParams | None = None) -> dict[str, float | None]:
    """Eqn. 6 for every object (s): from G_H for movable ones, 0 for fixed or falling
    ones, and with :data:`PRIOR` for unexplored ones (what probing them could gain).
    None stands for an unbounded gain (a blockade that only a push opens)."""
    unknown = [Obstacle(o.id, o.polygon, PRIOR) for o in obstacles if o.tag is None]
    guess = build_haptic_graph(nav, unknown, mp).manipulation if unknown else {}
    out: dict[str, float | None] = {}
    for o in obstacles:
        m = gh.manipulation.get(o.id) or guess.get(o.id)
        b = m.benefit_s if m is not None else 0.0
        out[o.id] = round(b, 3) if math.isfinite(b) else None
    return out


def map_after(grid: OccupancyGrid, gh: HapticGraph, obstacles: list[Obstacle]
              ) -> OccupancyGrid:
    """The map after the pushes recorded in ``gh``: each moved object's old footprint is
    free and its new one occupied (the graph is rebuilt from it when the robot rests)."""
    state = with_objects(grid, obstacles).state.copy()
    for oid in gh.moved:
        old = next(o for o in obstacles if o.id == oid)
        state[footprint_mask(grid, old.polygon)] = CellState.FREE
    for moved in gh.moved.values():
        state[footprint_mask(grid, moved.polygon)] = CellState.OCCUPIED
    return OccupancyGrid.from_state(state, grid.resolution, grid.origin, grid.source)

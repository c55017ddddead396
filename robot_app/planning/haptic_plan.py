"""Plans over the visuo-haptic graph for the command line: objects from a JSON file, and
the one-shot :func:`plan` (a thin wrapper over :class:`~robot_app.planning.planner.
Planner`) giving the visual route, the haptic route as steps (navigate, push, navigate,
...) and the benefits as the documented JSON. Their pictures are drawn by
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

from robot_app.errors import RobotAppError
from robot_app.files import read_json
from robot_app.haptic_tag import HapticTag
from robot_app.names import RULE_TEXT, is_file_name
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.haptic_graph import (
    HapticGraph,
    ManipulationParams,
    Obstacle,
    build_haptic_graph,
)
from robot_app.planning.navgraph import GraphParams, NavGraph
from robot_app.planning.planner import PRIOR, Plan, Planner, with_objects
from robot_app.planning.push import footprint_mask
from robot_app.planning.route import Unreachable

__all__ = ["PRIOR", "ObjectsError", "Plan", "Planner", "Unreachable", "benefits",
           "benefits_json", "load_objects", "map_after", "plan", "plan_doc", "plan_or_none",
           "with_objects"]


class ObjectsError(RobotAppError):
    """An OBJECTS.json file is malformed."""


def _num(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ObjectsError(f"{where} = {v!r}: must be a finite number (m)")
    return float(v)


def polygon_problem(poly: np.ndarray, min_area_m2: float = 1e-6) -> str | None:
    """Why a footprint (k, 2, m) is no object's outline, or None: no area to speak of, or
    two of its sides crossing (a figure of eight)."""
    k = len(poly)
    sides = [(poly[i], poly[(i + 1) % k]) for i in range(k)]

    def cross(o, a, b) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    for i in range(k):
        for j in range(i + 1, k):
            if j == i + 1 or (i == 0 and j == k - 1):
                continue                       # neighbours share a corner
            (p1, p2), (q1, q2) = sides[i], sides[j]
            d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
            d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
            if d1 * d2 < 0 and d3 * d4 < 0:
                return f"sides {i} and {j} cross: an outline may not cross itself"
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    if area < min_area_m2:
        return f"encloses {area:g} m^2: an outline needs an area"
    return None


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
        if not is_file_name(o["id"]):
            raise ObjectsError(f"{w}: id {o['id']!r}: names the object's picture "
                               f"push_<id>.png, so it must be {RULE_TEXT}")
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
            why = polygon_problem(poly)
            if why:
                raise ObjectsError(f"{w}.polygon: {why}")
        tag = HapticTag.from_json(o["tag"], f"{w}.tag") if "tag" in o else None
        if tag is not None and tag.static_friction_n is not None and \
                tag.dynamic_friction_n is not None and \
                tag.dynamic_friction_n > tag.static_friction_n:
            raise ObjectsError(f"{w}.tag.dynamic_friction_n = {tag.dynamic_friction_n:g}: "
                               f"must not be above static_friction_n = "
                               f"{tag.static_friction_n:g} (N; sliding never takes more "
                               f"than breaking away)")
        out.append(Obstacle(o["id"], poly, tag))
    return out


def plan_or_none(planner: Planner, start, goal, mode: str = "haptic",
                 objective: str = "time") -> Plan | None:
    """:meth:`Planner.plan`, or None when no path joins the two points; a start or goal
    outside the reachable area still raises :class:`Unreachable`."""
    try:
        return planner.plan(start, goal, mode=mode, objective=objective)
    except Unreachable as exc:
        if exc.point is not None:
            raise
        return None


def benefits_json(benefit_s: dict[str, float]) -> dict[str, float | None]:
    """Benefits as the JSON has them: rounded to ms, None for an unbounded gain."""
    return {k: round(b, 3) if math.isfinite(b) else None for k, b in benefit_s.items()}


def plan_doc(visual: Plan | None, haptic: Plan | None, benefit_s: dict[str, float]) -> dict:
    """The documented plan JSON: ``{"visual": {length_m, time_s} | null, "haptic":
    {length_m, time_s, steps} | null, "benefit_s": {id: s | null}}``."""
    v = visual and visual.to_json()
    return {"visual": v and {"length_m": v["length_m"], "time_s": v["time_s"]},
            "haptic": haptic and haptic.to_json(), "benefit_s": benefits_json(benefit_s)}


def plan(grid: OccupancyGrid, obstacles: list[Obstacle], start, goal,
         params: GraphParams, mp: ManipulationParams | None = None
         ) -> tuple[dict, NavGraph, HapticGraph]:
    """One-shot: the documented plan JSON (:func:`plan_doc`: visual route or None, haptic
    route or None, benefits), G and G_H, from a :class:`Planner` built for this call.
    A running robot keeps a :class:`Planner` instead, which builds the graphs once."""
    planner = Planner(grid, obstacles, params, mp)
    visual = plan_or_none(planner, start, goal, "visual")
    haptic = plan_or_none(planner, start, goal, "haptic")
    return plan_doc(visual, haptic, planner.benefits()), planner.nav, planner.haptic_graph


def benefits(nav: NavGraph, gh: HapticGraph, obstacles: list[Obstacle],
             mp: ManipulationParams | None = None) -> dict[str, float | None]:
    """Eqn. 6 for every object (s, rounded; None = unbounded) from given graphs: from G_H
    for movable ones, 0 for fixed or falling ones, and with :data:`PRIOR` for unexplored
    ones. :meth:`Planner.benefits` does the same from its cached graphs."""
    unknown = [Obstacle(o.id, o.polygon, PRIOR) for o in obstacles if o.tag is None]
    guess = build_haptic_graph(nav, unknown, mp).manipulation if unknown else {}
    out: dict[str, float] = {}
    for o in obstacles:
        m = gh.manipulation.get(o.id) or guess.get(o.id)
        out[o.id] = m.benefit_s if m is not None else 0.0
    return benefits_json(out)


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

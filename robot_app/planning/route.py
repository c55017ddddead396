"""Routes on the navigation graph (SPEC section 8): start cell -> its node (down ``MP``),
the cheapest node path over the graph, node -> goal cell; then line-of-sight shortcuts
(:mod:`robot_app.planning.smoothing`) so the robot does not drive the medial axis's
zig-zags. The time estimate integrates ``mc`` along the returned path. Ends close
together are also joined by a grid search over the cost map around them (the graph's
way by its nodes can be a detour there, e.g. round an object just pushed), and the
quicker of the two is taken.

A start or goal outside the reachable area, or a goal no path leads to, raises
:class:`Unreachable`; callers catch that type (its ``point`` says which end, or None for
no path), never the message text."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csgraph

from robot_app.errors import PlanningError
from robot_app.planning.grid import CellState
from robot_app.planning.navgraph import NavGraph
from robot_app.planning.regions import grid_graph
from robot_app.planning.smoothing import shortcut


class Unreachable(PlanningError):
    """The robot cannot get there: ``point`` is ``"start"`` or ``"goal"`` when that end
    lies outside the reachable area (outside the map, in an obstacle or unknown space,
    closer than r_rob to an obstacle, or cut off from the graph), None when both ends are
    fine but no path joins them. The message names the point and why."""

    def __init__(self, message: str, point: str | None = None):
        super().__init__(message)
        self.point = point


@dataclass(frozen=True)
class Route:
    """A planned route: graph nodes, world polyline (k, 2) in m, length (m), time (s)."""

    nodes: list[int]
    polyline: np.ndarray
    length_m: float
    time_s: float

    def to_json(self) -> dict:
        return {"nodes": [int(n) for n in self.nodes], "length_m": round(self.length_m, 4),
                "time_s": round(self.time_s, 4),
                "polyline": [[round(float(x), 4), round(float(y), 4)] for x, y in self.polyline]}


def check_point(nav: NavGraph, name: str, x: float, y: float) -> tuple[int, int]:
    """The cell of a start or goal point; :class:`Unreachable` (``point=name``) when it
    lies outside the reachable area, :class:`PlanningError` for non-finite coordinates."""
    grid = nav.grid
    where = f"{name} ({x:g}, {y:g})"
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PlanningError(f"{where}: coordinates must be finite numbers")
    r, c = (int(v) for v in grid.world_to_cell(x, y))
    if not grid.contains(r, c):
        x0, y0, x1, y1 = grid.extent()
        raise Unreachable(f"{where} is outside the map {grid.source} (x {x0:g}..{x1:g}, "
                          f"y {y0:g}..{y1:g} m)", point=name)
    state = grid.state[r, c]
    if state == CellState.OCCUPIED:
        raise Unreachable(f"{where} is inside an obstacle (cell row {r}, col {c})",
                          point=name)
    if state == CellState.UNKNOWN:
        raise Unreachable(f"{where} is in unknown space (cell row {r}, col {c})",
                          point=name)
    md = float(nav.md[r, c])
    if md < nav.params.radius_m:
        raise Unreachable(f"{where} is {md:.3f} m from an obstacle or the map's edge, closer "
                          f"than the robot radius r_rob = {nav.params.radius_m:g} m",
                          point=name)
    if nav.regions.region[r, c] < 0:
        raise Unreachable(f"{where} is not connected to the navigation graph", point=name)
    return r, c


def no_path_message(start, goal, extra: str = "") -> str:
    """Why no route joins two valid points (for :class:`Unreachable` with no ``point``)."""
    return (f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start "
            f"({start[0]:g}, {start[1]:g}): they lie in separate free areas{extra}")


def graph_path(nav: NavGraph, source: int, target: int) -> list[int] | None:
    """Cheapest node path by ``cost_s``, or None when there is none.

    A* with the straight-line heuristic (distance / v_max) in Python expanded most of
    the graph anyway on real maps; scipy's compiled Dijkstra gives the same optimal
    path in about half the time.
    """
    if source == target:
        return [source]
    # the matrix holds both directions, so the directed search is the undirected one
    # without a CSR -> CSC conversion per query
    dist, pred = csgraph.dijkstra(nav.cost_matrix(), directed=True, indices=source,
                                  return_predecessors=True)
    if not np.isfinite(dist[target]):
        return None
    path = [target]
    while path[-1] != source:
        path.append(int(pred[path[-1]]))
    return path[::-1]


#: ends at most this far apart (m) are also joined by a search of the cost map around them
LOCAL_SPAN_M = 4.0
#: ... over their bounding box grown by this much (m) on every side
LOCAL_MARGIN_M = 1.0


def local_path(nav: NavGraph, a: tuple[int, int], b: tuple[int, int]
               ) -> np.ndarray | None:
    """The cheapest 8-connected cell path (k, 2) from cell ``a`` to cell ``b`` over the
    cost map within their bounding box grown by :data:`LOCAL_MARGIN_M`; None when the
    ends are more than :data:`LOCAL_SPAN_M` apart or no way joins them in there."""
    res = nav.grid.resolution
    if math.hypot(a[0] - b[0], a[1] - b[1]) * res > LOCAL_SPAN_M:
        return None
    m = int(math.ceil(LOCAL_MARGIN_M / res))
    h, w = nav.mc.shape
    r0, r1 = max(0, min(a[0], b[0]) - m), min(h, max(a[0], b[0]) + m + 1)
    c0, c1 = max(0, min(a[1], b[1]) - m), min(w, max(a[1], b[1]) + m + 1)
    gg = grid_graph(nav.mc[r0:r1, c0:c1], res)
    ww = c1 - c0
    va = int(gg.vertex[(a[0] - r0) * ww + (a[1] - c0)])
    vb = int(gg.vertex[(b[0] - r0) * ww + (b[1] - c0)])
    if va < 0 or vb < 0:
        return None
    dist, pred = csgraph.dijkstra(gg.matrix, directed=True, indices=va,
                                  return_predecessors=True)
    if not math.isfinite(dist[vb]):
        return None
    chain = [vb]
    while chain[-1] != va:
        chain.append(int(pred[chain[-1]]))
    flat = gg.cells[np.asarray(chain[::-1])]
    return np.stack([flat // ww + r0, flat % ww + c0], axis=1)


def route(nav: NavGraph, start: tuple[float, float], goal: tuple[float, float]) -> Route:
    """Plan from ``start`` to ``goal`` (world m); raises :class:`Unreachable` (a bad
    end, or no path) or :class:`PlanningError` (non-finite coordinates)."""
    sr, sc = check_point(nav, "start", *start)
    gr, gc = check_point(nav, "goal", *goal)
    reg = nav.regions
    ns, ng = int(reg.region[sr, sc]), int(reg.region[gr, gc])
    nodes = graph_path(nav, ns, ng)
    near = local_path(nav, (sr, sc), (gr, gc))
    if nodes is None and near is None:
        raise Unreachable(no_path_message(start, goal))
    cells, time_s = _graph_cells(nav, nodes, (sr, sc), (gr, gc)) if nodes is not None \
        else (None, math.inf)
    if near is not None:
        near_cells, near_s = shortcut(near, nav.mc, nav.clear_cost(), nav.grid.resolution)
        if near_s < time_s:
            cells, time_s = near_cells, near_s
    xs, ys = nav.grid.cell_to_world(cells[:, 0], cells[:, 1])
    poly = np.stack([xs, ys], axis=1)
    if len(poly) == 1:   # start and goal share a cell: drive straight, at that cell's speed
        poly = np.array([start, goal], dtype=float)
        time_s = math.dist(start, goal) * float(nav.mc[sr, sc])
    poly[0] = start
    poly[-1] = goal
    length = float(np.hypot(*np.diff(poly, axis=0).T).sum())
    return Route(nodes=[int(n) for n in nodes or []], polyline=poly, length_m=length,
                 time_s=time_s)


def _graph_cells(nav: NavGraph, nodes: list[int], s: tuple[int, int], g: tuple[int, int]
                 ) -> tuple[np.ndarray, float]:
    """The graph's way: start cell down to its node, the node path, up to the goal cell,
    shortcut; (cells (k, 2), time s)."""
    reg = nav.regions
    (sr, sc), (gr, gc) = s, g
    ns = int(reg.region[sr, sc])
    ng = int(reg.region[gr, gc])
    down_s, down_g = reg.descend(sr, sc), reg.descend(gr, gc)
    if ns == ng:
        # both ends in one region: the two descents meet in the predecessor tree;
        # join them where they meet instead of visiting the node
        on_goal_path = {tuple(c): k for k, c in enumerate(down_g.tolist())}
        k_s = next(k for k, c in enumerate(down_s.tolist()) if tuple(c) in on_goal_path)
        pieces = [down_s[:k_s + 1], down_g[:on_goal_path[tuple(down_s[k_s])]][::-1]]
    else:
        pieces = [down_s]
        for u, v in zip(nodes[:-1], nodes[1:], strict=True):
            pieces.append(nav.edge_cells(u, v))
        pieces.append(down_g[::-1])
    cells = np.concatenate(pieces)
    keep = np.r_[True, np.any(np.diff(cells, axis=0) != 0, axis=1)]
    return shortcut(cells[keep], nav.mc, nav.clear_cost(), nav.grid.resolution)

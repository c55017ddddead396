"""Routes on the navigation graph (SPEC section 8): start cell -> its node (down ``MP``),
A* over the graph, node -> goal cell."""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from robot_app.errors import PlanningError
from robot_app.planning.grid import CellState
from robot_app.planning.navgraph import NavGraph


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
    """The cell of a start or goal point, or a :class:`PlanningError` saying what is wrong."""
    grid = nav.grid
    where = f"{name} ({x:g}, {y:g})"
    if not (math.isfinite(x) and math.isfinite(y)):
        raise PlanningError(f"{where}: coordinates must be finite numbers")
    r, c = (int(v) for v in grid.world_to_cell(x, y))
    if not grid.contains(r, c):
        x0, y0, x1, y1 = grid.extent()
        raise PlanningError(f"{where} is outside the map {grid.source} (x {x0:g}..{x1:g}, "
                            f"y {y0:g}..{y1:g} m)")
    state = grid.state[r, c]
    if state == CellState.OCCUPIED:
        raise PlanningError(f"{where} is inside an obstacle (cell row {r}, col {c})")
    if state == CellState.UNKNOWN:
        raise PlanningError(f"{where} is in unknown space (cell row {r}, col {c})")
    md = float(nav.md[r, c])
    if md < nav.params.radius_m:
        raise PlanningError(f"{where} is {md:.3f} m from an obstacle, closer than the robot "
                            f"radius r_rob = {nav.params.radius_m:g} m")
    if nav.regions.region[r, c] < 0:
        raise PlanningError(f"{where} is not connected to the navigation graph")
    return r, c


def astar(nav: NavGraph, source: int, target: int) -> list[int] | None:
    """A* over the graph by ``cost_s``; the heuristic (straight-line distance / v_max)
    never overestimates, so the node path is optimal. None when there is no path."""
    adj, xy = nav.adjacency()
    inv_v = 1.0 / nav.params.v_max_m_s
    tx, ty = xy[target]
    hx = xy[:, 0].tolist()
    hy = xy[:, 1].tolist()
    hypot = math.hypot
    best = {source: 0.0}
    parent = {source: source}
    heap = [(hypot(hx[source] - tx, hy[source] - ty) * inv_v, 0.0, source)]
    done = set()
    while heap:
        _, g, u = heapq.heappop(heap)
        if u == target:
            path = [u]
            while path[-1] != source:
                path.append(parent[path[-1]])
            return path[::-1]
        if u in done:
            continue
        done.add(u)
        for v, c in adj[u]:
            ng = g + c
            if ng < best.get(v, math.inf):
                best[v] = ng
                parent[v] = u
                heapq.heappush(heap, (ng + hypot(hx[v] - tx, hy[v] - ty) * inv_v, ng, v))
    return None


def route(nav: NavGraph, start: tuple[float, float], goal: tuple[float, float]) -> Route:
    """Plan from ``start`` to ``goal`` (world m); raises :class:`PlanningError`."""
    sr, sc = check_point(nav, "start", *start)
    gr, gc = check_point(nav, "goal", *goal)
    reg = nav.regions
    ns, ng = int(reg.region[sr, sc]), int(reg.region[gr, gc])
    nodes = astar(nav, ns, ng)
    if nodes is None:
        raise PlanningError(f"goal ({goal[0]:g}, {goal[1]:g}) is not reachable from start "
                            f"({start[0]:g}, {start[1]:g}): they lie in separate free "
                            f"areas")
    pieces = [reg.descend(sr, sc)]
    graph_cost = 0.0
    for u, v in zip(nodes[:-1], nodes[1:], strict=True):
        pieces.append(nav.edge_cells(u, v))
        graph_cost += nav.graph.edges[u, v]["cost_s"]
    pieces.append(reg.descend(gr, gc)[::-1])
    cells = np.concatenate(pieces)
    keep = np.r_[True, np.any(np.diff(cells, axis=0) != 0, axis=1)]
    cells = cells[keep]
    xs, ys = nav.grid.cell_to_world(cells[:, 0], cells[:, 1])
    poly = np.stack([xs, ys], axis=1)
    poly[0] = start
    poly[-1] = goal
    if len(poly) == 1:
        poly = np.array([start, goal], dtype=float)
    length = float(np.hypot(*np.diff(poly, axis=0).T).sum())
    time_s = float(reg.potential[sr, sc] + graph_cost + reg.potential[gr, gc])
    return Route(nodes=[int(n) for n in nodes], polyline=poly, length_m=length, time_s=time_s)

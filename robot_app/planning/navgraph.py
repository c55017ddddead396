"""The global navigation graph of a map (SPEC section 8), built stage by stage.

``build_nav_graph`` is pure: an occupancy grid and parameters in, a :class:`NavGraph`
out, with the time each stage took.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy import sparse

from robot_app.config import Config
from robot_app.planning.costmap import cost_map, distance_map
from robot_app.planning.grid import OccupancyGrid
from robot_app.planning.regions import Regions, grid_graph, wavefront
from robot_app.planning.simplify import MultiGraph, simplify
from robot_app.planning.skeleton import skeleton_graph, skeleton_of
from robot_app.planning.steps import Steps, run_steps

NAVIGATION = "navigation"
CONNECTION = "connection"
STAGES = ("distance", "cost", "skeleton", "graph", "simplification", "regions")


@dataclass(frozen=True)
class GraphParams:
    """Parameters of the graph: robot radius (m), speeds (m/s), simplification (m)."""

    radius_m: float = 0.18
    v_min_m_s: float = 0.05
    v_max_m_s: float = 0.3
    stub_length_m: float = 0.4
    connection_spacing_m: float = 1.0

    @classmethod
    def from_config(cls, cfg: Config, radius_m: float | None = None) -> GraphParams:
        return cls(radius_m=cfg.robot.radius_m if radius_m is None else radius_m,
                   v_min_m_s=cfg.robot.v_min_m_s, v_max_m_s=cfg.robot.v_max_m_s,
                   stub_length_m=cfg.graph.stub_length_m,
                   connection_spacing_m=cfg.graph.connection_spacing_m)


@dataclass
class NavGraph:
    """A map with its distance and cost maps, skeleton, graph and regions.

    ``graph`` nodes carry ``cell`` (row, col), ``x``/``y`` (m) and ``kind``
    (navigation | connection); edges carry ``cost_s``, ``length_m`` and ``cells``, the
    polyline ordered from node ``start`` to the other end.
    """

    grid: OccupancyGrid
    params: GraphParams
    md: np.ndarray
    mc: np.ndarray
    skeleton: np.ndarray
    graph: nx.Graph
    regions: Regions
    timings: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    _matrix: sparse.csr_matrix | None = field(default=None, repr=False)
    _clear: np.ndarray | None = field(default=None, repr=False)
    _cells: dict | None = field(default=None, repr=False)

    @property
    def reachable(self) -> np.ndarray:
        return np.isfinite(self.mc)

    def node_cells(self) -> np.ndarray:
        return np.array([self.graph.nodes[n]["cell"] for n in self.graph.nodes],
                        dtype=np.int64).reshape(-1, 2)

    def cost_matrix(self) -> sparse.csr_matrix:
        """The graph as a symmetric CSR matrix of edge costs (s), built once for queries."""
        if self._matrix is None:
            n = self.graph.number_of_nodes()
            if self.graph.number_of_edges():
                u, v, c = (np.array(t) for t in zip(*self.graph.edges(data="cost_s"),
                                                    strict=True))
            else:
                u = v = np.zeros(0, dtype=np.int64)
                c = np.zeros(0)
            self._matrix = sparse.csr_matrix((np.r_[c, c], (np.r_[u, v], np.r_[v, u])),
                                             shape=(n, n))
        return self._matrix

    def clear_cost(self) -> np.ndarray:
        """``mc`` where a straight shortcut may pass (``md >= r_rob + cell / 2``), else
        ``inf``; built once (see :mod:`robot_app.planning.smoothing`)."""
        if self._clear is None:
            margin = self.params.radius_m + 0.5 * self.grid.resolution
            self._clear = np.where(self.md >= margin, self.mc, np.inf)
        return self._clear

    def edge_cells(self, u: int, v: int) -> np.ndarray:
        """The polyline cells of edge (u, v), ordered from u to v."""
        if self._cells is None:
            cells = {}
            for a, b, d in self.graph.edges(data=True):
                fwd = d["cells"] if d["start"] == a else d["cells"][::-1]
                cells[a, b] = fwd
                cells[b, a] = fwd[::-1]
            self._cells = cells
        return self._cells[u, v]


def _to_networkx(g: MultiGraph, grid: OccupancyGrid) -> nx.Graph:
    """Relabel nodes 0..n-1 in (row, col) order and build the simple networkx graph."""
    order = sorted(g.cells, key=lambda k: g.cells[k])
    new_id = {old: i for i, old in enumerate(order)}
    out = nx.Graph()
    for old in order:
        r, c = g.cells[old]
        x, y = grid.cell_to_world(r, c)
        kind = CONNECTION if g.degree(old) == 2 else NAVIGATION
        out.add_node(new_id[old], cell=(r, c), x=float(x), y=float(y), kind=kind)
    for e in g.edges.values():
        u, v = new_id[e.u], new_id[e.v]
        out.add_edge(u, v, cost_s=e.cost_s, length_m=e.length_m, cells=e.cells, start=u)
    return out


#: what each stage costs, in work units (see :mod:`robot_app.planning.steps`) per 10,000
#: cells of the map, as measured on an office map on the reference machine
STAGE_UNITS = {"distance": 1.0, "cost": 0.3, "skeleton": 1.5, "graph": 3.0,
               "simplification": 2.5, "regions": 7.0}


def build_nav_graph(grid: OccupancyGrid, params: GraphParams,
                    progress: Callable[[str, float], None] | None = None) -> NavGraph:
    """Build the navigation graph; ``progress(stage, seconds)`` is called after each stage."""
    return run_steps(nav_graph_steps(grid, params, progress))


def nav_graph_steps(grid: OccupancyGrid, params: GraphParams,
                    progress: Callable[[str, float], None] | None = None
                    ) -> Steps[NavGraph]:
    """:func:`build_nav_graph` a stage at a time: yields each stage's nominal cost (work
    units, :data:`STAGE_UNITS` scaled by the map's size), returns the graph. A stage is
    never split, so on a large map one slice can cost more than a tick's budget."""
    timings: dict[str, float] = {}
    per = grid.state.size / 1e4

    def stage(name: str, t0: float) -> float:
        t1 = time.perf_counter()
        timings[name] = t1 - t0
        if progress is not None:
            progress(name, timings[name])
        return t1

    t = time.perf_counter()
    state = grid.state
    md = distance_map(state, grid.resolution, edge_occupied=True)   # the map's edge too
    t = stage("distance", t)
    mc = cost_map(md, state, params.radius_m, params.v_min_m_s, params.v_max_m_s)
    t = stage("cost", t)
    yield per * (STAGE_UNITS["distance"] + STAGE_UNITS["cost"])
    t = time.perf_counter()
    skel = skeleton_of(np.isfinite(mc))
    t = stage("skeleton", t)
    yield per * STAGE_UNITS["skeleton"]
    t = time.perf_counter()
    node_cells, edges = skeleton_graph(skel, mc, grid.resolution)
    mg = MultiGraph.build(node_cells, edges)
    counts = {"skeleton_pixels": int(skel.sum()), "raw_nodes": len(node_cells),
              "raw_edges": len(edges)}
    t = stage("graph", t)
    yield per * STAGE_UNITS["graph"]
    t = time.perf_counter()
    counts.update(simplify(mg, params.stub_length_m, params.connection_spacing_m, mc,
                           grid.resolution))
    graph = _to_networkx(mg, grid)
    t = stage("simplification", t)
    yield per * STAGE_UNITS["simplification"]
    t = time.perf_counter()
    cells = np.array([graph.nodes[n]["cell"] for n in graph.nodes], dtype=np.int64)
    regions = wavefront(grid_graph(mc, grid.resolution), cells.reshape(-1, 2),
                        np.arange(len(cells)))
    stage("regions", t)
    timings["total"] = sum(timings[s] for s in STAGES)
    yield per * STAGE_UNITS["regions"]
    return NavGraph(grid=grid, params=params, md=md, mc=mc, skeleton=skel, graph=graph,
                    regions=regions, timings=timings, counts=counts)

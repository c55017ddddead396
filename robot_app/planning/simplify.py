"""Simplification of the raw skeleton graph (SPEC section 8, "Simplify").

Works on a multigraph so that merging degree-2 nodes can never lose a loop: a loop that
collapses onto one node stays as a self-loop, two routes between the same pair of nodes
stay as parallel edges. At the end, self-loops and parallel edges are split by
connection nodes so the result is a simple graph in which each loop is a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robot_app.planning.skeleton import Edge, make_edge


@dataclass
class MultiGraph:
    """Nodes (id -> cell) and edges (id -> :class:`Edge`) with an adjacency index."""

    cells: dict[int, tuple[int, int]] = field(default_factory=dict)
    edges: dict[int, Edge] = field(default_factory=dict)
    adj: dict[int, set[int]] = field(default_factory=dict)
    occupied: set[tuple[int, int]] = field(default_factory=set)   # cells holding a node
    _next_node: int = 0
    _next_edge: int = 0

    @classmethod
    def build(cls, node_cells: np.ndarray, edges: list[Edge]) -> MultiGraph:
        g = cls()
        for r, c in node_cells:
            g.add_node((int(r), int(c)))
        for e in edges:
            g.add_edge(e)
        return g

    def add_node(self, cell: tuple[int, int]) -> int:
        nid = self._next_node
        self._next_node += 1
        self.cells[nid] = cell
        self.adj[nid] = set()
        self.occupied.add(cell)
        return nid

    def add_edge(self, e: Edge) -> int:
        eid = self._next_edge
        self._next_edge += 1
        self.edges[eid] = e
        self.adj[e.u].add(eid)
        self.adj[e.v].add(eid)
        return eid

    def remove_edge(self, eid: int) -> Edge:
        e = self.edges.pop(eid)
        self.adj[e.u].discard(eid)
        self.adj[e.v].discard(eid)
        return e

    def remove_node(self, nid: int) -> None:
        for eid in list(self.adj[nid]):
            self.remove_edge(eid)
        del self.adj[nid]
        self.occupied.discard(self.cells.pop(nid))

    def degree(self, nid: int) -> int:
        return sum(2 if self.edges[e].u == self.edges[e].v else 1 for e in self.adj[nid])


def _oriented(e: Edge, start: int) -> np.ndarray:
    return e.cells if e.u == start else e.cells[::-1]


def prune_stubs(g: MultiGraph, min_length_m: float) -> int:
    """Remove dead-end edges shorter than ``min_length_m`` that hang off a junction.

    Only edges from a degree-1 node to a node of degree >= 3 go, so no component ever
    loses its last edge. Returns the number of stubs removed.
    """
    removed = 0
    for nid in list(g.cells):
        if nid not in g.cells or g.degree(nid) != 1:
            continue
        (eid,) = g.adj[nid]
        e = g.edges[eid]
        other = e.v if e.u == nid else e.u
        if e.length_m < min_length_m and g.degree(other) >= 3:
            g.remove_node(nid)
            removed += 1
    return removed


def merge_degree2(g: MultiGraph) -> int:
    """Delete degree-2 nodes, joining their two edges (costs and lengths add up).

    A node whose only edge is a self-loop is kept, so loops survive. Returns the number
    of nodes removed.
    """
    merged = 0
    for nid in list(g.cells):
        if nid not in g.cells or len(g.adj[nid]) != 2 or g.degree(nid) != 2:
            continue
        e1id, e2id = sorted(g.adj[nid])
        e1, e2 = g.edges[e1id], g.edges[e2id]
        a = e1.u if e1.v == nid else e1.v
        b = e2.v if e2.u == nid else e2.u
        cells = np.concatenate([_oriented(e1, a), _oriented(e2, nid)[1:]])
        g.remove_edge(e1id)
        g.remove_edge(e2id)
        g.add_edge(Edge(a, b, cells, e1.cost_s + e2.cost_s, e1.length_m + e2.length_m))
        del g.adj[nid]
        g.occupied.discard(g.cells.pop(nid))
        merged += 1
    return merged


def split_edge(g: MultiGraph, eid: int, at: list[int], mc: np.ndarray, resolution: float
               ) -> list[int]:
    """Split edge ``eid`` at the polyline indices ``at`` (strictly inside, increasing).

    New connection nodes sit on those cells; piece costs come from the same per-step
    integration as the whole edge. Returns the new node ids.
    """
    e = g.remove_edge(eid)
    new_nodes = [g.add_node((int(e.cells[i, 0]), int(e.cells[i, 1]))) for i in at]
    ends = [e.u, *new_nodes, e.v]
    cuts = [0, *at, len(e.cells) - 1]
    for k in range(len(cuts) - 1):
        piece = e.cells[cuts[k]:cuts[k + 1] + 1]
        g.add_edge(make_edge(ends[k], ends[k + 1], piece, mc, resolution))
    return new_nodes


def _cut_indices(g: MultiGraph, cells: np.ndarray, fractions: list[float],
                 resolution: float) -> list[int]:
    """Polyline indices near the given fractions of its length, strictly inside and on
    cells that hold no node yet (two nodes never share a cell)."""
    d = np.diff(cells, axis=0)
    cum = np.r_[0.0, np.cumsum(np.hypot(d[:, 0], d[:, 1]))] * resolution
    out: list[int] = []
    taken: set[tuple[int, int]] = set()
    for i in np.searchsorted(cum, [f * cum[-1] for f in fractions]):
        for j in (int(i) + k for k in (0, 1, -1, 2, -2, 3, -3)):
            cell = (int(cells[j, 0]), int(cells[j, 1])) if 0 < j < len(cells) - 1 else None
            if (cell is not None and cell not in g.occupied and cell not in taken
                    and (not out or j > out[-1])):
                out.append(j)
                taken.add(cell)
                break
    return out


def make_simple(g: MultiGraph, mc: np.ndarray, resolution: float) -> None:
    """Split self-loops (two nodes) and parallel edges (one node) into simple paths.

    Loops too short to hold the new nodes are skeleton artefacts and are dropped.
    """
    for eid in [k for k, e in g.edges.items() if e.u == e.v]:
        cuts = _cut_indices(g, g.edges[eid].cells, [1 / 3, 2 / 3], resolution)
        if len(cuts) == 2:
            split_edge(g, eid, cuts, mc, resolution)
        else:
            g.remove_edge(eid)
    groups: dict[tuple[int, int], list[int]] = {}
    for eid, e in g.edges.items():
        groups.setdefault((min(e.u, e.v), max(e.u, e.v)), []).append(eid)
    for eids in groups.values():
        if len(eids) < 2:
            continue
        eids.sort(key=lambda k: g.edges[k].cost_s)
        for eid in eids[1:]:
            cuts = _cut_indices(g, g.edges[eid].cells, [0.5], resolution)
            if cuts:
                split_edge(g, eid, cuts, mc, resolution)
            else:
                g.remove_edge(eid)


def add_connection_nodes(g: MultiGraph, spacing_m: float, mc: np.ndarray,
                         resolution: float) -> int:
    """Split every edge longer than ``spacing_m`` into pieces of about that length.

    ``spacing_m = 0`` adds none. Returns the number of nodes added.
    """
    if spacing_m <= 0:
        return 0
    added = 0
    for eid in list(g.edges):
        e = g.edges[eid]
        k = int(round(e.length_m / spacing_m))
        if k < 2:
            continue
        cuts = _cut_indices(g, e.cells, [j / k for j in range(1, k)], resolution)
        if cuts:
            added += len(split_edge(g, eid, cuts, mc, resolution))
    return added


def simplify(g: MultiGraph, stub_length_m: float, spacing_m: float, mc: np.ndarray,
             resolution: float, max_rounds: int = 50) -> dict[str, int]:
    """Prune stubs and merge degree-2 nodes until stable, then make the graph simple and
    add connection nodes. Returns counts of what was done."""
    pruned = merged = 0
    merged += merge_degree2(g)
    for _ in range(max_rounds):
        p = prune_stubs(g, stub_length_m)
        merged += merge_degree2(g)
        pruned += p
        if p == 0:
            break
    make_simple(g, mc, resolution)
    connections = add_connection_nodes(g, spacing_m, mc, resolution)
    return {"stubs_pruned": pruned, "nodes_merged": merged, "connection_nodes": connections}

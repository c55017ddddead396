"""Stub pruning, degree-2 merging and connection nodes."""

import networkx as nx
import numpy as np
import pytest

from robot_app.planning.grid import CellState
from robot_app.planning.navgraph import CONNECTION, NAVIGATION, GraphParams, build_nav_graph
from tests.conftest import fill_m, grid_of, room_grid


def tee(stub_m: float):
    """A 1 m wide corridor with a side branch ``stub_m`` long past its wall."""
    state = room_grid(8.0, 1.2)
    fill_m(state, 3.5, 1.0, 4.5, 1.1 + stub_m, CellState.FREE)
    state = np.vstack([np.full((int(stub_m / 0.05) + 2, state.shape[1]), CellState.OCCUPIED,
                               np.uint8), state])
    fill_m(state, 3.5, 1.0, 4.5, 1.1 + stub_m, CellState.FREE)
    return grid_of(state)


def test_short_stubs_are_pruned_and_long_branches_kept():
    short = build_nav_graph(tee(0.25), GraphParams(stub_length_m=0.8, connection_spacing_m=0))
    long = build_nav_graph(tee(2.0), GraphParams(stub_length_m=0.8, connection_spacing_m=0))
    assert short.graph.number_of_nodes() == 2       # just the corridor's two ends
    assert long.graph.number_of_nodes() == 4        # two ends, the junction, the branch end
    degrees = sorted(d for _, d in long.graph.degree())
    assert degrees == [1, 1, 1, 3]


def _end_to_end(spacing):
    nav = build_nav_graph(grid_of(room_grid(10.0, 1.2)), GraphParams(connection_spacing_m=spacing))
    g = nav.graph
    ends = [n for n, d in g.nodes(data=True) if d["kind"] == NAVIGATION]
    assert len(ends) == 2
    path = nx.shortest_path(g, *ends, weight="cost_s")
    pairs = list(zip(path[:-1], path[1:], strict=True))
    return (g, sum(g.edges[e]["cost_s"] for e in pairs),
            sum(g.edges[e]["length_m"] for e in pairs))


@pytest.mark.parametrize("spacing", [0.5, 1.0, 2.5])
def test_connection_spacing_keeps_the_total_cost(spacing):
    g0, cost0, length0 = _end_to_end(0.0)
    assert g0.number_of_edges() == 1
    assert all(d["kind"] == NAVIGATION for _, d in g0.nodes(data=True))
    g, cost, length = _end_to_end(spacing)
    assert cost == pytest.approx(cost0, rel=1e-9) and length == pytest.approx(length0)
    n_conn = sum(1 for _, d in g.nodes(data=True) if d["kind"] == CONNECTION)
    assert n_conn == round(length / spacing) - 1
    lengths = [d["length_m"] for *_, d in g.edges(data=True)]
    assert max(lengths) <= spacing * 1.5 + 0.1


def test_edge_polylines_join_their_nodes():
    state = room_grid(6.0, 6.0)
    fill_m(state, 2.0, 2.0, 2.6, 3.5, CellState.OCCUPIED)
    fill_m(state, 4.0, 0.0, 4.2, 2.5, CellState.OCCUPIED)
    nav = build_nav_graph(grid_of(state), GraphParams())
    for u, v, d in nav.graph.edges(data=True):
        cells = nav.edge_cells(u, v)
        assert tuple(cells[0]) == nav.graph.nodes[u]["cell"]
        assert tuple(cells[-1]) == nav.graph.nodes[v]["cell"]
        steps = np.hypot(*np.diff(cells, axis=0).T)
        assert d["length_m"] == pytest.approx(steps.sum() * 0.05)
        c = nav.mc[cells[:, 0], cells[:, 1]]
        assert d["cost_s"] == pytest.approx((steps * 0.05 * (c[1:] + c[:-1]) / 2).sum())

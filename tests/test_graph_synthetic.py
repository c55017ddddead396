"""Synthetic maps the tests build: corridor, pillar loop, closed doorway, unknown cells."""

import cv2
import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from robot_app.errors import PlanningError
from robot_app.planning.grid import CellState
from robot_app.planning.navgraph import NAVIGATION, GraphParams, build_nav_graph
from robot_app.planning.route import route
from tests.conftest import fill_m, grid_of, room_grid

P = GraphParams(radius_m=0.18, v_min_m_s=0.05, v_max_m_s=0.3, stub_length_m=0.4,
                connection_spacing_m=1.0)


def corridor(width_m=1.2, length_m=6.0):
    state = room_grid(length_m, width_m + 0.2)
    return grid_of(state)


def test_corridor_skeleton_runs_along_the_middle():
    g = corridor()
    nav = build_nav_graph(g, P)
    rows, cols = np.nonzero(nav.skeleton)
    mid = (g.height - 1) / 2
    inner = (cols > 30) & (cols < g.width - 30)
    assert inner.sum() > 50
    assert np.all(np.abs(rows[inner] - mid) <= 1.0)
    ys = [d["y"] for _, d in nav.graph.nodes(data=True)]
    assert np.allclose(ys, g.cell_to_world(mid, 0)[1], atol=0.06)
    assert nx.number_connected_components(nav.graph) == 1
    kinds = [d["kind"] for _, d in nav.graph.nodes(data=True)]
    assert kinds.count(NAVIGATION) == 2                 # the two ends
    assert len(kinds) - 2 >= 3                          # connection nodes about 1 m apart


def pillar_room():
    state = room_grid(5.0, 5.0)
    fill_m(state, 2.25, 2.25, 2.75, 2.75, CellState.OCCUPIED)
    return grid_of(state)


def loop_polygons(nav):
    for cycle in nx.cycle_basis(nav.graph):
        cells = np.concatenate([nav.edge_cells(u, v) for u, v in
                                zip(cycle, cycle[1:] + cycle[:1], strict=True)])
        yield cells[:, ::-1].astype(np.float32)


def test_pillar_gives_a_loop_with_two_ways_around():
    g = pillar_room()
    nav = build_nav_graph(g, P)
    r, c = g.world_to_cell(2.5, 2.5)
    around = [poly for poly in loop_polygons(nav)
              if cv2.pointPolygonTest(poly, (float(c), float(r)), False) > 0]
    assert len(around) == 1
    # two ways around: left and right of the pillar, both in the graph
    left = route(nav, (1.0, 2.5), (4.0, 2.5))
    assert len(left.nodes) >= 2
    cycle_nodes = next(cy for cy in nx.cycle_basis(nav.graph) if len(cy) >= 3)
    a, b = cycle_nodes[0], cycle_nodes[len(cycle_nodes) // 2]
    paths = list(nx.node_disjoint_paths(nav.graph, a, b))
    assert len(paths) >= 2


def test_loops_survive_without_connection_nodes():
    nav = build_nav_graph(pillar_room(), GraphParams(connection_spacing_m=0.0))
    assert len(nx.cycle_basis(nav.graph)) >= 1
    assert nx.is_connected(nav.graph)


def two_rooms(door_open: bool):
    state = room_grid(8.0, 4.0)
    fill_m(state, 3.95, 0, 4.05, 4.0, CellState.OCCUPIED)          # dividing wall
    if door_open:
        fill_m(state, 3.9, 1.5, 4.1, 2.5, CellState.FREE)         # 1 m doorway
    return grid_of(state)


def test_closed_doorway_disconnects_the_rooms():
    open_nav = build_nav_graph(two_rooms(True), P)
    assert nx.number_connected_components(open_nav.graph) == 1
    r = route(open_nav, (1.0, 2.0), (7.0, 2.0))
    assert r.length_m >= 6.0 - 1e-9
    xs = np.linspace(r.polyline[0], r.polyline[-1], 601) if len(r.polyline) == 2 else r.polyline
    at_wall = xs[np.argmin(np.abs(xs[:, 0] - 4.0))]
    assert 1.5 < at_wall[1] < 2.5                           # through the doorway
    closed = build_nav_graph(two_rooms(False), P)
    assert nx.number_connected_components(closed.graph) == 2
    with pytest.raises(PlanningError, match="not reachable from start"):
        route(closed, (1.0, 2.0), (7.0, 2.0))


def test_unknown_cells_are_never_entered():
    state = room_grid(6.0, 4.0)
    fill_m(state, 2.5, 0.1, 3.5, 2.8, CellState.UNKNOWN)
    g = grid_of(state)
    nav = build_nav_graph(g, P)
    assert not np.any(nav.reachable & (g.state == CellState.UNKNOWN))
    assert not np.any(nav.skeleton & (g.state != CellState.FREE))
    r = route(nav, (1.0, 1.0), (5.0, 1.0))
    rows, cols = g.world_to_cell(r.polyline[:, 0], r.polyline[:, 1])
    assert np.all(g.state[rows, cols] == CellState.FREE)
    assert r.polyline[:, 1].max() > 2.8                      # goes round the unknown block
    with pytest.raises(PlanningError, match="unknown space"):
        route(nav, (1.0, 1.0), (3.0, 1.0))


@st.composite
def cluttered_room(draw):
    state = room_grid(4.0, 3.0)
    for _ in range(draw(st.integers(0, 6))):
        x = draw(st.floats(0.0, 3.6))
        y = draw(st.floats(0.0, 2.6))
        w = draw(st.floats(0.05, 1.5))
        h = draw(st.floats(0.05, 1.5))
        kind = draw(st.sampled_from([CellState.OCCUPIED, CellState.UNKNOWN]))
        fill_m(state, x, y, x + w, y + h, kind)
    return state


@settings(max_examples=30, deadline=None)
@given(state=cluttered_room(), radius=st.floats(0.05, 0.4))
def test_random_rooms_keep_the_graph_invariants(state, radius):
    g = grid_of(state)
    nav = build_nav_graph(g, GraphParams(radius_m=radius))
    check_invariants(nav)


def check_invariants(nav, pairs: int = 0, seed: int = 0):
    """The structural properties every navigation graph must have."""
    reach = nav.reachable
    cells = nav.node_cells()
    if len(cells):
        assert np.all(nav.md[cells[:, 0], cells[:, 1]] >= nav.params.radius_m)
        assert np.all(reach[cells[:, 0], cells[:, 1]])
    # regions partition the reachable cells, each region holds its node
    reg = nav.regions.region
    assert np.array_equal(reg >= 0, reach)
    if len(cells):
        assert np.array_equal(reg[cells[:, 0], cells[:, 1]], np.arange(len(cells)))
    # one graph component per connected reachable area
    lab, n_lab = ndimage.label(reach, structure=np.ones((3, 3)))
    comps = list(nx.connected_components(nav.graph))
    assert len(comps) == n_lab
    labels = {frozenset(int(lab[tuple(cells[n])]) for n in comp) for comp in comps}
    assert all(len(s) == 1 for s in labels) and len(labels) == n_lab
    return lab

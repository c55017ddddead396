"""route(): the polyline, the estimates and each bad start or goal."""

import math
from pathlib import Path

import numpy as np
import pytest

from robot_app.errors import PlanningError
from robot_app.planning.demo_map import DEMO_GOAL, DEMO_MAP, DEMO_START
from robot_app.planning.mapio import load_map
from robot_app.planning.navgraph import GraphParams, build_nav_graph
from robot_app.planning.regions import grid_graph
from robot_app.planning.route import Unreachable, route


@pytest.fixture(scope="module")
def nav():
    return build_nav_graph(load_map(DEMO_MAP), GraphParams())


def test_route_ends_at_start_and_goal_and_follows_the_graph(nav):
    r = route(nav, DEMO_START, DEMO_GOAL)
    assert tuple(r.polyline[0]) == DEMO_START and tuple(r.polyline[-1]) == DEMO_GOAL
    for u, v in zip(r.nodes[:-1], r.nodes[1:], strict=True):
        assert nav.graph.has_edge(u, v)
    seg = np.hypot(*np.diff(r.polyline, axis=0).T)
    assert math.isclose(r.length_m, seg.sum())
    assert r.length_m >= math.dist(DEMO_START, DEMO_GOAL)
    assert r.time_s >= r.length_m / nav.params.v_max_m_s - 1e-9
    assert_clear(nav, r.polyline)
    doc = r.to_json()
    assert set(doc) == {"nodes", "length_m", "time_s", "polyline"}


def assert_clear(nav, polyline, step_m=0.01):
    """Every point of every segment keeps r_rob from obstacles."""
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step_m)) + 1)
        pts = a + (b - a) * np.linspace(0, 1, n)[:, None]
        rows, cols = nav.grid.world_to_cell(pts[:, 0], pts[:, 1])
        assert np.all(nav.md[rows, cols] >= nav.params.radius_m - 1e-9)


def test_shortcuts_straighten_the_medial_axis_in_open_space():
    from tests.conftest import grid_of, room_grid
    nav = build_nav_graph(grid_of(room_grid(8.0, 8.0)), GraphParams())
    r = route(nav, (1.0, 1.2), (7.0, 6.5))
    assert r.length_m < 1.02 * math.dist((1.0, 1.2), (7.0, 6.5))
    assert len(r.polyline) <= 4
    assert_clear(nav, r.polyline)


def test_shortcut_never_costs_more_and_keeps_blocked_stretches():
    from robot_app.planning.smoothing import shortcut
    mc = np.full((20, 20), 2.0)
    clear = mc.copy()
    clear[5:15, 10] = np.inf               # a wall the straight line would cross
    path = np.array([(10, c) for c in range(0, 9)] + [(r, 9) for r in range(10, 16)]
                    + [(16, c) for c in range(9, 12)] + [(r, 11) for r in range(15, 9, -1)]
                    + [(10, c) for c in range(12, 20)])
    cells, cost = shortcut(path, mc, clear, 0.05)
    steps = np.hypot(*np.diff(path, axis=0).T) * 0.05
    assert cost <= (steps * 2.0).sum() + 1e-9
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        from skimage.draw import line
        rr, cc = line(*map(int, a), *map(int, b))
        assert np.isfinite(clear[rr, cc]).all()
    assert tuple(cells[0]) == (10, 0) and tuple(cells[-1]) == (10, 19)


def test_time_estimate_is_close_to_the_grid_optimum(nav):
    from scipy.sparse import csgraph
    gg = grid_graph(nav.mc, nav.grid.resolution)
    r = route(nav, DEMO_START, DEMO_GOAL)
    s = gg.vertex[np.ravel_multi_index(nav.grid.world_to_cell(*DEMO_START), nav.grid.shape)]
    t = gg.vertex[np.ravel_multi_index(nav.grid.world_to_cell(*DEMO_GOAL), nav.grid.shape)]
    best = csgraph.dijkstra(gg.matrix, indices=int(s))[int(t)]
    assert 0.97 * best <= r.time_s <= 1.3 * best


def test_same_region_gives_a_local_path(nav):
    x, y = DEMO_START
    r = route(nav, (x, y), (x + 0.1, y))
    assert r.length_m < 3.0


@pytest.mark.parametrize("start,goal,message", [
    ((-3.0, 1.0), DEMO_GOAL, r"start \(-3, 1\) is outside the map"),
    (DEMO_START, (30.0, 5.0), r"goal \(30, 5\) is outside the map"),
    ((2.5, 1.5), DEMO_GOAL, r"start \(2.5, 1.5\) is inside an obstacle"),
    (DEMO_START, (3.0, 1.1), r"goal \(3, 1.1\) is 0.1.* m from an obstacle or the map's "
                             r"edge, closer than the robot radius r_rob = 0.18 m"),
    ((-0.3, 5.0), DEMO_GOAL, r"start \(-0.3, 5\) is in unknown space"),
    ((float("nan"), 1.0), DEMO_GOAL, r"coordinates must be finite"),
])
def test_bad_points_say_which_and_why(nav, start, goal, message):
    with pytest.raises(PlanningError, match=message):
        route(nav, start, goal)


def test_start_and_goal_in_one_cell(nav):
    x, y = DEMO_START
    r = route(nav, (x, y), (x + 0.01, y))
    assert r.length_m == pytest.approx(0.01)
    assert r.time_s == pytest.approx(0.01 * nav.mc[nav.grid.world_to_cell(x, y)])


def test_the_shortcut_never_crosses_slow_ground_to_save_length():
    """The straight line across a slow patch is shorter than the L round it, and
    dearer."""
    from robot_app.planning.smoothing import shortcut
    mc = np.full((60, 60), 1.0)
    mc[25:35, 25:35] = 30.0               # slow ground near a corner (not blocked)
    clear = mc.copy()
    # an L along the outside of the slow patch: down column 10, along row 50
    path = np.array([(r, 10) for r in range(10, 50)] + [(50, c) for c in range(10, 50)])
    cells, cost = shortcut(path, mc, clear, 0.05)
    straight = 0.05 * math.hypot(40, 40) * np.mean(
        [mc[10 + k, 10 + k] for k in range(41)])
    assert cost < straight
    steps = np.hypot(*np.diff(path, axis=0).T) * 0.05
    assert cost <= steps.sum() + 1e-9          # never dearer than the stretch itself
    from skimage.draw import line
    for a, b in zip(cells[:-1], cells[1:], strict=True):
        rr, cc = line(*map(int, a), *map(int, b))
        assert (mc[rr, cc] < 30.0).all()        # no segment crosses the slow patch


@pytest.mark.parametrize("start, goal", [((2.0, 2.4), (4.2, 1.6)), ((1.0, 4.0), (4.2, 0.5)),
                                         ((1.0, 1.0), (6.0, 4.5))])
def test_routes_through_doorways_are_near_the_grid_optimum(start, goal):
    """The office's doorways: the shortcut route costs little more than the cheapest
    8-connected grid path (which itself zig-zags a few per cent long)."""
    from scipy.sparse import csgraph

    from robot_app.mapping.localise import grid_from_segments
    from sim.sim_scene import load_sim_scene
    scene = load_sim_scene(Path(__file__).resolve().parent.parent / "config" / "scenes"
                           / "office.toml")
    grid = grid_from_segments(scene.walls, scene.objects, 0.05, source="office")
    nav = build_nav_graph(grid, GraphParams())
    gg = grid_graph(nav.mc, grid.resolution)
    s, t = (int(gg.vertex[np.ravel_multi_index(grid.world_to_cell(*p), grid.shape)])
            for p in (start, goal))
    best = csgraph.dijkstra(gg.matrix, indices=s)[t]
    assert route(nav, start, goal).time_s <= 1.05 * best


def test_the_maps_edge_counts_as_an_obstacle():
    """Beyond a map nothing is known to be free: a robot cannot stand at its edge, and a
    map smaller than the robot holds no route at all."""
    from robot_app.planning.grid import CellState, OccupancyGrid
    free = np.full((40, 40), CellState.FREE, dtype=np.int8)
    nav = build_nav_graph(OccupancyGrid.from_state(free, 0.05), GraphParams())
    with pytest.raises(Unreachable, match=r"start \(0.05, 0.05\) is 0.100 m from an obstacle "
                                          r"or the map's edge"):
        route(nav, (0.05, 0.05), (1.0, 1.0))
    r = route(nav, (0.5, 0.5), (1.5, 1.5))
    rows, cols = nav.grid.world_to_cell(r.polyline[:, 0], r.polyline[:, 1])
    assert (nav.md[rows, cols] >= 0.18 - 1e-9).all()
    tiny = OccupancyGrid.from_state(np.full((1, 1), CellState.FREE, dtype=np.int8), 0.05)
    with pytest.raises((Unreachable, PlanningError)):
        route(build_nav_graph(tiny, GraphParams()), (0.02, 0.02), (0.03, 0.03))


@pytest.mark.parametrize("start", [(3.85, 2.4), (3.75, 2.4), (3.6, 2.4)])
def test_ends_close_together_are_joined_near_the_grid_optimum_round_a_pushed_object(start):
    """The office after the stool was pushed out of the door to (4.35, 2.4): from behind it
    to a goal beside it. The graph's way by its nodes detours (its region's node lies
    elsewhere); the search round the two ends finds the way the grid would."""
    from scipy.sparse import csgraph

    from robot_app.mapping.localise import grid_from_segments
    from robot_app.planning.route import LOCAL_SPAN_M, _graph_cells, local_path
    from sim.sim_scene import load_sim_scene
    scene = load_sim_scene(Path(__file__).resolve().parent.parent / "config" / "scenes"
                           / "office.toml")
    import dataclasses

    from drivers.interfaces import Pose2D
    pushed = [o if o.id != "stool" else dataclasses.replace(o, pose=Pose2D(4.35, 2.4, 0.0))
              for o in scene.objects]
    grid = grid_from_segments(scene.walls, pushed, 0.05, source="office, stool pushed")
    nav = build_nav_graph(grid, GraphParams())
    goal = (4.2, 1.6)
    gg = grid_graph(nav.mc, grid.resolution)
    s, t = (int(gg.vertex[np.ravel_multi_index(grid.world_to_cell(*p), grid.shape)])
            for p in (start, goal))
    best = csgraph.dijkstra(gg.matrix, indices=s)[t]
    r = route(nav, start, goal)
    assert r.time_s <= 1.05 * best
    # the graph's way alone is dearer here: what the local search is for
    sc, gc = grid.world_to_cell(*start), grid.world_to_cell(*goal)
    reg = nav.regions
    from robot_app.planning.route import graph_path
    nodes = graph_path(nav, int(reg.region[sc]), int(reg.region[gc]))
    _cells, graph_s = _graph_cells(nav, nodes, sc, gc)
    assert r.time_s < graph_s
    assert local_path(nav, sc, gc) is not None
    far = (sc[0], sc[1] + int(LOCAL_SPAN_M / grid.resolution) + 5)
    assert local_path(nav, sc, far) is None              # beyond the span: the graph alone

"""The visuo-haptic graph on an office scene in the spirit of the paper's Fig. 9."""

import math

import numpy as np
import pytest

from robot_app.haptic_tag import HapticTag
from robot_app.planning.grid import CellState
from robot_app.planning.haptic_graph import (
    MANIPULATION,
    ManipulationParams,
    Obstacle,
    build_haptic_graph,
    node_path,
    t_mani,
)
from robot_app.planning.navgraph import GraphParams, build_nav_graph
from tests.conftest import fill_m, grid_of, room_grid

STOOL = np.array([[1.2, 2.8], [1.6, 2.8], [1.6, 3.2], [1.2, 3.2]])
MOVABLE = HapticTag(static_friction_n=8.1, dynamic_friction_n=7.5, deformability=0.08,
                    drift=0.03, fixed=False, fall=False, explorations=1)


def scene():
    state = room_grid(8.0, 6.0)
    fill_m(state, 0.0, 2.95, 8.0, 3.05, CellState.OCCUPIED)     # dividing wall
    fill_m(state, 1.0, 2.9, 1.8, 3.1, CellState.FREE)           # short passage
    fill_m(state, 6.9, 2.9, 7.9, 3.1, CellState.FREE)           # far gap: the detour
    fill_m(state, 1.2, 2.8, 1.6, 3.2, CellState.OCCUPIED)       # the stool blocks it
    return build_nav_graph(grid_of(state), GraphParams())


@pytest.fixture(scope="module")
def nav():
    return scene()


def nodes_of(nav, *pts):
    return [int(nav.regions.region[tuple(int(v) for v in nav.grid.world_to_cell(*p))])
            for p in pts]


def test_pushing_the_stool_beats_the_detour(nav):
    s, g = nodes_of(nav, (1.4, 1.5), (1.4, 4.5))
    visual = node_path(nav.graph, s, g)
    assert visual is not None
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, MOVABLE)])
    assert "stool" in gh.manipulation, gh.skipped
    haptic = node_path(gh.graph, s, g)
    assert haptic[1] < visual[1]
    assert any(gh.graph.nodes[n].get("kind") == MANIPULATION for n in haptic[0])
    mn = gh.manipulation["stool"]
    assert mn.benefit_s > 5.0 and mn.t_mani_s > ManipulationParams().setup_s
    # G is unchanged
    assert nav.graph.number_of_nodes() == gh.graph.number_of_nodes() - 1
    assert all(nav.graph.nodes[n].get("kind") != MANIPULATION for n in nav.graph.nodes)


@pytest.mark.parametrize("tag", [
    HapticTag(static_friction_n=15.3, fixed=True, explorations=1),       # the PC tower
    HapticTag(static_friction_n=1.3, fall=True, fixed=False, explorations=1),   # cleaner
    None,                                                                  # unknown
])
def test_fixed_falling_or_unknown_objects_are_never_pushed(nav, tag):
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, tag)])
    assert gh.manipulation == {} and "stool" in gh.skipped


def test_t_mani_components():
    p = ManipulationParams()
    fast = t_mani(HapticTag(dynamic_friction_n=1.4, fixed=False, explorations=4), 0.5, 0.3, p)
    slow = t_mani(HapticTag(dynamic_friction_n=15.0, fixed=False, explorations=4), 0.5, 0.3, p)
    assert p.setup_s < fast < slow
    risky = t_mani(HapticTag(dynamic_friction_n=1.4, fixed=False, explorations=4,
                             failures=3), 0.5, 0.3, p)
    assert risky > fast
    assert math.isinf(t_mani(HapticTag(dynamic_friction_n=25.0, fixed=False,
                                       explorations=1), 0.5, 0.3, p))
    assert math.isinf(t_mani(HapticTag(dynamic_friction_n=1.0, drift=0.5, fixed=False,
                                       explorations=1), 0.5, 0.3, p))


def test_after_a_push_the_node_is_a_navigation_node(nav):
    from robot_app.planning.haptic_graph import after_push
    s, g = nodes_of(nav, (1.4, 1.5), (1.4, 4.5))
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, MOVABLE)])
    before = node_path(gh.graph, s, g)[1]
    mn = gh.manipulation["stool"]
    done = after_push(gh, "stool")
    assert done.graph.nodes[mn.id]["kind"] == "navigation" and done.manipulation == {}
    after = node_path(done.graph, s, g)[1]
    assert after == pytest.approx(before - mn.t_mani_s)
    moved = done.moved["stool"].polygon.mean(axis=0)
    assert moved == pytest.approx(mn.push.target)


def test_a_failed_push_replans_the_next_best(nav):
    from robot_app.planning.haptic_graph import after_failed_push
    s, g = nodes_of(nav, (1.4, 1.5), (1.4, 4.5))
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, MOVABLE)])
    failed = after_failed_push(gh, "stool")
    path, cost = node_path(failed.graph, s, g)
    assert cost == pytest.approx(node_path(nav.graph, s, g)[1])    # back to the detour
    assert gh.manipulation["stool"].id not in path


def test_side_conditions(nav):
    from robot_app.planning.haptic_graph import weighted
    s, g = nodes_of(nav, (1.4, 1.5), (1.4, 4.5))
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, MOVABLE)])
    mid = gh.manipulation["stool"].id
    assert mid in node_path(weighted(gh, "time"), s, g)[0]
    assert mid not in node_path(weighted(gh, "fewest_pushes"), s, g)[0]
    risky = HapticTag(dynamic_friction_n=7.5, fixed=False, explorations=4, failures=3)
    gr = build_haptic_graph(nav, [Obstacle("stool", STOOL, risky)])
    assert gr.manipulation["stool"].id not in node_path(weighted(gr, "most_reliable"), s, g)[0]
    with pytest.raises(ValueError, match="objective 'fun'"):
        weighted(gh, "fun")


def test_exploration_order_by_benefit_and_proximity(nav):
    from robot_app.planning.haptic_graph import exploration_order
    near = Obstacle("near", STOOL + [3.0, -1.5])
    far = Obstacle("far", STOOL + [5.5, 1.5])
    unknown = Obstacle("unknown", STOOL + [1.0, -1.0])
    order = exploration_order(nav, (4.0, 1.5), [near, far, unknown],
                              {"near": 1.0, "far": 60.0})
    assert order == ["far", "near", "unknown"]
    assert exploration_order(nav, (4.0, 1.5), [near, far], {"near": 1.0, "far": 1.0}) == \
        ["near", "far"]


def test_contacts_the_robot_cannot_reach_are_not_used(nav):
    from robot_app.planning.haptic_graph import _reachable
    gh = build_haptic_graph(nav, [Obstacle("stool", STOOL, MOVABLE)])
    assert _reachable(nav, *gh.manipulation["stool"].push.contact)
    assert not _reachable(nav, 0.02, 0.02)                 # inside the corner walls


def test_the_push_speed_falls_with_the_load_from_the_drives_top_speed():
    from robot_app.planning.haptic_graph import push_speed
    p = ManipulationParams(push_capability_n=20.0, top_speed_m_s=0.7)
    assert push_speed(1.0, 0.3, p) == pytest.approx(0.3)         # light: at v_max
    assert push_speed(12.0, 0.3, p) == pytest.approx(0.7 * 0.4)  # loaded: the drive's curve
    assert push_speed(19.5, 0.3, p) == pytest.approx(0.06)       # near the capability: floor
    speeds = [push_speed(f, 0.3, p) for f in np.linspace(0.0, 20.0, 41)]
    assert all(a >= b for a, b in zip(speeds, speeds[1:], strict=False))

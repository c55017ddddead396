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

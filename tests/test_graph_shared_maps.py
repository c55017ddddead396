"""Property tests over every shared map (map_server maps and the ipa office maps)."""

import numpy as np
import pytest

from robot_app.errors import PlanningError
from robot_app.planning.route import route
from tests.conftest import (
    SKIP_SHARED,
    cached_nav,
    shared_ipa_images,
    shared_map_yamls,
    shared_params,
)
from tests.test_graph_synthetic import check_invariants
from tests.test_route import assert_clear

MAPS = shared_map_yamls() + shared_ipa_images()


def _id(p):
    return p.stem if p.suffix == ".png" else p.parent.name


@pytest.mark.parametrize("path", shared_params(MAPS), ids=_id)
def test_graph_invariants_and_routes_match_grid_connectivity(path):
    nav = cached_nav(str(path))
    lab = check_invariants(nav)
    reach = np.argwhere(nav.reachable)
    rng = np.random.default_rng(7)
    g = nav.grid
    for _ in range(25):
        a, b = reach[rng.integers(len(reach), size=2)]
        s = tuple(float(v) for v in g.cell_to_world(*a))
        t = tuple(float(v) for v in g.cell_to_world(*b))
        same = lab[tuple(a)] == lab[tuple(b)]
        if same:
            r = route(nav, s, t)
            assert_clear(nav, r.polyline, step_m=g.resolution / 3)
            assert r.time_s >= np.hypot(*(np.subtract(t, s))) / nav.params.v_max_m_s - 1e-6
        else:
            with pytest.raises(PlanningError, match="not reachable"):
                route(nav, s, t)


@pytest.mark.parametrize("path", shared_params(MAPS), ids=_id)
def test_descending_mp_reaches_the_own_node(path):
    nav = cached_nav(str(path))
    reach = np.argwhere(nav.reachable)
    rng = np.random.default_rng(3)
    mp = nav.regions.potential
    for r, c in reach[rng.integers(len(reach), size=40)]:
        cells = nav.regions.descend(r, c)
        node = nav.regions.region[r, c]
        assert tuple(cells[-1]) == nav.graph.nodes[node]["cell"]
        assert np.all(nav.reachable[cells[:, 0], cells[:, 1]])
        assert np.all(np.abs(np.diff(cells, axis=0)).max(axis=1, initial=1) <= 1)
        assert np.all(np.diff(mp[cells[:, 0], cells[:, 1]]) < 0)
        assert np.all(nav.regions.region[cells[:, 0], cells[:, 1]] == node)


def test_the_shared_maps_are_all_covered():
    if not MAPS:
        pytest.skip(SKIP_SHARED)
    assert len(MAPS) == 8 + 28

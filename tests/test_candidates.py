"""Candidate objects from occupancy grids (SPEC section 11)."""

import numpy as np
import pytest
from scipy import ndimage

from robot_app.planning.candidates import find_candidates
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import load_bare_image
from tests.conftest import fill_m, grid_of, room_grid, shared_path


def office():
    state = room_grid(8.0, 6.0)
    fill_m(state, 2.0, 2.0, 2.4, 2.4, CellState.OCCUPIED)        # a stool, 0.4 m
    fill_m(state, 5.0, 1.0, 5.05, 1.05, CellState.OCCUPIED)      # a speck, 5 cm
    fill_m(state, 3.0, 4.0, 4.6, 4.8, CellState.OCCUPIED)        # a table, 1.6 x 0.8 m
    fill_m(state, 6.5, 3.0, 6.6, 5.9, CellState.OCCUPIED)        # a thin partition
    yy, xx = np.mgrid[0:120, 0:160]
    state[(xx - 30) ** 2 + (yy - 30) ** 2 <= 3 ** 2] = CellState.OCCUPIED   # a round bin
    return grid_of(state)


def test_only_object_sized_regions_are_candidates():
    cands = find_candidates(office())
    assert len(cands) == 2
    stool = min(cands, key=lambda c: abs(c.centre[0] - 2.2))
    assert stool.centre == pytest.approx((2.2, 2.2), abs=1e-9)
    assert stool.size_m == pytest.approx((0.4, 0.4))
    x0, y0 = stool.footprint.min(axis=0)
    x1, y1 = stool.footprint.max(axis=0)
    assert (x0, y0, x1, y1) == pytest.approx((2.0, 2.0, 2.4, 2.4))
    (bin_,) = [c for c in cands if c is not stool]
    assert 0.3 <= bin_.size_m[0] <= 0.4


def test_limits_are_configurable():
    assert len(find_candidates(office(), 0.04, 0.7)) == 3      # the speck too
    assert len(find_candidates(office(), 0.1, 2.0)) == 3       # the table too


def _added_blobs(name):
    plain = load_bare_image(shared_path("segmentation_maps", f"{name}.png"))
    variant = load_bare_image(shared_path("segmentation_maps", f"{name}_furnitures.png"))
    added = (variant.state == CellState.OCCUPIED) & (plain.state != CellState.OCCUPIED)
    labels, n = ndimage.label(added, structure=np.ones((3, 3)))
    return variant, plain, labels, n


@pytest.mark.parametrize("name", ["lab_ipa", "Freiburg52_scan", "office_a"])
def test_furniture_maps_bins_are_candidates_walls_are_not(name):
    variant, plain, labels, n = _added_blobs(name)
    cands = find_candidates(variant)
    assert cands
    walls = plain.state == CellState.OCCUPIED
    for c in cands:
        r, col = (int(v) for v in variant.world_to_cell(*c.centre))
        # no candidate is a piece of the building itself
        near = walls[max(r - 1, 0):r + 2, max(col - 1, 0):col + 2]
        assert not near.all()
        assert 0.1 <= c.size_m[0] <= c.size_m[1] <= 0.7
    # added round objects of bin size (3x3 px and up, square bounding box) are found
    found = 0
    total = 0
    for sl in ndimage.find_objects(labels):
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if 3 <= h <= 12 and abs(h - w) <= 1:
            r, col = (sl[0].start + sl[0].stop) // 2, (sl[1].start + sl[1].stop) // 2
            x, y = variant.cell_to_world(r, col)
            total += 1
            found += any(np.hypot(c.centre[0] - x, c.centre[1] - y) < 0.3 for c in cands)
    assert total > 5 and found / total > 0.8


def test_trashbin_markers_are_single_cells_found_with_a_smaller_minimum():
    """In the _trashbins maps each bin is a one-pixel marker (5 cm), below the default
    0.1 m minimum; with the limit at 0.05 m every marker is a candidate."""
    plain = load_bare_image(shared_path("segmentation_maps", "lab_ipa.png"))
    bins = load_bare_image(shared_path("segmentation_maps", "lab_ipa_trashbins.png"))
    markers = np.argwhere((bins.state == CellState.OCCUPIED) &
                          (plain.state != CellState.OCCUPIED))
    cands = find_candidates(bins, 0.05, 0.7)
    for r, c in markers:
        x, y = bins.cell_to_world(r, c)
        assert any(np.hypot(k.centre[0] - x, k.centre[1] - y) < 0.1 for k in cands)


@pytest.mark.parametrize("name", ["lab_ipa_furnitures", "Freiburg52_scan_furnitures"])
def test_pushes_on_real_furniture_maps_keep_eqn7_and_are_collision_free(name):
    from robot_app.haptic_tag import HapticTag
    from robot_app.planning.haptic_graph import Obstacle, build_haptic_graph
    from robot_app.planning.navgraph import GraphParams, build_nav_graph
    from robot_app.planning.push import _md_at, m_goal, prepare

    grid = load_bare_image(shared_path("segmentation_maps", f"{name}.png"))
    nav = build_nav_graph(grid, GraphParams())
    prior = HapticTag(dynamic_friction_n=3.0, fixed=False, fall=False, explorations=1)
    obstacles = [Obstacle(f"c{k}", c.footprint, prior)
                 for k, c in enumerate(find_candidates(grid))]
    gh = build_haptic_graph(nav, obstacles)
    assert gh.manipulation, "some furniture should be worth pushing"
    for mn in gh.manipulation.values():
        pp = prepare(grid, mn.obstacle.polygon, nav.params.radius_m)
        c, t = np.array(pp.centre), np.array(mn.push.target)
        assert m_goal(pp, t)
        # clearance as the map can know it: to one cell (points on cell boundaries may
        # be read from either neighbour)
        res = grid.resolution
        sweep = c + np.linspace(0, 1, 40)[:, None] * (t - c)
        assert np.all(_md_at(pp, sweep) > pp.r_obj - res)
        behind = sweep - (pp.r_obj + pp.r_rob) * np.array(mn.push.direction)
        assert np.all(_md_at(pp, behind) > pp.r_rob - res)

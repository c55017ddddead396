"""md and mc exactly as SPEC section 8 steps 2-3."""

import math

import numpy as np
import pytest

from robot_app.planning.costmap import cost_map, distance_map
from robot_app.planning.grid import CellState


def test_distance_is_metres_to_the_nearest_occupied_cell():
    state = np.zeros((41, 41), dtype=np.uint8)
    state[20, 20] = CellState.OCCUPIED
    md = distance_map(state, 0.05)
    assert md[20, 20] == 0
    assert math.isclose(md[20, 30], 0.5, rel_tol=1e-6)
    assert math.isclose(md[23, 24], 0.25, rel_tol=1e-6)   # 3-4-5 triangle
    assert np.all(np.isinf(distance_map(np.zeros((3, 3), np.uint8), 0.05)))


def test_unknown_cells_do_not_count_as_obstacles_for_md():
    state = np.zeros((5, 50), dtype=np.uint8)
    state[:, 0] = CellState.OCCUPIED
    state[:, 10] = CellState.UNKNOWN
    md = distance_map(state, 0.1)
    assert math.isclose(md[2, 20], 2.0, rel_tol=1e-6)


def test_cost_map_formula():
    r, vmin, vmax = 0.2, 0.05, 0.4
    md = np.array([[0.0, 0.19999, 0.2, 0.3, 0.4, 0.5, 0.6, 5.0]])
    state = np.zeros(md.shape, dtype=np.uint8)
    mc = cost_map(md, state, r, vmin, vmax)
    slow, fast = 1 / vmin, 1 / vmax
    expected = [math.inf, math.inf, slow, slow + 0.25 * (fast - slow),
                slow + 0.5 * (fast - slow), slow + 0.75 * (fast - slow), fast, fast]
    assert mc[0].tolist() == pytest.approx(expected)


def test_unknown_and_occupied_cells_are_infinite():
    md = np.full((1, 3), 10.0)
    state = np.array([[CellState.FREE, CellState.UNKNOWN, CellState.OCCUPIED]], np.uint8)
    mc = cost_map(md, state, 0.18, 0.05, 0.3)
    assert mc[0, 0] == pytest.approx(1 / 0.3) and np.isinf(mc[0, 1:]).all()


def test_bad_speeds_are_refused():
    with pytest.raises(ValueError, match="v_min <= v_max"):
        cost_map(np.ones((1, 1)), np.zeros((1, 1), np.uint8), 0.18, 0.5, 0.3)

"""World <-> cell conversion honours origin x, y and yaw."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_app.planning.grid import OccupancyGrid
from robot_app.planning.mapio import load_map
from tests.conftest import shared_path


def grid(h=10, w=20, res=0.1, origin=(0.0, 0.0, 0.0)):
    return OccupancyGrid(np.zeros((h, w), dtype=np.int8), res, origin)


def test_lower_left_cell_centre_without_yaw():
    g = grid(origin=(2.0, -1.0, 0.0))
    x, y = g.cell_to_world(9, 0)        # bottom row of the image, first column
    assert math.isclose(x, 2.05) and math.isclose(y, -0.95)
    x, y = g.cell_to_world(0, 19)       # top-right cell
    assert math.isclose(x, 2.0 + 1.95) and math.isclose(y, -1.0 + 0.95)
    assert tuple(map(int, g.world_to_cell(2.01, -0.99))) == (9, 0)


def test_yaw_rotates_about_the_origin():
    g = grid(origin=(1.0, 1.0, math.pi / 2))
    # local (+x along the image row) points to world +y
    x, y = g.cell_to_world(9, 4)        # local centre (0.45, 0.05)
    assert math.isclose(x, 1.0 - 0.05, abs_tol=1e-12) and math.isclose(y, 1.45)
    assert tuple(map(int, g.world_to_cell(x, y))) == (9, 4)


@settings(max_examples=200, deadline=None)
@given(row=st.integers(0, 49), col=st.integers(0, 79), res=st.floats(0.01, 1.0),
       ox=st.floats(-100, 100), oy=st.floats(-100, 100), yaw=st.floats(-math.pi, math.pi))
def test_cell_world_round_trip(row, col, res, ox, oy, yaw):
    g = grid(50, 80, res, (ox, oy, yaw))
    x, y = g.cell_to_world(row, col)
    r, c = g.world_to_cell(x, y)
    assert (int(r), int(c)) == (row, col)


def test_outside_points_are_not_contained_and_extent_bounds_the_map():
    g = grid(origin=(0.0, 0.0, 0.3))
    r, c = g.world_to_cell(-5.0, -5.0)
    assert not g.contains(r, c)
    x0, y0, x1, y1 = g.extent()
    xs, ys = g.cell_to_world(*np.meshgrid(np.arange(10), np.arange(20), indexing="ij"))
    assert xs.min() > x0 and xs.max() < x1 and ys.min() > y0 and ys.max() < y1


def test_stata_basement_yaw():
    g = load_map(shared_path("maps", "mit_stata_basement", "stata_basement.yaml"))
    x, y = g.cell_to_world(g.height - 1, 0)
    c, s = math.cos(3.14), math.sin(3.14)
    half = 0.5 * 0.0504
    assert math.isclose(x, 25.9 + c * half - s * half)
    assert math.isclose(y, 48.5 + s * half + c * half)


@settings(max_examples=50, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), r0=st.integers(0, 20), c0=st.integers(0, 30),
       row=st.integers(0, 19), col=st.integers(0, 29))
def test_a_crop_keeps_world_coordinates(yaw, r0, c0, row, col):
    g = grid(50, 80, 0.05, (1.5, -2.0, yaw))
    sub = g.crop(r0, r0 + 20, c0, c0 + 30)
    assert np.allclose(sub.cell_to_world(row, col), g.cell_to_world(r0 + row, c0 + col))


def test_points_far_off_or_not_finite_fall_outside_without_warnings():
    import warnings

    from robot_app.planning.grid import CellState, OccupancyGrid
    g = OccupancyGrid.from_state(np.full((10, 20), CellState.FREE, dtype=np.int8), 0.05,
                                 (1.0, 2.0, 0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows, cols = g.world_to_cell(np.array([1e308, -1e308, np.nan, np.inf, 1.2]),
                                     np.array([1e308, 5.0, 1.0, 0.0, 2.1]))
    inside = g.contains(rows, cols)
    assert inside.tolist() == [False, False, False, False, True]

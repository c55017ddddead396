"""Push planning: contact, straight push, target by Eqn. 7."""

import numpy as np

from robot_app.planning.grid import CellState
from robot_app.planning.push import blocked_subpaths, m_goal, plan_push, prepare
from tests.conftest import fill_m, grid_of, room_grid

R = 0.18


def square(cx, cy, half=0.15):
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half],
                     [cx - half, cy + half]])


def test_eqn7_one_wall_is_fine_two_obstacles_are_not():
    state = room_grid(6.0, 4.0)
    fill_m(state, 3.0, 0.0, 3.1, 1.5, CellState.OCCUPIED)      # a door frame: two posts
    fill_m(state, 3.0, 2.4, 3.1, 4.0, CellState.OCCUPIED)      # with a 0.9 m gap between
    g = grid_of(state)
    pp = prepare(g, square(1.5, 2.0), R)
    assert blocked_subpaths(pp, np.array([1.5, 2.0])) == 0       # open floor
    assert m_goal(pp, np.array([0.5, 2.0]))                      # against the left wall
    assert blocked_subpaths(pp, np.array([0.5, 2.0])) == 1
    assert not m_goal(pp, np.array([3.05, 1.95]))                # in the doorway
    assert not m_goal(pp, np.array([0.05, 2.0]))                 # into the wall


def test_push_clears_the_passage_and_never_into_the_doorway():
    # a 1 m corridor ending in a doorway; the box sits in the corridor before the door
    state = room_grid(6.0, 3.0)
    fill_m(state, 0.0, 0.0, 3.5, 1.0, CellState.OCCUPIED)
    fill_m(state, 0.0, 2.0, 3.5, 3.0, CellState.OCCUPIED)
    fill_m(state, 3.5, 0.0, 3.6, 1.05, CellState.OCCUPIED)
    g = grid_of(state)
    pp = prepare(g, square(3.0, 1.5), R)
    plan = plan_push(pp, r_mani=2.0)
    assert not isinstance(plan, str), plan
    target = np.array(plan.target)
    assert m_goal(pp, target)
    assert np.hypot(*(target - np.array([3.0, 1.5]))) >= pp.r_obj + R
    # contact behind the object on the push line through its centre
    d = np.array(plan.direction)
    assert np.allclose(np.array(plan.contact) + (pp.r_obj + R) * d, [3.0, 1.5], atol=1e-9)


def test_no_push_says_why():
    state = room_grid(2.0, 2.0)
    g = grid_of(state)
    pp = prepare(g, square(1.0, 1.0, half=0.5), R)                # fills the room
    plan = plan_push(pp, r_mani=1.0)
    assert isinstance(plan, str) and "no free contact point" in plan
    pp2 = prepare(grid_of(room_grid(4.0, 4.0)), square(2.0, 2.0), R)
    assert "no reachable one" in plan_push(pp2, 1.0, reachable=lambda x, y: False)


def test_the_push_line_is_checked_for_collisions():
    state = room_grid(6.0, 6.0)
    fill_m(state, 3.0, 0.0, 3.2, 6.0, CellState.OCCUPIED)         # a wall right of the box
    g = grid_of(state)
    pp = prepare(g, square(2.6, 3.0), R)
    plan = plan_push(pp, r_mani=3.0)
    assert not isinstance(plan, str)
    assert plan.target[0] < 3.0                                    # never through the wall
    path = np.linspace(plan.target, [2.6, 3.0], 50)
    rows, cols = g.world_to_cell(path[:, 0], path[:, 1])
    assert np.all(pp.md[rows, cols] > pp.r_obj)


def test_further_targets_follow_each_directions_first_and_are_all_valid():
    from robot_app.planning.push import FURTHER_STEP_M, opens, plan_pushes
    state = room_grid(6.0, 4.0)
    g = grid_of(state)
    pp = prepare(g, square(3.0, 2.0), R)
    first = plan_pushes(pp, r_mani=1.5)
    every = plan_pushes(pp, r_mani=1.5, further=True)
    assert not isinstance(first, str) and not isinstance(every, str)
    # the first per direction come first, in the same order; further ones after them
    assert every[:len(first)] == first and len(every) > 2 * len(first)
    by_dir: dict = {}
    for p in every:
        by_dir.setdefault(p.direction, []).append(p.push_length_m)
        t = np.array(p.target)
        assert m_goal(pp, t) and opens(pp, t)
        assert p.push_length_m <= 1.5 + 1e-9
    for lengths in by_dir.values():
        gaps = np.diff(sorted(lengths))
        assert (gaps >= FURTHER_STEP_M - pp.grid.resolution).all()

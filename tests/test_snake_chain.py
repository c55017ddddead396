"""The outer snake chosen whole (dynamic programming along the rod): an isolated jump
does not pay, a contact's flank does, and the last frame's snake holds a point between
two equal edges."""

import numpy as np
import pytest

from robot_app.perception.snake import _chain_min, _chain_walk

K, J = 40, 120
T_PX = np.arange(J, dtype=float)
M_PER_PX = np.full(K, 2e-4)             # 0.2 mm a sample


def _edges(at: np.ndarray, strength: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Edge strength with one peak per line at ``at`` and the matching cost (-1 there)."""
    g = np.full((K, J), 0.05)
    cost = np.zeros((K, J))
    for i, j in enumerate(at):
        g[i, j - 2:j + 3] = strength * np.array([0.3, 0.7, 1.0, 0.7, 0.3])
        cost[i, j] = -strength
    return g, cost


def test_an_isolated_jump_does_not_pay():
    at = np.full(K, 80)
    g, cost = _edges(at)
    # point 20 sees a second, stronger edge 10 mm inside the foam (a pore, a glint)
    g[20, 28:33] = [0.6, 1.4, 2.0, 1.4, 0.6]
    cost[20, 30] = -2.0
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)
    assert np.all(j == 80)
    # the same stronger edge on a stretch of 12 points is a contact: followed
    for i in range(14, 26):
        g[i, 28:33] = [0.6, 1.4, 2.0, 1.4, 0.6]
        cost[i, 30] = -2.0
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)
    assert np.all(j[14:26] == 30) and j[0] == 80 and j[-1] == 80


def test_a_contacts_flank_is_followed():
    # a dent 8 mm deep with flanks 2-4 mm a point
    depth_px = np.clip(40 - 12 * np.abs(np.arange(K) - 20), 0, 40).astype(int)
    at = 80 - depth_px
    g, cost = _edges(at)
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)
    assert np.array_equal(j, at)


def test_unseen_points_follow_their_neighbours():
    at = np.full(K, 70)
    g, cost = _edges(at)
    cost[:6] = 0.0                      # off the image: no say
    g[:6] = 0.05
    g[:6, 40] = 0.5                     # some peaks to stand on
    g[:6, 69:72] = [0.2, 0.3, 0.2]
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)
    assert np.all(j[:6] == 70)


def test_a_seen_point_is_not_pulled_by_an_unseen_neighbour():
    at = np.full(K, 70)
    g, cost = _edges(at)
    # the first seen point (6) has a weak edge where it is, and a slightly better
    # one where the unseen points' only edges lie (their lines leave the image)
    cost[6, 70] = -0.2
    g[6, 30:33] = [0.4, 0.5, 0.4]
    cost[6, 31] = -0.3
    cost[:6] = 0.0
    g[:6] = 0.05
    g[:6, 29:34] = [0.2, 0.4, 0.5, 0.4, 0.2]
    linked = np.ones(K - 1, bool)
    linked[:6] = False
    # with the unseen points linked, the cheap steps to them drag point 6 away from
    # its neighbours 7, 8, ...; unlinked, it keeps to them
    assert _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)[6] != 70
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5, linked=linked)
    assert j[6] == 70


def test_a_dear_edge_is_still_a_state_when_ripples_are_cheaper():
    at = np.full(K, 80)
    g, cost = _edges(at)
    # point 20's edge is faint and dear (beside a contact, on a foam of the floor's
    # gray); its long line has more noise ripples than the chain keeps states, all
    # cheaper than that edge
    g[20, 78:83] = 0.2 * np.array([0.3, 0.7, 1.0, 0.7, 0.3])
    cost[20, 80] = 0.4
    for r in range(5, 65, 4):
        g[20, r] = 0.08
        cost[20, r] = 0.18
    ripple = g < 0.15
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5)
    assert j[20] != 80                  # the edge was not among the states
    j = _chain_min(cost, g, T_PX, M_PER_PX, 250.0, 1.5, ripple=ripple)
    assert np.all(j == 80)


def _least_path(first: np.ndarray, step: np.ndarray) -> tuple[float, list[int]]:
    """The textbook chain: a forward pass point by point, then the walk back."""
    acc, back = [first], []
    for s in step:
        tot = acc[-1][:, None] + s
        back.append(tot.argmin(axis=0))
        acc.append(tot.min(axis=0))
    path = [int(acc[-1].argmin())]
    for b in reversed(back):
        path.append(int(b[path[-1]]))
    return float(acc[-1].min()), path[::-1]


def _path_cost(first: np.ndarray, step: np.ndarray, path: list[int]) -> float:
    return float(first[path[0]] + sum(step[i, path[i], path[i + 1]]
                                       for i in range(len(step))))


@pytest.mark.parametrize("k", [1, 2, 3, 4, 7, 40, 83])
def test_the_chain_solved_from_both_ends_is_the_least_one(k):
    rng = np.random.default_rng(k)
    for m in (1, 3, 12):
        for trial in range(20):
            first = rng.normal(size=m)
            step = rng.uniform(0.0, 2.0, size=(k - 1, m, m))
            capped = trial % 2 == 1
            if capped:                  # as the snake's steps are: many equal entries
                step = np.minimum(step, rng.uniform(0.5, 2.0))
            best, ref = _least_path(first, step)
            got = _chain_walk(first, step)
            assert len(got) == k
            assert _path_cost(first, step, got) == pytest.approx(best, abs=1e-12)
            if not capped:              # no two paths cost the same: the same path
                assert got == ref


def test_a_chain_of_ties_takes_the_first_state():
    # unseen points: no cost and free steps, every state alike
    first, step = np.zeros(5), np.zeros((9, 5, 5))
    assert _chain_walk(first, step) == [0] * 10

"""The planner built and queried a slice at a time, as the robot's loop runs it: the same
graphs and plans as built at once, the push plans kept across rebuilds, and the world
after a push built ahead without touching the planner in use."""

import numpy as np
import pytest

from robot_app.haptic_tag import HapticTag
from robot_app.planning.haptic_graph import Obstacle
from robot_app.planning.navgraph import GraphParams
from robot_app.planning.planner import Planner
from robot_app.planning.steps import Sliced, run_steps
from tests.conftest import grid_of, room_grid
from tests.test_planner import GOAL, MOVABLE, START, STOOL, corridor_map

CRATE = STOOL + [3.0, -1.5]


def make(tag=MOVABLE, crate_tag=MOVABLE):
    return Planner(corridor_map(), [Obstacle("stool", STOOL, tag),
                                    Obstacle("crate", CRATE, crate_tag)], GraphParams())


class Summary(tuple):
    """What G_H and the benefits came to; equal when the structure is the same and every
    number agrees to 1e-6 relative (two builds of the same graphs may differ in the last
    bits: numpy's sums depend on how their arrays happen to be aligned in memory)."""

    @staticmethod
    def _flat(x, numbers: list[float]) -> object:
        if isinstance(x, (int, float, np.floating, np.integer)) and not isinstance(x, bool):
            numbers.append(float(x))
            return "#"
        if isinstance(x, (tuple, list)):
            return tuple(Summary._flat(v, numbers) for v in x)
        if hasattr(x, "__dataclass_fields__"):
            return (type(x).__name__, Summary._flat(
                [getattr(x, f) for f in x.__dataclass_fields__], numbers))
        return x

    def __eq__(self, other) -> bool:
        a, b = [], []
        if self._flat(tuple(self), a) != self._flat(tuple(other), b):
            return False
        return np.allclose(a, b, rtol=1e-6, atol=1e-9, equal_nan=True)

    __hash__ = tuple.__hash__


def summary(p: Planner) -> Summary:
    gh = p.haptic_graph
    return Summary((sorted((k, sorted(m.neighbours.items()), m.benefit_s, m.push)
                           for k, m in gh.manipulation.items()),
                    sorted(gh.skipped.items()), sorted(p.benefits().items())))


def test_warm_steps_build_what_warm_builds_a_budget_at_a_time():
    at_once = make().warm()
    sliced = make()
    calls = 0
    while not sliced.warm_step(5.0):
        calls += 1
        assert calls < 10_000
    assert calls > 20                      # spread over many ticks, not one
    assert sliced.ready("nav") and sliced.ready("haptic") and sliced.ready("prior")
    assert summary(sliced) == summary(at_once)
    assert sliced.sync_builds == 0         # no query had to build anything
    assert sliced.builds == at_once.builds
    assert sliced.warm_step() is True      # nothing left: no work
    plan_a, plan_b = at_once.plan(START, GOAL), sliced.plan(START, GOAL)
    assert plan_a == plan_b and plan_b.pushes == 1


def test_a_query_on_a_cold_planner_builds_at_once_and_says_so():
    p = make()
    assert not p.ready("nav")
    p.plan(START, GOAL, mode="visual")
    assert p.sync_builds == 1 and p.ready("nav") and not p.ready("haptic")
    p.plan(START, GOAL)
    assert p.sync_builds == 2 and p.ready("haptic")
    p.plan(START, GOAL)
    assert p.sync_builds == 2


def test_a_change_under_way_drops_the_build_and_starts_from_the_new_state():
    p = make()
    for _ in range(40):
        p.warm_step(5.0)
    assert p.ready("nav") and not p.ready("haptic")
    fixed = HapticTag(static_friction_n=30.0, fixed=True, explorations=1)
    p.update_tags([Obstacle("stool", STOOL, fixed)])
    while not p.warm_step(5.0):
        pass
    assert "stool" not in p.haptic_graph.manipulation
    assert p.plan(START, GOAL).pushes == 0
    assert summary(p) == summary(make(tag=fixed).warm())


def test_a_query_in_slices_gives_the_plan_a_query_at_once_gives():
    p = make().warm()
    for mode in ("visual", "haptic"):
        q = Sliced(p.plan_steps(START, GOAL, mode))
        ticks = 0
        while not q.step(3.0):
            ticks += 1
        assert q.result == p.plan(START, GOAL, mode)
        if mode == "haptic":
            assert ticks >= 3 and q.units > 3.0
    from robot_app.planning.route import Unreachable
    q = Sliced(p.plan_steps(START, (100.0, 100.0)))
    with pytest.raises(Unreachable):
        q.step(100.0)


def test_push_plans_are_kept_across_tag_changes_and_changes_elsewhere():
    p = make().warm()
    misses, hits = p.push_cache.misses, p.push_cache.hits
    assert misses >= 2
    p.update_tags([Obstacle("stool", STOOL, HapticTag(static_friction_n=3.0,
                                                      dynamic_friction_n=2.5,
                                                      fixed=False, explorations=2))])
    p.warm()
    assert p.push_cache.misses == misses   # a new tag: the same push plans
    assert p.push_cache.hits > hits          # looked up, and found
    assert p.builds["haptic"] == 2


def test_the_world_after_a_push_is_built_ahead_and_the_planner_in_use_is_untouched():
    p = make().warm()
    before = summary(p)
    target = STOOL - STOOL.mean(axis=0) + p.plan(START, GOAL).push_steps[0].target_xy
    after = p.after_moving("stool", target)
    assert summary(p) == before and p.ready("prior")      # unchanged, still built
    assert not after.ready("nav")
    while not after.warm_step(8.0):
        pass
    same = make().warm()
    same.moved("stool", target)
    same.hold("stool")
    assert summary(after) == summary(same)
    assert np.array_equal(after.grid.state, same.grid.state)
    assert after.plan(START, GOAL) == same.plan(START, GOAL)
    assert after.push_cache is p.push_cache


def test_a_failed_build_is_raised_once_and_then_by_every_query_until_a_change(monkeypatch):
    import robot_app.planning.planner as planner_mod
    p = Planner(grid_of(room_grid(3.0, 3.0)), [], GraphParams())
    calls = {"n": 0}
    real = planner_mod.nav_graph_steps

    def broken(*a, **k):
        calls["n"] += 1
        raise ValueError("broken map")
        yield 0.0

    monkeypatch.setattr(planner_mod, "nav_graph_steps", broken)
    with pytest.raises(ValueError, match="broken map"):
        p.warm_step()
    assert p.ready("prior") and p.warm_step() is True      # not tried every tick
    with pytest.raises(ValueError, match="broken map"):
        p.plan((1.0, 1.0), (2.0, 2.0))
    assert calls["n"] == 1
    monkeypatch.setattr(planner_mod, "nav_graph_steps", real)
    p.update_map(grid_of(room_grid(3.0, 3.0)))              # a change: tried again
    assert p.warm_step(1e9) is True and p.nav is not None


def test_run_steps_returns_the_generators_result():
    def gen():
        yield 1.0
        yield 2.0
        return "done"
    assert run_steps(gen()) == "done"
    s = Sliced(gen())
    assert not s.step(0.5) and s.units == 1.0
    assert s.step(10.0) and s.result == "done" and s.units == 3.0


def test_a_failed_haptic_build_leaves_the_navigation_graph_usable(monkeypatch):
    """G_H failing to build raises for haptic queries, while visual plans and G, built
    before it, go on working."""
    import robot_app.planning.planner as planner_mod

    def broken(*a, **k):
        raise ValueError("broken object")
        yield 0.0

    monkeypatch.setattr(planner_mod, "haptic_graph_steps", broken)
    p = make()
    with pytest.raises(ValueError, match="broken object"):
        while not p.warm_step():
            pass
    assert p.nav is not None and p.ready("nav")
    assert p.plan(START, GOAL, "visual").time_s > 0
    with pytest.raises(ValueError, match="broken object"):
        p.plan(START, GOAL, "haptic")

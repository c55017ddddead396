"""The Planner: typed plans, Unreachable, graphs built once and reused, world changes."""

import dataclasses
import math

import cv2
import numpy as np
import pytest

import robot_app.planning.planner as planner_mod
from robot_app.errors import PlanningError
from robot_app.haptic_tag import HapticTag
from robot_app.planning.grid import CellState
from robot_app.planning.haptic_graph import Obstacle
from robot_app.planning.navgraph import GraphParams
from robot_app.planning.planner import NavigateStep, Plan, Planner, PushStep, Unreachable
from tests.conftest import fill_m, grid_of, room_grid

STOOL = np.array([[1.2, 2.8], [1.6, 2.8], [1.6, 3.2], [1.2, 3.2]])
MOVABLE = HapticTag(static_friction_n=8.1, dynamic_friction_n=7.5, deformability=0.08,
                    drift=0.03, fixed=False, fall=False, explorations=1)
START, GOAL = (1.4, 1.5), (1.4, 4.5)


def corridor_map(detour: bool = True):
    """Two rooms split by a wall at y = 3 m: a short passage at x 1.0-1.8 m (where the
    stool stands) and, with ``detour``, a far gap at x 6.9-7.9 m."""
    state = room_grid(8.0, 6.0)
    fill_m(state, 0.0, 2.95, 8.0, 3.05, CellState.OCCUPIED)
    fill_m(state, 1.0, 2.9, 1.8, 3.1, CellState.FREE)
    if detour:
        fill_m(state, 6.9, 2.9, 7.9, 3.1, CellState.FREE)
    return grid_of(state)


def make(tag=MOVABLE, detour=True, extra=()):
    return Planner(corridor_map(detour), [Obstacle("stool", STOOL, tag), *extra],
                   GraphParams())


@pytest.fixture
def counts(monkeypatch):
    """Count the graph builds the planner makes."""
    n = {"nav": 0, "haptic": 0}
    nav_build, gh_build = planner_mod.nav_graph_steps, planner_mod.haptic_graph_steps

    def nav(*a, **k):
        n["nav"] += 1
        return nav_build(*a, **k)

    def gh(*a, **k):
        n["haptic"] += 1
        return gh_build(*a, **k)

    monkeypatch.setattr(planner_mod, "nav_graph_steps", nav)
    monkeypatch.setattr(planner_mod, "haptic_graph_steps", gh)
    return n


def cell_state(p: Planner, xy):
    r, c = p.grid.world_to_cell(*xy)
    return p.grid.state[int(r), int(c)]


def outside(polygon, xy, margin=0.0) -> bool:
    d = cv2.pointPolygonTest(polygon.astype(np.float32), (float(xy[0]), float(xy[1])), True)
    return d < -margin


def test_the_haptic_plan_pushes_the_stool_the_visual_one_detours():
    p = make()
    h = p.plan(START, GOAL)
    v = p.plan(START, GOAL, mode="visual")
    assert isinstance(h, Plan) and (h.mode, h.objective, h.pushes) == ("haptic", "time", 1)
    assert [type(s) for s in h.steps] == [NavigateStep, PushStep, NavigateStep]
    assert (v.mode, v.pushes) == ("visual", 0) and [type(s) for s in v.steps] == [NavigateStep]
    assert h.time_s < v.time_s and h.length_m < v.length_m
    for plan in (h, v):
        assert plan.length_m > 0 and plan.time_s > 0
        assert plan.time_s == pytest.approx(sum(s.time_s for s in plan.steps))
        for s in plan.steps:
            assert s.time_s > 0
            if isinstance(s, NavigateStep):
                assert s.route_xy.ndim == 2 and s.route_xy.shape[1] == 2 and s.length_m > 0
                assert not s.route_xy.flags.writeable
    first, push, last = h.steps
    assert tuple(first.route_xy[0]) == START and tuple(last.route_xy[-1]) == GOAL
    assert tuple(first.route_xy[-1]) == pytest.approx(push.contact_xy)
    assert push.object_id == "stool" and push.expected_force_n == 7.5
    assert push.t_mani_s > 4.0 and push.push_length_m > 0
    start, end = push.push_line
    assert start == push.contact_xy
    assert math.dist(start, end) == pytest.approx(push.push_length_m)
    # the robot stands outside the stool, the stool's centre goes outside its old place
    assert outside(STOOL, push.contact_xy, margin=0.15)
    assert outside(STOOL, push.target_xy)
    with pytest.raises(dataclasses.FrozenInstanceError):
        push.object_id = "other"


def test_the_target_unblocks_the_corridor():
    p = make()
    detour = p.plan(START, GOAL, mode="visual")
    push = p.plan(START, GOAL).push_steps[0]
    p.moved("stool", STOOL + np.subtract(push.target_xy, STOOL.mean(axis=0)))
    through = p.plan(START, GOAL, mode="visual")
    assert through.length_m < 0.5 * detour.length_m    # the short passage is open
    assert p.plan(START, GOAL).pushes == 0


def test_to_json_is_the_documented_form():
    h = make().plan(START, GOAL)
    doc = h.to_json()
    assert set(doc) == {"length_m", "time_s", "steps"}
    assert [s["kind"] for s in doc["steps"]] == ["navigate", "push", "navigate"]
    assert set(doc["steps"][1]) == {"kind", "object", "contact", "target", "t_mani_s"}
    assert doc["length_m"] == round(h.length_m, 3)
    assert doc["steps"][0]["polyline"][0] == list(START)


def test_a_goal_inside_a_wall_is_unreachable():
    p = make()
    for mode in ("haptic", "visual"):
        with pytest.raises(Unreachable, match=r"goal \(4, 3\) is inside an obstacle") as e:
            p.plan(START, (4.0, 3.0), mode=mode)
        assert type(e.value) is Unreachable and isinstance(e.value, PlanningError)
        assert e.value.point == "goal"
    with pytest.raises(Unreachable, match="start .* outside the map") as e:
        p.plan((-1.0, 1.0), GOAL)
    assert e.value.point == "start"
    with pytest.raises(PlanningError, match="finite") as e:
        p.plan((math.nan, 1.0), GOAL)
    assert type(e.value) is PlanningError


@pytest.mark.parametrize("tag", [None, HapticTag(static_friction_n=15.3, fixed=True,
                                                 explorations=1)])
def test_a_disconnected_goal_is_unreachable(tag):
    p = make(tag=tag, detour=False)        # the stool is the only way, and it cannot move
    for mode in ("haptic", "visual"):
        with pytest.raises(Unreachable, match="not reachable from start") as e:
            p.plan(START, GOAL, mode=mode)
        assert type(e.value) is Unreachable and e.value.point is None


def test_a_blockade_only_a_push_opens():
    p = make(detour=False)
    with pytest.raises(Unreachable):
        p.plan(START, GOAL, mode="visual")
    for objective in ("time", "fewest_pushes", "most_reliable"):
        assert p.plan(START, GOAL, objective=objective).pushes == 1
    assert math.isinf(p.benefits()["stool"])
    p.failed_push("stool")
    with pytest.raises(Unreachable, match="no push of a movable object") as e:
        p.plan(START, GOAL)
    assert e.value.point is None


def test_graphs_are_built_once_and_reused(counts):
    p = make()
    assert counts == {"nav": 0, "haptic": 0}            # lazily
    p.plan(START, GOAL)
    p.plan(START, (6.0, 4.5))
    p.plan(START, GOAL, mode="visual")
    p.plan(START, GOAL, objective="fewest_pushes")
    p.benefits()
    p.exploration_order((1.0, 1.0), ["stool"])
    assert counts == {"nav": 1, "haptic": 1} and p.builds["nav"] == 1
    p.update_tags([Obstacle("stool", STOOL.copy(), MOVABLE)])     # same tag: nothing
    p.plan(START, GOAL)
    assert counts == {"nav": 1, "haptic": 1}
    p.update_tags([Obstacle("stool", STOOL, HapticTag(static_friction_n=15.3, fixed=True,
                                                      explorations=1))])
    assert p.plan(START, GOAL).pushes == 0                        # now fixed
    assert counts == {"nav": 1, "haptic": 2}                     # G kept, G_H rebuilt
    with pytest.raises(ValueError, match="footprint of 'stool' changed"):
        p.update_tags([Obstacle("stool", STOOL + 1.0, MOVABLE)])


def test_warm_builds_up_front(counts):
    p = make().warm()
    assert counts == {"nav": 1, "haptic": 1}
    p.plan(START, GOAL)
    assert counts == {"nav": 1, "haptic": 1}


def test_the_one_shot_plan_builds_each_graph_once(counts):
    from robot_app.planning.haptic_plan import plan
    doc, nav, gh = plan(corridor_map(), [Obstacle("stool", STOOL, MOVABLE)], START, GOAL,
                        GraphParams())
    assert counts == {"nav": 1, "haptic": 1}
    assert doc["haptic"]["time_s"] < doc["visual"]["time_s"] and "stool" in gh.manipulation


def test_after_a_failed_push_the_next_plan_does_not_push_it(counts):
    p = make()
    assert p.plan(START, GOAL).pushes == 1
    p.failed_push("stool")
    again = p.plan(START, GOAL)
    assert again.pushes == 0
    assert again.length_m == pytest.approx(p.plan(START, GOAL, mode="visual").length_m)
    assert p.failed == {"stool"} and counts == {"nav": 1, "haptic": 1}   # edited, not rebuilt
    p.update_tags([Obstacle("stool", STOOL, HapticTag(dynamic_friction_n=7.0, fixed=False,
                                                      explorations=2, failures=1))])
    assert p.plan(START, GOAL).pushes == 0               # still failed after a rebuild
    p.forget_failures()
    assert p.plan(START, GOAL).pushes == 1
    with pytest.raises(ValueError, match="no object 'chair'"):
        p.failed_push("chair")


def test_after_pushed_plans_pass_where_the_stool_stood(counts):
    p = make()
    first = p.plan(START, GOAL)
    p.pushed("stool")
    after = p.plan(START, GOAL)
    assert after.pushes == 0
    # no t_mani any more: the drive through where it stood, at most as long as the
    # drive to the contact and on
    assert after.time_s < first.time_s - 0.5 * first.push_steps[0].t_mani_s
    line = after.steps[0].route_xy
    assert np.hypot(*(line - STOOL.mean(axis=0)).T).min() < 0.1     # through its old place
    assert counts == {"nav": 1, "haptic": 1}
    with pytest.raises(ValueError, match="no manipulation node"):
        p.pushed("stool")


def test_moved_updates_the_map_and_rebuilds(counts):
    p = make()
    p.plan(START, GOAL)
    new = STOOL + [4.0, -1.5]                            # now in the lower room
    p.moved("stool", new)
    assert cell_state(p, new.mean(axis=0)) == CellState.OCCUPIED
    assert cell_state(p, STOOL.mean(axis=0)) == CellState.FREE
    assert np.allclose(p.obstacles[0].polygon, new) and p.obstacles[0].tag == MOVABLE
    assert counts == {"nav": 1, "haptic": 1}             # rebuilt on next use
    r = p.plan(START, GOAL)
    assert counts == {"nav": 2, "haptic": 2}
    assert r.pushes == 0 and r.length_m < 4.0            # straight through the passage
    with pytest.raises(ValueError, match="3 or more"):
        p.moved("stool", [[0, 0], [1, 1]])


def test_moved_frees_a_stool_drawn_in_the_map():
    grid = corridor_map()
    state = grid.state.copy()
    fill_m(state, 1.2, 2.8, 1.6, 3.2, CellState.OCCUPIED)
    p = Planner(grid_of(state), [Obstacle("stool", STOOL, MOVABLE)], GraphParams())
    p.moved("stool", STOOL + [4.0, -1.5])
    r, c = p.grid.world_to_cell(STOOL[:, 0], STOOL[:, 1])
    # no cell of the drawn stool is left (the drawing covers its polygon)
    rows = slice(int(r.min()) + 1, int(r.max()))
    cols = slice(int(c.min()) + 1, int(c.max()))
    assert not np.any(p.grid.state[rows, cols] == CellState.OCCUPIED)
    assert p.plan(START, GOAL, mode="visual").length_m < 4.0


def test_fewest_pushes_prefers_the_detour():
    p = make()
    assert p.plan(START, GOAL, objective="time").pushes == 1
    fewest = p.plan(START, GOAL, objective="fewest_pushes")
    assert fewest.pushes == 0 and fewest.objective == "fewest_pushes"
    assert fewest.length_m == pytest.approx(p.plan(START, GOAL, mode="visual").length_m)
    risky = HapticTag(dynamic_friction_n=7.5, fixed=False, explorations=4, failures=3)
    p.update_tags([Obstacle("stool", STOOL, risky)])
    assert p.plan(START, GOAL, objective="most_reliable").pushes == 0
    with pytest.raises(ValueError, match="objective 'fun'"):
        p.plan(START, GOAL, objective="fun")
    with pytest.raises(ValueError, match="mode 'fly'"):
        p.plan(START, GOAL, mode="fly")


def test_benefits_and_exploration_order_from_the_cached_graphs():
    crate = Obstacle("crate", STOOL + [3.0, -1.5])        # unexplored, in the open floor
    p = make(tag=None, extra=(crate,))                     # the stool unexplored too
    b = p.benefits()
    assert b["stool"] > 5.0 and b["crate"] == 0.0          # a prior: worth probing
    assert p.plan(START, GOAL).pushes == 0                 # but never pushed unexplored
    assert p.builds == {"nav": 1, "haptic": 1, "prior": 1}
    assert p.exploration_order((4.0, 1.5)) == ["stool", "crate"]
    assert p.builds == {"nav": 1, "haptic": 1, "prior": 1}
    p.update_tags([Obstacle("stool", STOOL, MOVABLE)])     # probed: the prior changes
    b = p.benefits()
    assert b["stool"] > 5.0 and p.plan(START, GOAL).pushes == 1
    assert p.builds == {"nav": 1, "haptic": 2, "prior": 2}


def test_the_push_chosen_is_the_quickest_of_all_lengths_and_sides():
    """Every valid push (each side, each length) is scored: the drive to its contact,
    t_mani, the drive on round the object where it leaves it. The plan takes the best;
    with further targets on offer it is never worse than the first-per-side ones."""
    from robot_app.planning.haptic_graph import t_mani
    from robot_app.planning.planner import _push_from, route
    from robot_app.planning.steps import run_steps
    p = make()
    gh = p.haptic_graph
    mn = gh.manipulation["stool"]
    gp, mp = gh.nav.params, p.mp
    assert len({q.direction for q in mn.pushes}) < len(mn.pushes)   # longer ones offered
    poly = mn.obstacle.polygon
    centre = poly.mean(axis=0)

    def total(q) -> float:
        try:
            t = route(gh.nav, START, q.contact).time_s
        except Unreachable:
            return math.inf
        end = np.asarray(q.contact) + (q.push_length_m - 0.1) * np.asarray(q.direction)
        on = mn.reach.cost_with_object_at(poly - centre + q.target, tuple(end), GOAL,
                                          gp.radius_m, gp.v_min_m_s, gp.v_max_m_s)
        return t + t_mani(mn.obstacle.tag, q.push_length_m, gp.v_max_m_s, mp) + on

    chosen = run_steps(_push_from(gh.nav, mn, START, GOAL, gp.v_max_m_s, mp))
    best = min(total(q) for q in mn.pushes)
    assert total(chosen) == pytest.approx(best)
    firsts = {}
    for q in mn.pushes:
        firsts.setdefault(q.direction, q)
    assert total(chosen) <= min(total(q) for q in firsts.values()) + 1e-9


def test_on_the_way_to_a_push_the_object_to_push_does_not_slow_the_robot():
    from behaviors.navigate import Follow, NavGoal, Navigation
    from drivers.interfaces import Pose2D
    p = make()
    plan = p.plan(START, GOAL)
    nav = Navigation(NavGoal(*GOAL), plan=plan, step=0)
    follow = Follow.__new__(Follow)
    push = plan.push_steps[0]
    # just short of the contact: beside the stool, which the map alone would crawl past
    u = np.subtract(push.push_line[1], push.push_line[0]) / push.push_length_m
    near = np.asarray(push.contact_xy) - 0.05 * u
    pose = Pose2D(float(near[0]), float(near[1]), 0.0)
    to_push = follow._speed_limit(p, nav, pose)
    nav.step = 2                                       # the leg after the push
    after = follow._speed_limit(p, nav, pose)
    assert to_push is not None and after is not None and to_push > 1.5 * after


def test_an_object_outside_the_map_is_refused_by_name():
    far = Obstacle("far", np.array([[1e6, 1e6], [1e6 + 0.3, 1e6], [1e6, 1e6 + 0.3]]),
                   MOVABLE)
    with pytest.raises(PlanningError, match=r"object 'far' at \(1e\+06, 1e\+06\) lies "
                                            r"outside the map"):
        Planner(corridor_map(), [far], GraphParams())
    bad = Obstacle("nan", np.array([[1.0, 1.0], [np.nan, 1.0], [1.0, 2.0]]), MOVABLE)
    with pytest.raises(PlanningError, match=r"object 'nan': its footprint must be"):
        Planner(corridor_map(), [bad], GraphParams())

"""Navigation in the robot's process on the simulator: GOTO plans on the current map
from the localised pose, follows the route, arrives; an obstacle that the map does not
have blocks the route, and the robot recovers and replans around it."""

import math
from pathlib import Path

from robot_app.process.run import Process
from robot_app.process.sim_setup import SimSetup
from tests.process_helpers import fake_config, run_until, send, sim_process, status

OFFICE = Path(__file__).resolve().parent.parent / "config" / "scenes" / "office.toml"


def _office(tmp_path, map_objects=None):
    return sim_process(tmp_path, OFFICE, map_objects)


def test_goto_visual_takes_the_long_way_round_and_arrives(tmp_path):
    proc, sim = _office(tmp_path)
    try:
        assert send(proc, "GOTO X=4.0 Y=2.4 MODE=visual").startswith("ok navigating")
        assert proc.robot.state.startswith("navigate")
        top = []
        assert run_until(proc, lambda: top.append(sim.world.robot_pose.y) or
                         proc.robot.state in ("idle", "fault"), 90.0)
        assert proc.robot.state == "idle", status(proc)["faults"]
        t = sim.world.robot_pose
        assert math.hypot(t.x - 4.0, t.y - 2.4) < 0.15
        assert max(top) > 4.0                      # through the gap at the top
        assert sim.world.objects["stool"].body.position.x == 3.0   # never touched
    finally:
        proc.close()


def test_goto_with_a_heading_turns_to_face_it_there(tmp_path):
    proc, sim = _office(tmp_path)
    try:
        reply = send(proc, "GOTO X=1.6 Y=2.0 A=-1.5 MODE=visual")
        assert reply.startswith("ok navigating to (1.6, 2), then facing -1.5 rad"), reply
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 60.0)
        assert proc.robot.state == "idle", status(proc)["faults"]
        t = sim.world.robot_pose
        assert math.hypot(t.x - 1.6, t.y - 2.0) < 0.15
        assert abs(math.remainder(t.theta + 1.5, 2 * math.pi)) < 0.1
        assert send(proc, "GOTO X=1.6 Y=2.0 A=9").startswith("!! GOTO: A=9")
    finally:
        proc.close()


def test_goto_refuses_without_a_map_and_outside_idle(tmp_path):
    cfg = fake_config(base={"driver": "sim"}, laser={"driver": "sim"})
    proc = Process(cfg, tmp_path / "state", sim=SimSetup(str(OFFICE), cfg), env={})
    proc.robot.start()
    try:
        run_until(proc, lambda: proc.robot.state == "idle", 5.0)
        assert send(proc, "GOTO X=1 Y=1").startswith("!! GOTO: no map")
        assert send(proc, "GOTO X=1 Y=1 MODE=fly").startswith("!! GOTO: MODE=fly: one of")
        send(proc, "STOP")
        assert send(proc, "GOTO X=1 Y=1").startswith("!! GOTO: not in state fault")
    finally:
        proc.close()


ROOM = """
walls = [[0.0, 0.0, 4.0, 0.0], [4.0, 0.0, 4.0, 3.0], [4.0, 3.0, 0.0, 3.0], [0.0, 3.0, 0.0, 0.0]]
[robot]
start = [0.5, 1.5, 0.0]
[[objects]]
id = "crate"
box = [0.4, 0.4]
pose = [2.0, 1.5, 0.0]
fixed = true
height_m = 0.4
colour = [60, 60, 60]
"""


def test_an_unknown_obstacle_blocks_the_route_and_the_robot_replans(tmp_path):
    """A room whose map lacks the crate in the middle: the straight route runs into it;
    the robot stops short, recovers, adds what its laser sees and drives round it."""
    proc, sim = sim_process(tmp_path, ROOM, lambda objs: [])
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        assert send(proc, "GOTO X=3.5 Y=1.5 MODE=visual").startswith("ok")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 120.0)
        text = "\n".join(lines)
        assert "recovery 1/" in text and text.count("// plan (visual") >= 2, text
        assert proc.robot.state == "idle", status(proc)["faults"]
        t = sim.world.robot_pose
        assert math.hypot(t.x - 3.5, t.y - 1.5) < 0.15
        assert sim.world.objects["crate"].body.position.x == 2.0
    finally:
        proc.close()


def test_the_dynamic_layer_takes_only_returns_the_map_does_not_explain():
    """A return on a mapped wall (within a cell, the laser's noise) leaves the map as it
    is, so the graphs are kept; one in open floor becomes an obstacle."""
    import numpy as np

    from behaviors.navigate import with_scan
    from drivers.interfaces import Pose2D
    from robot_app.planning.grid import CellState
    from tests.conftest import grid_of, room_grid

    grid = grid_of(room_grid(3.0, 3.0))          # walls 0.1 m thick all round
    pose = Pose2D(1.5, 1.5, 0.0)
    # straight ahead to the right-hand wall's face at x = 2.9 m, 3 cm short of it: noise
    wall = with_scan(grid, pose, np.array([1.37]), np.array([0.0]), 0.0)
    assert wall is grid
    # a box 0.5 m ahead in open floor
    box = with_scan(grid, pose, np.array([1.37, 0.5]), np.array([0.0, 0.0]), 0.0)
    assert box is not grid
    r, c = grid.world_to_cell(2.0, 1.5)
    assert box.state[int(r), int(c)] == CellState.OCCUPIED
    assert int((box.state != grid.state).sum()) == 1
    # beyond the dynamic range nothing is taken
    far = with_scan(grid, Pose2D(0.3, 1.5, 0.0), np.array([2.2]), np.array([0.0]), 0.0)
    assert far is grid


def test_the_planner_follows_the_store_keeping_its_graphs_for_a_new_tag(tmp_path):
    """A tag the store learns reaches the planner in use (G kept, G_H rebuilt); an object
    the store learns of, or an object stored on another map's ground, makes a planner of
    the objects on this map, which keeps the process's push plans."""
    from types import SimpleNamespace

    from behaviors.navigate import planner_for
    from robot_app.haptic_tag import HapticTag
    from robot_app.store import TagStore
    from tests.conftest import grid_of, room_grid

    grid = grid_of(room_grid(4.0, 3.0))
    store = TagStore(tmp_path / "tags.sqlite")
    ctx = SimpleNamespace(extra={"store": store}, current_map=grid, config=fake_config())
    box = [(1.8, 1.3), (2.2, 1.3), (2.2, 1.7), (1.8, 1.7)]
    store.add_object("box", box)
    store.add_object("far", [(40.0, 40.0), (40.4, 40.0), (40.4, 40.4), (40.0, 40.4)])
    first = planner_for(ctx)
    assert [o.id for o in first.obstacles] == ["box"] and first.obstacles[0].tag is None
    assert planner_for(ctx) is first
    first.warm()
    builds = dict(first.builds)
    store.record_exploration("box", HapticTag(static_friction_n=6.0, dynamic_friction_n=5.0),
                             t_s=0.0)
    assert planner_for(ctx) is first
    assert first.obstacles[0].tag.static_friction_n == 6.0
    first.warm()
    assert first.builds["nav"] == builds["nav"]
    assert first.builds["haptic"] == builds["haptic"] + 1
    store.add_object("bin", [(3.0, 0.5), (3.3, 0.5), (3.3, 0.8), (3.0, 0.8)])
    second = planner_for(ctx)
    assert second is not first
    assert sorted(o.id for o in second.obstacles) == ["bin", "box"]
    assert second.push_cache is first.push_cache
    assert planner_for(ctx) is second

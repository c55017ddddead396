"""Exploration in the robot's process on the simulated office: PROBE drives to an object's
probe start, probes it through the segmenter's phases, records the probe and stores the
tag; a restarted process does not probe a stored object again."""

import json
import math
from pathlib import Path

from robot_app.perception.probe import acquire_probe, read_probe
from tests.process_helpers import run_until, send, sim_process, status

OFFICE = Path(__file__).resolve().parent.parent / "config" / "scenes" / "office.toml"


def _office(tmp_path):
    return sim_process(tmp_path, OFFICE, camera_fps=20.0)


def test_probe_the_stool_stores_a_movable_tag_and_a_replayable_recording(tmp_path):
    proc, sim = _office(tmp_path)
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        reply = send(proc, "PROBE ID=nothing")
        assert reply.startswith("!! PROBE: no object nothing (objects: obj_")
        stool = next(i for i in reply.split("(objects: ")[1].rstrip(")").split(", ")
                     if i == "obj_3.0_2.4")
        assert send(proc, f"PROBE ID={stool}").startswith("ok exploring 1")
        seen = set()
        assert run_until(proc, lambda: seen.add(proc.robot.state) or
                         proc.robot.state in ("idle", "fault"), 120.0), lines
        assert proc.robot.state == "idle", (status(proc)["faults"], lines[-10:])
        for phase in ("explore.goto", "explore.probe.approach", "explore.probe.contact",
                      "explore.probe.stop", "explore.probe.retreat", "explore.record"):
            assert phase in seen, (phase, sorted(seen), "\n".join(lines[-12:]))
        tags = json.loads(send(proc, f"TAGS ID={stool}")[3:])
        tag = tags[0]["tag"]
        assert tag is not None and not tag["fixed"] and tag["dynamic_friction_n"] > 5.0
        print("stool tag:", tag)
        for writer in proc.robot.ctx.extra["writers"]:   # written in the background
            writer.close(timeout_s=60.0)
        folders = list(proc.state.probes.iterdir())
        assert len(folders) == 1 and not folders[0].name.endswith(".partial")
        # robot-app tag replays the recording to the tag the robot stored
        replayed = acquire_probe(read_probe(folders[0])).tag.to_json()
        for k in ("static_friction_n", "dynamic_friction_n", "fixed", "fall"):
            assert replayed[k] == tag[k], (k, replayed[k], tag[k])
    finally:
        proc.close()


def test_with_record_probes_off_the_tag_is_stored_and_no_frames_are_written(tmp_path):
    two_rooms = OFFICE.parent / "two_rooms.toml"
    proc, _sim = sim_process(tmp_path, two_rooms, camera_fps=20.0,
                             process={"record_probes": False})
    try:
        reply = send(proc, "PROBE ID=nothing")
        target = reply.split("(objects: ")[1].rstrip(")").split(", ")[0]
        assert send(proc, f"PROBE ID={target}").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 120.0)
        assert proc.robot.state == "idle", status(proc)["faults"]
        tag = json.loads(send(proc, f"TAGS ID={target}")[3:])[0]["tag"]
        assert tag is not None and tag["explorations"] == 1 and not tag.get("failures")
        assert list(proc.state.probes.iterdir()) == []
        assert not proc.robot.ctx.extra.get("writers")
    finally:
        proc.close()


def _door_scene(height_m: float, door: tuple[float, float], box_kg: float) -> str:
    """A room split by a wall at x = 3 m, its door (y from, to) with a box in it; the wall
    stops 0.6 m short of the top, a long way round, when the room is taller than 3.2 m."""
    top = height_m - 0.6 if height_m > 3.2 else height_m
    return f"""
walls = [[0.0, 0.0, 6.0, 0.0], [6.0, 0.0, 6.0, {height_m}], [6.0, {height_m}, 0.0, {height_m}],
         [0.0, {height_m}, 0.0, 0.0], [3.0, 0.0, 3.0, {door[0]}], [3.0, {door[1]}, 3.0, {top}]]
[robot]
start = [1.2, 1.6, 0.0]
[[objects]]
id = "box"
box = [0.35, 0.35]
pose = [3.0, 1.6, 0.0]
mass_kg = {box_kg}
mu_static = 0.3
mu_dynamic = 0.28
height_m = 0.4
colour = [40, 110, 180]
texture = "noise"
"""


DOOR = _door_scene(3.2, (1.2, 2.0), 2.0)           # the only way: through the door
HEAVY = _door_scene(5.0, (1.2, 2.0), 12.0)         # far heavier than its tag; a long way
#: what the store says of the box: light and movable
LIGHT_TAG = {"static_friction_n": 6.0, "dynamic_friction_n": 5.5, "drift": 0.03,
             "fixed": False, "fall": False, "explorations": 2, "failures": 0}


def _known(proc, oid, tag):
    """The store learns ``tag`` for the map's candidate ``oid`` (as a probe would)."""
    from robot_app.haptic_tag import HapticTag
    from robot_app.planning.candidates import find_candidates
    store = proc.robot.ctx.extra["store"]
    cand = next(c for c in find_candidates(proc.robot.ctx.current_map, 0.1, 0.7)
                if f"obj_{c.centre[0]:.1f}_{c.centre[1]:.1f}" == oid)
    store.add_object(oid, [tuple(map(float, p)) for p in cand.footprint])
    store.record_exploration(oid, HapticTag.from_json(tag), t_s=0.0)


def test_a_box_in_the_only_door_is_pushed_by_the_plan(tmp_path, monkeypatch):
    """The only way to the goal is a door a light box stands in: the haptic plan pushes it
    (goto_contact, align, push, clear) with the foam's force read all along, and the map
    takes the box's new place. No tick builds a graph whole. (Driving on past the box just
    behind the door is not yet reliable: the stop zone sees the pushed box on the new
    route.)"""
    # no tick builds a graph whole: the loop builds them a slice per tick, ahead
    from robot_app.planning.planner import Planner
    whole: list[str] = []
    finish = Planner._finish

    def counted(self, need):
        before = self.sync_builds
        finish(self, need)
        if self.sync_builds > before:
            whole.append(need)

    monkeypatch.setattr(Planner, "_finish", counted)
    proc, sim = sim_process(tmp_path, DOOR, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        assert send(proc, "GOTO X=5.0 Y=1.6 MODE=visual").startswith("ok")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 60.0)
        assert proc.robot.state == "fault"            # shut for a plan that pushes nothing
        assert send(proc, "RESET") == "ok reset", status(proc)["faults"]
        t = sim.world.robot_pose
        send(proc, f"POSE X={t.x} Y={t.y} A={t.theta}")
        _known(proc, "obj_3.0_1.6", LIGHT_TAG)
        assert send(proc, "GOTO X=5.0 Y=1.6 MODE=haptic").startswith("ok")
        seen = set()
        assert run_until(proc, lambda: seen.add(proc.robot.state) or
                         "pushes" in proc.robot.ctx.extra or
                         proc.robot.state in ("idle", "fault"), 120.0)
        for phase in ("navigate.push.goto_contact", "navigate.push.align",
                      "navigate.push.push", "navigate.push.clear"):
            assert phase in seen, (phase, sorted(seen), "\n".join(lines[-12:]))
        push = proc.robot.ctx.extra["pushes"][-1]
        assert push["ok"] and push["object"] == "obj_3.0_1.6"
        # the box slides at 5.5 N; as it breaks loose one frame may catch the rod's
        # transient compression well above that, but never the platform's capability
        assert 4.0 < push["peak_force_n"] < proc.robot.ctx.config.robot.push_capability_n
        box = sim.world.objects["box"].body.position
        assert box.x > 3.25                               # out of the door
        moved = next(o for o in proc.robot.ctx.extra["planner"].obstacles
                     if o.id == "obj_3.0_1.6")
        assert abs(moved.polygon.mean(axis=0)[0] - push["to"][0]) < 1e-6
        assert any("pushed obj_3.0_1.6" in x for x in lines)
        assert whole == [], whole
    finally:
        proc.close()



def test_a_push_that_fails_at_the_capability_is_given_up_for_the_detour(tmp_path):
    """The box in the door is far heavier than its stored tag says: the push stops at the
    platform's capability, its edges go to infinity, and the robot drives the long way
    round to the goal."""
    proc, sim = sim_process(tmp_path, HEAVY, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        _known(proc, "obj_3.0_1.6", LIGHT_TAG)
        assert send(proc, "GOTO X=5.0 Y=1.6 MODE=haptic").startswith("ok")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 240.0)
        text = "\\n".join(lines)
        assert "push obj_3.0_1.6 failed" in text, text
        assert proc.robot.state == "idle", "\\n".join(lines[-20:])
        t = sim.world.robot_pose
        assert abs(t.x - 5.0) < 0.15 and abs(t.y - 1.6) < 0.15
        push = proc.robot.ctx.extra["pushes"][0]
        assert not push["ok"] and push["peak_force_n"] >= 20.0
        # it never went through: pushed off square, it may turn a little in the door
        box = sim.world.objects["box"].body.position
        assert box.x < 3.25 and math.dist(box, push["to"]) > 0.3
    finally:
        proc.close()


def test_select_skips_a_measured_object_but_probes_again_one_whose_probes_all_failed(
        tmp_path):
    """A failed probe is counted, never a tag: EXPLORE probes that object again; one with
    a measured tag is skipped unless AGAIN=1. The planner takes the failed one as
    unknown."""
    from types import SimpleNamespace

    from behaviors.explore import Select
    from behaviors.navigate import store_obstacles
    from behaviors.probe import ProbeTarget
    from robot_app.haptic_tag import HapticTag
    from robot_app.store import TagStore

    store = TagStore(tmp_path / "tags.sqlite")
    square = [(1.0, 1.0), (1.3, 1.0), (1.3, 1.3), (1.0, 1.3)]
    for oid in ("measured", "failed"):
        store.add_object(oid, square)
    store.record_exploration("measured", HapticTag(static_friction_n=4.0,
                                                   dynamic_friction_n=3.5), t_s=0.0)
    store.record_exploration("failed", HapticTag(), failed=True, t_s=0.0)
    said: list[str] = []
    ctx = SimpleNamespace(extra={"store": store, "explore_queue": [
        ProbeTarget("measured", square), ProbeTarget("failed", square)]}, emit=said.append)
    assert Select(ctx).tick(0.0, None) == "selected"
    assert ctx.extra["probe_target"].object_id == "failed"
    assert "explore: measured has a tag already, skipped" in said
    tags = {o.id: o.tag for o in store_obstacles(ctx)}
    assert tags["failed"] is None and tags["measured"].static_friction_n == 4.0

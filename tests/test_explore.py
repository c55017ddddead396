"""Exploration in the robot's process on the simulated office: PROBE drives to an object's
probe start, probes it through the segmenter's phases, records the probe and stores the
tag; a restarted process does not probe a stored object again."""

import json
from pathlib import Path

from robot_app.mapping.localise import grid_from_segments
from robot_app.perception.probe import acquire_probe, read_probe
from robot_app.process.run import Process
from robot_app.process.sim_setup import SimSetup
from robot_app.statedir import StateDir
from tests.process_helpers import fake_config, run_until, send, status

OFFICE = Path(__file__).resolve().parent.parent / "config" / "scenes" / "office.toml"


def _office(tmp_path):
    cfg = fake_config(base={"driver": "sim"}, laser={"driver": "sim"},
                      camera={"driver": "sim", "fps": 20.0})
    sim = SimSetup(str(OFFICE), cfg)
    state = StateDir(tmp_path / "state")
    state.save_map(grid_from_segments(sim.scene.walls, sim.scene.objects), "office")
    proc = Process(cfg, tmp_path / "state", sim=sim, env={})
    proc.robot.start()
    assert run_until(proc, lambda: proc.robot.state == "idle", 5.0)
    send(proc, "MAP LOAD NAME=office")
    s = sim.scene.start
    send(proc, f"POSE X={s.x} Y={s.y} A={s.theta}")
    return proc, sim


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
            assert phase in seen, (phase, sorted(seen))
        tags = json.loads(send(proc, f"TAGS ID={stool}")[3:])
        tag = tags[0]["tag"]
        assert tag is not None and not tag["fixed"] and tag["dynamic_friction_n"] > 5.0
        print("stool tag:", tag)
        folders = list(proc.state.probes.iterdir())
        assert len(folders) == 1 and not folders[0].name.endswith(".partial")
        # robot-app tag replays the recording to the tag the robot stored
        replayed = acquire_probe(read_probe(folders[0])).tag.to_json()
        for k in ("static_friction_n", "dynamic_friction_n", "fixed", "fall"):
            assert replayed[k] == tag[k], (k, replayed[k], tag[k])
    finally:
        proc.close()

"""Probe recordings from the independent mesh renderer (sim/mesh_probe.py), read back as
folders through the tag acquisition, for objects like the paper's Table I: each in its
category, HF within 20 %, HF' within 15 %, HI within 0.25 s where Table I gives them,
the turn HR within 30 % (the vase is turned as it is pushed). The rig is read out at
half resolution (the renderer's cost; the tracker is the same)."""

import functools
import json
import math
from dataclasses import replace

import pytest

from robot_app.cli import main
from robot_app.config import DEFAULT_CONFIG_PATH
from robot_app.perception.probe import acquire_probe, read_probe
from robot_app.perception.scene_tracking import SceneParams
from sim import mesh_camera as mc
from sim.mesh_probe import record, table_one

RIG = replace(mc.Rig(), width=640, height=360)
#: the paper's Table I: static force HF (N), dynamic HF' (N), deceleration HI (s) (None
#: where the table has none; a friction-stopped object's HI is 0)
TABLE_I = {"pc_tower": (15.3, None, None), "stool": (8.1, 7.5, 0.0),
           "paper_bin": (1.5, 1.4, 0.0), "door": (2.8, None, 0.6),
           "vase": (0.6, 0.6, 0.0), "cleaner": (1.3, None, None)}


@functools.cache
def probe(name: str, tmp: str):
    body = table_one(RIG)[name]
    cap = 15.3 if body.fixed else 16.0
    rec = record(RIG, body, f"{tmp}/{name}", push_capability_n=cap)
    # the floor's drop below the rod is the robot's configuration, not the recording's
    return rec, acquire_probe(read_probe(f"{tmp}/{name}"),
                              SceneParams(floor_drop_m=RIG.floor_drop_m))


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return str(tmp_path_factory.mktemp("mesh_probes"))


@pytest.mark.parametrize("name", ["stool", "paper_bin", "vase", "door"])
def test_movable_objects_are_movable_with_their_forces(name, tmp):
    rec, acq = probe(name, tmp)
    hf, hf2, hi = TABLE_I[name]
    tag = acq.tag
    assert tag.fixed is False and tag.fall is False and acq.refused is None
    assert tag.static_friction_n == pytest.approx(hf, rel=0.20)
    if hf2 is not None:
        assert tag.dynamic_friction_n == pytest.approx(hf2, rel=0.15)
    assert tag.deceleration_s == pytest.approx(hi, abs=0.25)


def test_the_pc_tower_is_fixed_at_the_push_capability(tmp):
    rec, acq = probe("pc_tower", tmp)
    assert acq.tag.fixed is True and acq.tag.dynamic_friction_n is None
    assert acq.tag.static_friction_n == pytest.approx(TABLE_I["pc_tower"][0], rel=0.20)
    assert max(abs(o[0]) for o in rec.object_m) == 0.0        # it never moved


def test_the_cleaner_falls_at_its_tipping_force(tmp):
    rec, acq = probe("cleaner", tmp)
    assert acq.tag.fall is True and acq.tag.fixed is False
    assert acq.tag.static_friction_n == pytest.approx(TABLE_I["cleaner"][0], rel=0.20)


def test_the_door_swings_on_after_the_stop(tmp):
    rec, acq = probe("door", tmp)
    assert acq.tag.deceleration_s > 0.3


def test_the_vase_turns_the_way_it_was_turned(tmp):
    rec, acq = probe("vase", tmp)
    truth = table_one(RIG)["vase"].rotation_rad_per_m
    assert acq.tag.rotation_rad_per_m == pytest.approx(truth, rel=0.30)


def test_a_mesh_recording_through_the_cli(tmp, tmp_path, capsys):
    probe("paper_bin", tmp)
    text = DEFAULT_CONFIG_PATH.read_text()
    assert "floor_drop_m = 0.012" in text
    cfg = tmp_path / "robot.toml"
    cfg.write_text(text.replace("floor_drop_m = 0.012", f"floor_drop_m = {RIG.floor_drop_m}"))
    assert main(["--config", str(cfg), "tag", f"{tmp}/paper_bin"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fixed"] is False and out["static_friction_n"] == pytest.approx(1.5, rel=0.2)


def _driven_in_contact(tmp: str, name: str, acq) -> float:
    """What the platform drove (m) from the touch to the stop, by the recording's truth."""
    rec = read_probe(f"{tmp}/{name}")
    at = {e.name: e.t_s for e in acq.events}
    return math.dist(rec.pose_at(at["stopped"]), rec.pose_at(at["contact"]))


@pytest.mark.parametrize("name", ["stool", "vase", "cleaner"])
def test_the_camera_measures_the_travel_where_the_floor_shows(name, tmp):
    rec, acq = probe(name, tmp)
    # the floor beside the rod, less what a tall object may hide of it, is enough: the
    # odometry measured only the first unloaded millimetres, where the camera was checked
    assert acq.travel_note is None
    assert acq.tag.odometry_travel_m <= 0.0035
    if "stopped" in [e.name for e in acq.events]:
        assert acq.tag.travel_m == pytest.approx(_driven_in_contact(tmp, name, acq), rel=0.03)


def test_a_face_filling_the_view_falls_back_to_the_odometry_and_says_so(tmp):
    # the door is wider than the rod and taller than the camera: it covers the floor
    # beside the rod as the platform comes (the camera is not trusted there), and from
    # the touch on it may hide all the floor beyond its face; the sliver before it
    # shows too little most of the time
    rec, acq = probe("door", tmp)
    tag = acq.tag
    assert tag.odometry_travel_m > 0.5 * tag.travel_m
    assert tag.to_json()["odometry_travel_m"] == tag.odometry_travel_m
    assert tag.travel_m == pytest.approx(_driven_in_contact(tmp, "door", acq), rel=0.03)

"""The office experiment end to end, by the firmware process in the simulator: the
documented JSON, the visual run, exploration's categories, the haptic plan's push."""

import json
import math
from pathlib import Path

from robot_app.cli import main

OFFICE = Path(__file__).resolve().parent.parent / "config" / "scenes" / "office.toml"


def test_the_office_experiment(tmp_path, capsys):
    rc = main(["experiment", str(OFFICE), "--from", "2.0", "2.4", "--to", "4.2", "1.6",
               "--out", str(tmp_path / "out")])
    assert rc == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out.strip().splitlines()[-1])
    assert set(doc) == {"visual", "haptic", "exploration", "localisation", "collisions",
                        "faults"}
    v = doc["visual"]
    assert set(v) == {"planned", "executed"} and v["executed"]["reached"]
    assert v["planned"]["length_m"] > 4.0                  # the long way round
    ex = doc["exploration"]
    tags = ex["tags"]
    assert len(ex["probed"]) >= 5 and ex["time_s"] > 0
    # Table I: each object in its category, its friction near the paper's figures
    for oid, (lo, hi) in {"obj_3.0_2.4": (5.0, 12.0),      # stool 8.1 / 7.5 N
                          "obj_2.0_0.6": (0.8, 3.0),       # paper bin 1.5 / 1.4 N
                          "obj_2.6_0.6": (4.0, 10.0),      # full paper bin 6.5 / 6.1 N
                          "obj_6.0_1.0": (0.3, 1.5)}.items():   # vase 0.6 / 0.6 N
        t = tags[oid]
        assert t["fixed"] is False and t["fall"] is False, (oid, t)
        assert lo < t["static_friction_n"] < hi and t["dynamic_friction_n"] is not None
        # rigid: the camera's travel, not the simulated wheels' (scale error, noise), is
        # what the rod's compression is judged against (the wheels' only for the first
        # millimetres where the camera is checked against them, if at all)
        assert t["deformability"] < 0.1, (oid, t)
        assert t.get("odometry_travel_m", 0.0) <= 0.25 * t["travel_m"], (oid, t)
    assert tags["obj_1.2_4.6"]["fixed"] is True             # the PC tower
    assert tags["obj_1.2_4.6"]["deformability"] < 0.1
    assert tags["obj_5.5_1.5"]["fixed"] is True             # the cushion stool
    assert 0.1 < tags["obj_5.5_1.5"]["deformability"] < 0.35     # Table I: 0.2
    assert tags["obj_6.0_4.0"]["fall"] is True              # the cleaner
    assert "obj_1.2_4.6" not in [p["object"] for p in doc["haptic"]["pushes"]]
    h = doc["haptic"]
    assert h["planned"]["length_m"] < 0.7 * v["planned"]["length_m"]
    assert h["planned"]["time_s"] < v["planned"]["time_s"]
    # the paper's point: pushing the stool aside beats the long way round (paper: 14 s
    # against 26 s)
    assert h["executed"]["time_s"] <= 0.7 * v["executed"]["time_s"]
    # the plans' times are what driving them takes
    for run in (v, h):
        assert 0.8 * run["planned"]["time_s"] < run["executed"]["time_s"] \
            < 1.25 * run["planned"]["time_s"]
    assert h["executed"]["reached"] and not doc["faults"]
    assert [p["object"] for p in h["pushes"]] == ["obj_3.0_2.4"] and h["pushes"][0]["ok"]
    assert 4.0 < h["pushes"][0]["peak_force_n"] < 20.0
    loc = doc["localisation"]
    assert loc["rms_m"] <= 0.05 and loc["rms_rad"] <= math.radians(2.0)
    assert doc["collisions"] == 0
    for name in ("trajectories.png", "timeline.png", "pushed_stool.png", "haptic_graph.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000
    assert "haptic / visual executed time" in captured.err


def test_a_second_layout_a_hallway_with_a_crate_in_the_near_opening(tmp_path, capsys):
    """Not the office: a hallway and a room joined by two openings, a light crate in the
    near one. The visual run takes the far opening; the haptic run pushes the crate."""
    scene = OFFICE.parent / "hallway.toml"
    rc = main(["experiment", str(scene), "--from", "2.5", "0.6", "--to", "2.5", "2.6"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    v, h = doc["visual"], doc["haptic"]
    assert v["executed"]["reached"] and v["planned"]["length_m"] > 8.0
    tags = doc["exploration"]["tags"]
    assert tags["obj_2.5_1.4"]["fixed"] is False                 # the crate
    assert tags["obj_5.0_3.6"]["fixed"] is True                  # the cabinet
    assert tags["obj_1.0_3.0"]["fixed"] is False and tags["obj_1.0_3.0"]["fall"] is False
    assert [p["object"] for p in h["pushes"]] == ["obj_2.5_1.4"] and h["pushes"][0]["ok"]
    assert h["executed"]["reached"] and not doc["faults"]
    assert h["planned"]["length_m"] < 0.5 * v["planned"]["length_m"]
    assert h["executed"]["time_s"] < v["executed"]["time_s"]
    assert doc["collisions"] == 0 and doc["localisation"]["rms_m"] <= 0.05


def test_a_start_the_robot_cannot_stand_at_is_refused_with_its_reason(tmp_path, capsys,
                                                                    monkeypatch):
    rc = main(["experiment", str(OFFICE), "--from", "0.05", "0.05", "--to", "4.2", "1.6",
               "--state-dir", str(tmp_path / "state")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--from 0.05 0.05: the robot (radius 0.18 m) cannot stand there" in err
    # without --state-dir the process's state is a temporary folder, gone afterwards
    import tempfile
    made = []
    real = tempfile.mkdtemp
    monkeypatch.setattr(tempfile, "mkdtemp",
                        lambda **k: made.append(real(dir=tmp_path, **k)) or made[-1])
    rc = main(["experiment", str(OFFICE), "--from", "20", "2.4", "--to", "4.2", "1.6"])
    assert rc == 2 and "--from 20 2.4 is outside the map" in capsys.readouterr().err
    assert made and not Path(made[0]).exists()

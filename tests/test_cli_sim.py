"""``robot-app sim`` and ``robot-app sim-probe`` on the shipped scenes (every office object
lands in its category), determinism, and scene-file errors."""

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from robot_app.cli import main
from robot_app.perception.camera import save_camera
from robot_app.perception.probe import acquire_probe, read_probe
from sim.sim_scene import SimSceneError, load_sim_scene
from tests.sensor_helpers import camera
from tests.test_sim_drivers import FakeWall

SCENES = Path(__file__).resolve().parent.parent / "config" / "scenes"


@pytest.fixture(scope="module")
def half_camera(tmp_path_factory):
    p = tmp_path_factory.mktemp("cam") / "camera.toml"
    save_camera(camera().scaled(0.5), p)
    return str(p)


def test_shipped_scenes_load():
    office = load_sim_scene(SCENES / "office.toml")
    ids = {o.id for o in office.objects}
    assert {"stool", "pc_tower", "paper_bin", "paper_bin_full", "door", "vase", "cleaner",
            "cushion_stool"} <= ids
    assert any(o.hinge for o in office.objects) and any(o.tip_height_m for o in office.objects)
    two = load_sim_scene(SCENES / "two_rooms.toml")
    assert [o.id for o in two.objects] == ["bin"]


def test_sim_drives_by_script_and_writes_scans_frames_and_a_picture(tmp_path, half_camera,
                                                                     capsys):
    out = tmp_path / "run"
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.3 0 2; 0 0.6 1",
                 "--out", str(out), "--fps", "2", "--camera", half_camera]) == 0
    assert "31 scans" in capsys.readouterr().out             # 10 Hz, from t = 0
    with open(out / "scans.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:4] == ["t_s", "x_m", "y_m", "theta_rad"] and len(rows[0]) == 4 + 682
    assert float(rows[-1][1]) == pytest.approx(0.6, abs=0.05)         # odometry: 2 s at 0.3
    assert len(list((out / "frames").glob("*.png"))) == 7
    assert (out / "topdown.png").stat().st_size > 1000


def test_sim_probe_writes_a_recording_the_tag_replay_reads(tmp_path, half_camera):
    out = tmp_path / "bin"
    assert main(["sim-probe", str(SCENES / "two_rooms.toml"), "bin", "--out", str(out),
                 "--camera", half_camera]) == 0
    truth = json.loads((out / "true_tag.json").read_text())
    assert truth["fixed"] is False and truth["fall"] is False
    acq = acquire_probe(read_probe(out))
    assert acq.tag.fixed is False
    assert acq.tag.dynamic_friction_n == pytest.approx(truth["dynamic_friction_n"], rel=0.15)
    assert truth["dynamic_friction_n"] == pytest.approx(1.4, rel=0.1)   # Table I: paper bin


@pytest.mark.parametrize("text, message", [
    ('[[objects]]\nid = "a"\npose = [0, 0, 0]\n', r"needs exactly one of box, circle"),
    ('[[objects]]\nid = "a"\ncircle = -1\npose = [0, 0, 0]\n', r"circle = -1: must be above"),
    ('[[objects]]\nid = "a"\ncircle = 0.1\npose = [0, 0]\n', r"pose = \[0, 0\]: must be a list"),
    ('[[objects]]\nid = "a"\ncircle = 0.1\npose = [0, 0, 0]\nmu_static = 0.2\n'
     'mu_dynamic = 0.3\n', r"mu_dynamic = 0.3: must not be above"),
    ('[[objects]]\nid = "a"\ncircle = 0.1\npose = [0, 0, 0]\nwheels = 3\n',
     r"unknown key\(s\) wheels"),
    ('walls = [[0, 0, 1]]\n', r"walls\[0\]"),
    ('drops = [[[0, 0], [1, 0]]]\n', r"drops\[0\]: must be 3 or more"),
    ('drops = [[[0, 0], [1, "x"], [1, 1]]]\n', r"drops\[0\]\[1\]\[1\] = 'x'"),
    ('[[objects]]\nid = "a"\ncircle = 0.1\npose = [0, 0, 0]\nface_stiffness_n_m = 0\n',
     r"face_stiffness_n_m = 0.*above 0"),
    ('map = "nope.yaml"\n', r"no such file"),
    ("objects = [\n", r"not valid TOML"),
    ('[[objects]]\nid = "../../x"\ncircle = 0.1\npose = [0, 0, 0]\n',
     r"objects\[0\]: id '../../x': names the object's probe folder"),
])
def test_scene_file_errors_name_the_file_object_and_key(tmp_path, text, message, capsys):
    p = tmp_path / "scene.toml"
    p.write_text(text)
    with pytest.raises(SimSceneError, match=message):
        load_sim_scene(p)
    assert main(["sim", str(p), "--drive", "0.1 0 1", "--out", str(tmp_path / "o")]) == 2
    assert "scene.toml" in capsys.readouterr().err


def test_a_bad_drive_script_is_named(tmp_path, capsys):
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.1 zero 1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--drive part 1 '0.1 zero 1'" in capsys.readouterr().err
    # a run far longer than any scene needs is refused before a byte is written
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.1 0 1e9",
                 "--out", str(tmp_path / "long")]) == 2
    assert "--drive: 1e+09 s in all: at most 3600 s" in capsys.readouterr().err
    assert not (tmp_path / "long").exists()


ROOM = "walls = [[0, 0, 4, 0], [4, 0, 4, 4], [4, 4, 0, 4], [0, 4, 0, 0]]\n"


@pytest.mark.parametrize("text, message", [
    ("", r"an empty scene: give it walls, objects, drops or a map"),
    (ROOM, r"needs \[robot\] start = \[x, y, theta\]"),
    (ROOM + "[robot]\nstart = [9, 9, 0]\n", r"robot.start \(9, 9\) lies outside the rooms"),
    (ROOM + "[robot]\nstart = [0.1, 2, 0]\n", r"0.10 m from walls\[3\]: the robot"),
    (ROOM + '[robot]\nstart = [2, 2, 0]\n[[objects]]\nid = "box"\nbox = [1, 1]\n'
     'pose = [2.2, 2, 0]\n', r"is inside object 'box'"),
    (ROOM + '[robot]\nstart = [2, 2, 0]\n[[objects]]\nid = "bin"\ncircle = 0.2\n'
     'pose = [2.3, 2, 0]\n', r"from object 'bin'"),
    ("walls = [[0, 0, 1e308, 0]]\n[robot]\nstart = [1, 1, 0]\n",
     r"walls\[0\]\[2\] = 1e\+308: must be within 10000 of 0"),
])
def test_a_scene_says_where_the_robot_cannot_start(tmp_path, text, message):
    p = tmp_path / "scene.toml"
    p.write_text(text)
    with pytest.raises(SimSceneError, match=message):
        load_sim_scene(p)


def test_a_single_wall_closes_no_room_so_the_robot_may_start_beside_it(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text("walls = [[3, -2, 3, 2]]\n[robot]\nstart = [0, 0, 0]\n")
    assert load_sim_scene(p).start.x == 0.0


def test_same_scene_seed_and_commands_give_the_same_bytes(tmp_path, half_camera):
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.4 0.2 1.5",
                     "--out", str(out), "--fps", "2", "--camera", half_camera,
                     "--seed", "7"]) == 0
        outs.append(out)
    a, b = outs
    assert (a / "scans.csv").read_bytes() == (b / "scans.csv").read_bytes()
    for f in sorted((a / "frames").glob("*.png")):
        assert f.read_bytes() == (b / "frames" / f.name).read_bytes()


OFFICE_CATEGORIES = {"stool": "movable", "paper_bin": "movable", "paper_bin_full": "movable",
                     "vase": "movable", "door": "swings", "pc_tower": "fixed",
                     "cushion_stool": "deformable", "cleaner": "falls"}


@pytest.mark.parametrize("name", sorted(OFFICE_CATEGORIES))
def test_every_office_object_probed_in_the_simulator_lands_in_its_category(
        name, tmp_path, half_camera):
    out = tmp_path / name
    assert main(["sim-probe", str(SCENES / "office.toml"), name, "--out", str(out),
                 "--camera", half_camera, "--max-s", "12"]) == 0
    tag = acquire_probe(read_probe(out)).tag
    kind = OFFICE_CATEGORIES[name]
    truth = json.loads((out / "true_tag.json").read_text())
    if kind in ("fixed", "deformable"):
        assert tag.fixed is True and tag.dynamic_friction_n is None
        if kind == "deformable":
            assert 0.1 < truth["deformability"] < 0.3                   # Table I: 0.2
            # the face takes 1-2 mm of a push of under a centimetre: the wheels'
            # odometry noise over it alone is a few tenths of a mm (over seeds the reading
            # is off by 0.06 rms), so within 0.1, and clearly above a rigid object's 0
            assert tag.deformability == pytest.approx(truth["deformability"], abs=0.1)
            assert tag.deformability > 0.1
        else:
            assert tag.deformability == pytest.approx(0.0, abs=0.05)
    elif kind == "falls":
        assert tag.fall is True
    else:
        assert tag.fixed is False and tag.fall is False and tag.dynamic_friction_n is not None
        if kind == "swings":
            assert 0.3 < truth["deceleration_s"] < 1.0              # Table I: 0.6 s
            assert tag.deceleration_s == pytest.approx(truth["deceleration_s"], abs=0.2)
            # the wing turns about its hinge as it is pushed: the turn's sense is seen
            assert truth["rotation_rad_per_m"] > 1.0
            assert tag.rotation_rad_per_m > 0.3 * truth["rotation_rad_per_m"]
        else:
            assert tag.dynamic_friction_n == pytest.approx(truth["dynamic_friction_n"],
                                                           rel=0.15)


def test_sim_reports_a_cliff_and_the_wheel_that_fell_and_draws_the_drop(tmp_path, capsys):
    scene = tmp_path / "stairs.toml"
    scene.write_text("walls = [[3, -2, 3, 2]]\ndrops = [[[1.0, -1], [2, -1], [2, 1], "
                     "[1.0, 1]]]\n[robot]\nstart = [0, 0, 0]\n")
    out = tmp_path / "run"
    assert main(["sim", str(scene), "--drive", "0.3 0 5", "--out", str(out),
                 "--fps", "0"]) == 0
    text = capsys.readouterr().out
    lines = [ln for ln in text.splitlines() if ln.startswith("sim: cliff centre at")]
    assert lines and float(lines[0].split()[-2]) == pytest.approx(
        (1.0 - 0.85 * 0.18) / 0.3, abs=0.3)                 # about when it reached the edge
    assert "wheel drop left" in text and "stuck" in text
    picture = cv2.imread(str(out / "topdown.png"))
    assert (np.all(picture == (190, 190, 255), axis=2)).sum() > 1000      # the drop


def test_sim_paces_itself_to_real_time(tmp_path, monkeypatch):
    import sim.sim_drivers as sd
    fake = FakeWall()
    monkeypatch.setattr(sd, "time", fake)
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.2 0 0.6",
                 "--out", str(tmp_path / "o"), "--fps", "0"]) == 0
    assert not fake.slept                                   # headless: as fast as it can
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0.2 0 0.6",
                 "--out", str(tmp_path / "o"), "--fps", "0", "--real-time"]) == 0
    # it waited each control period for the wall clock: the run took its 0.6 s
    assert len(fake.slept) >= 25 and fake.t == pytest.approx(0.6, abs=0.03)


def test_sim_presses_the_base_buttons_it_is_told_to(tmp_path, capsys):
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0 0 1", "--fps", "0",
                 "--out", str(tmp_path / "o"), "--press", "B1@0.5", "--press", "B2@0.7"]) == 0
    text = capsys.readouterr().out
    assert "sim: button B1 at 0.5" in text and "sim: button B2 at 0.7" in text
    assert "B0" not in text
    assert main(["sim", str(SCENES / "two_rooms.toml"), "--drive", "0 0 1", "--fps", "0",
                 "--out", str(tmp_path / "o"), "--press", "B7@soon"]) == 2
    assert "--press 'B7@soon'" in capsys.readouterr().err


def test_the_top_down_picture_shows_map_walls_boxes_and_discs(tmp_path):
    pgm = np.full((40, 60), 254, np.uint8)
    pgm[0, :] = pgm[-1, :] = pgm[:, 0] = pgm[:, -1] = 0           # a 3 x 2 m room
    cv2.imwrite(str(tmp_path / "room.pgm"), pgm)
    (tmp_path / "room.yaml").write_text("image: room.pgm\nresolution: 0.05\n"
                                        "origin: [0.0, 0.0, 0.0]\nnegate: 0\n"
                                        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    scene = tmp_path / "room.toml"
    scene.write_text('map = "room.yaml"\n[robot]\nstart = [0.5, 1.0, 0]\n'
                     '[[objects]]\nid = "box"\nbox = [0.3, 0.2]\npose = [2.0, 1.0, 0.5]\n'
                     '[[objects]]\nid = "bin"\ncircle = 0.12\npose = [2.2, 0.4, 0]\n')
    out = tmp_path / "run"
    assert main(["sim", str(scene), "--drive", "0.2 0 1", "--out", str(out),
                 "--fps", "0"]) == 0
    pic = cv2.imread(str(out / "topdown.png"))
    objects = np.all(pic == (40, 120, 200), axis=2)
    walls = np.all(pic == 0, axis=2)
    # the box (0.06 m^2) and the bin (0.045 m^2) at 100 px/m, and the room's outline
    assert objects.sum() > 0.8 * (0.06 + 0.045) * 100 ** 2
    assert walls.sum() > 2 * (3 + 2) * 100 * 0.05 * 0.8


@pytest.mark.parametrize("name", ["door", "vase"])
def test_the_door_and_the_vase_at_the_cameras_full_resolution(tmp_path, name):
    """At full resolution features move farther per frame and the plane is sampled
    finer. The door's turn is a rigid fit on the plane (an 8-parameter homography took it
    the wrong way); the light vase, rattling as it slides, keeps its track (features on
    the far part of its disc, where the rays graze the plane, lost it: a false fall)."""
    out = tmp_path / name
    assert main(["sim-probe", str(SCENES / "office.toml"), name, "--out", str(out),
                 "--max-s", "12"]) == 0
    truth = json.loads((out / "true_tag.json").read_text())
    acq = acquire_probe(read_probe(out))
    tag = acq.tag
    assert tag.fall is False and tag.fixed is False and "fall" not in [e.name for e in
                                                                       acq.events]
    if name == "door":
        assert tag.deceleration_s == pytest.approx(truth["deceleration_s"], abs=0.2)
        assert 0.3 * truth["rotation_rad_per_m"] < tag.rotation_rad_per_m \
            < 1.5 * truth["rotation_rad_per_m"]
    else:
        assert tag.dynamic_friction_n == pytest.approx(truth["dynamic_friction_n"], rel=0.15)
        assert tag.rotation_rad_per_m == pytest.approx(truth["rotation_rad_per_m"], abs=0.3)

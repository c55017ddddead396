"""robot-app plan: the documented JSON and pictures; objects drawn in the map or not."""

import json

import cv2
import pytest

from robot_app.cli import main
from robot_app.planning.grid import CellState
from robot_app.planning.mapio import save_map
from tests.conftest import fill_m, grid_of, room_grid

MOVABLE = {"static_friction_n": 8.1, "dynamic_friction_n": 7.5, "deformability": 0.08,
           "drift": 0.03, "fixed": False, "fall": False, "explorations": 1}


def office_map(tmp_path, draw_stool: bool):
    state = room_grid(8.0, 6.0)
    fill_m(state, 0.0, 2.95, 8.0, 3.05, CellState.OCCUPIED)
    fill_m(state, 1.0, 2.9, 1.8, 3.1, CellState.FREE)
    fill_m(state, 6.9, 2.9, 7.9, 3.1, CellState.FREE)
    if draw_stool:
        fill_m(state, 1.2, 2.8, 1.6, 3.2, CellState.OCCUPIED)
    return save_map(grid_of(state), tmp_path / "office.yaml")


def objects(tmp_path, tag=MOVABLE):
    doc = [{"id": "stool", "polygon": [[1.2, 2.8], [1.6, 2.8], [1.6, 3.2], [1.2, 3.2]],
            **({"tag": tag} if tag else {})},
           {"id": "bin", "circle": {"x": 4.0, "y": 1.0, "r": 0.15}}]
    p = tmp_path / "objects.json"
    p.write_text(json.dumps(doc))
    return p


@pytest.mark.parametrize("drawn", [True, False])
def test_plan_pushes_the_stool(tmp_path, capsys, drawn):
    m = office_map(tmp_path, drawn)
    rc = main(["plan", str(m), "--objects", str(objects(tmp_path)), "--from", "1.4", "1.5",
               "--to", "1.4", "4.5", "--out", str(tmp_path / "out")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(doc) == {"visual", "haptic", "benefit_s"}
    assert set(doc["haptic"]) == {"length_m", "time_s", "steps"}
    assert doc["haptic"]["time_s"] < doc["visual"]["time_s"]
    assert doc["haptic"]["length_m"] < doc["visual"]["length_m"]
    kinds = [s["kind"] for s in doc["haptic"]["steps"]]
    assert kinds == ["navigate", "push", "navigate"]
    push = doc["haptic"]["steps"][1]
    assert push["object"] == "stool" and push["t_mani_s"] > 4.0
    assert set(push) == {"kind", "object", "contact", "target", "t_mani_s"}
    assert doc["benefit_s"]["stool"] > 0 and doc["benefit_s"]["bin"] == 0.0
    for name in ("plan.png", "push_stool.png"):
        assert cv2.imread(str(tmp_path / "out" / name)) is not None


def test_a_fixed_stool_means_the_detour(tmp_path, capsys):
    m = office_map(tmp_path, True)
    tag = {**MOVABLE, "fixed": True}
    assert main(["plan", str(m), "--objects", str(objects(tmp_path, tag)), "--from", "1.4",
                 "1.5", "--to", "1.4", "4.5", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [s["kind"] for s in doc["haptic"]["steps"]] == ["navigate"]
    assert doc["haptic"]["time_s"] == pytest.approx(doc["visual"]["time_s"])
    assert doc["benefit_s"] == {"stool": 0.0, "bin": 0.0}


def test_an_unexplored_object_gets_a_prior_benefit(tmp_path, capsys):
    m = office_map(tmp_path, True)
    assert main(["plan", str(m), "--objects", str(objects(tmp_path, tag=None)), "--from",
                 "1.4", "1.5", "--to", "1.4", "4.5", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [s["kind"] for s in doc["haptic"]["steps"]] == ["navigate"]   # never pushed
    assert doc["benefit_s"]["stool"] > 5.0                               # worth probing


def test_a_blockade_no_visual_route_but_a_haptic_one(tmp_path, capsys):
    state = room_grid(8.0, 6.0)
    fill_m(state, 0.0, 2.95, 8.0, 3.05, CellState.OCCUPIED)
    fill_m(state, 1.0, 2.9, 1.8, 3.1, CellState.FREE)          # the only passage
    m = save_map(grid_of(state), tmp_path / "cut.yaml")
    assert main(["plan", str(m), "--objects", str(objects(tmp_path)), "--from", "1.4", "1.5",
                 "--to", "5.0", "4.5", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["visual"] is None
    assert "push" in [s["kind"] for s in doc["haptic"]["steps"]]


@pytest.mark.parametrize("bad,message", [
    ([{"id": "a"}], r"objects\[0\] \(a\): needs exactly one of"),
    ([{"id": "a", "circle": {"x": 1, "y": 1, "r": -2}}], r"circle.r = -2"),
    ([{"id": "a", "polygon": [[0, 0], [1, 1]]}], r"3 or more"),
    ([{"id": "a", "circle": {"x": 1, "y": 1, "r": 1}, "tag": {"fixed": 3}}],
     r"objects\[0\] \(a\).tag.fixed = 3"),
    ({"id": "a"}, r"must be a list"),
    # an id names a picture file: none may lead out of --out or hide a NUL
    ([{"id": "../../x", "circle": {"x": 1, "y": 1, "r": 0.2}}],
     r"objects\[0\]: id '../../x': names the object's picture push_<id>.png"),
    ([{"id": "/etc/x", "circle": {"x": 1, "y": 1, "r": 0.2}}], r"id '/etc/x'"),
    ([{"id": "a\u0000b", "circle": {"x": 1, "y": 1, "r": 0.2}}], r"id 'a\\x00b'"),
    ([{"id": ".hidden", "circle": {"x": 1, "y": 1, "r": 0.2}}], r"starting with a letter"),
    ([{"id": "a", "polygon": [[0, 0], [1, 1], [2, 2]]}], r"a.\.polygon: encloses 0 m\^2"),
    ([{"id": "a", "polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}],
     r"a.\.polygon: sides 0 and 2 cross"),
    ([{"id": "a", "circle": {"x": 1, "y": 1, "r": 0.2},
       "tag": {"static_friction_n": 2.0, "dynamic_friction_n": 3.0, "fixed": False}}],
     r"objects\[0\] \(a\).tag.dynamic_friction_n = 3: must not be above static"),
])
def test_bad_objects_name_the_entry(tmp_path, capsys, bad, message):
    m = office_map(tmp_path, True)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(bad))
    assert main(["plan", str(m), "--objects", str(p), "--from", "1.4", "1.5", "--to", "1.4",
                 "4.5", "--out", str(tmp_path)]) == 2
    import re
    assert re.search(message, capsys.readouterr().err.strip().splitlines()[-1])
    # nothing was written, inside --out or outside it
    assert not list(tmp_path.rglob("*.png")) and not (tmp_path.parent / "x.png").exists()


def test_the_map_after_a_push_has_the_object_at_its_target(tmp_path):
    from robot_app.planning.haptic_graph import after_push
    from robot_app.planning.haptic_plan import load_objects, map_after, plan
    from robot_app.planning.mapio import load_map
    from robot_app.planning.navgraph import GraphParams
    from robot_app.planning.route import route
    grid = load_map(office_map(tmp_path, True))
    obs = load_objects(objects(tmp_path))
    doc, nav, gh = plan(grid, obs, (1.4, 1.5), (1.4, 4.5), GraphParams())
    done = after_push(gh, "stool")
    after = map_after(grid, done, obs)
    tr, tc = after.world_to_cell(*gh.manipulation["stool"].push.target)
    sr, sc = after.world_to_cell(1.4, 3.0)
    assert after.state[tr, tc] == CellState.OCCUPIED and after.state[sr, sc] == CellState.FREE
    from robot_app.planning.navgraph import build_nav_graph
    r = route(build_nav_graph(after, GraphParams()), (1.4, 1.5), (1.4, 4.5))
    assert r.length_m < doc["visual"]["length_m"]            # the short passage is open

"""The CLI: graph, route and demo write what they document; bad input exits non-zero."""

import json
import subprocess
import sys

import cv2
import pytest

from robot_app.cli import main
from robot_app.planning.demo_map import DEMO_MAP


def test_graph_writes_json_and_pictures(tmp_path, capsys):
    assert main(["graph", str(DEMO_MAP), "--radius", "0.2", "--out", str(tmp_path)]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("graph: ") and "nodes" in line and "edges" in line
    assert "components" in line and line.count("\n") == 0
    doc = json.loads((tmp_path / "graph.json").read_text())
    assert doc["radius_m"] == 0.2
    ids = {n["id"] for n in doc["nodes"]}
    assert all(set(n) >= {"id", "x", "y", "kind"} for n in doc["nodes"])
    assert {n["kind"] for n in doc["nodes"]} == {"navigation", "connection"}
    for e in doc["edges"]:
        assert e["u"] in ids and e["v"] in ids and e["cost_s"] > 0 and e["length_m"] > 0
        assert len(e["polyline"]) >= 2 and all(len(p) == 2 for p in e["polyline"])
    nodes = {n["id"]: n for n in doc["nodes"]}
    e = doc["edges"][0]
    assert e["polyline"][0] == pytest.approx([nodes[e["u"]]["x"], nodes[e["u"]]["y"]])
    for name in ("graph.png", "regions.png"):
        img = cv2.imread(str(tmp_path / name))
        assert img is not None and max(img.shape[:2]) >= 800


def test_route_prints_json_and_writes_picture(tmp_path, capsys):
    rc = main(["route", str(DEMO_MAP), "--from", "1.2", "3", "--to", "16.5", "9.5",
               "--out", str(tmp_path)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {"nodes", "length_m", "time_s", "polyline"}
    assert doc["polyline"][0] == [1.2, 3.0] and doc["polyline"][-1] == [16.5, 9.5]
    assert cv2.imread(str(tmp_path / "route.png")) is not None


@pytest.mark.parametrize("args,message", [
    (["route", str(DEMO_MAP), "--from", "1.2", "3", "--to", "50", "3"], "outside the map"),
    (["route", "missing.yaml", "--from", "0", "0", "--to", "1", "1"], "no such map file"),
    (["--config", "nowhere.toml", "graph", str(DEMO_MAP)], "nowhere.toml: no such file"),
])
def test_bad_input_exits_non_zero_with_the_error(tmp_path, capsys, args, message):
    assert main(args + ["--out", str(tmp_path)]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("robot-app: error: ") and message in last


def test_bad_radius_is_an_argument_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["graph", str(DEMO_MAP), "--radius", "-1"])
    assert e.value.code == 2
    assert "must be above 0" in capsys.readouterr().err


def test_demo_runs_as_a_program(tmp_path):
    out = tmp_path / "demo"
    p = subprocess.run([sys.executable, "-m", "robot_app", "demo", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "route (1.2, 3.0) -> (16.5, 9.5)" in p.stdout
    for name in ("graph.png", "regions.png", "route.png", "graph.json", "route.json"):
        assert (out / name).exists() and str((out / name).resolve()) in p.stdout


def test_ipa_bare_image_through_the_cli(tmp_path, capsys):
    from tests.conftest import shared_path
    img = shared_path("segmentation_maps", "lab_ipa_furnitures.png")
    assert main(["graph", str(img), "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "graph.json").read_text())
    assert doc["resolution_m"] == 0.05 and len(doc["nodes"]) > 10

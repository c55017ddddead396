"""The sensor's commands through the CLI: calibrate-foam, foam-samples, render-foam,
foam-track (documented files in, JSON lines and pictures out)."""

import json
import shutil

import cv2
import numpy as np
import pytest

from robot_app.cli import main
from robot_app.cli_sensor import DEFAULT_CAMERA, DEFAULT_FOAM
from robot_app.perception.foam import load_foam


def test_foam_samples_then_calibrate(tmp_path, capsys):
    samples = tmp_path / "s.csv"
    assert main(["foam-samples", "--out", str(samples), "--seed", "3"]) == 0
    assert samples.read_text().startswith("displacement_m,force_n,phase\n")
    out = tmp_path / "cal" / "foam.toml"
    assert main(["calibrate-foam", str(samples), "--out", str(out), "--material", "X"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["monotone"] and len(doc["pressure_coeffs_pa"]) == 4
    foam = load_foam(out)
    assert foam.material == "X" and foam.strain_range[1] > 0.5
    png = cv2.imread(str(out.with_suffix(".png")))
    assert png is not None and png.shape[1] >= 600


def test_calibrate_bad_csv_exits_2_naming_the_line(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text("displacement_m,force_n,phase\n0.001,x,loading\n")
    assert main(["calibrate-foam", str(p), "--out", str(tmp_path / "f.toml")]) == 2
    assert "bad.csv: line 2" in capsys.readouterr().err


def test_calibrate_names_the_samples_a_fit_fails_on_and_refuses_a_folder(tmp_path, capsys):
    few = tmp_path / "few.csv"
    few.write_text("displacement_m,force_n,phase\n" + "0.001,1,loading\n" * 3)
    assert main(["calibrate-foam", str(few), "--out", str(tmp_path / "f.toml")]) == 2
    assert "few.csv: cannot fit the foam: only 3 loading samples" in capsys.readouterr().err
    good = tmp_path / "good.csv"
    good.write_text("displacement_m,force_n,phase\n" + "".join(
        f"{0.001 * i:.4f},{2.0 * i ** 1.5:.3f},loading\n" for i in range(1, 15)))
    folder = tmp_path / "out"
    folder.mkdir()
    assert main(["calibrate-foam", str(good), "--out", str(folder)]) == 2
    assert "out: is a folder; give the file to write" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["few.csv", "good.csv", "out"]
    assert list(folder.iterdir()) == []


SCENE = {"noise_sigma": 12, "edge_jitter_m": 1e-4,
         "objects": [{"id": "bin", "circle": {"x": 0.058, "y": 0.04, "r": 0.04}},
                     {"id": "box", "polygon": [[0.017, -0.09], [0.017, -0.05], [0.06, -0.05],
                                               [0.06, -0.09]], "texture": "stripes"}],
         "frames": [{}, {"move": {"bin": [-0.004, 0]}}]}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("render")
    (d / "scene.json").write_text(json.dumps(SCENE))
    assert main(["render-foam", "--scene", str(d / "scene.json"), "--out", str(d / "f")]) == 0
    return d / "f"


def test_render_foam_writes_frames_and_truth(rendered):
    names = sorted(p.name for p in rendered.iterdir())
    assert names == [f"frame_{k:04d}.{e}" for k in range(3) for e in ("json", "png")]
    truth = json.loads((rendered / "frame_0002.json").read_text())
    assert {"s_m", "delta_m", "contacts", "objects"} <= set(truth)
    assert len(truth["contacts"]) == 2
    assert all(c["force_n"] > 0.2 for c in truth["contacts"])
    img = cv2.imread(str(rendered / "frame_0000.png"))
    assert img.shape == (896, 1600, 3)


def test_foam_track_prints_one_line_per_frame_and_writes_overlays(rendered, tmp_path, capsys):
    frames = tmp_path / "frames"
    shutil.copytree(rendered, frames)
    for p in frames.glob("*.json"):
        p.unlink()
    (frames / "frame_0001b.png").write_bytes(b"not a png")          # unreadable
    cv2.imwrite(str(frames / "frame_0001c.png"), np.zeros((10, 10, 3), np.uint8))  # wrong size
    rc = main(["foam-track", "--camera", str(DEFAULT_CAMERA), "--foam", str(DEFAULT_FOAM),
               "--frames", str(frames), "--out", str(tmp_path / "ov")])
    assert rc == 0
    out, err = capsys.readouterr()
    lines = [json.loads(x) for x in out.strip().splitlines()]
    assert [x["frame"] for x in lines] == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    assert lines[0]["contacts"] == []
    assert all(x["unseen"] == [] and isinstance(x["hidden"], list) for x in lines)
    truth = json.loads((rendered / "frame_0002.json").read_text())["contacts"]
    got = lines[2]["contacts"]
    assert len(got) == 2
    for c, t in zip(got, truth, strict=True):
        assert set(c) == {"s1_m", "s2_m", "force_n", "saturated", "primitive"}
        assert c["force_n"] == pytest.approx(t["force_n"], abs=0.2)
    kinds = {c["primitive"]["kind"] for c in got if c["primitive"]}
    assert kinds == {"segment", "circle"}
    assert "frame_0001b.png: unreadable frame, skipped" in err
    assert "frame_0001c.png: frame is 10x10" in err
    assert len(list((tmp_path / "ov").glob("overlay_*.png"))) == 3


def test_foam_track_bad_calibration_exits_2(tmp_path, capsys):
    bad = tmp_path / "cam.toml"
    bad.write_text("image_width = 10\n")
    assert main(["foam-track", "--camera", str(bad), "--foam", str(DEFAULT_FOAM),
                 "--frames", str(tmp_path)]) == 2
    assert "cam.toml: image_height: missing" in capsys.readouterr().err

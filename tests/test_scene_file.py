import json

import pytest

from sim.scene_file import SceneError, load_scene


def write(tmp_path, doc):
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(doc))
    return p


def test_frames_start_idle_and_apply_moves(tmp_path):
    spec = load_scene(write(tmp_path, {
        "objects": [{"id": "bin", "circle": {"x": 0.05, "y": 0, "r": 0.03}}],
        "frames": [{"move": {"bin": [-0.004, 0]}}, {"brightness": 0.5, "hide": ["bin"]}],
        "camera": "cam.toml"}))
    assert len(spec.frames) == 3 and spec.frames[0].objects == ()
    assert spec.frames[1].objects[0].shape.x == pytest.approx(0.046)
    assert spec.frames[2].brightness == 0.5 and spec.frames[2].objects == ()
    assert spec.camera == tmp_path / "cam.toml"


@pytest.mark.parametrize("doc,message", [
    ({"objects": [{"id": "a"}]}, r"objects\[0\] \(a\): needs exactly one of"),
    ({"objects": [{"id": "a", "circle": {"x": 0, "y": 0, "r": -1}}]}, r"circle.r = -1"),
    ({"objects": [{"id": "a", "polygon": [[0, 0], [1, 1]]}]}, r"3 or more"),
    ({"objects": [{"id": "a", "circle": {"x": 0, "y": 0, "r": 1}, "texture": "fur"}]},
     r"texture = 'fur'"),
    ({"frames": [{"move": {"ghost": [0, 0]}}]}, r"frames\[0\]: no object with id 'ghost'"),
    ({"noise_sigma": "loud"}, r"noise_sigma = 'loud'"),
    ({"lights": 3}, r"unknown key\(s\) lights"),
])
def test_bad_scenes_name_the_entry(tmp_path, doc, message):
    with pytest.raises(SceneError, match=message):
        load_scene(write(tmp_path, doc))

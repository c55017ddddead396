"""Tag acquisition on rendered probes of objects like the paper's Table I (SPEC section
7): the robot drives at each object, pushes, stops; the frames and the
odometry go through the foam tracker, the scene tracking and the segmenter. The camera is
the shipped one read out at half resolution (the renderer's cost; the tracker is the same)."""

import csv
import functools
import json

import numpy as np
import pytest

from robot_app.cli import main
from robot_app.perception.probe import ProbeError, acquire, read_probe, write_probe
from robot_app.perception.tag_acquisition import ProbeParams, TagSegmenter
from sim.foam_camera import Scene
from sim.probe_sequence import ProbeBody, box, disc, simulate_probe, start_gap
from tests.sensor_helpers import NOISE, camera, foam

CAM = camera().scaled(0.5)
GAP = start_gap(foam())
LOOK = {"height_m": 0.12}
BODIES = {
    "pc_tower": ProbeBody(box("pc", GAP, 0.0, 0.2, 0.12, colour=(40, 40, 45), **LOOK),
                          fixed=True),
    "stool": ProbeBody(box("stool", GAP, 0.0, 0.1, 0.12, colour=(30, 90, 150), **LOOK),
                       8.1, 7.5, drift=0.03),
    "paper_bin": ProbeBody(disc("bin", GAP, 0.0, 0.06, colour=(70, 70, 160), **LOOK), 1.5, 1.4,
                           drift=0.03),
    "cushion": ProbeBody(box("cushion", GAP, 0.0, 0.1, 0.12, colour=(150, 80, 160), **LOOK),
                         fixed=True, stiffness_n_m=13000.0),
    "door": ProbeBody(box("door", GAP, 0.0, 0.04, 0.2, colour=(120, 160, 190), **LOOK), 2.8,
                      2.6, coast_s=0.6),
    "cleaner": ProbeBody(disc("cleaner", GAP, 0.0, 0.04, colour=(50, 50, 200), **LOOK), 5.0,
                         4.0, tip_force_n=1.3),
    "vase": ProbeBody(disc("vase", GAP, 0.06, 0.04, colour=(160, 120, 60), **LOOK), 0.6, 0.6,
                      rotation_rad_per_m=-3.0),
    "plain_box": ProbeBody(box("plain", GAP, 0.0, 0.1, 0.12, colour=(90, 160, 90),
                               texture="none", **LOOK), 4.0, 3.6),
}


@functools.cache
def probe(name: str):
    run = simulate_probe(CAM, foam(), BODIES[name], scene=Scene(**NOISE))
    frames = [(t, img, (p[0], p[1])) for t, img, p in zip(run.t_s, run.frames, run.platform,
                                                          strict=True)]
    return run, acquire(CAM, foam(), frames)


def names(acq):
    return [e.name for e in acq.events]


def test_a_fixed_heavy_object_is_fixed_and_never_moves():
    run, acq = probe("pc_tower")
    assert acq.tag.fixed is True and acq.tag.fall is False
    assert "motion" not in names(acq) and "force_limit" in names(acq)
    assert acq.tag.dynamic_friction_n is None and acq.tag.deceleration_s is None
    assert acq.tag.static_friction_n >= 20.0
    assert acq.tag.deformability == pytest.approx(0.0, abs=0.05)


@pytest.mark.parametrize("name", ["stool", "paper_bin"])
def test_movable_objects_dynamic_friction_within_15_percent(name):
    run, acq = probe(name)
    assert acq.tag.fixed is False and "motion" in names(acq) and "stopped" in names(acq)
    truth = run.true_tag["dynamic_friction_n"]
    assert acq.tag.dynamic_friction_n == pytest.approx(truth, rel=0.15)
    assert acq.tag.deformability == pytest.approx(0.0, abs=0.05)
    assert acq.tag.deceleration_s == pytest.approx(0.0, abs=0.1)   # friction stops it


def test_cushion_deformability_within_0_05():
    run, acq = probe("cushion")
    assert 0.1 < run.true_tag["deformability"] < 0.35          # a cushion: about 0.2
    assert acq.tag.deformability == pytest.approx(run.true_tag["deformability"], abs=0.05)
    assert acq.tag.fixed is True


def test_door_swings_on_after_the_stop():
    run, acq = probe("door")
    assert acq.tag.deceleration_s > 0
    assert acq.tag.deceleration_s == pytest.approx(run.true_tag["deceleration_s"], abs=0.2)
    assert acq.tag.fall is False


def test_cleaner_falls():
    run, acq = probe("cleaner")
    assert run.true_tag["fall"] and acq.tag.fall is True and "fall" in names(acq)
    assert acq.tag.fixed is False and acq.tag.dynamic_friction_n is None


def test_vase_touched_off_centre_turns_the_right_way():
    run, acq = probe("vase")
    truth = run.true_tag["rotation_rad_per_m"]
    assert np.sign(acq.tag.rotation_rad_per_m) == np.sign(truth)
    assert acq.tag.rotation_rad_per_m == pytest.approx(truth, rel=0.2)


def test_an_untextured_object_is_tagged_from_forces_and_flagged():
    run, acq = probe("plain_box")
    assert acq.textureless and "textureless" in names(acq)
    assert acq.tag.rotation_rad_per_m is None                  # needs the surface
    assert acq.tag.dynamic_friction_n == pytest.approx(run.true_tag["dynamic_friction_n"],
                                                       rel=0.15)


def test_a_probe_without_contact_is_a_failure():
    from robot_app.perception.tag_acquisition import TagSegmenter
    seg = TagSegmenter()
    for k in range(5):
        seg.update(0.1 * k, (0.01 * k, 0.0), [])
    tag = seg.tag()
    assert tag.failures == 1 and tag.static_friction_n is None and not seg.events


def test_probe_folder_through_the_cli(tmp_path, capsys):
    run, acq = probe("stool")
    d = write_probe(tmp_path / "stool", CAM, foam(), 20.0, 0.04, run.frames, run.t_s,
                    [(t, *p) for t, p in zip(run.t_s, run.platform, strict=True)])
    assert main(["tag", str(d)]) == 0
    doc = json.loads(capsys.readouterr().out)
    keys = {"static_friction_n", "dynamic_friction_n", "deceleration_s", "drift",
            "deformability", "rotation_rad_per_m", "primitive", "fixed", "fall", "frames",
            "travel_m", "odometry_travel_m", "events"}
    assert set(doc) == keys
    # the project's floor is textured and the stool leaves it in view: the camera measured
    # the travel, not the wheels (but for the first unloaded millimetres, where the
    # camera was checked against them)
    assert doc["odometry_travel_m"] <= 0.0035 and doc["travel_m"] > 0.01
    assert "travel_note" not in doc
    assert doc["dynamic_friction_n"] == pytest.approx(acq.tag.dynamic_friction_n, rel=1e-6)
    assert [e["name"] for e in doc["events"]][:2] == ["contact", "motion"]
    assert (d / "timeline.png").stat().st_size > 1000


def _copy_probe(tmp_path):
    run, _ = probe("pc_tower")
    k = 4
    return write_probe(tmp_path / "p", CAM, foam(), 20.0, 0.04, run.frames[:k], run.t_s[:k],
                       [(t, *p) for t, p in zip(run.t_s[:k], run.platform[:k], strict=True)])


def _rewrite(path, rows):
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "frames.csv").unlink(), r"frames.csv: missing"),
    (lambda d: _rewrite(d / "frames.csv", [["name", "t"]]), r"frames.csv: line 1: header"),
    (lambda d: _rewrite(d / "frames.csv", [["frame", "t_s"], ["frame000000.png", "x"]]),
     r"frames.csv: line 2: t_s = 'x' is not a number"),
    (lambda d: _rewrite(d / "frames.csv", [["frame", "t_s"], ["nope.png", "0"]]),
     r"frames.csv: line 2: frame 'nope.png' not in"),
    (lambda d: _rewrite(d / "odometry.csv", [["t_s", "x_m", "y_m", "theta_rad"],
                                             ["0", "0", "0", "0"]]),
     r"odometry.csv: must cover the frames' times"),
    (lambda d: (d / "probe.toml").write_text("speed_m_s = 0.04\n"),
     r"probe.toml: .*push_capability_n"),
    (lambda d: (d / "frames.csv").write_bytes(b"frame,t_s\nframe000000.png,\xff\xfe0\n"),
     r"frames.csv: after line 1: not UTF-8 text"),
    (lambda d: (d / "odometry.csv").write_bytes(b"t_s,x_m,y_m,theta_rad\n\xc3\x28,0,0,0\n"),
     r"odometry.csv: after line 1: not UTF-8 text"),
])
def test_a_malformed_probe_folder_names_the_file_and_row(tmp_path, damage, message, capsys):
    d = _copy_probe(tmp_path)
    read_probe(d)
    damage(d)
    with pytest.raises(Exception, match=message) as exc:
        read_probe(d)
    assert isinstance(exc.value, ProbeError) or "probe.toml" in str(exc.value)
    assert main(["tag", str(d)]) == 2
    assert message.split(":")[0].split("\\")[0][:6] in capsys.readouterr().err


def test_a_slow_probe_at_another_frame_rate():
    """The phases are judged over stretches of driving, not of time: a probe at a quarter
    of the speed and half the frame rate gives the same tag."""
    body = ProbeBody(disc("bin", foam().width_m + 0.01, 0.0, 0.06, colour=(70, 70, 160),
                          **LOOK), 1.5, 1.4)
    run = simulate_probe(CAM, foam(), body, speed_m_s=0.01, fps=10.0, scene=Scene(**NOISE))
    frames = [(t, img, (p[0], p[1])) for t, img, p in zip(run.t_s, run.frames, run.platform,
                                                          strict=True)]
    acq = acquire(CAM, foam(), frames)
    assert ["contact", "motion"] == names(acq)[:2] and "stopped" in names(acq)
    assert acq.tag.dynamic_friction_n == pytest.approx(run.true_tag["dynamic_friction_n"],
                                                       rel=0.15)
    assert acq.tag.fixed is False


def _push(object_dx_per_frame: float | None, frames: int = 30):
    """A scripted push: 1 mm of driving a frame, the rod's deformation steady from the
    touch on (as a misread rod, or a pushed object, shows it), and the object's step per
    frame as the camera on the platform sees it (None: not followed)."""
    from robot_app.perception.foam import Contact
    from robot_app.perception.scene_tracking import ObjectStep, PlaneMotion
    seg = TagSegmenter(ProbeParams(push_capability_n=30.0, width_m=0.05))
    for k in range(frames):
        touch = [Contact(10, 20, -0.02, 0.01, 3.0, False, 0.004)] if k >= 2 else []
        step = None
        if k >= 2 and object_dx_per_frame is not None:
            step = ObjectStep(PlaneMotion(object_dx_per_frame, 0.0, 0.0, 30, 30), False,
                              False)
        seg.update(0.033 * k, (0.001 * k, 0.0), touch, [None] * len(touch), False, None,
                   step)
    return seg


def test_motion_needs_the_object_to_go_with_the_rod_where_the_camera_follows_it():
    """A steady rod is motion only if the object is not seen standing still in the world:
    an object the platform closes in on (it comes towards the camera by the platform's
    travel) is fixed, however steady the rod reads."""
    pushed = _push(0.0)                       # still in the image: it goes with the rod
    assert "motion" in names_of(pushed)
    fixed = _push(-0.001)                     # comes towards the camera: it stands
    assert "motion" not in names_of(fixed)
    assert fixed.tag().fixed is True
    unseen = _push(None)                      # no features followed: the rod alone says
    assert "motion" in names_of(unseen)


def names_of(seg) -> list[str]:
    return [e.name for e in seg.events]


def test_a_motion_the_force_then_contradicts_is_withdrawn():
    """A touch that does not grow (an object's edge nearing the rod's reads 0.3 N) looks
    like motion over the first millimetres of driving; then the real contact climbs to
    8 N and the object breaks away and slides at 7.5 N. The motion is withdrawn when the
    force climbs past it, the contact starts where the climb began, and the tag is the
    real push's."""
    from robot_app.perception.foam import Contact
    seg = TagSegmenter(ProbeParams(push_capability_n=30.0, width_m=0.02))
    forces = [0.0] * 3 + [0.3] * 6 + [2.5, 5.0, 8.0] + [7.5] * 20
    for k, f in enumerate(forces):
        touch = [Contact(10, 20, -0.02, 0.01, f, False, 0.0002 + f * 5e-4)] if f else []
        seg.update(0.033 * k, (0.0013 * k, 0.0), touch, [0.0] * len(touch), False, None,
                   None)
    events = {e.name: e.t_s for e in seg.events}
    assert "motion" in events and events["motion"] > 0.033 * 9      # the second one
    assert events["contact"] == pytest.approx(0.033 * 8, abs=1e-3)  # where the climb began
    tag = seg.tag()
    assert tag.static_friction_n == pytest.approx(8.0)
    assert tag.dynamic_friction_n == pytest.approx(7.5, abs=0.05)
    assert tag.fixed is False

"""The probe one frame at a time (ProbeSession) and the probe's stop rule
(TagSegmenter.stop_reason, SPEC section 7): stepping a rendered or recorded probe gives
what acquire() gives; the stop conditions fire where they hold and not before contact."""

import math

import cv2
import pytest

from robot_app.perception.foam import Contact
from robot_app.perception.probe import (
    ProbeSession,
    ProbeStep,
    acquire_probe,
    read_probe,
    write_probe,
)
from robot_app.perception.tag_acquisition import ProbeParams, TagSegmenter
from tests.sensor_helpers import foam
from tests.test_tag_acquisition import CAM, names, probe

KINDS = {"line", "segment", "corner", "circle"}


def frames(run):
    return [(t, img, (p[0], p[1])) for t, img, p in zip(run.t_s, run.frames, run.platform,
                                                          strict=True)]


def stepped(name: str, params: ProbeParams | None = None):
    run, _ = probe(name)
    s = ProbeSession(CAM, foam(), params)
    return run, s, [s.step(*f) for f in frames(run)]


# -- the session against acquire()

@pytest.mark.parametrize("name", ["pc_tower", "stool", "door"])
def test_stepping_a_rendered_probe_gives_what_acquire_gives(name):
    _, acq = probe(name)
    _, s, steps = stepped(name)
    assert s.result() == acq                       # tag, events, timeline, textureless
    assert list(steps[-1].events) == acq.events == s.events


def test_stepping_a_recorded_probe_gives_what_acquire_probe_gives(tmp_path):
    run, _ = probe("stool")
    d = write_probe(tmp_path / "stool", CAM, foam(), 20.0, 0.04, run.frames, run.t_s,
                    [(t, *p) for t, p in zip(run.t_s, run.platform, strict=True)])
    rec = read_probe(d)
    params = ProbeParams(push_capability_n=rec.push_capability_n, width_m=rec.foam.width_m)
    s = ProbeSession(rec.camera, rec.foam, params)
    for path, t in zip(rec.frames, rec.t_s, strict=True):
        s.step(float(t), cv2.imread(str(path), cv2.IMREAD_COLOR), rec.pose_at(float(t)))
    acq = acquire_probe(rec)
    assert s.result() == acq
    assert acq.tag.fixed is False and names(acq)[:2] == ["contact", "motion"]


def test_probe_steps_are_sane():
    run, s, steps = stepped("stool")
    assert all(isinstance(st, ProbeStep) for st in steps) and s.last is steps[-1]
    assert [st.t_s for st in steps] == run.t_s
    for st in steps:
        assert st.force_n == pytest.approx(sum(c.force_n for c in st.contacts))
        if st.contacts:
            main = max(st.contacts, key=lambda c: c.force_n)
            assert st.delta_m == main.peak_delta_m
            assert st.primitive is None or st.primitive in KINDS
        else:
            assert st.delta_m == 0.0 and st.primitive is None
    # the events only grow, in order
    for a, b in zip(steps, steps[1:], strict=False):
        assert b.events[:len(a.events)] == a.events
    contact = next(k for k, st in enumerate(steps) if "contact" in [e.name for e in st.events])
    assert all(st.stop is None for st in steps[:contact])
    assert all(st.force_n <= 0.05 for st in steps[:contact])
    assert 0 < contact < len(steps) - 10
    assert any(st.primitive in KINDS for st in steps)
    tl = s.result().timeline
    assert [st.platform_m for st in steps] == tl.platform_m
    assert [st.object_m for st in steps] == tl.object_m
    assert all(b.object_m >= a.object_m for a, b in zip(steps, steps[1:], strict=False))
    # the platform's travel is the odometry's up to the touch and the camera's ego-motion
    # from the floor after it: within a thousandth of what the simulated platform drove
    assert steps[-1].platform_m == pytest.approx(math.dist(run.platform[0][:2],
                                                           run.platform[-1][:2]), rel=1e-3)
    first = next(k for k, st in enumerate(steps) if st.contacts)
    assert all(smp.odometry for smp in s.segmenter.samples[1:first + 1])
    # after the touch, the odometry's steps only until the camera has agreed with the
    # wheels over its first unloaded millimetres
    after = [smp.odometry for smp in s.segmenter.samples[first + 1:]]
    trusted = after.index(False)
    assert s.travel.verified is True and trusted <= 3 and not any(after[trusted:])
    # the stool is pushed at about its friction (7.5 N): no stop condition at the default
    # budget's 2 cm, which the simulator counts from the true touch, before the rod sees it
    assert not any(st.stop in ("capability", "densification") for st in steps)
    # the behaviour's view
    assert s.moving and s.in_contact is (steps[-1].force_n > s.params.contact_force_n)
    assert s.stop == steps[-1].stop


# -- the stop rule on rendered probes

def test_a_low_capability_on_a_fixed_object_stops_on_capability():
    cap = 5.0
    _, s, steps = stepped("pc_tower", ProbeParams(push_capability_n=cap,
                                                  width_m=foam().width_m))
    assert {st.stop for st in steps} == {None, "capability"}
    for st in steps:
        assert (st.stop == "capability") is (st.force_n >= cap)
    first = next(k for k, st in enumerate(steps) if st.stop)
    assert steps[first - 1].force_n < cap <= steps[first].force_n
    assert "force_limit" in names(s.result())
    assert s.result().tag.fixed is True


def test_the_default_capability_on_a_fixed_object():
    _, _, steps = stepped("pc_tower")
    first = next(st for st in steps if st.stop)
    assert first.stop == "capability" and first.force_n >= 20.0


def test_a_movable_object_stops_on_moved_past_width():
    budget = 0.01                                     # half the rod: the probe is 1.8 cm
    _, s, steps = stepped("stool", ProbeParams(width_m=budget))
    contact = next(k for k, st in enumerate(steps) if st.events
                   and st.events[0].name == "contact")
    assert all(st.stop is None for st in steps[:contact])
    first = next(k for k, st in enumerate(steps) if st.stop)
    assert steps[first].stop == "moved_past_width"
    past = [steps[k].platform_m - steps[contact].platform_m for k in (first - 1, first)]
    assert past[0] <= budget < past[1]                # the platform drives straight on
    assert "moved_past_width" in names(s.result()) and s.result().tag.fixed is False


# -- the stop rule on the segmenter alone

def touch(force_n: float, peak_m: float = 0.004, saturated: bool = False) -> list[Contact]:
    return [Contact(10, 20, -0.02, 0.01, force_n, saturated, peak_m)]


def test_nothing_stops_before_contact():
    seg = TagSegmenter(ProbeParams(push_capability_n=5.0, width_m=0.02))
    for k in range(20):                               # 10 cm of driving, no touch
        seg.update(0.05 * k, (0.005 * k, 0.0), [])
        assert seg.stop_reason() is None and not seg.in_contact
    seg.update(1.0, (0.1, 0.0), touch(0.01))          # below the contact force
    assert seg.stop_reason() is None and not seg.events


def test_capability_is_the_total_force():
    seg = TagSegmenter(ProbeParams(push_capability_n=5.0, width_m=0.02))
    seen = []
    for k, f in enumerate([0.0, 1.0, 2.0, 2.4, 2.6, 3.0]):
        two = [Contact(5, 9, -0.05, -0.04, f, False, 0.002),
               Contact(20, 25, 0.03, 0.04, f, False, 0.002)] if f else []
        seg.update(0.05 * k, (0.0005 * k, 0.0), two)
        seen.append(seg.stop_reason())
    assert seen == [None, None, None, None, "capability", "capability"]
    assert "force_limit" in [e.name for e in seg.events] and seg.in_contact


def test_moved_past_width_counts_from_the_contact():
    seg = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    seen = []
    for k in range(40):                               # 2.5 mm per frame, friction 3 N
        x = 0.0025 * k
        seg.update(0.05 * k, (x, 0.0), touch(3.0) if x >= 0.05 else [])
        seen.append((round(x - 0.05, 4), seg.stop_reason()))
    assert all(r is None for past, r in seen if past <= 0.0175)
    assert all(r == "moved_past_width" for past, r in seen if past >= 0.0225)
    assert "moved_past_width" in [e.name for e in seg.events]


def test_densification_from_the_main_contact_comes_first():
    seg = TagSegmenter(ProbeParams(push_capability_n=5.0, width_m=0.02))
    seg.update(0.0, (0.0, 0.0), [])
    seg.update(0.05, (0.001, 0.0), touch(2.0))
    assert seg.stop_reason() is None
    # the main contact's own flag counts even when the caller passes saturated=False
    seg.update(0.1, (0.002, 0.0), touch(6.0, 0.012, saturated=True))
    assert seg.stop_reason() == "densification"
    assert "densification" in [e.name for e in seg.events]
    seg.update(0.15, (0.003, 0.0), touch(6.0))
    assert seg.stop_reason() == "capability"          # each frame on its own
    seg.update(0.2, (0.004, 0.0), touch(3.0), saturated=True)
    assert seg.stop_reason() == "densification"


def test_a_fall_stops_and_stopped_does_not():
    seg = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    for k, f in enumerate([0.0, 1.0, 1.5, 2.0, 0.0, 0.0, 0.0]):   # tips over, force gone
        seg.update(0.05 * k, (0.002 * k, 0.0), touch(f) if f else [])
    assert "fall" in [e.name for e in seg.events] and seg.stop_reason() == "fall"
    still = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    for k in range(10):                               # pushes 3 N, then stands still
        x = 0.002 * min(k, 5)
        still.update(0.05 * k, (x, 0.0), touch(3.0) if k else [])
    assert "stopped" in [e.name for e in still.events]
    assert still.stop_reason() is None


def _lost_track(force_after: list[float]) -> TagSegmenter:
    """Pushing at 3 N, the object's track is lost at once on frame 4; ``force_after``
    is what the foam reads from that frame on."""
    from robot_app.perception.scene_tracking import ObjectStep
    seg = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    forces = [0.0, 3.0, 3.0, 3.0] + force_after
    for k, f in enumerate(forces):
        step = ObjectStep(None, False, lost=(k == 4)) if k else None
        seg.update(0.05 * k, (0.002 * k, 0.0), touch(f) if f else [], object_step=step)
    return seg


def test_a_lost_track_with_the_force_gone_is_a_fall_at_the_loss():
    seg = _lost_track([3.0, 0.0, 0.0])                # the force goes a frame later
    falls = [e.t_s for e in seg.events if e.name == "fall"]
    assert falls == [pytest.approx(0.2)] and seg.stop_reason() == "fall"


def test_a_lost_track_while_the_foam_still_holds_the_object_is_no_fall():
    """Glare or blur loses the features while the rod still presses the object: the
    force says it is there, so it did not fall."""
    seg = _lost_track([3.0, 3.1, 3.0, 3.2, 3.0])
    assert "fall" not in [e.name for e in seg.events] and seg.stop_reason() is None
    assert seg.tag().fall is False


def test_a_tag_on_too_little_evidence_is_refused_as_a_failure():
    """A touch of a fifth of a millimetre, then the platform stops: no
    measurement, a failure saying why; a probe of many frames carries its evidence."""
    seg = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    for k, (x, f) in enumerate([(0.0, 0.0), (0.0003, 1.0), (0.0005, 1.2), (0.0005, 1.2),
                                (0.0005, 1.2)]):
        seg.update(0.05 * k, (x, 0.0), touch(f) if f else [])
    tag = seg.tag()
    assert tag.failures == 1 and not tag.measured and tag.static_friction_n is None
    assert seg.refused.startswith("too little evidence: 3 frames and 0.2 mm")
    good = TagSegmenter(ProbeParams(push_capability_n=20.0, width_m=0.02))
    for k in range(30):                               # 2 mm a frame into 3 N
        good.update(0.05 * k, (0.002 * k, 0.0), touch(3.0) if k >= 5 else [])
    tag = good.tag()
    assert tag.measured and good.refused is None
    assert tag.frames == 25 and tag.travel_m == pytest.approx(0.048)


def test_a_recording_the_disk_cannot_keep_up_with_is_abandoned_cleanly(tmp_path, monkeypatch):
    """Past its timeout a probe's writer stops after the frame it is on: the thread ends
    (an interpreter exiting with it inside the encoder would abort), the folder stays
    ``.partial`` and the error says what happened."""
    import threading
    import time

    import numpy as np

    import robot_app.perception.probe as probe_mod

    encode = cv2.imencode
    started = threading.Event()

    def slow(ext, img, params):
        started.set()
        time.sleep(0.2)
        return encode(ext, img, params)

    monkeypatch.setattr(probe_mod.cv2, "imencode", slow)
    w = probe_mod.ProbeWriter(tmp_path / "box-1", CAM, foam(), 5.0, 0.03)
    for i in range(30):
        w.frame(0.1 * i, np.zeros((8, 8, 3), np.uint8))
    assert started.wait(5.0)
    with pytest.raises(probe_mod.ProbeError, match="left unfinished"):
        w.close(timeout_s=0.3)
    assert not w._thread.is_alive()
    assert "abandoned" in (w.error or "")
    assert not (tmp_path / "box-1").exists() and (tmp_path / "box-1.partial").is_dir()
    written = len(list((tmp_path / "box-1.partial" / "frames").iterdir()))
    assert 1 <= written < 30


def test_a_recording_written_in_time_is_complete(tmp_path):
    import numpy as np

    import robot_app.perception.probe as probe_mod

    w = probe_mod.ProbeWriter(tmp_path / "box-2", CAM, foam(), 5.0, 0.03)
    for i in range(5):
        w.frame(0.1 * i, np.full((8, 8, 3), i, np.uint8))
        w.add_odometry(0.1 * i, 0.001 * i, 0.0, 0.0)
    assert w.close(timeout_s=60.0) == tmp_path / "box-2"
    assert len(list((tmp_path / "box-2" / "frames").iterdir())) == 5
    assert not (tmp_path / "box-2.partial").exists()

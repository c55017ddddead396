"""The probe's platform travel from the camera's ego-motion (the floor beside the rod,
less what the robot's rod and the touched object hide of it), and its fall-back to the
wheels' odometry where too little floor shows; the tag says how much of its travel the
odometry measured (``odometry_travel_m``)."""

import math

import numpy as np
import pytest

from robot_app.haptic_tag import HapticTag, TagError
from robot_app.perception.foam import Contact
from robot_app.perception.platform_travel import SCALE_CHECK_M, PlatformTravel
from robot_app.perception.probe import acquire
from robot_app.perception.scene_tracking import EgoMotion, PlaneMotion, SceneParams, hidden_floor
from robot_app.perception.tag_acquisition import ProbeParams
from sim.foam_camera import Scene
from sim.probe_sequence import simulate_probe
from tests.sensor_helpers import NOISE, foam
from tests.test_tag_acquisition import BODIES, CAM, probe

DROP = 0.012


def _pixel(x: float, y: float, z: float) -> tuple[int, int]:
    u, v = CAM.plane_to_pixel(np.array([[x, y, z]]))[0]
    return int(round(v)), int(round(u))


def test_the_hidden_floor_is_what_stands_behind_the_object():
    m = hidden_floor(CAM, DROP, 0.03, -0.05, 0.05)
    assert m.shape == (CAM.height, CAM.width)
    assert m[_pixel(0.07, 0.0, -DROP)] == 1            # straight behind its face
    assert m[_pixel(0.02, 0.0, -DROP)] == 0            # nearer than its face
    assert m[_pixel(0.05, 0.20, -DROP)] == 0           # well beside it
    # a ray that reaches the floor beside it but crosses its span on the way is hidden
    assert m[_pixel(0.09, 0.07, -DROP)] == 1
    # an object past both ends of the rod hides all the floor beyond its face
    wide = hidden_floor(CAM, DROP, 0.03, -math.inf, math.inf)
    assert wide[_pixel(0.05, 0.20, -DROP)] == 1 and wide[_pixel(0.02, 0.2, -DROP)] == 0


def test_the_floor_patches_leave_out_the_rod_it_stands_on():
    f = foam()
    p = SceneParams(floor_drop_m=0.03)
    ego = EgoMotion(CAM, f.length_m, p, f.width_m)
    bare = EgoMotion(CAM, f.length_m, p, None)
    # the rod's end, on its own top's plane: the floor patch there is hidden by it
    end = _pixel(0.01, f.length_m / 2 - 0.001, 0.0)
    assert ego.mask[end] == 0
    # without the rod's width its footprint is taken out to the patches' far side
    assert 0 < bare.mask.sum() < ego.mask.sum()
    # nothing of either patch lies on the rod's footprint
    s = np.linspace(-f.length_m / 2, f.length_m / 2, 41)
    on_rod = [_pixel(x, y, 0.0) for x in (0.002, 0.01, f.width_m) for y in s]
    inside = [(r, c) for r, c in on_rod if 0 <= r < CAM.height and 0 <= c < CAM.width]
    assert inside and all(ego.mask[r, c] == 0 for r, c in inside)


def _driven(run, gain: float = 1.0, loaded_n: float = 0.0):
    """The run's frames with odometry whose steps report ``gain`` times what was driven
    where the rod took at least ``loaded_n`` (N, by the truth): wheels slipping under
    load (``loaded_n`` 0: everywhere, a wheel scale off)."""
    out, x = [], run.platform[0][0]
    prev = x
    for t, img, p, truth in zip(run.t_s, run.frames, run.platform, run.truth, strict=True):
        loaded = sum(r["force_n"] for r in truth.regions) >= loaded_n
        x += (gain if loaded else 1.0) * (p[0] - prev)
        prev = p[0]
        out.append((t, img, (x, p[1], p[2])))
    return out


def _true_travel(run, acq) -> float:
    at = {e.name: e.t_s for e in acq.events}
    t = np.asarray(run.t_s)
    x = np.array([p[0] for p in run.platform])
    return float(np.interp(at["stopped"], t, x) - np.interp(at["contact"], t, x))


def test_slipping_wheels_do_not_move_the_platform_the_camera_sees():
    # a platform that can push 12 N pushes the stool (8.1 N to break it away): past half
    # its capability the wheels slip, reporting 1.5 times what the platform drove
    run, acq = probe("stool")
    params = ProbeParams(push_capability_n=12.0, width_m=foam().width_m)
    frames = _driven(run, 1.5, loaded_n=6.0)
    slip = acquire(CAM, foam(), frames, params)
    truth = acquire(CAM, foam(), _driven(run), params)
    # the camera's travel, not the wheels': it had agreed with them before they slipped
    assert slip.travel_note is None
    assert slip.tag.travel_m == pytest.approx(truth.tag.travel_m, rel=0.03)
    assert slip.tag.travel_m == pytest.approx(_true_travel(run, acq), rel=0.03)
    at = {e.name: e.t_s for e in acq.events}
    x = np.array([f[2][0] for f in frames])
    wheels = float(np.interp(at["stopped"], run.t_s, x) - np.interp(at["contact"], run.t_s, x))
    assert wheels > 1.2 * _true_travel(run, acq)
    assert slip.tag.odometry_travel_m <= SCALE_CHECK_M + 0.0025
    assert slip.tag.fixed is False
    assert slip.tag.dynamic_friction_n == pytest.approx(truth.tag.dynamic_friction_n, rel=0.02)


def test_a_fixed_object_at_the_platforms_limit_is_measured_by_the_camera():
    # the fixed PC tower pushed to the platform's 20 N: past half of it the wheels slip
    run, _ = probe("pc_tower")
    truth = acquire(CAM, foam(), _driven(run))
    slip = acquire(CAM, foam(), _driven(run, 1.5, loaded_n=10.0))
    assert slip.tag.fixed is True and slip.travel_note is None
    assert slip.tag.odometry_travel_m == 0.0
    assert slip.tag.travel_m == pytest.approx(truth.tag.travel_m, rel=0.03)
    assert slip.tag.deformability == pytest.approx(truth.tag.deformability, abs=0.02)


def test_a_camera_that_disagrees_with_the_wheels_unloaded_is_not_trusted():
    # wheels reporting twice the travel everywhere are as a floor not where the
    # configuration puts it, or frames whose floor does not move: the scale is unknown
    run, acq = probe("stool")
    off = acquire(CAM, foam(), _driven(run, 2.0))
    assert off.travel_note is not None and "floor_drop_m" in off.travel_note
    assert off.tag.odometry_travel_m == pytest.approx(off.tag.travel_m)
    assert off.tag.travel_m == pytest.approx(2.0 * _true_travel(run, acq), rel=0.03)


def test_a_floor_without_texture_falls_back_to_the_odometry_and_says_so():
    scene = Scene(**NOISE, floor_texture="none")
    run = simulate_probe(CAM, foam(), BODIES["stool"], scene=scene)
    acq = acquire(CAM, foam(), _driven(run, 1.5, loaded_n=2.0))
    assert acq.refused is None and acq.tag.fixed is False
    # the wheels measured it all: their 1.5 times the travel, and the tag says so
    assert acq.tag.odometry_travel_m == pytest.approx(acq.tag.travel_m)
    assert acq.tag.travel_m > 1.2 * _true_travel(run, acq)
    assert acq.tag.to_json()["odometry_travel_m"] == acq.tag.odometry_travel_m


def test_the_odometry_share_is_kept_summed_and_checked():
    a = HapticTag(static_friction_n=1.0, explorations=1, frames=10, travel_m=0.02,
                  odometry_travel_m=0.005)
    back = HapticTag.from_json(a.to_json())
    assert back.odometry_travel_m == 0.005
    both = back.refine(HapticTag(static_friction_n=2.0, explorations=1, frames=5,
                                 travel_m=0.01, odometry_travel_m=0.01))
    assert both.travel_m == pytest.approx(0.03) and both.odometry_travel_m == pytest.approx(0.015)
    assert "odometry_travel_m" not in HapticTag(explorations=1, frames=3,
                                                travel_m=0.01).to_json()
    with pytest.raises(TagError, match=r"tag\.odometry_travel_m = 0\.03: must not exceed"):
        HapticTag.from_json({"explorations": 1, "travel_m": 0.02, "odometry_travel_m": 0.03})
    with pytest.raises(TagError, match=r"odometry_travel_m = -1"):
        HapticTag.from_json({"explorations": 1, "odometry_travel_m": -1})


def test_platform_travel_takes_the_camera_from_the_touch_and_the_wheels_otherwise():
    f = foam()
    travel = PlatformTravel(CAM, f)
    seen: list[PlaneMotion | None] = []
    travel.ego.update = lambda image, hidden: seen.pop(0)
    img = np.zeros((CAM.height, CAM.width, 3), np.uint8)
    north = math.pi / 2                 # the robot heads along the odometry's +y
    # before the touch: the odometry's steps, while the camera is checked against them
    # over the first 5 mm (2.5 mm twice, agreeing), then left to rest
    seen += [None, PlaneMotion(0.00249, 0.0, 0.0, 20, 20)]
    assert travel.step(img, (1.0, 1.995), north) == ((1.0, 1.995), True)
    assert travel.step(img, (1.0, 1.9975), north) == (pytest.approx((1.0, 1.9975)), True)
    assert travel.verified is None
    seen.append(PlaneMotion(0.00251, 0.0, 0.0, 20, 20))
    assert travel.step(img, (1.0, 2.0), north) == (pytest.approx((1.0, 2.0)), True)
    assert travel.verified is True and travel.scale_ratio == pytest.approx(1.0)
    assert travel.step(img, (1.0, 2.003), north) == (pytest.approx((1.0, 2.003)), True)
    touch = Contact(i0=10, i1=20, s1_m=-0.02, s2_m=0.01, force_n=0.5, saturated=False,
                    peak_delta_m=0.003)
    travel.touch(touch, None, 82)
    assert travel.occluder == pytest.approx((f.width_m - 0.003, -0.04, 0.03))
    # from the touch on the camera's steps (its first one again from afresh)
    seen += [None, PlaneMotion(0.00101, 0.0, 0.0, 20, 20)]
    assert travel.step(img, (1.0, 2.0035), north, 0.5)[1] is True
    (x, y), odo = travel.step(img, (1.0, 2.0045), north, 0.5)
    assert not odo and (x, y) == pytest.approx((1.0, 2.00451))
    # loaded to 15 N (past half the 20 N the platform can push), the wheels report
    # 2 mm, the floor 1 mm ahead (the platform's x): slip; the step is the camera's,
    # along the heading
    seen.append(PlaneMotion(0.001, 0.0, 0.0, 20, 20))
    (x, y), odo = travel.step(img, (1.0, 2.0065), north, 15.0)
    assert not odo and (x, y) == pytest.approx((1.0, 2.00551))
    # the camera measured nothing: the odometry's own step
    seen.append(None)
    (x, y), odo = travel.step(img, (1.0, 2.0085), north, 15.0)
    assert odo and (x, y) == pytest.approx((1.0, 2.00751))
    # the wheels stand still: so does the platform, whatever the camera's noise says
    seen.append(PlaneMotion(0.0003, 0.0001, 0.0, 20, 20))
    assert travel.step(img, (1.0, 2.0085), north, 15.0) == (pytest.approx((1.0, 2.00751)),
                                                            False)
    assert not seen
    assert (travel.ego_frames, travel.odometry_frames) == (2, 5)
    # a contact over an end of the rod: its object reaches past it, the span unbounded
    travel.touch(Contact(i0=0, i1=20, s1_m=-0.12, s2_m=0.01, force_n=2.0, saturated=False,
                         peak_delta_m=0.004), None, 82)
    assert travel.occluder[1] == -math.inf and travel.occluder[2] >= 0.03


def test_platform_travel_keeps_the_wheels_when_the_floor_does_not_move():
    travel = PlatformTravel(CAM, foam())
    travel.ego.update = lambda image, hidden: PlaneMotion(0.0, 0.0, 0.0, 20, 20)
    img = np.zeros((CAM.height, CAM.width, 3), np.uint8)
    travel.step(img, (0.0, 0.0), 0.0)
    steps = [travel.step(img, (0.001 * k, 0.0), 0.0) for k in range(1, 4)]
    travel.touch(Contact(i0=10, i1=20, s1_m=-0.02, s2_m=0.01, force_n=0.3,
                         saturated=False, peak_delta_m=0.001), None, 82)
    steps += [travel.step(img, (0.001 * k, 0.0), 0.0, 0.3) for k in range(4, 10)]
    assert travel.verified is False and travel.scale_ratio == 0.0
    assert "0.00 times the wheels' travel" in travel.scale_note
    assert all(odo for _, odo in steps) and steps[-1][0] == pytest.approx((0.009, 0.0))

"""Scene tracking on rendered sequences (SPEC section 6): the approach detector before contact
and on a bare floor, its retraining after a floor change, and the platform's ego-motion from
the floor beside the rod."""

import math

import numpy as np
import pytest

from drivers.interfaces import Pose2D
from robot_app.mapping.scan_match import compose
from robot_app.perception.scene_tracking import ApproachDetector, EgoMotion, ObjectMotion
from sim.foam_camera import Scene, SceneObject
from sim.foam_rod import Circle
from sim.probe_sequence import drive_frames
from tests.sensor_helpers import NOISE, camera, foam
from tests.test_tag_acquisition import CAM, probe


def integrate(ego, frames):
    est = Pose2D()
    steps = 0
    for img in frames:
        m = ego.update(img)
        if m is not None:
            est = compose(est, Pose2D(m.dx_m, m.dy_m, m.dtheta_rad))
            steps += 1
    return est, steps


def test_ego_motion_within_5_percent_over_a_push():
    run, _ = probe("stool")                  # the floor streams past; the stool is pushed
    est, steps = integrate(EgoMotion(CAM, foam().length_m), run.frames)
    true = run.platform[-1][0] - run.platform[0][0]
    assert steps >= len(run.frames) - 2
    assert math.hypot(est.x, est.y) == pytest.approx(true, rel=0.05)
    assert abs(est.y) < 0.05 * true and abs(est.theta) < 0.01


@pytest.mark.parametrize("full", [False, True])
def test_ego_motion_follows_an_arc(full):
    cam = camera() if full else CAM
    frames, poses = drive_frames(cam, foam(), speed_m_s=0.08, turn_rad_s=0.3, seconds=1.5,
                                 scene=Scene(**NOISE))
    est, _ = integrate(EgoMotion(cam, foam().length_m), frames)
    truth = Pose2D(*poses[-1])
    travelled = sum(math.dist(a[:2], b[:2]) for a, b in zip(poses, poses[1:], strict=False))
    assert math.hypot(est.x - truth.x, est.y - truth.y) < 0.05 * travelled
    assert est.theta == pytest.approx(truth.theta, abs=0.02)


def test_approach_detector_fires_before_contact_and_sees_it_coming():
    run, _ = probe("stool")
    det = ApproachDetector(CAM.height)
    contact = next(k for k, tr in enumerate(run.truth) if tr is not None
                   and tr.delta_m.max() > 1e-4)
    seen = [det.update(img) for img in run.frames[:contact]]
    first = next(k for k, a in enumerate(seen) if a.obstacle)
    assert first < contact
    rows = [a.nearest_row for a in seen if a.obstacle]
    assert rows[-1] > rows[0]                   # it comes down the image as it nears


def test_approach_detector_is_quiet_on_a_bare_moving_floor_and_retrains_after_a_change():
    # from a grey carpet onto brown tiles (another colour and grain)
    frames, _ = drive_frames(CAM, foam(), seconds=3.0, scene=Scene(**NOISE),
                             floor_change_at_s=1.5,
                             new_floor={"floor_colour": (60, 100, 150),
                                        "floor_texture_scale_m": 0.008})
    det = ApproachDetector(CAM.height)
    seen = [det.update(img) for img in frames]
    change = 30                                  # 1.5 s at 20 frames/s
    assert not any(a.obstacle for a in seen[:change])
    assert any(a.floor_changed for a in seen[change:change + 2])
    assert not any(a.obstacle for a in seen[change + det.p.retrain_frames + 2:])


def test_object_motion_sees_a_turn_and_a_fall():
    cam = CAM
    body = SceneObject("vase", Circle(0.07, 0.0, 0.04), height_m=0.12, colour=(160, 120, 60))
    om = ObjectMotion(cam)
    om.start(0.03, -0.04, 0.04, circle=(0.07, 0.0, 0.04))
    from sim.foam_camera import render
    steps = []
    for k in range(8):
        obj = body.moved(0.0, 0.0, -0.02 * k)
        steps.append(om.update(render(cam, foam(), Scene(objects=(obj,), seed=k,
                                                         **NOISE))[0]))
    assert steps[-1].turned_rad == pytest.approx(-0.14, abs=0.02)
    from dataclasses import replace
    gone = replace(body.moved(0.0, 0.0, -0.16), opacity=0.2, blur_px=6.0)
    fall = om.update(render(cam, foam(), Scene(objects=(gone,), seed=9, **NOISE))[0])
    assert fall.lost and not any(s.lost for s in steps)
    assert not any(s.textureless for s in steps)


def test_floor_texture_is_fixed_to_the_world():
    from sim.foam_camera import render
    a = render(CAM, foam(), Scene(floor_pose=(0.0, 0.0, 0.0), noise_sigma=0))[0]
    b = render(CAM, foam(), Scene(floor_pose=(0.01, 0.0, 0.0), noise_sigma=0))[0]
    same = render(CAM, foam(), Scene(floor_pose=(0.01, 0.0, 0.0), noise_sigma=0))[0]
    assert np.array_equal(b, same)                   # deterministic
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0   # the floor moved


def test_the_noise_estimate_reads_the_camera_noise_on_flat_and_textured_surfaces():
    import cv2

    from robot_app.perception.scene_tracking import noise_sigma
    from sim.foam_camera import render
    gray_per_channel = math.sqrt(0.114 ** 2 + 0.587 ** 2 + 0.299 ** 2)   # BGR -> gray
    for texture in ("none", "noise"):
        box = SceneObject("box", Circle(0.09, 0.0, 0.05), height_m=0.12, texture=texture)
        img = render(CAM, foam(), Scene(objects=(box,), noise_sigma=10.0, seed=4))[0]
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        mask = np.zeros(gray.shape, np.uint8)
        mask[: gray.shape[0] // 3, gray.shape[1] // 3: 2 * gray.shape[1] // 3] = 1
        assert noise_sigma(gray, mask) == pytest.approx(10.0 * gray_per_channel, rel=0.15)


@pytest.mark.parametrize("sigma", [2.0, 12.0])
def test_textureless_is_told_from_textured_at_any_camera_noise(sigma):
    def step(texture):
        body = SceneObject("box", Circle(0.07, 0.0, 0.04), height_m=0.12, texture=texture,
                           colour=(90, 160, 90))
        om = ObjectMotion(CAM)
        om.start(0.03, -0.04, 0.04, circle=(0.07, 0.0, 0.04))
        from sim.foam_camera import render
        return [om.update(render(CAM, foam(), Scene(objects=(body,), seed=k,
                                                    noise_sigma=sigma))[0]) for k in range(3)]
    assert all(s.textureless for s in step("none"))
    assert not any(s.textureless for s in step("noise"))


def test_plane_masks_from_kept_rays_match_masks_made_afresh_for_every_camera():
    """A mask from the rays kept for a camera is the mask its own pixels give; another
    camera (here binned to half the resolution) gets rays of its own, not the first's."""
    import cv2

    from robot_app.perception.scene_tracking import MASK_STEP, mask_rays, plane_mask

    def afresh(cam, z_m, inside):
        vv, uu = np.mgrid[0:cam.height:MASK_STEP, 0:cam.width:MASK_STEP]
        xy = cam.pixel_to_plane(np.stack([uu.ravel(), vv.ravel()], axis=1).astype(float),
                                z_m)
        small = inside(xy[:, 0], xy[:, 1]).reshape(uu.shape).astype(np.uint8)
        return cv2.resize(small, (cam.width, cam.height), interpolation=cv2.INTER_NEAREST)

    def inside(x, y):
        return (x > 0.05) & (x < 0.2) & (np.abs(y) < 0.08)

    full = camera()
    half = full.scaled(0.5)
    for cam in (full, half, full):
        for z in (0.0, -0.03):
            got = plane_mask(cam, z, inside)
            assert got.shape == (cam.height, cam.width) and got.any()
            assert np.array_equal(got, afresh(cam, z, inside))
    assert mask_rays(full)[0] is mask_rays(full)[0]
    assert len(mask_rays(half)[0]) < len(mask_rays(full)[0])

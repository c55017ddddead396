"""Other cameras, resolutions and a curved mounting plate: the rough rod position comes
from the two calibration files alone."""

from dataclasses import replace

import pytest

from robot_app.perception.camera import look_down_camera
from robot_app.perception.snake import FoamTracker
from sim.foam_camera import Scene, SceneObject, render
from sim.foam_objects import cylinder, depth_for_force, small_plate
from tests.sensor_helpers import NOISE, foam

CAMERAS = {
    "640x360 straight down": dict(width=640, height=360, hfov_deg=70, tilt_deg=0.0,
                                  height_m=0.16, dist=(0.0, 0.0, 0.0, 0.0, 0.0)),
    "1280x720 tilted, barrel": dict(width=1280, height=720, hfov_deg=78, tilt_deg=15.0,
                                    height_m=0.22, dist=(-0.12, 0.03, 0.001, -0.001, 0.0)),
}


@pytest.mark.parametrize("name", sorted(CAMERAS))
def test_other_cameras(name):
    cam = look_down_camera(**CAMERAS[name])
    f = foam()
    d = depth_for_force(f, lambda x: cylinder(f, x, 0.02, 0.08), 3.0)
    tr = FoamTracker(cam, f)
    tr.initialise(render(cam, f, Scene(seed=1, **NOISE))[0])
    img, truth = render(cam, f, Scene(objects=(SceneObject("bin", cylinder(f, d, 0.02, 0.08)),),
                                      seed=2, **NOISE))
    m = tr.track(img)
    assert len(m.contacts) == 1
    assert m.contacts[0].force_n == pytest.approx(truth.regions[0]["force_n"], abs=0.2)


def test_curved_mounting_plate():
    f = replace(foam(), mounting_radius_m=0.3)
    cam = look_down_camera()
    shape = small_plate(f, 0.0, 0.0, 0.04)
    d = depth_for_force(f, lambda x: small_plate(f, x, 0.0, 0.04), 2.0)
    shape = small_plate(f, d, 0.0, 0.04)
    tr = FoamTracker(cam, f)
    tr.initialise(render(cam, f, Scene(seed=1, **NOISE))[0])
    img, truth = render(cam, f, Scene(objects=(SceneObject("box", shape),), seed=3, **NOISE))
    m = tr.track(img)
    assert sum(c.force_n for c in m.contacts) == pytest.approx(
        sum(r["force_n"] for r in truth.regions), abs=0.15)


@pytest.mark.parametrize("shift_px", [(0.0, 15.0), (0.0, -22.0), (12.0, 0.0)])
def test_rough_rod_position_may_be_off_by_a_few_mm(shift_px):
    """The camera file's rod is where the real one is to a few millimetres: the inner
    snake snaps point by point from the middle outwards."""
    import numpy as np

    from tests.sensor_helpers import camera
    cam = camera()
    f = foam()
    d = depth_for_force(f, lambda x: cylinder(f, x, 0.02, 0.08), 3.0)
    scene_idle = Scene(seed=1, shake_px=shift_px, **NOISE)
    objs = (SceneObject("bin", cylinder(f, d, 0.02, 0.08)),)
    img, truth = render(cam, f, Scene(objects=objs, seed=2, shake_px=shift_px, **NOISE))
    tr = FoamTracker(cam, f)
    tr.initialise(render(cam, f, scene_idle)[0])
    moved = np.abs(tr.inner_idle - tr.inner_model_px).max(axis=0)
    if shift_px[1]:                              # across the rod: it found the real edge
        assert moved[1] > 0.6 * abs(shift_px[1])
    m = tr.track(img)
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.regions[0]["force_n"],
                                                               abs=0.2)


@pytest.mark.parametrize("shift_px", [300, 700])
def test_the_rod_partly_out_of_the_image_is_unseen_never_contact(shift_px):
    """The principal point moved so the rod's left end leaves the image: idle frames read
    no contact (without the mask these shifts read 2 and 4 spurious ones over six
    frames), the stretch out of view is reported, and a press in view still reads
    right."""
    from tests.sensor_helpers import camera
    cam = camera()
    k = cam.K.copy()
    k[0, 2] += shift_px
    away = replace(cam, K=k)
    f = foam()
    tr = FoamTracker(away, f)
    tr.initialise(render(away, f, Scene(seed=1, **NOISE))[0])
    for seed in range(2, 8):
        m = tr.track(render(away, f, Scene(seed=seed, **NOISE))[0])
        assert m.contacts == [], (seed, m.contacts)
    assert len(m.unseen) == 1
    s1, s2 = m.unseen[0]
    assert s1 == -f.length_m / 2 and -0.1 < s2 < 0.0           # the left end, out of view
    d = depth_for_force(f, lambda x: cylinder(f, x, 0.03, 0.04), 3.0)
    img, truth = render(away, f, Scene(objects=(SceneObject("c", cylinder(f, d, 0.03, 0.04)),),
                                       seed=9, **NOISE))
    m = tr.track(img)
    assert len(m.contacts) == 1 and m.contacts[0].s1_m > s2
    want = sum(r["force_n"] for r in truth.regions)
    assert abs(m.contacts[0].force_n - want) <= 0.2 * want

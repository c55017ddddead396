"""The simulated camera: frames rendered from the world's physics, read by the real foam
tracker, give the force the physics applies (simulator issue, section 6)."""

import numpy as np

from drivers.interfaces import Pose2D
from robot_app.perception.snake import FoamTracker
from sim.foam_camera import Scene
from sim.sim_camera import SimCamera
from sim.sim_drivers import SimClock
from sim.world import ObjectSpec, World
from tests.sensor_helpers import NOISE, camera, foam

SQUARE = ((-0.05, -0.06), (0.05, -0.06), (0.05, 0.06), (-0.05, 0.06))


def test_frames_show_the_force_the_physics_applies():
    cam = camera().scaled(0.5)
    w = World(foam(), [ObjectSpec("box", Pose2D(0.265, 0.0, 0.0), vertices=SQUARE,
                                  fixed=True)])
    sc = SimCamera(w, cam, {"box": {"colour": (40, 90, 160), "height_m": 0.12}},
                   Scene(**NOISE))
    clock = SimClock(w)
    first = sc.read()
    assert first.index == 0 and first.image.shape == (cam.height, cam.width, 3)
    tr = FoamTracker(cam, foam())
    tr.initialise(first.image)
    pairs = []
    for _ in range(30):
        w.drive(0.02, 0.0)
        clock.advance(0.05)
        f = w.reading.force_n.get("box", 0.0)
        if 1.0 < f < 20.0:
            m = tr.track(sc.read().image)
            pairs.append((f, sum(c.force_n for c in m.contacts)))
    assert len(pairs) >= 5
    truth, seen = np.array(pairs).T
    assert np.all(np.abs(seen - truth) <= 0.1 * truth + 0.2)


def test_the_camera_sees_the_floor_move_with_the_robot():
    cam = camera().scaled(0.25)
    w = World(foam(), [])
    sc = SimCamera(w, cam, scene=Scene(noise_sigma=0.0))
    a = sc.read().image
    w.drive(0.2, 0.0)
    SimClock(w).advance(0.5)
    b = sc.read().image
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0
    assert b.shape == a.shape and sc.index == 2



def test_a_toppling_object_is_drawn_going_over_then_gone():
    from sim.sim_camera import FALL_S
    tall = ObjectSpec("cleaner", Pose2D(0.25, 0.0, 0.0), mass_kg=0.5, radius_m=0.04,
                      tip_height_m=0.5, base_half_m=0.04)
    w = World(foam(), [tall])
    sc = SimCamera(w, camera().scaled(0.25), {"cleaner": {"height_m": 0.6}})
    while not w.objects["cleaner"].fallen and w.t < 5.0:
        w.drive(0.05, 0.0)
        w.step()
    assert w.objects["cleaner"].fallen
    start = sc.objects_in_view()[0]
    w.run(FALL_S / 2)
    half = sc.objects_in_view()[0]
    assert half.opacity < start.opacity and half.blur_px > start.blur_px
    assert half.shape.x > start.shape.x + 0.02                # its top swings away
    w.run(FALL_S)
    assert sc.objects_in_view() == ()

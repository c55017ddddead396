"""The simulated camera: frames rendered from the world's physics, read by the real foam
tracker, give the force the physics applies; frames follow simulated time and are
rendered only when read."""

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
    sc.open()
    clock = SimClock(w)
    first = sc.latest()
    assert first.index == 0 and first.image.shape == (cam.height, cam.width, 3)
    tr = FoamTracker(cam, foam())
    tr.initialise(first.image)
    pairs = []
    for _ in range(30):
        w.drive(0.02, 0.0)
        clock.advance(0.05)
        f = w.reading.force_n.get("box", 0.0)
        if 1.0 < f < 20.0:
            m = tr.track(sc.latest().image)
            pairs.append((f, sum(c.force_n for c in m.contacts)))
    assert len(pairs) >= 5
    truth, seen = np.array(pairs).T
    assert np.all(np.abs(seen - truth) <= 0.1 * truth + 0.2)


def test_the_camera_sees_the_floor_move_with_the_robot():
    cam = camera().scaled(0.25)
    w = World(foam(), [])
    sc = SimCamera(w, cam, scene=Scene(noise_sigma=0.0))
    sc.open()
    a = sc.latest().image
    w.drive(0.2, 0.0)
    SimClock(w).advance(0.5)
    b = sc.latest()
    assert np.abs(a.astype(int) - b.image.astype(int)).mean() > 1.0
    assert b.image.shape == a.shape and b.index == 15           # 0.5 s at 30 Hz
    assert sc.renders == 2                                      # only the frames read


def test_frames_follow_simulated_time_drawn_only_when_looked_at():
    cam = camera().scaled(0.25)
    w = World(foam(), [])
    sc = SimCamera(w, cam, scene=Scene(noise_sigma=2.0), seed=3, fps=10.0)
    assert sc.latest() is None                                  # not open yet
    sc.open()
    clock = SimClock(w)
    first = sc.latest()
    assert sc.renders == 0                                      # taken, not yet drawn
    assert first.image is not None
    assert sc.renders == 1
    clock.advance(0.05)
    assert sc.latest() is first and sc.renders == 1             # the same period
    clock.advance(0.3)                                          # t = 0.35: period 3
    third = sc.latest()
    assert third.index == 3 and third.t_s == w.t and sc.renders == 1
    assert third.image is third.image and sc.renders == 2       # drawn once
    assert sc.latest() is third and sc.renders == 2
    # the same world, seed and reads give the same bytes
    w2 = World(foam(), [])
    sc2 = SimCamera(w2, cam, scene=Scene(noise_sigma=2.0), seed=3, fps=10.0)
    sc2.open()
    SimClock(w2).advance(0.35)
    assert sc2.latest().image.tobytes() == third.image.tobytes()


def test_a_frame_drawn_late_shows_the_moment_it_was_taken():
    """The rod pressed into a box, the frame taken, then the robot backs off and the box
    is pushed on before anyone looks: the pixels are those of the moment of taking, byte
    for byte what an eager render of a twin world shows at that moment."""
    def rig():
        box = ObjectSpec("box", Pose2D(0.3, 0.0, 0.0), mass_kg=5.0, radius_m=0.06)
        w = World(foam(), [box])
        sc = SimCamera(w, camera().scaled(0.25), scene=Scene(noise_sigma=2.0), seed=5)
        sc.open()
        clock = SimClock(w)
        w.drive(0.1, 0.0)
        clock.advance(1.6)
        return w, sc, clock
    w, sc, clock = rig()
    late = sc.latest()
    assert max(w.reading.delta_m) > 0.002                       # pressing now
    w.objects["box"].body.position = (0.6, 0.1)
    w.drive(-0.2, 0.3)
    clock.advance(1.0)
    w2, sc2, _ = rig()
    assert sc2.latest().image.tobytes() == late.image.tobytes()
    assert sc.latest().image.tobytes() != late.image.tobytes()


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

"""Physics sanity of the simulator's world: friction needs mu m g, an off-centre push
turns, a door wing swings on, a tall light object tips, walls stop the robot, the same
commands give the same world, and step hooks run after each step."""

import math

import numpy as np
import pytest

from drivers.interfaces import Pose2D
from sim.world import G, ObjectSpec, World
from tests.sensor_helpers import foam

SQUARE = ((-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1))


def push(world, seconds, v=0.1):
    out = []
    for _ in range(int(round(seconds / world.dt))):
        world.drive(v, 0.0)
        world.step()
        out.append((world.t, dict(world.reading.force_n),
                    {k: tuple(o.body.position) for k, o in world.objects.items()}))
    return out


def test_an_object_needs_mu_m_g_to_move_then_slides_at_mu_dynamic():
    box = ObjectSpec("box", Pose2D(0.5, 0.0, 0.0), mass_kg=2.0, vertices=SQUARE,
                     mu_static=0.5, mu_dynamic=0.4)
    w = World(foam(), [box])
    body = w.objects["box"].body
    at_start, start = None, None
    forces = []
    # slowly, as a probe drives: the rod is stiff and the box has mass, so a fast touch
    # overshoots by about v sqrt(m k)
    for t, f, at in push(w, 8.0, v=0.03):
        if start is None and at["box"][0] > 0.50005:          # it starts to move
            start, at_start = t, f["box"]
        elif start is not None and t > start + 1.0:
            forces.append(f["box"])
    assert start is not None
    assert at_start == pytest.approx(0.5 * 2.0 * G, rel=0.1)      # static: mu_s m g
    assert np.mean(forces) == pytest.approx(0.4 * 2.0 * G, rel=0.03)  # sliding: mu_d m g
    assert body.velocity.x == pytest.approx(0.03, rel=0.05)         # along with the rod


def test_a_fixed_object_never_moves_and_the_rod_takes_the_push():
    wall = ObjectSpec("pc", Pose2D(0.5, 0.0, 0.0), vertices=SQUARE, fixed=True)
    w = World(foam(), [wall])
    push(w, 3.0)
    assert tuple(w.objects["pc"].body.position) == (0.5, 0.0)
    assert w.robot_pose.x < 0.5 - 0.1 - 0.18                      # the rod is squeezed
    assert max(w.reading.delta_m) > 0.5 * foam().width_m


def test_an_off_centre_push_turns_the_object():
    # only the rod's end touches it, well right of its centre: it turns to the left
    box = ObjectSpec("box", Pose2D(0.5, 0.2, 0.0), mass_kg=1.0, vertices=SQUARE,
                     mu_static=0.4, mu_dynamic=0.3)
    w = World(foam(), [box])
    push(w, 3.0)
    assert w.objects["box"].body.angle > 0.1
    centred = World(foam(), [ObjectSpec("box", Pose2D(0.5, 0.0, 0.0), mass_kg=1.0,
                                        vertices=SQUARE, mu_static=0.4, mu_dynamic=0.3)])
    push(centred, 3.0)
    assert abs(centred.objects["box"].body.angle) < 1e-3      # a centred push does not


def test_a_door_wing_keeps_swinging_after_the_robot_stops():
    wing = ObjectSpec("door", Pose2D(0.48, 0.25, 0.0), mass_kg=3.0,
                      vertices=((-0.02, -0.4), (0.02, -0.4), (0.02, 0.05), (-0.02, 0.05)),
                      hinge=(0.48, 0.3))
    w = World(foam(), [wing])
    push(w, 2.5, v=0.2)
    push(w, 0.5, v=-0.2)                                          # back off and stop
    push(w, 0.5, v=0.0)
    body = w.objects["door"].body
    assert abs(body.angular_velocity) > 0.05
    hinge = body.local_to_world((0.0, 0.05))
    assert math.dist(hinge, (0.48, 0.3)) < 0.01                  # still on its hinge


def test_a_tall_light_object_tips_a_squat_heavy_one_slides():
    tall = ObjectSpec("cleaner", Pose2D(0.45, 0.0, 0.0), mass_kg=0.5, radius_m=0.04,
                      tip_height_m=0.3, base_half_m=0.03)
    squat = ObjectSpec("bin", Pose2D(0.45, 0.0, 0.0), mass_kg=2.0, radius_m=0.15,
                       tip_height_m=0.1, base_half_m=0.15)
    w = World(foam(), [tall])
    push(w, 3.0)
    assert w.objects["cleaner"].fallen and w.objects["cleaner"].fell_at_s is not None
    w2 = World(foam(), [squat])
    push(w2, 4.0)
    assert not w2.objects["bin"].fallen and w2.objects["bin"].body.position.x > 0.5


def test_walls_stop_the_robot():
    w = World(foam(), [], walls=[(1.0, -1.0, 1.0, 1.0)])
    push(w, 6.0, v=0.3)
    assert w.robot_pose.x == pytest.approx(1.0 - 0.18 - 0.01, abs=0.01)


def test_the_same_commands_give_the_same_world():
    def run():
        box = ObjectSpec("box", Pose2D(0.5, 0.05, 0.3), mass_kg=1.5, vertices=SQUARE)
        w = World(foam(), [box])
        push(w, 3.0)
        return tuple(w.objects["box"].body.position), w.objects["box"].body.angle, \
            w.robot_pose
    assert run() == run()


def test_the_robot_keeps_its_start_heading_and_drives_along_it():
    w = World(foam(), [], start=Pose2D(1.0, 2.0, 1.2))
    push(w, 2.0, v=0.2)
    p = w.robot_pose
    assert p.theta == pytest.approx(1.2, abs=1e-3)
    assert math.atan2(p.y - 2.0, p.x - 1.0) == pytest.approx(1.2, abs=1e-3)


def test_a_sprung_face_gives_way_by_the_force_over_its_stiffness():
    k = 3000.0
    soft = ObjectSpec("cushion", Pose2D(0.5, 0.0, 0.0), vertices=SQUARE, fixed=True,
                      face_stiffness_n_m=k)
    hard = ObjectSpec("cushion", Pose2D(0.5, 0.0, 0.0), vertices=SQUARE, fixed=True)
    worlds = {}
    touch = 0.5 - 0.1 - 0.18 - foam().width_m         # the rod meets the face here
    for name, spec in (("soft", soft), ("hard", hard)):
        w = World(foam(), [spec], start=Pose2D(touch - 0.003, 0.0, 0.0))
        push(w, 0.5, v=0.03)                            # the same drive into both
        worlds[name] = w
    s, h = worlds["soft"], worlds["hard"]
    face, f = s.objects["cushion"].face_m, s.reading.force_n["cushion"]
    assert face > 0.001 and h.objects["cushion"].face_m == 0.0
    assert f == pytest.approx(k * face, rel=0.02)                # series springs
    assert max(s.reading.delta_m) < max(h.reading.delta_m) - 0.5 * face
    assert f < h.reading.force_n["cushion"]


STAIRS = [[(0.6, -0.5), (1.5, -0.5), (1.5, 0.5), (0.6, 0.5)]]


def test_cliff_sensors_see_a_drop_before_the_wheels_fall_in_and_then_it_is_stuck():
    w = World(foam(), [], drops=STAIRS)
    first_cliff = None
    while w.t < 8.0 and not w.stuck:
        w.drive(0.2, 0.0)
        w.step()
        if first_cliff is None and w.cliffs():
            first_cliff = (w.robot_pose.x, set(w.cliffs()))
    assert first_cliff is not None and "centre" in first_cliff[1]
    # the centre sensor is 0.85 r ahead of the centre: it sees the edge first
    assert first_cliff[0] == pytest.approx(0.6 - 0.85 * w.rspec.radius_m, abs=0.01)
    assert w.stuck and w.wheel_drops() == {"left", "right"}
    assert w.robot_pose.x == pytest.approx(0.6, abs=0.03)      # the wheels at the edge
    x = w.robot_pose.x
    for _ in range(480):                                       # commands do nothing now
        w.drive(0.3, 1.0)
        w.step()
    assert w.robot_pose.x == pytest.approx(x, abs=0.005)


def test_a_side_sensor_sees_a_drop_on_its_side_only():
    w = World(foam(), [], start=Pose2D(0.0, 0.0, 0.0),
              drops=[[(0.05, 0.1), (0.5, 0.1), (0.5, 0.6), (0.05, 0.6)]])
    assert w.cliffs() == {"left"} and not w.wheel_drops()


def test_lifted_wheels_report_and_the_robot_does_not_drive():
    w = World(foam(), [])
    w.lifted = {"left", "right"}
    for _ in range(240):
        w.drive(0.3, 0.0)
        w.step()
    assert w.wheel_drops() == {"left", "right"} and abs(w.robot_pose.x) < 1e-3
    w.lifted = set()
    for _ in range(240):
        w.drive(0.3, 0.0)
        w.step()
    assert w.robot_pose.x > 0.05 and not w.wheel_drops()


def test_step_hooks_run_after_each_step_in_order_until_removed():
    w = World(foam(), [])
    seen = []

    def first(world):
        seen.append(("first", world.t))

    def second(world):
        seen.append(("second", world.t))
    w.add_step_hook(first)
    w.add_step_hook(second)
    w.run(3 * w.dt)
    assert [name for name, _ in seen] == ["first", "second"] * 3
    assert [t for _, t in seen[::2]] == pytest.approx([w.dt, 2 * w.dt, 3 * w.dt])
    w.remove_step_hook(first)
    w.remove_step_hook(first)                   # not there any more: ignored
    seen.clear()
    w.step()
    assert seen == [("second", pytest.approx(4 * w.dt))]

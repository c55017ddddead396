"""The push phase with scripted perception: every way out of ``navigate.push.push`` (the
planned length pushed from the touch, the force held at the capability, the object
turned out of bounds, the object slid off the rod), without a simulator."""

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest

from behaviors.context import Inputs
from behaviors.push import MAX_TURN_RAD, OFF_ROD_S, OVER_CAPABILITY_S, Pushing, PushRun
from drivers.interfaces import BaseFeedback, Pose2D
from robot_app.planning.planner import PushStep
from tests.process_helpers import fake_config


@dataclass
class Sample:
    turned: float | None = None


@dataclass
class FakeSession:
    """What the push reads of the probe session: the last step's force and the
    segmenter's samples (the object's turn)."""

    force_n: float = 0.0
    turned: float | None = None
    samples: list = field(default_factory=list)

    @property
    def last(self):
        return SimpleNamespace(force_n=self.force_n)

    @property
    def segmenter(self):
        return SimpleNamespace(samples=[Sample(self.turned)])


class Motors:
    def __init__(self):
        self.cmds = []

    def drive(self, v, w):
        self.cmds.append((v, w))

    def stop(self):
        self.cmds.append((0.0, 0.0))


STEP = PushStep("box", (0.0, 0.0), (0.5, 0.0), ((0.0, 0.0), (0.5, 0.0)), 0.5, 5.0, 8.0,
                0.15)


def _run(script, cap=20.0):
    """Tick the push with the robot at x = ``script[k][0]`` and the session reading
    ``script[k][1:]`` (force N, turn rad) every 0.02 s; the event and the commands."""
    cfg = fake_config()
    session = FakeSession()
    run = PushRun(STEP, session)
    run.pushed_from = (0.3, 0.0)
    ctx = SimpleNamespace(config=cfg, motors=Motors(), extra={"push": run},
                          pose_offset=Pose2D())
    beh = Pushing(ctx)
    t = 0.0
    for x, force, turned in script:
        session.force_n, session.turned = force, turned
        fb = BaseFeedback(t_s=t, stamp_s=t, odometry=Pose2D(x, 0.0, 0.0),
                          wheel_speed_m_s=(0.0, 0.0), gyro_heading_rad=0.0,
                          gyro_rate_rad_s=0.0)
        ev = beh.tick(t, Inputs(now=t, state="navigate.push.push", feedback=fb))
        if ev is not None:
            return ev, run, ctx.motors.cmds
        t += 0.02
    return None, run, ctx.motors.cmds


def test_the_push_counts_from_the_touch_and_ends_at_the_planned_length():
    # the rod meets the object 0.1 m past the contact: 0.5 m more to push
    script = [(0.01 * k, 0.0 if k < 10 else 6.0, 0.0) for k in range(80)]
    ev, run, cmds = _run(script)
    assert ev == "pushed" and run.touched_at == pytest.approx(0.10)
    assert run.failed is None
    # before the touch at the meeting speed, then slowly, then at the plan's speed
    assert cmds[0][0] == pytest.approx(0.1) and max(v for v, _ in cmds) == pytest.approx(0.15)


def test_a_force_held_at_the_capability_fails_the_push():
    n = int(OVER_CAPABILITY_S / 0.02) + 3
    ev, run, _ = _run([(0.1, 25.0, 0.0)] * n)
    assert ev == "push_failed" and "capability" in run.failed


def test_one_frame_over_the_capability_does_not():
    script = [(0.1 + 0.01 * k, 25.0 if k == 3 else 6.0, 0.0) for k in range(20)]
    ev, run, _ = _run(script)
    assert ev is None and run.failed is None


def test_an_object_turning_out_of_bounds_fails_the_push():
    script = [(0.1 + 0.01 * k, 6.0, 0.1 * k) for k in range(30)]
    ev, run, _ = _run(script)
    # the first frame past the bound: 1.1 rad
    assert ev == "push_failed" and run.failed == "the object turned 63 degrees"
    assert 1.0 == MAX_TURN_RAD


def test_an_object_sliding_off_the_rod_fails_the_push():
    n = int(OFF_ROD_S / 0.02) + 3
    script = [(0.1, 6.0, 0.0)] * 3 + [(0.12, 0.0, 0.0)] * n
    ev, run, _ = _run(script)
    assert ev == "push_failed" and "slid off" in run.failed


def test_the_rod_meets_a_box_side_before_the_contact_circle():
    from behaviors.push import MEET_ZONE_M, meet_along
    box = np.array([[1.0, -0.2], [1.4, -0.2], [1.4, 0.2], [1.0, 0.2]])   # centre (1.2, 0)
    r_obj = math.hypot(0.2, 0.2)
    contact = 1.2 - r_obj - 0.18
    line = ((contact, 0.0), (contact + 0.5, 0.0))
    # square onto the side at x = 1.0: the front (0.2 m ahead) meets it there
    assert meet_along(box, line, 0.2) == pytest.approx(
        (1.0 - 0.2) - contact - MEET_ZONE_M)
    # onto the corner: the corner lies on the circle, nothing to gain
    u = np.array([1.0, 1.0]) / math.sqrt(2)
    c = np.array([1.2, 0.0]) - (r_obj + 0.18) * u
    assert meet_along(box, (tuple(c), tuple(c + 0.5 * u)), 0.18) == 0.0


def test_backing_along_the_way_on_as_far_as_it_runs_back():
    from behaviors.push import BACK_ALONG_TOL_M, back_along
    # the way on runs 0.3 m back (west) along the line, then turns south
    route = np.array([[1.0, 0.0], [0.85, 0.01], [0.7, 0.0], [0.6, -0.3], [0.6, -1.0]])
    assert back_along(route, (1.0, 0.0), (-1.0, 0.0), 1.0) == pytest.approx(0.3)
    assert back_along(route, (1.0, 0.0), (-1.0, 0.0), 0.2) == pytest.approx(0.2)
    # a way on that turns off at once, or goes on forward, gives nothing
    assert back_along(np.array([[1.0, 0.0], [1.0, -0.5]]), (1.0, 0.0), (-1.0, 0.0),
                      1.0) == 0.0
    assert back_along(np.array([[1.0, 0.0], [1.5, 0.0]]), (1.0, 0.0), (-1.0, 0.0),
                      1.0) == 0.0
    # off the line by more than the tolerance ends the stretch
    off = np.array([[1.0, 0.0], [0.8, 0.0], [0.6, 2 * BACK_ALONG_TOL_M]])
    assert back_along(off, (1.0, 0.0), (-1.0, 0.0), 1.0) == pytest.approx(0.2)


def test_before_the_meeting_zone_the_robot_approaches_at_the_push_speed():
    # the rod may meet the object from 0.2 m along the line: at 0.15 m/s before, slowly
    # after; it meets it at 0.3 m
    cfg = fake_config()
    session = FakeSession()
    run = PushRun(STEP, session)
    run.pushed_from = (0.3, 0.0)
    run.meet_along = 0.2
    ctx = SimpleNamespace(config=cfg, motors=Motors(), extra={"push": run},
                          pose_offset=Pose2D())
    beh = Pushing(ctx)
    speeds = {}
    for k in range(35):
        x = 0.01 * k
        session.force_n = 6.0 if x >= 0.3 else 0.0
        fb = BaseFeedback(t_s=0.02 * k, stamp_s=0.02 * k, odometry=Pose2D(x, 0.0, 0.0),
                          wheel_speed_m_s=(0.0, 0.0), gyro_heading_rad=0.0,
                          gyro_rate_rad_s=0.0)
        beh.tick(0.02 * k, Inputs(now=0.02 * k, state="navigate.push.push", feedback=fb))
        speeds[round(x, 2)] = ctx.motors.cmds[-1][0]
    from behaviors.push import MEET_M_S, SLOW_START_M_S
    assert speeds[0.1] == pytest.approx(STEP.push_speed_m_s)
    assert speeds[0.25] == pytest.approx(MEET_M_S)
    assert speeds[0.31] == pytest.approx(SLOW_START_M_S)


def _clear_from(cls, x: float):
    """Ticks ``cls`` (a Clear) from odometry x (m), 20 ms apart, on a base that does what
    it is told, until it ends or 10 s pass: (behaviour, ctx, its event, the final x)."""
    run = PushRun(STEP, FakeSession())
    ctx = SimpleNamespace(config=fake_config(), motors=Motors(), extra={"push": run},
                          pose_offset=Pose2D())
    beh = cls(ctx)
    beh.enter(0.0)
    event, k = None, 0
    while event is None and k < 500:
        fb = BaseFeedback(t_s=0.02 * k, stamp_s=0.02 * k, odometry=Pose2D(x, 0.0, 0.0),
                          wheel_speed_m_s=(0.0, 0.0), gyro_heading_rad=0.0,
                          gyro_rate_rad_s=0.0)
        event = beh.tick(0.02 * k, Inputs(now=0.02 * k, state="navigate.push.clear",
                                          feedback=fb))
        if event is None:
            x += 0.02 * ctx.motors.cmds[-1][0]
        k += 1
    return beh, ctx, event, x


@pytest.mark.parametrize("way_back_m", [0.0, 0.25])
def test_clear_frees_the_rod_slowly_then_backs_along_the_way_on_without_a_stop(way_back_m):
    """Clear backs ``CLEAR_M`` slowly (the rod comes off the object); when the way on
    leads back along the swept corridor it carries on at the backing speed, with no stop
    between the two, and stops only when it is done."""
    from behaviors.push import BACK_MAX_M_S, CLEAR_M, CLEAR_M_S, Clear

    class Planned(Clear):                 # the map update and the way on, planned
        def _update_map(self, pose):
            self.updated_at = pose.x

        def _way_back(self, pose, run):
            return way_back_m

        def _plan_way_on(self, run, units):
            pass

    beh, ctx, event, x = _clear_from(Planned, 0.5)
    assert event == "cleared"
    v = [c[0] for c in ctx.motors.cmds]
    assert v[-1] == 0.0 and all(s < 0 for s in v[:-1])  # one stop: at the end
    assert beh.updated_at == pytest.approx(0.5)        # at once: rebuilt while backing
    assert x == pytest.approx(0.5 - CLEAR_M - way_back_m, abs=0.01)
    assert max(v[:-1]) == pytest.approx(-CLEAR_M_S)       # slowly off the rod
    if way_back_m:
        assert min(v) == pytest.approx(-BACK_MAX_M_S)     # then as fast as backing goes


def test_clear_waits_still_for_the_rebuilt_graphs_before_the_way_on():
    """The map update comes first, so the graphs are rebuilt and the way on planned while
    the robot backs; if that is not done when the rod is free, the robot stops and
    waits for it, then backs along the way on."""
    from behaviors.push import CLEAR_M, Clear

    class Rebuilding(Clear):
        waits = 3

        def _update_map(self, pose):
            self.updated_at = pose.x

        def _way_back(self, pose, run):
            if self.waits:
                self.waits -= 1
                return None
            return 0.2

        def _plan_way_on(self, run, units):
            pass

    beh, ctx, event, x = _clear_from(Rebuilding, 0.5)
    v = [c[0] for c in ctx.motors.cmds]
    assert event == "cleared" and beh.waits == 0
    stops = [i for i, s in enumerate(v[:-1]) if s == 0.0]
    assert len(stops) == 3 and stops == list(range(stops[0], stops[0] + 3))
    assert all(s < 0 for s in v[stops[-1] + 1:-1])         # then on, backing
    assert x == pytest.approx(0.5 - CLEAR_M - 0.2, abs=0.01)

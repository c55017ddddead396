"""Pure pursuit: a unicycle reaches the end of a route, keeps to it, obeys the speed the
cost map allows and stands when the stop zone ahead has a return."""

import math

import numpy as np

from drivers.interfaces import Pose2D, advance
from robot_app.control.pursuit import PurePursuit, PursuitParams


def _drive(pp, pose, steps=3000, dt=0.02, limit=None, scan=(None, None)):
    path = [pose]
    for _ in range(steps):
        cmd = pp.step(pose, limit, *scan)
        if cmd.done or cmd.blocked:
            return pose, path, cmd
        pose = advance(pose, cmd.v_m_s * dt, cmd.omega_rad_s * dt)
        path.append(pose)
    return pose, path, cmd


def _route_distance(route, xy):
    best = np.inf
    for a, b in zip(route[:-1], route[1:], strict=True):
        d = b - a
        u = np.clip(np.dot(xy - a, d) / np.dot(d, d), 0, 1)
        best = min(best, float(np.hypot(*(a + u * d - xy))))
    return best


def test_an_l_shaped_route_is_followed_to_its_end():
    route = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.5]])
    pp = PurePursuit(route)
    end, path, cmd = _drive(pp, Pose2D(0.0, 0.0, 0.0))
    assert cmd.done and math.hypot(end.x - 2.0, end.y - 1.5) <= 0.08
    worst = max(_route_distance(route, np.array([p.x, p.y])) for p in path)
    assert worst < 0.2                      # the corner is cut by less than a lookahead


def test_a_robot_facing_away_turns_in_place_first():
    pp = PurePursuit(np.array([[0.0, 0.0], [1.0, 0.0]]))
    cmd = pp.step(Pose2D(0.0, 0.0, math.pi))
    assert cmd.v_m_s == 0.0 and abs(cmd.omega_rad_s) > 0


def test_the_cost_maps_speed_limit_is_obeyed():
    pp = PurePursuit(np.array([[0.0, 0.0], [3.0, 0.0]]), PursuitParams(v_max_m_s=0.3))
    assert pp.step(Pose2D(), 0.1).v_m_s == 0.1
    assert pp.step(Pose2D(), 0.01).v_m_s == 0.05          # never below the crawl speed
    assert pp.step(Pose2D(), None).v_m_s == 0.3


def test_a_return_in_the_stop_zone_stops_the_robot():
    pp = PurePursuit(np.array([[0.0, 0.0], [3.0, 0.0]]))
    angles = np.linspace(-2.0, 2.0, 401)
    far = np.full(401, 4.0)
    near = far.copy()
    near[200] = 0.25                 # 0.1 m mount + 0.25 m: 0.17 m past the front
    assert not pp.step(Pose2D(), None, far, angles).blocked
    cmd = pp.step(Pose2D(), None, near, angles)
    assert cmd.blocked and cmd.v_m_s == 0.0
    side = far.copy()
    side[0] = 0.3                    # beside, not ahead
    assert not pp.step(Pose2D(), None, side, angles).blocked


def _wall_ahead(distance_m: float, half_width_m: float = 0.3):
    """A scan (ranges, angles) of a wall across the robot's way ``distance_m`` ahead of
    the laser (at the robot's centre)."""
    a = np.linspace(-1.2, 1.2, 241)
    r = np.full(a.shape, np.inf)
    hit = np.abs(distance_m * np.tan(a)) <= half_width_m
    r[hit] = distance_m / np.cos(a[hit])
    return r, a


def test_blocked_ahead_but_the_route_turns_away_the_robot_turns_in_place():
    # the route leaves to the left; something stands straight ahead
    pp = PurePursuit(np.array([[0.0, 0.0], [0.0, 2.0]]), PursuitParams(laser_mount_x_m=0.0))
    r, a = _wall_ahead(0.3)
    cmd = pp.step(Pose2D(0.0, 0.0, 0.0), None, r, a)
    assert not cmd.blocked and cmd.v_m_s == 0.0 and cmd.omega_rad_s > 0.0
    # facing the route with the thing in the way: blocked
    r, a = _wall_ahead(0.3)
    cmd = PurePursuit(np.array([[0.0, 0.0], [2.0, 0.0]]), PursuitParams(
        laser_mount_x_m=0.0)).step(Pose2D(0.0, 0.0, 0.0), None, r, a)
    assert cmd.blocked and cmd.v_m_s == 0.0 and cmd.omega_rad_s == 0.0


def test_what_lies_beyond_the_goal_does_not_block():
    r, a = _wall_ahead(0.18 + 0.2)          # 0.2 m past the front
    far = PurePursuit(np.array([[0.0, 0.0], [2.0, 0.0]]), PursuitParams(laser_mount_x_m=0.0))
    assert far.step(Pose2D(0.0, 0.0, 0.0), None, r, a).blocked
    near = PurePursuit(np.array([[0.0, 0.0], [0.15, 0.0]]),
                       PursuitParams(laser_mount_x_m=0.0))
    cmd = near.step(Pose2D(0.0, 0.0, 0.0), None, r, a)
    assert not cmd.blocked and cmd.v_m_s > 0.0

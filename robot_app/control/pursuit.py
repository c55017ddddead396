"""Following a route: pure pursuit along a polyline, at the speed the cost map allows
(SPEC Eqn. 5: ``mc`` is the inverse speed, s/m), with a stop zone ahead read from the
laser.

Pure and synchronous: a pose (m, rad) and a scan in, a velocity command out; the caller
(a behaviour) owns the clock and the motors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.interfaces import Pose2D, wrap_angle


@dataclass(frozen=True)
class PursuitParams:
    """Lookahead (m), speeds (m/s, rad/s), the goal tolerance (m), the stop zone ahead of
    the robot's front (m) and its half width beyond the robot's radius (m)."""

    lookahead_m: float = 0.35
    min_lookahead_m: float = 0.12        # the lookahead at the crawl speed near obstacles
    v_max_m_s: float = 0.3
    v_min_m_s: float = 0.05
    omega_max_rad_s: float = 1.5
    goal_tolerance_m: float = 0.08
    turn_in_place_rad: float = 0.9       # heading error beyond which the robot turns first
    aligned_rad: float = 0.15            # blocked ahead: turn in place to within this first
    stop_zone_m: float = 0.25
    stop_margin_m: float = 0.0          # the route keeps r_rob from what the map has
    radius_m: float = 0.18
    laser_mount_x_m: float = 0.1


@dataclass(frozen=True)
class Command:
    v_m_s: float
    omega_rad_s: float
    done: bool = False
    blocked: bool = False        # something is in the stop zone: the robot stands
    progress_m: float = 0.0      # how far along the route the robot is (m)


class PurePursuit:
    """Follows ``route_xy`` (N, 2, world m) to its last point."""

    def __init__(self, route_xy: np.ndarray, params: PursuitParams | None = None) -> None:
        pts = np.asarray(route_xy, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("pure pursuit: an empty route")
        if len(pts) == 1:
            pts = np.vstack([pts, pts])
        self.route = pts
        self.p = params or PursuitParams()
        seg = np.diff(pts, axis=0)
        self._seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self._cum = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self.length_m = float(self._cum[-1])
        self._progress = 0.0

    def _project(self, xy: np.ndarray) -> float:
        """Arc length (m) of the route point nearest ``xy``, not going back more than a
        lookahead (a route that passes near itself)."""
        a = self.route[:-1]
        d = np.diff(self.route, axis=0)
        ll = np.maximum(self._seg_len ** 2, 1e-12)
        u = np.clip(((xy - a) * d).sum(axis=1) / ll, 0.0, 1.0)
        near = a + u[:, None] * d
        dist = np.hypot(*(near - xy).T)
        s = self._cum[:-1] + u * self._seg_len
        ok = s >= self._progress - self.p.lookahead_m
        dist = np.where(ok, dist, np.inf)
        return float(s[int(np.argmin(dist))])

    def _point_at(self, s: float) -> np.ndarray:
        s = min(max(s, 0.0), self.length_m)
        k = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0,
                        len(self._seg_len) - 1))
        u = (s - self._cum[k]) / max(self._seg_len[k], 1e-12)
        return self.route[k] + u * (self.route[k + 1] - self.route[k])

    def blocked(self, ranges_m: np.ndarray | None, angles_rad: np.ndarray | None,
                reverse: bool = False, zone_m: float | None = None,
                pose: Pose2D | None = None) -> bool:
        """Whether a laser return lies in the stop zone: the corridor the robot sweeps
        along the route from just ahead of its centre to ``zone_m`` (default
        ``stop_zone_m``) past its front, as wide as the robot plus ``stop_margin_m`` on
        each side, and only in front of the robot. Without ``pose``, the box straight
        ahead (robot frame: x from the front to ``zone_m`` beyond it)."""
        if ranges_m is None or reverse:
            return False
        r = np.asarray(ranges_m, float)
        a = np.asarray(angles_rad, float)
        ok = np.isfinite(r)
        x = self.p.laser_mount_x_m + r[ok] * np.cos(a[ok])
        y = r[ok] * np.sin(a[ok])
        front = self.p.radius_m
        depth = self.p.stop_zone_m if zone_m is None else zone_m
        half = self.p.radius_m + self.p.stop_margin_m
        if pose is None:
            inside = (x > front) & (x < front + depth) & (np.abs(y) < half)
            return bool(inside.any())
        ahead = (x > 0.5 * front) & (np.hypot(x, y) < front + depth + half)
        if not ahead.any():
            return False
        c, s_ = math.cos(pose.theta), math.sin(pose.theta)
        pts = np.stack([pose.x + c * x[ahead] - s_ * y[ahead],
                        pose.y + s_ * x[ahead] + c * y[ahead]], axis=1)
        s0 = self._progress + 0.5 * front
        along = np.arange(s0, min(self.length_m, self._progress + front + depth) + 1e-9,
                          0.02)
        if not len(along):
            return False
        path = np.array([self._point_at(v) for v in along])
        d = np.hypot(pts[:, None, 0] - path[None, :, 0], pts[:, None, 1] - path[None, :, 1])
        return bool((d.min(axis=1) < half).any())

    def step(self, pose: Pose2D, speed_limit_m_s: float | None = None,
             ranges_m: np.ndarray | None = None, angles_rad: np.ndarray | None = None
             ) -> Command:
        """The command for ``pose``; ``speed_limit_m_s`` from the cost map at the robot
        (``1 / mc``), a scan for the stop zone."""
        p = self.p
        xy = np.array([pose.x, pose.y])
        self._progress = max(self._progress, self._project(xy))
        goal = self.route[-1]
        to_goal = float(np.hypot(*(goal - xy)))
        if to_goal <= p.goal_tolerance_m or (self.length_m - self._progress < 1e-3
                                            and to_goal < 2 * p.goal_tolerance_m):
            return Command(0.0, 0.0, done=True, progress_m=self._progress)
        # the lookahead shrinks with the speed the cost map allows (as regulated pure
        # pursuit does): near obstacles the robot keeps to the route instead of cutting
        # the corner it bends round
        look = p.lookahead_m
        if speed_limit_m_s is not None and math.isfinite(speed_limit_m_s):
            look = float(np.clip(p.lookahead_m * speed_limit_m_s / p.v_max_m_s,
                                 p.min_lookahead_m, p.lookahead_m))
        target = self._point_at(self._progress + look)
        dx, dy = target - xy
        alpha = wrap_angle(math.atan2(dy, dx) - pose.theta)
        if abs(alpha) > p.turn_in_place_rad:
            w = math.copysign(min(p.omega_max_rad_s, 1.5 * abs(alpha)), alpha)
            return Command(0.0, w, progress_m=self._progress)
        v = p.v_max_m_s
        if speed_limit_m_s is not None and math.isfinite(speed_limit_m_s):
            v = min(v, max(p.v_min_m_s, speed_limit_m_s))
        v = min(v, max(p.v_min_m_s, to_goal))            # slow down into the goal
        dist = max(math.hypot(dx, dy), 1e-6)
        w = float(np.clip(2.0 * v * math.sin(alpha) / dist, -p.omega_max_rad_s,
                          p.omega_max_rad_s))
        # what lies beyond the goal is not in the way: near it the zone ends there
        if self.blocked(ranges_m, angles_rad, zone_m=min(p.stop_zone_m, to_goal), pose=pose):
            if abs(alpha) > p.aligned_rad:
                # a round robot turns in place without touching anything: face the route
                # first (say away from an object just pushed), then see what is ahead
                w = math.copysign(min(p.omega_max_rad_s, 1.5 * abs(alpha)), alpha)
                return Command(0.0, w, progress_m=self._progress)
            return Command(0.0, 0.0, blocked=True, progress_m=self._progress)
        return Command(v, w, progress_m=self._progress)


def speed_limit(mc: np.ndarray, grid, pose: Pose2D) -> float | None:
    """The speed (m/s) the cost map allows at ``pose``: ``1 / mc`` of its cell; None
    outside the map or where ``mc`` is infinite (the caller keeps its crawl speed)."""
    r, c = grid.world_to_cell(pose.x, pose.y)
    r, c = int(r), int(c)
    if not grid.contains(r, c):
        return None
    v = mc[r, c]
    return float(1.0 / v) if np.isfinite(v) and v > 0 else None

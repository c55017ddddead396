"""Correlative scan matching (in the spirit of Olson's and Karto's matchers): a scan is scored
against a likelihood field of recent scans over a window of poses around the odometry prior,
coarse first, then finer. The best pose comes with a covariance from the score surface and is
taken only when it explains the scan better than the odometry prior does."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, map_coordinates

from drivers.interfaces import Pose2D, wrap_angle
from robot_app.mapping.logs import LogScan


@dataclass(frozen=True)
class MatchConfig:
    """Search window and field: metres, radians."""

    resolution_m: float = 0.05
    sigma_m: float = 0.07             # likelihood field width
    window_xy_m: float = 0.25
    window_theta_rad: float = math.radians(12.0)
    coarse_theta_rad: float = math.radians(1.0)
    fine_step_m: float = 0.01
    fine_theta_rad: float = math.radians(0.2)
    max_range_m: float = 15.0
    points: int = 180                 # beams kept per scan (evenly)
    min_score: float = 0.35           # mean likelihood a match needs
    prior_sigma_m: float = 0.5        # odometry prior: a far peak must score much better
    prior_sigma_rad: float = 1.0
    local_scans: int = 8              # scans in the local map


@dataclass(frozen=True)
class Match:
    pose: Pose2D
    score: float               # mean likelihood of the scan's points at ``pose`` (0..1)
    prior_score: float         # the same at the odometry prior
    covariance: np.ndarray     # 3x3, (m, m, rad)
    accepted: bool


def scan_points(scan: LogScan, max_range_m: float, keep: int) -> np.ndarray:
    """The scan's returns as (N, 2) points in the robot frame (m), laser offset applied."""
    ok = np.isfinite(scan.ranges_m) & (scan.ranges_m < max_range_m) & (scan.ranges_m > 0.05)
    r, a = scan.ranges_m[ok], scan.angles_rad[ok]
    if len(r) > keep:
        idx = np.linspace(0, len(r) - 1, keep).round().astype(int)
        r, a = r[idx], a[idx]
    return np.stack([scan.laser_offset_m + r * np.cos(a), r * np.sin(a)], axis=1)


def transform(points: np.ndarray, pose: Pose2D) -> np.ndarray:
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return points @ np.array([[c, s], [-s, c]]) + (pose.x, pose.y)


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """a ⊕ b: ``b`` expressed in ``a``'s frame, taken to the world."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y,
                  wrap_angle(a.theta + b.theta))


def between(a: Pose2D, b: Pose2D) -> Pose2D:
    """⊖a ⊕ b: the motion from ``a`` to ``b`` in ``a``'s frame."""
    c, s = math.cos(a.theta), math.sin(a.theta)
    dx, dy = b.x - a.x, b.y - a.y
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap_angle(b.theta - a.theta))


class LikelihoodField:
    """exp(-d²/2σ²) of the distance d (m) to the nearest reference point, on a grid."""

    def __init__(self, world_points: np.ndarray, cfg: MatchConfig) -> None:
        self.res = cfg.resolution_m
        margin = cfg.window_xy_m + 3 * cfg.sigma_m + 0.5
        self.x0, self.y0 = world_points.min(axis=0) - margin
        x1, y1 = world_points.max(axis=0) + margin
        w = int(math.ceil((x1 - self.x0) / self.res)) + 1
        h = int(math.ceil((y1 - self.y0) / self.res)) + 1
        occ = np.ones((h, w), bool)
        c = ((world_points[:, 0] - self.x0) / self.res).round().astype(int)
        r = ((world_points[:, 1] - self.y0) / self.res).round().astype(int)
        occ[r, c] = False
        d = distance_transform_edt(occ) * self.res
        self.field = np.exp(-(d ** 2) / (2 * cfg.sigma_m ** 2))

    def score(self, world_points: np.ndarray, exact: bool = True) -> np.ndarray:
        """Mean likelihood of each point set in (..., N, 2), 0 outside the field; bilinear
        when ``exact``, else the nearest cell (the coarse search, about 5x cheaper)."""
        cols = (world_points[..., 0] - self.x0) / self.res
        rows = (world_points[..., 1] - self.y0) / self.res
        if exact:
            v = map_coordinates(self.field, [rows.ravel(), cols.ravel()], order=1, cval=0.0)
            return v.reshape(rows.shape).mean(axis=-1)
        r, c = np.rint(rows).astype(np.intp), np.rint(cols).astype(np.intp)
        h, w = self.field.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        v = np.where(inside, self.field[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)], 0.0)
        return v.mean(axis=-1)


def _search(field: LikelihoodField, pts: np.ndarray, centre: Pose2D, prior: Pose2D,
            cfg: MatchConfig, half_xy: float, step_xy: float, half_t: float, step_t: float):
    """Best (weighted score, raw score, pose) over the window; all candidates and scores."""
    offs = np.arange(-half_xy, half_xy + 1e-9, step_xy)
    thetas = centre.theta + np.arange(-half_t, half_t + 1e-9, step_t)
    dx, dy = np.meshgrid(offs, offs, indexing="ij")
    best = (-1.0, 0.0, centre)
    poses, scores = [], []
    gx, gy = centre.x + dx.ravel(), centre.y + dy.ravel()
    shifts = np.stack([gx, gy], axis=1)[:, None, :]
    near = np.exp(-0.5 * ((gx - prior.x) ** 2 + (gy - prior.y) ** 2) / cfg.prior_sigma_m ** 2)
    exact = step_xy < cfg.resolution_m
    for t in thetas:
        c, s = math.cos(t), math.sin(t)
        sc = field.score(pts @ np.array([[c, s], [-s, c]]) + shifts, exact=exact)
        turn = wrap_angle(t - prior.theta) / cfg.prior_sigma_rad
        weighted = sc * near * math.exp(-0.5 * turn ** 2)
        k = int(np.argmax(weighted))
        if weighted[k] > best[0]:
            best = (float(weighted[k]), float(sc[k]), Pose2D(gx[k], gy[k], wrap_angle(float(t))))
        poses.append(np.stack([gx, gy, np.full(gx.size, t)], axis=1))
        scores.append(sc)
    return best, np.concatenate(poses), np.concatenate(scores)


def _covariance(poses: np.ndarray, scores: np.ndarray, best: Pose2D,
                cfg: MatchConfig) -> np.ndarray:
    """The score-weighted spread of the candidates near the best score (Olson's estimate)."""
    w = np.exp((scores - scores.max()) / 0.02)
    d = poses - (best.x, best.y, best.theta)
    d[:, 2] = wrap_angle(d[:, 2])
    cov = (d * w[:, None]).T @ d / w.sum()
    floor = np.diag([cfg.fine_step_m ** 2, cfg.fine_step_m ** 2, cfg.fine_theta_rad ** 2])
    return cov + floor


def match_scan(field: LikelihoodField, pts: np.ndarray, prior: Pose2D,
               cfg: MatchConfig) -> Match:
    """Register robot-frame points ``pts`` in ``field`` near ``prior`` (world pose)."""
    prior_score = float(field.score(transform(pts, prior)[None])[0])
    (w1, s1, p1), _, _ = _search(field, pts, prior, prior, cfg, cfg.window_xy_m,
                                 cfg.resolution_m, cfg.window_theta_rad, cfg.coarse_theta_rad)
    (w2, s2, p2), poses, scores = _search(field, pts, p1, prior, cfg, cfg.resolution_m,
                                          cfg.fine_step_m, cfg.coarse_theta_rad,
                                          cfg.fine_theta_rad)
    best, score = (p2, s2) if w2 >= w1 else (p1, s1)
    accepted = score >= cfg.min_score and score >= prior_score
    cov = _covariance(poses, scores, best, cfg)
    return Match(best if accepted else prior, score, prior_score, cov, accepted)


class ScanMatcher:
    """The front end: each scan matched against the last few, odometry as the prior."""

    def __init__(self, cfg: MatchConfig | None = None) -> None:
        self.cfg = cfg or MatchConfig()
        self._local: deque[np.ndarray] = deque(maxlen=self.cfg.local_scans)
        self._pose: Pose2D | None = None
        self._odom: Pose2D | None = None

    def add(self, scan: LogScan) -> Match:
        """Match ``scan``; its odometry gives the prior motion since the previous scan."""
        pts = scan_points(scan, self.cfg.max_range_m, self.cfg.points)
        if self._pose is None:
            m = Match(scan.odometry, 1.0, 1.0, np.zeros((3, 3)), True)
        else:
            prior = compose(self._pose, between(self._odom, scan.odometry))
            if len(pts) < 10:
                m = Match(prior, 0.0, 0.0, np.diag([1.0, 1.0, 1.0]), False)
            else:
                field = LikelihoodField(np.concatenate(self._local), self.cfg)
                m = match_scan(field, pts, prior, self.cfg)
        self._pose, self._odom = m.pose, scan.odometry
        if len(pts):
            self._local.append(transform(pts, m.pose))
        return m

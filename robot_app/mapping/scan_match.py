"""Correlative scan matching (in the spirit of Olson's and Karto's matchers): a scan is scored
against a likelihood field of recent scans over a window of poses around the odometry prior,
coarse first (nearest cell, whole-cell shifts), then finer (bilinear) close to the coarse best.
The best pose comes with a covariance from the coarse score surface over the whole window and
is taken only when it explains the scan better than the odometry prior does."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, map_coordinates

from drivers.interfaces import Pose2D, between, compose, wrap_angle
from robot_app.mapping.icp import LineReference, refine
from robot_app.mapping.logs import LogScan


@dataclass(frozen=True)
class MatchConfig:
    """Search window and field: metres, radians."""

    resolution_m: float = 0.05
    sigma_m: float = 0.07             # likelihood field width
    window_xy_m: float = 0.25
    window_theta_rad: float = math.radians(12.0)
    coarse_theta_rad: float = math.radians(1.0)
    fine_step_m: float = 0.015
    fine_theta_rad: float = math.radians(0.3)
    fine_xy_m: float = 0.03           # fine window each way around the coarse best
    fine_window_rad: float = math.radians(0.6)
    max_range_m: float = 15.0
    points: int = 180                 # beams kept per scan (evenly)
    min_score: float = 0.35           # mean likelihood a match needs
    prior_sigma_m: float = 0.5        # odometry prior: a far peak must score much better
    prior_sigma_rad: float = 1.0
    local_scans: int = 8              # scans in the local map
    icp_max_dist_m: float = 0.1       # ICP refinement: correspondences within this
    icp_min_inliers: float = 0.5      # and taken when this share of points has one
    local_step_m: float = 0.1         # a scan joins the local map this far from the last
    local_step_rad: float = math.radians(5.0)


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


class LikelihoodField:
    """exp(-d²/2σ²) of the distance d (m) to the nearest reference point, on a grid."""

    def __init__(self, world_points: np.ndarray, cfg: MatchConfig) -> None:
        res = cfg.resolution_m
        margin = cfg.window_xy_m + 3 * cfg.sigma_m + 0.5
        x0, y0 = world_points.min(axis=0) - margin
        x1, y1 = world_points.max(axis=0) + margin
        w = int(math.ceil((x1 - x0) / res)) + 1
        h = int(math.ceil((y1 - y0) / res)) + 1
        free = np.ones((h, w), bool)
        c = ((world_points[:, 0] - x0) / res).round().astype(int)
        r = ((world_points[:, 1] - y0) / res).round().astype(int)
        free[r, c] = False
        self._build(free, float(x0), float(y0), cfg)

    @classmethod
    def from_cells(cls, occupied: np.ndarray, x0: float, y0: float,
                   cfg: MatchConfig) -> LikelihoodField:
        """The field on a grid's own cells, so that no point is rounded to a cell:
        ``occupied`` (H, W) bool with cell (row, col) centred at (x0 + col res, y0 + row
        res), rows growing with y, res = ``cfg.resolution_m``; framed by the margin the
        points' constructor leaves."""
        res = cfg.resolution_m
        pad = int(math.ceil((cfg.window_xy_m + 3 * cfg.sigma_m + 0.5) / res))
        free = ~np.pad(np.asarray(occupied, bool), pad)
        field = cls.__new__(cls)
        field._build(free, x0 - pad * res, y0 - pad * res, cfg)
        return field

    def _build(self, free: np.ndarray, x0: float, y0: float, cfg: MatchConfig) -> None:
        """The field of the cells not ``free``, cell (0, 0) centred at (x0, y0)."""
        self.res = cfg.resolution_m
        self.x0, self.y0 = x0, y0
        w = free.shape[1]
        d = distance_transform_edt(free) * self.res
        self.field = np.exp(-(d ** 2) / (2 * cfg.sigma_m ** 2))
        # the coarse search steps by whole cells: a zero border wider than twice the window
        # lets a point clipped into it be shifted by any window offset and still read zero
        self._pad = 2 * int(math.ceil(cfg.window_xy_m / self.res)) + 2
        self._flat = np.pad(self.field, self._pad).ravel()
        self._stride = w + 2 * self._pad

    def score(self, world_points: np.ndarray) -> np.ndarray:
        """Bilinear mean likelihood of each point set in (..., N, 2); 0 outside the field."""
        cols = (world_points[..., 0] - self.x0) / self.res
        rows = (world_points[..., 1] - self.y0) / self.res
        v = map_coordinates(self.field, [rows.ravel(), cols.ravel()], order=1, cval=0.0)
        return v.reshape(rows.shape).mean(axis=-1)

    def cell_index(self, world_points: np.ndarray, reach_cells: int) -> np.ndarray:
        """Flat indices into the padded field of the points' nearest cells, clipped so that
        shifting them by up to ``reach_cells`` each way stays inside the padding."""
        h, w = self.field.shape
        lim = self._pad - reach_cells - 1
        c = np.clip(np.rint((world_points[:, 0] - self.x0) / self.res), -lim, w - 1 + lim)
        r = np.clip(np.rint((world_points[:, 1] - self.y0) / self.res), -lim, h - 1 + lim)
        return ((r.astype(np.intp) + self._pad) * self._stride + c.astype(np.intp)
                + self._pad)

    def shifted_scores(self, index: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """Nearest-cell mean likelihood of the points at ``index`` moved by each whole-cell
        shift (rows, cols) in ``shifts`` (M, 2): (M,)."""
        off = shifts[:, 0] * self._stride + shifts[:, 1]
        return np.take(self._flat, index[None, :] + off[:, None]).sum(axis=1) / len(index)


def _search(field: LikelihoodField, pts: np.ndarray, centre: Pose2D, prior: Pose2D,
            cfg: MatchConfig, half_xy: float, step_xy: float, half_t: float, step_t: float,
            keep: bool = False):
    """Best (weighted score, raw score, pose) over the window; with ``keep``, all candidates
    (M, 3) and their scores (M,) too.
    A window stepping by whole cells is scored at the nearest cell by shifting indices
    (the coarse search); a finer one bilinearly."""
    n = int(round(half_xy / step_xy))
    k = np.arange(-n, n + 1)
    ki, kj = np.meshgrid(k, k, indexing="ij")          # x steps, y steps
    gx, gy = centre.x + ki.ravel() * step_xy, centre.y + kj.ravel() * step_xy
    thetas = centre.theta + np.arange(-half_t, half_t + 1e-9, step_t)
    near = np.exp(-0.5 * ((gx - prior.x) ** 2 + (gy - prior.y) ** 2) / cfg.prior_sigma_m ** 2)
    whole_cells = abs(step_xy - field.res) < 1e-9
    if whole_cells:
        cell_shifts = np.stack([kj.ravel(), ki.ravel()], axis=1)       # (rows, cols)
    else:
        shifts = np.stack([gx - centre.x, gy - centre.y], axis=1)[:, None, :]
    best = (-1.0, 0.0, centre)
    poses, scores = [], []
    for t in thetas:
        c, s = math.cos(t), math.sin(t)
        placed = pts @ np.array([[c, s], [-s, c]]) + (centre.x, centre.y)
        if whole_cells:
            sc = field.shifted_scores(field.cell_index(placed, n), cell_shifts)
        else:
            sc = field.score(placed[None] + shifts)
        turn = wrap_angle(t - prior.theta) / cfg.prior_sigma_rad
        weighted = sc * near * math.exp(-0.5 * turn ** 2)
        i = int(np.argmax(weighted))
        if weighted[i] > best[0]:
            best = (float(weighted[i]), float(sc[i]), Pose2D(gx[i], gy[i], wrap_angle(float(t))))
        if keep:
            poses.append(np.stack([gx, gy, np.full(gx.size, t)], axis=1))
            scores.append(sc)
    if not keep:
        return best, None, None
    return best, np.concatenate(poses), np.concatenate(scores)


def _covariance(poses: np.ndarray, scores: np.ndarray, best: Pose2D,
                cfg: MatchConfig) -> np.ndarray:
    """The score-weighted spread of the candidates near the best score (Olson's estimate),
    over the coarse window so that a corridor's long doubt is seen whole: m², rad²."""
    w = np.exp((scores - scores.max()) / 0.02)
    d = poses - (best.x, best.y, best.theta)
    d[:, 2] = wrap_angle(d[:, 2])
    cov = (d * w[:, None]).T @ d / w.sum()
    floor = np.diag([cfg.fine_step_m ** 2, cfg.fine_step_m ** 2, cfg.fine_theta_rad ** 2])
    return cov + floor


def match_scan(field: LikelihoodField, pts: np.ndarray, prior: Pose2D,
               cfg: MatchConfig, ref: LineReference | None = None) -> Match:
    """Register robot-frame points ``pts`` in ``field`` near ``prior`` (world pose); with
    ``ref`` (the field's points), refine by point-to-line ICP within a cell."""
    prior_score = float(field.score(transform(pts, prior)[None])[0])
    (_, _, p1), poses, scores = _search(field, pts, prior, prior, cfg, cfg.window_xy_m,
                                          cfg.resolution_m, cfg.window_theta_rad,
                                          cfg.coarse_theta_rad, keep=True)
    # the coarse best lies within about half a cell and half a coarse step of the true
    # peak; the fine window contains it, and its bilinear scores are the ones compared
    # (a nearest-cell score is not: a lucky cell can read above the true peak)
    _, score, best = _search(field, pts, p1, prior, cfg, cfg.fine_xy_m, cfg.fine_step_m,
                             cfg.fine_window_rad, cfg.fine_theta_rad)[0]
    # taken or not on the correlative score: ICP's pose may read a little lower on the
    # cell-built field, though it is the truer one
    accepted = score >= cfg.min_score and score >= prior_score
    if ref is not None and accepted:
        fit = refine(ref, pts, best, cfg.icp_max_dist_m)
        if (fit.inliers >= cfg.icp_min_inliers
                and math.hypot(fit.pose.x - best.x, fit.pose.y - best.y) < cfg.resolution_m
                and abs(wrap_angle(fit.pose.theta - best.theta)) < cfg.coarse_theta_rad):
            best = fit.pose
    cov = _covariance(poses, scores, best, cfg)
    return Match(best if accepted else prior, score, prior_score, cov, accepted)


class ScanMatcher:
    """The front end: each scan matched against the last few, odometry as the prior."""

    def __init__(self, cfg: MatchConfig | None = None) -> None:
        self.cfg = cfg or MatchConfig()
        self._local: deque[np.ndarray] = deque(maxlen=self.cfg.local_scans)
        self._field: LikelihoodField | None = None
        self._ref: LineReference | None = None
        self._joined: Pose2D | None = None
        self._pose: Pose2D | None = None
        self._odom: Pose2D | None = None

    def add(self, scan: LogScan) -> Match:
        """Match ``scan``; its odometry gives the prior motion since the previous scan."""
        pts = scan_points(scan, self.cfg.max_range_m, self.cfg.points)
        if self._pose is None:
            m = Match(scan.odometry, 1.0, 1.0, np.zeros((3, 3)), True)
        else:
            prior = compose(self._pose, between(self._odom, scan.odometry))
            if len(pts) < 10 or self._field is None:
                m = Match(prior, 0.0, 0.0, np.diag([1.0, 1.0, 1.0]), False)
            else:
                m = match_scan(self._field, pts, prior, self.cfg, self._ref)
        self._pose, self._odom = m.pose, scan.odometry
        if len(pts) and self._should_join(m.pose):
            # scans join only after some motion: a map rebuilt from every scan would follow
            # each small error, and errors below the search step would add up unseen
            self._local.append(transform(pts, m.pose))
            self._joined = m.pose
            local = np.concatenate(self._local)
            self._field = LikelihoodField(local, self.cfg)
            self._ref = LineReference(local)
        return m

    def _should_join(self, pose: Pose2D) -> bool:
        if self._joined is None:
            return True
        d = between(self._joined, pose)
        return (math.hypot(d.x, d.y) >= self.cfg.local_step_m
                or abs(d.theta) >= self.cfg.local_step_rad)

"""Correlative scan matching: synthetic rooms with a known answer, and the real logs with
drift added to (or raw in) the odometry."""

import math
from dataclasses import replace

import numpy as np
import pytest

from drivers.interfaces import Pose2D
from robot_app.mapping.icp import LineReference, refine
from robot_app.mapping.logs import LogScan, read_carmen, read_rover
from robot_app.mapping.occupancy import build_map, hit_cells
from robot_app.mapping.scan_match import (
    LikelihoodField,
    MatchConfig,
    ScanMatcher,
    between,
    compose,
    match_scan,
    scan_points,
    transform,
)
from tests.conftest import shared_path

CFG = MatchConfig()


def ray_cast(pose: Pose2D, walls: list[tuple[float, float, float, float]],
             n: int = 181, angles: np.ndarray | None = None) -> LogScan:
    """A scan from ``pose`` against wall segments (x0, y0, x1, y1), m: ``n`` beams over
    180°, or the given beam ``angles`` (rad); inf where no wall is hit."""
    if angles is None:
        angles = np.linspace(-math.pi / 2, math.pi / 2, n)
    a = pose.theta + np.asarray(angles)[:, None]                     # (beams, 1)
    w = np.asarray(walls, float)[None, :, :]                          # (1, walls, 4)
    ex, ey = w[..., 2] - w[..., 0], w[..., 3] - w[..., 1]
    qx, qy = w[..., 0] - pose.x, w[..., 1] - pose.y
    dx, dy = np.cos(a), np.sin(a)
    det = -dx * ey + ex * dy                  # solve t*d - u*e = q by Cramer's rule
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (-qx * ey + ex * qy) / det
        u = (dx * qy - dy * qx) / det
    ok = (np.abs(det) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
    ranges = np.where(ok, t, np.inf).min(axis=1)
    return LogScan(0.0, ranges, np.asarray(angles, float), pose)


ROOM = [(-2, -1.5, 4, -1.5), (4, -1.5, 4, 2.5), (4, 2.5, -2, 2.5), (-2, 2.5, -2, -1.5),
        (1, 0.8, 1.8, 0.8), (1.8, 0.8, 1.8, 1.6)]          # a room with a box in it
CORRIDOR = [(-20, -1, 20, -1), (-20, 1, 20, 1)]


def field_of(walls, poses):
    pts = [transform(scan_points(ray_cast(p, walls), CFG.max_range_m, CFG.points), p)
           for p in poses]
    return LikelihoodField(np.concatenate(pts), CFG)


def test_pose_recovered_from_an_offset_prior():
    truth = Pose2D(0.3, 0.2, math.radians(10))
    field = field_of(ROOM, [Pose2D(0, 0, 0), Pose2D(0.2, 0.1, math.radians(5))])
    pts = scan_points(ray_cast(truth, ROOM), CFG.max_range_m, CFG.points)
    prior = Pose2D(truth.x + 0.12, truth.y - 0.09, truth.theta + math.radians(6))
    m = match_scan(field, pts, prior, CFG)
    assert m.accepted and m.score > m.prior_score
    assert math.hypot(m.pose.x - truth.x, m.pose.y - truth.y) < 0.03
    assert abs(m.pose.theta - truth.theta) < math.radians(0.6)
    assert np.all(np.linalg.eigvalsh(m.covariance) > 0)


def test_corridor_is_uncertain_along_its_length():
    truth = Pose2D(0.0, 0.1, 0.0)
    field = field_of(CORRIDOR, [Pose2D(-0.5, 0, 0), Pose2D(0.5, 0, 0)])
    rotated = [Pose2D(0, 0.1, math.pi / 2), Pose2D(0, 0.1, -math.pi / 2)]
    pts = np.concatenate([scan_points(ray_cast(p, CORRIDOR), 8.0, 90) @ np.array(
        [[math.cos(p.theta), math.sin(p.theta)], [-math.sin(p.theta), math.cos(p.theta)]])
        for p in rotated])                    # a 360° view from the robot's frame
    m = match_scan(field, pts, Pose2D(0.05, 0.0, 0.0), CFG)
    assert abs(m.pose.y - truth.y) < 0.03
    assert m.covariance[0, 0] > 4 * m.covariance[1, 1]     # x along, y across


def test_a_match_worse_than_odometry_is_not_taken():
    field = field_of(ROOM, [Pose2D(0, 0, 0)])
    elsewhere = scan_points(ray_cast(Pose2D(0, 0, 0), CORRIDOR), CFG.max_range_m, CFG.points)
    prior = Pose2D(0.1, 0.0, 0.0)
    m = match_scan(field, elsewhere, prior, CFG)
    assert not m.accepted and m.pose == prior and m.score < CFG.min_score


def test_composition_round_trip():
    a, b = Pose2D(1.0, -2.0, 2.5), Pose2D(-0.3, 0.7, -3.0)
    back = compose(a, between(a, b))
    assert (back.x, back.y, back.theta) == pytest.approx((b.x, b.y, b.theta))


def ate(est, truth):
    e = np.array([[p.x, p.y] for p in est])
    t = np.array([[p.x, p.y] for p in truth])
    return float(np.sqrt(np.mean(np.sum((e - t) ** 2, axis=1))))


def add_drift(poses, scale=1.05, deg_per_m=1.0):
    """Odometry with a scale error and a heading error growing with distance."""
    out = [poses[0]]
    for a, b in zip(poses, poses[1:], strict=False):
        d = between(a, b)
        step = math.hypot(d.x, d.y)
        out.append(compose(out[-1], Pose2D(d.x * scale, d.y * scale,
                                           d.theta + math.radians(deg_per_m) * step)))
    return out


def rpe(est, truth):
    """Median per-step error of the relative motion: (m, rad)."""
    e = [between(between(a, b), between(c, d))
         for a, b, c, d in zip(est, est[1:], truth, truth[1:], strict=False)]
    return (float(np.median([math.hypot(x.x, x.y) for x in e])),
            float(np.median([abs(x.theta) for x in e])))


def test_intel_front_end_undoes_odometry_drift():
    scans = read_carmen(shared_path("logs", "intel-corrected.log.gz"))[:300]
    truth = [s.odometry for s in scans]
    drifted = add_drift(truth)
    fe = ScanMatcher()
    est = [fe.add(replace(s, odometry=o)).pose for s, o in zip(scans, drifted, strict=True)]
    # a front end alone still drifts slowly (closing loops is the back end's job), but it
    # takes out nearly all of the odometry's error
    assert ate(drifted, truth) > 5.0
    assert ate(est, truth) < 0.05 * ate(drifted, truth)
    # step by step it is as good as the corrected poses themselves (about 2 cm, 0.3°,
    # the reference's own noise), where the drifted odometry is 5 cm and 1° off
    (t_est, r_est), (t_odo, r_odo) = rpe(est, truth), rpe(drifted, truth)
    assert t_est < 0.03 and r_est < math.radians(0.4)
    assert t_est < 0.6 * t_odo and r_est < 0.5 * r_odo


def test_rover_front_end_sharpens_the_dead_reckoning_map():
    scans = read_rover(shared_path("logs", "breezyslam_exp2.dat"))[::2]
    fe = ScanMatcher()
    matches = [fe.add(s) for s in scans]
    assert sum(m.accepted for m in matches) > 0.9 * len(matches)
    dead = [s.odometry for s in scans]
    est = [m.pose for m in matches]
    grid = build_map(scans, dead, free_range_m=5.0)
    assert hit_cells(grid, scans, est) < 0.7 * hit_cells(grid, scans, dead)


def test_icp_refines_below_the_fields_cell():
    views = [Pose2D(0, 0, 0), Pose2D(0.5, 0.3, 2.5), Pose2D(2.5, 1.5, -2.0)]
    ref = LineReference(np.concatenate(
        [transform(scan_points(ray_cast(p, ROOM, n=361), 8.0, 361), p) for p in views]))
    truth = Pose2D(0.8, 0.1, 0.3)
    pts = scan_points(ray_cast(truth, ROOM), CFG.max_range_m, CFG.points)
    fit = refine(ref, pts, Pose2D(0.82, 0.085, 0.31))
    assert fit.inliers > 0.9 and fit.rms_m < 0.005
    assert math.hypot(fit.pose.x - truth.x, fit.pose.y - truth.y) < 0.003
    assert abs(fit.pose.theta - truth.theta) < math.radians(0.1)


def test_icp_leaves_a_corridor_alone_along_its_length():
    wall = np.array([[x, 1.0] for x in np.arange(-8, 8, 0.02)])
    ref = LineReference(np.concatenate([wall, wall * (1, -1)]))
    pts = scan_points(ray_cast(Pose2D(), CORRIDOR, n=361), 8.0, 361)
    fit = refine(ref, pts, Pose2D(0.3, 0.04, 0.0))
    assert abs(fit.pose.y) < 0.002                    # across: fixed
    assert abs(fit.pose.x - 0.3) < 0.01               # along: nothing to say, so unchanged

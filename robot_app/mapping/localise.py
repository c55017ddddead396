"""Localisation on a known map: odometry predicts the pose from one scan to the next, and
each scan is matched against the map (the correlative matcher of :mod:`scan_match` in
localisation mode: its likelihood field is the map's, built once, never the robot's own
recent scans), in a small window around the prediction.

A match is taken when it explains the scan well enough (``min_score``, and better than the
prediction does) and its best pose lies inside the window, not pinned at its edge (there
the true peak may lie beyond); otherwise the prediction is kept and the scan is counted as
a rejection. Two windows: a narrow one while tracking, where the prediction is good to a
few millimetres a scan, and a wide one (the *acquisition* window) from the initial pose or
an operator's :meth:`Localiser.set_pose` until a scan matches, and again after
``acquire_after`` rejections in a row. How far a wrong pose is pulled in is the
acquisition window's reach (0.5 m, 10 deg by default); beyond it the scans are rejected
and the estimate dead-reckons.

Single-threaded, like the loop it runs in: 50 Hz odometry through :meth:`add_odometry`,
10 Hz scans through :meth:`add_scan`. Units m, rad, s."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import binary_erosion

from drivers.interfaces import LaserScan, Pose2D, between, compose, wrap_angle
from robot_app.errors import RobotAppError
from robot_app.mapping.icp import LineReference
from robot_app.mapping.live import OdometryTrack
from robot_app.mapping.logs import LogScan
from robot_app.mapping.scan_match import LikelihoodField, MatchConfig, match_scan, scan_points
from robot_app.planning.grid import OCC_FREE, OCC_OCCUPIED, CellState, OccupancyGrid

# On the map a scan at its true pose scores about 0.95 (the laser's noise and the cells'
# size take the rest); in the office a wrong peak 0.5 m to 0.8 m off scores up to 0.67.
# The wide window takes only what a wrong peak cannot reach; the narrow one, close to a
# pose already found, allows for a map that has changed a little (an object moved, a
# person in view). Mapping's 0.35 is for a field of a few recent scans.
TRACK_MIN_SCORE = 0.6
ACQUIRE_MIN_SCORE = 0.8


def _track_window() -> MatchConfig:
    return MatchConfig(window_xy_m=0.15, window_theta_rad=math.radians(5.0), points=180,
                       min_score=TRACK_MIN_SCORE)


def _acquire_window() -> MatchConfig:
    # 17 times the narrow window's candidate poses (21 x 21 x 21): fewer beams keep it
    # within the loop's period (it runs once after a POSE or a lost track)
    return MatchConfig(window_xy_m=0.5, window_theta_rad=math.radians(10.0), points=120,
                       min_score=ACQUIRE_MIN_SCORE)


@dataclass(frozen=True)
class LocaliseConfig:
    """The two search windows (their resolution and field width must agree: one field
    serves both), when to widen, what a scan needs."""

    track: MatchConfig = field(default_factory=_track_window)
    acquire: MatchConfig = field(default_factory=_acquire_window)
    acquire_after: int = 5          # rejections in a row before the wide window again
    min_points: int = 20            # returns a scan needs to be matched
    icp: bool = True                # refine each match by point-to-line ICP on the map
    latency_s: float = 0.0          # the scan's time minus this is when it was taken

    def __post_init__(self) -> None:
        t, a = self.track, self.acquire
        if (t.resolution_m, t.sigma_m) != (a.resolution_m, a.sigma_m):
            raise ValueError("LocaliseConfig: track and acquire need the same resolution_m "
                             "and sigma_m (one likelihood field serves both)")


@dataclass(frozen=True)
class LocaliseResult:
    """What one scan did. ``correction`` is the pose minus the prediction in the world
    frame (dx, dy m, dtheta rad; zero when the prediction was kept)."""

    t_s: float
    pose: Pose2D                # the estimate at the scan's time
    prediction: Pose2D          # odometry's prediction the scan was matched around
    matched: bool
    score: float                # mean likelihood of the scan at its best pose (0..1)
    correction: Pose2D
    reason: str                 # "matched", or why the prediction was kept
    acquiring: bool = False     # matched in the wide window


def occupied_points(grid: OccupancyGrid, edges_only: bool = True) -> np.ndarray:
    """World points (N, 2) of the grid's occupied cells' centres; with ``edges_only``
    only the cells a laser can see (beside a cell that is not occupied, or on the map's
    border), not the inside of thick walls."""
    occ = grid.state == CellState.OCCUPIED
    if edges_only:
        occ = occ & ~binary_erosion(occ, border_value=0)
    rows, cols = np.nonzero(occ)
    x, y = grid.cell_to_world(rows, cols)
    return np.stack([np.asarray(x, float), np.asarray(y, float)], axis=1).reshape(-1, 2)


def map_field(grid: OccupancyGrid, cfg: MatchConfig) -> LikelihoodField:
    """The likelihood field of the map's visible occupied cells. On the grid's own
    cells when it is unrotated and of the matcher's resolution (exact), else from the
    cells' centres (each rounded to the field's nearest cell)."""
    if grid.origin[2] == 0.0 and abs(grid.resolution - cfg.resolution_m) < 1e-12:
        occ = grid.state == CellState.OCCUPIED
        occ = (occ & ~binary_erosion(occ, border_value=0))[::-1]      # rows grow with y
        half = 0.5 * grid.resolution
        return LikelihoodField.from_cells(occ, grid.origin[0] + half, grid.origin[1] + half,
                                          cfg)
    return LikelihoodField(occupied_points(grid), cfg)


def grid_from_segments(walls: Iterable[Sequence[float]], objects: Iterable = (),
                       resolution: float = 0.05, margin_m: float = 0.5,
                       source: str = "<segments>") -> OccupancyGrid:
    """An occupancy grid of wall segments (x0, y0, x1, y1) and objects, everything else
    free: a map of a simulator scene. An object has a ``pose`` (Pose2D) and either
    ``radius_m`` (a disc) or ``vertices`` (a polygon in its own frame), as
    ``sim.world.ObjectSpec`` does; it is filled. Cell centres lie on multiples of the
    resolution, so walls on such coordinates run through the cells' middles."""
    segs = [tuple(float(v) for v in w) for w in walls]
    shapes = []
    for o in objects:
        p = o.pose
        if getattr(o, "radius_m", None):
            shapes.append(("disc", p.x, p.y, float(o.radius_m)))
        else:
            c, s = math.cos(p.theta), math.sin(p.theta)
            v = np.asarray(o.vertices, float)
            shapes.append(("poly", v @ np.array([[c, s], [-s, c]]) + (p.x, p.y)))
    pts = [(x, y) for x0, y0, x1, y1 in segs for x, y in ((x0, y0), (x1, y1))]
    for sh in shapes:
        if sh[0] == "disc":
            _, x, y, r = sh
            pts += [(x - r, y - r), (x + r, y + r)]
        else:
            pts += [tuple(q) for q in sh[1]]
    if not pts:
        raise RobotAppError(f"{source}: no walls and no objects to make a map of")
    lo = np.floor((np.min(pts, axis=0) - margin_m) / resolution) * resolution - resolution / 2
    hi = np.max(pts, axis=0) + margin_m
    w, h = (np.ceil((hi - lo) / resolution).astype(int) + 1).tolist()
    occ = np.zeros((h, w), bool)                      # rows grow with y here

    def mark(x: np.ndarray, y: np.ndarray) -> None:
        c = np.floor((x - lo[0]) / resolution).astype(int)
        r = np.floor((y - lo[1]) / resolution).astype(int)
        ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
        occ[r[ok], c[ok]] = True

    def outline(corners: np.ndarray) -> None:
        for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
            line(*a, *b)

    def line(x0: float, y0: float, x1: float, y1: float) -> None:
        n = max(2, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / (resolution / 4))) + 1)
        u = np.linspace(0.0, 1.0, n)
        mark(x0 + u * (x1 - x0), y0 + u * (y1 - y0))

    for s in segs:
        line(*s)
    cx = lo[0] + (np.arange(w) + 0.5) * resolution
    cy = lo[1] + (np.arange(h) + 0.5) * resolution
    gx, gy = np.meshgrid(cx, cy)
    for sh in shapes:
        if sh[0] == "disc":
            _, x, y, r = sh
            occ |= (gx - x) ** 2 + (gy - y) ** 2 <= r * r
            a = np.linspace(0, 2 * math.pi, max(16, int(2 * math.pi * r / (resolution / 4))))
            mark(x + r * np.cos(a), y + r * np.sin(a))
        else:
            occ |= _inside(sh[1], gx, gy)
            outline(sh[1])
    data = np.where(occ[::-1], OCC_OCCUPIED, OCC_FREE).astype(np.int8)
    return OccupancyGrid(data=data, resolution=float(resolution),
                         origin=(float(lo[0]), float(lo[1]), 0.0), source=source)


def _inside(poly: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Even-odd test of points (x, y arrays) against a polygon (N, 2)."""
    out = np.zeros(x.shape, bool)
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        if y0 == y1:
            continue
        cross = (y0 > y) != (y1 > y)
        xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        out ^= cross & (x < xc)
    return out


class Localiser:
    """The robot's pose on ``grid`` from ``initial`` on: see the module's docstring.
    ``mount_x_m`` is the laser ahead of the base's centre, ``max_range_m`` its reach
    (farther returns are not matched). The map's likelihood field (and ICP's line
    reference) are built here, once."""

    def __init__(self, grid: OccupancyGrid, initial: Pose2D, mount_x_m: float,
                 max_range_m: float, cfg: LocaliseConfig | None = None) -> None:
        self.cfg = cfg or LocaliseConfig()
        self.mount_x_m, self.max_range_m = mount_x_m, max_range_m
        pts = occupied_points(grid)
        if len(pts) < 10:
            raise RobotAppError(f"{grid.source}: {len(pts)} occupied cells, too few to "
                                f"localise against")
        wide = max(self.cfg.track, self.cfg.acquire, key=lambda c: c.window_xy_m)
        self.field = map_field(grid, wide)       # its border serves the wider window
        self.ref = LineReference(pts) if self.cfg.icp else None
        self.odometry = OdometryTrack()
        self.matched = 0            # scans whose match was taken
        self.rejected = 0           # scans whose prediction was kept
        self.skipped = 0            # scans not newer than the last, or without odometry
        self._pose = initial        # the estimate at the anchor's time
        self._anchor: Pose2D | None = None      # odometry then (None: the next odometry)
        self._newest: Pose2D | None = None
        self._last_t = -math.inf
        self._streak = 0
        self._acquiring = True

    # --- inputs -----------------------------------------------------------------------

    def add_odometry(self, t_s: float, odometry_pose: Pose2D) -> None:
        """The base's odometry at host time ``t_s``; the first one anchors the initial
        pose (or the last :meth:`set_pose`)."""
        self.odometry.add(t_s, odometry_pose)
        self._newest = odometry_pose
        if self._anchor is None:
            self._anchor = odometry_pose

    def set_pose(self, pose: Pose2D, t_s: float | None = None) -> None:
        """Start again from ``pose`` (the robot's pose now, or at ``t_s``), searching the
        acquisition window until a scan matches."""
        odo = self._newest if t_s is None else self.odometry.at(t_s)
        self._pose, self._anchor = pose, odo
        self._streak = 0
        self._acquiring = True

    def add_scan(self, scan: LaserScan) -> LocaliseResult:
        """Predict to the scan's time from odometry, match, take or reject the match."""
        t = scan.t_s - self.cfg.latency_s
        if scan.t_s <= self._last_t:
            return self._skip(t, "not newer than the last scan")
        odo = self.odometry.at(t)
        if odo is None or self._anchor is None:
            return self._skip(t, "no odometry around the scan")
        self._last_t = scan.t_s
        prediction = compose(self._pose, between(self._anchor, odo))
        self._anchor = odo
        mcfg = self.cfg.acquire if self._acquiring else self.cfg.track
        log = LogScan(scan.t_s, np.asarray(scan.ranges_m, float),
                      np.asarray(scan.angles_rad, float), odo,
                      laser_offset_m=self.mount_x_m, max_range_m=self.max_range_m)
        pts = scan_points(log, self.max_range_m, mcfg.points)
        if len(pts) < self.cfg.min_points:
            return self._reject(t, prediction, 0.0, f"{len(pts)} returns, too few")
        m = match_scan(self.field, pts, prediction, mcfg, self.ref)
        corr = Pose2D(m.pose.x - prediction.x, m.pose.y - prediction.y,
                      wrap_angle(m.pose.theta - prediction.theta))
        if not m.accepted:
            return self._reject(t, prediction, m.score,
                                f"score {m.score:.2f} (prediction {m.prior_score:.2f})")
        # the coarse search's last cell or step each way is the window's edge
        edge_xy = mcfg.window_xy_m - 0.5 * mcfg.resolution_m
        edge_t = mcfg.window_theta_rad - 0.5 * mcfg.coarse_theta_rad
        if abs(corr.x) > edge_xy or abs(corr.y) > edge_xy or abs(corr.theta) > edge_t:
            return self._reject(t, prediction, m.score, "best pose at the window's edge")
        self._pose = m.pose
        self.matched += 1
        self._streak = 0
        was_acquiring, self._acquiring = self._acquiring, False
        return LocaliseResult(t, m.pose, prediction, True, m.score, corr, "matched",
                              was_acquiring)

    # --- the estimate -----------------------------------------------------------------

    def pose(self, t_s: float | None = None) -> Pose2D:
        """The estimate now (the newest odometry) or at ``t_s`` (odometry interpolated):
        the last corrected pose with the odometry's motion since."""
        odo = self._newest if t_s is None else self.odometry.at(t_s)
        if odo is None or self._anchor is None:
            return self._pose
        return compose(self._pose, between(self._anchor, odo))

    @property
    def acquiring(self) -> bool:
        """True while the next scan is searched in the wide window."""
        return self._acquiring

    # --- helpers ----------------------------------------------------------------------

    def _reject(self, t: float, prediction: Pose2D, score: float,
                reason: str) -> LocaliseResult:
        self._pose = prediction
        self.rejected += 1
        self._streak += 1
        acquiring = self._acquiring
        if self._streak >= self.cfg.acquire_after:
            self._acquiring = True
        return LocaliseResult(t, prediction, prediction, False, score, Pose2D(), reason,
                              acquiring)

    def _skip(self, t: float, reason: str) -> LocaliseResult:
        self.skipped += 1
        pose = self.pose(t)
        return LocaliseResult(t, pose, pose, False, 0.0, Pose2D(), reason, self._acquiring)


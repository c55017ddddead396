"""Graph SLAM: the scan-matching front end feeds keyframes into a GTSAM pose graph (Pose2,
odometry-by-matching edges, loop closures under a Cauchy kernel so that one wrong closure
cannot bend the map), optimised incrementally with iSAM2 as the scans arrive."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import gtsam
import numpy as np

from drivers.interfaces import Pose2D
from robot_app.mapping.logs import LogScan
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


@dataclass(frozen=True)
class SlamConfig:
    """Keyframes and loop closures: metres, radians."""

    keyframe_dist_m: float = 0.4
    keyframe_angle_rad: float = math.radians(20)
    closure_radius_m: float = 3.0        # old keyframes this near the estimate are tried
    closure_min_gap: int = 25            # keyframes between the two ends of a loop
    closure_every: int = 1               # try closures at every n-th keyframe
    closure_neighbours: int = 6          # keyframes each side forming the old local map
    closure_window_m: float = 0.6
    closure_window_rad: float = math.radians(15)
    closure_min_score: float = 0.6
    closure_sigma_m: float = 0.05        # closure noise, before the robust kernel
    closure_sigma_rad: float = math.radians(1.5)
    robust_k: float = 1.0                # Cauchy kernel width (in sigmas)
    # consistency: a closure that moves the estimate no more than the front end can have
    # drifted over the path between its two keyframes is taken at once; one that moves it
    # more waits for a second closure that implies the same correction (Olson's pairwise
    # test: the loop through both closures and the two stretches of graph is nearly null)
    agree_m: float = 0.1
    agree_per_m: float = 0.02            # of the path driven between the two keyframes
    agree_rad: float = math.radians(3)
    agree_rad_per_m: float = math.radians(0.2)
    pair_m: float = 0.1
    pair_rad: float = math.radians(3)
    pending_keyframes: int = 10          # a closure unconfirmed this long is dropped


@dataclass
class Closure:
    """A loop-closure candidate: keyframe ``new`` matched at ``rel`` in ``old``'s frame.
    ``status``: accepted, pending (waiting for a confirming closure), inconsistent (never
    confirmed) or low score (the match itself was too poor)."""

    old: int
    new: int
    score: float
    rel: Pose2D
    status: str = "pending"

    @property
    def accepted(self) -> bool:
        return self.status == "accepted"


@dataclass
class _Keyframe:
    scan_index: int
    points: np.ndarray          # robot frame (m)
    fe_pose: Pose2D             # the front end's pose
    path_m: float               # distance driven from the first keyframe


def _p2(p: Pose2D) -> gtsam.Pose2:
    return gtsam.Pose2(float(p.x), float(p.y), float(p.theta))


def _pose(p: gtsam.Pose2) -> Pose2D:
    return Pose2D(p.x(), p.y(), p.theta())


@dataclass
class Slam:
    cfg: SlamConfig = field(default_factory=SlamConfig)
    match_cfg: MatchConfig = field(default_factory=MatchConfig)

    def __post_init__(self) -> None:
        self.front = ScanMatcher(self.match_cfg)
        self.keyframes: list[_Keyframe] = []
        self.closures: list[Closure] = []
        self.edges: list[tuple[int, int]] = []
        self._isam = gtsam.ISAM2()
        self._estimate = gtsam.Values()
        self._scan_refs: list[tuple[int, Pose2D, float]] = []   # keyframe, offset, t_s
        # a closure searches wide and trusts no prior: the estimate may have drifted far
        self._closure_cfg = replace(self.match_cfg, window_xy_m=self.cfg.closure_window_m,
                                    window_theta_rad=self.cfg.closure_window_rad,
                                    coarse_theta_rad=math.radians(1.5),
                                    min_score=self.cfg.closure_min_score,
                                    prior_sigma_m=10.0, prior_sigma_rad=10.0)

    # -- building
    def add(self, scan: LogScan) -> None:
        """Match ``scan``, add a keyframe when the robot has moved enough, close loops."""
        m = self.front.add(scan)
        if not self.keyframes or self._moved(m.pose):
            self._add_keyframe(scan, m.pose, m.covariance)
        kf = self.keyframes[-1]
        self._scan_refs.append((len(self.keyframes) - 1, between(kf.fe_pose, m.pose), scan.t_s))

    def _moved(self, pose: Pose2D) -> bool:
        last = self.keyframes[-1].fe_pose
        d = between(last, pose)
        return (math.hypot(d.x, d.y) >= self.cfg.keyframe_dist_m
                or abs(d.theta) >= self.cfg.keyframe_angle_rad)

    def _add_keyframe(self, scan: LogScan, fe_pose: Pose2D, cov: np.ndarray) -> None:
        k = len(self.keyframes)
        pts = scan_points(scan, self.match_cfg.max_range_m, self.match_cfg.points)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        if k == 0:
            noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-3, 1e-3, 1e-4]))
            graph.add(gtsam.PriorFactorPose2(0, _p2(fe_pose), noise))
            values.insert(0, _p2(fe_pose))
        else:
            prev = self.keyframes[-1]
            rel = between(prev.fe_pose, fe_pose)
            # chained matches between keyframes: at least a few centimetres of doubt
            c = np.maximum(np.diag(cov), [0.02 ** 2, 0.02 ** 2, math.radians(1) ** 2])
            graph.add(gtsam.BetweenFactorPose2(k - 1, k, _p2(rel),
                                               gtsam.noiseModel.Diagonal.Variances(c)))
            values.insert(k, _p2(compose(self.pose(k - 1), rel)))
            self.edges.append((k - 1, k))
        path = 0.0
        if self.keyframes:
            prev = self.keyframes[-1]
            path = prev.path_m + math.hypot(fe_pose.x - prev.fe_pose.x,
                                            fe_pose.y - prev.fe_pose.y)
        self.keyframes.append(_Keyframe(len(self._scan_refs), pts, fe_pose, path))
        self._update(graph, values)
        self._expire(k)
        if k and k % self.cfg.closure_every == 0:
            self._try_closures(k)

    def _update(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> None:
        self._isam.update(graph, values)
        self._estimate = self._isam.calculateEstimate()

    def _try_closures(self, k: int) -> None:
        here = self.pose(k)
        old = [j for j in range(k - self.cfg.closure_min_gap)
               if math.hypot(self.pose(j).x - here.x,
                             self.pose(j).y - here.y) < self.cfg.closure_radius_m]
        if not old:
            return
        j = min(old, key=lambda i: math.hypot(self.pose(i).x - here.x, self.pose(i).y - here.y))
        lo, hi = max(0, j - self.cfg.closure_neighbours), j + self.cfg.closure_neighbours + 1
        ref = np.concatenate([transform(self.keyframes[i].points, self.pose(i))
                              for i in range(lo, min(hi, k - self.cfg.closure_min_gap))])
        mc = self._closure_cfg
        m = match_scan(LikelihoodField(ref, mc), self.keyframes[k].points, here, mc)
        self.consider_closure(Closure(j, k, m.score, between(self.pose(j), m.pose)))

    def consider_closure(self, c: Closure) -> None:
        """Record a closure candidate and take it into the graph when its score is high
        enough and it is consistent: at once if it agrees with the estimate within the
        drift bound, else when a later candidate confirms it pairwise (or never)."""
        self.closures.append(c)
        if c.score < self.cfg.closure_min_score:
            c.status = "low score"
            return
        if self._agrees(c):
            self._accept(c)
            return
        for p in self.closures[:-1]:
            if p.status == "pending" and self._pairwise(p, c):
                self._accept(p)
                self._accept(c)
                return

    def _expire(self, k: int) -> None:
        for p in self.closures:
            if p.status == "pending" and k - p.new > self.cfg.pending_keyframes:
                p.status = "inconsistent"

    def _agrees(self, c: Closure) -> bool:
        """The closure moves keyframe ``c.new`` from its estimate within the drift bound."""
        e = between(c.rel, between(self.pose(c.old), self.pose(c.new)))
        path = self.keyframes[c.new].path_m - self.keyframes[c.old].path_m
        return (math.hypot(e.x, e.y) <= self.cfg.agree_m + self.cfg.agree_per_m * path
                and abs(e.theta) <= self.cfg.agree_rad + self.cfg.agree_rad_per_m * path)

    def _pairwise(self, a: Closure, b: Closure) -> bool:
        """old_a -> new_a (closure a) -> new_b (graph) -> old_b (closure b, backwards) ->
        old_a (graph) composes to nearly nothing: the two closures tell the same story."""
        loop = compose(compose(compose(a.rel, between(self.pose(a.new), self.pose(b.new))),
                               between(b.rel, Pose2D())), between(self.pose(b.old),
                                                                  self.pose(a.old)))
        return (math.hypot(loop.x, loop.y) <= self.cfg.pair_m
                and abs(loop.theta) <= self.cfg.pair_rad)

    def _accept(self, c: Closure) -> None:
        c.status = "accepted"
        self.add_closure(c.old, c.new, c.rel)

    def add_closure(self, old: int, new: int, rel: Pose2D) -> None:
        """A loop-closure constraint: keyframe ``new`` seen at ``rel`` in ``old``'s frame."""
        sig = np.array([self.cfg.closure_sigma_m, self.cfg.closure_sigma_m,
                        self.cfg.closure_sigma_rad])
        noise = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Cauchy.Create(self.cfg.robust_k),
            gtsam.noiseModel.Diagonal.Sigmas(sig))
        graph = gtsam.NonlinearFactorGraph()
        graph.add(gtsam.BetweenFactorPose2(old, new, _p2(rel), noise))
        self._isam.update(graph, gtsam.Values())
        for _ in range(2):                      # let a big correction settle
            self._isam.update()
        self._estimate = self._isam.calculateEstimate()

    # -- results
    def pose(self, k: int) -> Pose2D:
        """Keyframe ``k``'s optimised pose (m, rad)."""
        return _pose(self._estimate.atPose2(k))

    def last_pose(self) -> Pose2D | None:
        """The optimised pose of the newest scan (m, rad), None before the first."""
        if not self._scan_refs:
            return None
        k, off, _ = self._scan_refs[-1]
        return compose(self.pose(k), off)

    def trajectory(self) -> list[tuple[float, Pose2D]]:
        """(t_s, optimised pose) of every scan added, in order."""
        return [(t, compose(self.pose(k), off)) for k, off, t in self._scan_refs]

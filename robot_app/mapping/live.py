"""Live mapping: scans from the laser interface and odometry from the base interface into
the same graph SLAM the logs go through. Each scan takes the odometry interpolated at its
time, so a 10 Hz laser and a 50 Hz base need no common clock beyond the host's. Nothing
here waits: :meth:`LiveMapper.poll` takes what the drivers hold now."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import numpy as np
import structlog

from drivers.interfaces import Base, BaseFeedback, Laser, LaserScan, Pose2D, wrap_angle
from robot_app.errors import RobotAppError
from robot_app.mapping.export import write_mapping
from robot_app.mapping.logs import LogScan
from robot_app.mapping.slam import Slam
from robot_app.planning.grid import OccupancyGrid

log = structlog.get_logger(__name__)


class OdometryTrack:
    """The base's recent odometry poses by host time (s), interpolated on request."""

    def __init__(self, horizon_s: float = 5.0, max_extrapolation_s: float = 0.1) -> None:
        self.horizon_s = horizon_s
        self.max_extrapolation_s = max_extrapolation_s
        self._track: deque[tuple[float, Pose2D]] = deque()

    def add(self, t_s: float, pose: Pose2D) -> None:
        """Record ``pose`` at ``t_s``; a time not after the newest is ignored."""
        if self._track and t_s <= self._track[-1][0]:
            return
        self._track.append((t_s, pose))
        while self._track[0][0] < t_s - self.horizon_s:
            self._track.popleft()

    def at(self, t_s: float) -> Pose2D | None:
        """The pose at ``t_s``: interpolated between the two poses around it, the newest one
        a little past it, ``None`` when the track does not cover ``t_s``."""
        if not self._track or t_s < self._track[0][0]:
            return None
        t1, p1 = self._track[-1]
        if t_s >= t1:
            return p1 if t_s - t1 <= self.max_extrapolation_s else None
        later = t1, p1
        for ta, a in reversed(self._track):     # scans are usually near the newest end
            tb, b = later
            later = ta, a
            if ta <= t_s <= tb:
                u = (t_s - ta) / (tb - ta)
                return Pose2D(a.x + u * (b.x - a.x), a.y + u * (b.y - a.y),
                              wrap_angle(a.theta + u * wrap_angle(b.theta - a.theta)))
        return None


class LiveMapper:
    """Polls a base and a laser, maps as the robot drives. Scans are kept (about 5 KB
    each, 10 per second) for the final ray casting: a mapping run, not a service."""

    def __init__(self, laser: Laser, base: Base, mount_x_m: float, max_range_m: float,
                 slam: Slam | None = None, latency_s: float = 0.0) -> None:
        self.laser, self.base = laser, base
        self.mount_x_m, self.max_range_m = mount_x_m, max_range_m
        self.latency_s = latency_s
        self.slam = slam or Slam()
        self.odometry = OdometryTrack()
        self.scans: list[LogScan] = []
        #: scans without odometry around them when they came (counted once each; a
        #: later poll still maps one when the odometry catches up), and laser faults
        #: (counted once each time one appears)
        self.dropped = 0
        self._mapped_t = -math.inf            # the newest scan mapped (host s)
        self._missed_t: float | None = None   # the newest scan counted without odometry
        self._laser_fault: str | None = None

    def add_feedback(self, fb: BaseFeedback) -> None:
        """Take a feedback the caller already holds into the odometry track."""
        self.odometry.add(fb.t_s, fb.odometry)

    def poll(self) -> bool:
        """Take the base's newest feedback, then map the laser's newest scan if it is
        newer than the last one mapped; True when a scan was mapped. Never blocks; a
        laser fault or a scan without odometry is counted and skipped, never raised."""
        fb = self.base.latest()
        if fb is not None:
            self.add_feedback(fb)
        fault = self.laser.fault
        if fault and fault != self._laser_fault:
            self.dropped += 1
            log.warning("mapping.laser_fault", error=fault)
        self._laser_fault = fault
        scan = self.laser.latest()
        if scan is None or scan.t_s <= self._mapped_t:
            return False
        odo = self.odometry.at(scan.t_s - self.latency_s)
        if odo is None:
            if scan.t_s != self._missed_t:
                self._missed_t = scan.t_s
                self.dropped += 1
                log.warning("mapping.no_odometry", t_s=scan.t_s)
            return False
        self._map(scan, odo)
        return True

    def add(self, scan: LaserScan) -> bool:
        """Map one scan (ranges m, angles rad, host time s); False when skipped."""
        odo = self.odometry.at(scan.t_s - self.latency_s)
        if odo is None:
            self.dropped += 1
            log.warning("mapping.no_odometry", t_s=scan.t_s)
            return False
        self._map(scan, odo)
        return True

    def _map(self, scan: LaserScan, odo: Pose2D) -> None:
        r = np.asarray(scan.ranges_m, dtype=float)
        r = np.where(np.isfinite(r) & (r <= self.max_range_m), r, np.nan)
        s = LogScan(scan.t_s, r, np.asarray(scan.angles_rad, dtype=float), odo,
                    laser_offset_m=self.mount_x_m, max_range_m=self.max_range_m)
        self.slam.add(s)
        self.scans.append(s)
        self._mapped_t = max(self._mapped_t, scan.t_s)

    def pose(self) -> Pose2D | None:
        """The latest scan's optimised pose (m, rad), None before the first scan."""
        return self.slam.last_pose()

    def save(self, out: Path) -> OccupancyGrid:
        """Write map.yaml (+ pgm), trajectory.csv and posegraph.png into ``out``."""
        if not self.scans:
            raise RobotAppError(f"{out}: live mapping has no scan yet, nothing to save")
        return write_mapping(Path(out), self.slam, self.scans,
                             free_range_m=self.max_range_m)


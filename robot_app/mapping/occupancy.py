"""Occupancy grids from scans and poses by log-odds ray casting: cells along a beam get
freer, the cell at its end more occupied; a beam without a return (beyond the sensor's
range) clears the cells up to ``free_range_m`` and marks nothing occupied."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivers.interfaces import Pose2D
from robot_app.mapping.logs import LogScan
from robot_app.planning.grid import CellState, OccupancyGrid


@dataclass(frozen=True)
class LogOdds:
    free: float = -0.4
    occupied: float = 0.85
    lo: float = -2.0
    hi: float = 3.5
    occupied_above: float = 0.7
    free_below: float = -0.4


def laser_origin(pose: Pose2D, offset_m: float) -> tuple[float, float]:
    return pose.x + offset_m * math.cos(pose.theta), pose.y + offset_m * math.sin(pose.theta)


def map_entropy(log_odds: np.ndarray) -> float:
    """Mean binary entropy (bits) of the observed cells: a sharp map is sure of its cells,
    a smeared one (poses off) leaves many near one half."""
    seen = log_odds[log_odds != 0]
    if seen.size == 0:
        return 0.0
    p = 1.0 / (1.0 + np.exp(-seen))
    p = np.clip(p, 1e-9, 1 - 1e-9)
    return float(np.mean(-(p * np.log2(p) + (1 - p) * np.log2(1 - p))))


def hit_cells(grid: OccupancyGrid, scans: list[LogScan], poses: list[Pose2D]) -> int:
    """How many distinct cells of ``grid`` the beam ends fall in: the sharpness measure
    (the same scans seen from wrong poses scatter their hits over more cells)."""
    cells = []
    for s, p in zip(scans, poses, strict=True):
        ox, oy = laser_origin(p, s.laser_offset_m)
        ok = np.isfinite(s.ranges_m)
        a = p.theta + s.angles_rad[ok]
        r = s.ranges_m[ok]
        rr, cc = grid.world_to_cell(ox + r * np.cos(a), oy + r * np.sin(a))
        inside = grid.contains(rr, cc)
        cells.append(rr[inside] * grid.width + cc[inside])
    return int(len(np.unique(np.concatenate(cells)))) if cells else 0


def _beam_cells(r0: int, c0: int, rr: np.ndarray, cc: np.ndarray,
                hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells every beam from (r0, c0) to (rr, cc) crosses, all beams at once (a DDA
    line, one cell per step along the longer axis); a beam that hit stops short of its end
    cell, one without a return includes it."""
    dr, dc = rr - r0, cc - c0
    steps = np.maximum(np.abs(dr), np.abs(dc))
    n = steps + (~hit)                       # cells per beam: 0..steps-1, or 0..steps
    beam = np.repeat(np.arange(len(n)), n)
    start = np.cumsum(n) - n
    i = np.arange(int(n.sum())) - np.repeat(start, n)
    t = i / np.maximum(steps[beam], 1)
    return (np.rint(r0 + t * dr[beam]).astype(np.intp),
            np.rint(c0 + t * dc[beam]).astype(np.intp))


def build_map(scans: list[LogScan], poses: list[Pose2D], resolution: float = 0.05,
              free_range_m: float = 4.0, margin_m: float = 1.0,
              lo: LogOdds | None = None) -> OccupancyGrid:
    """The occupancy grid of ``scans`` seen from ``poses`` (robot poses, m / rad)."""
    return build_log_odds(scans, poses, resolution, free_range_m, margin_m, lo)[0]


def build_log_odds(scans: list[LogScan], poses: list[Pose2D], resolution: float = 0.05,
                   free_range_m: float = 4.0, margin_m: float = 1.0,
                   lo: LogOdds | None = None) -> tuple[OccupancyGrid, np.ndarray]:
    """The grid and its log-odds (H, W) (see :func:`build_map`)."""
    lo = lo or LogOdds()
    ends, origins = [], []
    for s, p in zip(scans, poses, strict=True):
        ox, oy = laser_origin(p, s.laser_offset_m)
        # a range beyond the sensor's reach is no return, whatever a reader let through
        r = np.where(np.isfinite(s.ranges_m) & (s.ranges_m <= s.max_range_m), s.ranges_m,
                     np.nan)
        a = p.theta + s.angles_rad
        origins.append((ox, oy))
        ends.append(np.stack([ox + r * np.cos(a), oy + r * np.sin(a)], axis=1))
    pts = np.concatenate([e[np.all(np.isfinite(e), axis=1)] for e in ends] + [np.array(origins)])
    x0, y0 = pts.min(axis=0) - margin_m
    x1, y1 = pts.max(axis=0) + margin_m
    w = int(math.ceil((x1 - x0) / resolution))
    h = int(math.ceil((y1 - y0) / resolution))
    grid = OccupancyGrid(np.zeros((h, w), np.int8), resolution, (float(x0), float(y0), 0.0))
    L = np.zeros(h * w)
    for s, p, (ox, oy), e in zip(scans, poses, origins, ends, strict=True):
        hit = np.all(np.isfinite(e), axis=1)
        a = p.theta + s.angles_rad
        reach = np.minimum(free_range_m, s.max_range_m)
        tips = np.where(hit[:, None], e, np.stack([ox + reach * np.cos(a),
                                                   oy + reach * np.sin(a)], axis=1))
        r0, c0 = (int(v) for v in grid.world_to_cell(ox, oy))
        rr, cc = grid.world_to_cell(tips[:, 0], tips[:, 1])
        lr, lc = _beam_cells(r0, c0, np.asarray(rr), np.asarray(cc), hit)
        ok = (lr >= 0) & (lr < h) & (lc >= 0) & (lc < w)
        L[np.unique(lr[ok] * w + lc[ok])] += lo.free
        hr, hcl = np.asarray(rr)[hit], np.asarray(cc)[hit]
        ok = (hr >= 0) & (hr < h) & (hcl >= 0) & (hcl < w)
        L[np.unique(hr[ok] * w + hcl[ok])] += lo.occupied
        np.clip(L, lo.lo, lo.hi, out=L)
    L = L.reshape(h, w)
    state = np.full((h, w), CellState.UNKNOWN, np.uint8)
    state[L > lo.occupied_above] = CellState.OCCUPIED
    state[L < lo.free_below] = CellState.FREE
    return OccupancyGrid.from_state(state, resolution, grid.origin), L

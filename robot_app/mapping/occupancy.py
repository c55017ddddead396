"""Occupancy grids from scans and poses by log-odds ray casting: cells along a beam get
freer, the cell at its end more occupied; a beam without a return (beyond the sensor's
range) clears the cells up to ``free_range_m`` and marks nothing occupied."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from skimage.draw import line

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
        r = np.where(np.isfinite(s.ranges_m), s.ranges_m, np.nan)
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
        free_cells, hit_cells = [], []
        for k in range(len(tips)):
            lr, lc = line(r0, c0, int(rr[k]), int(cc[k]))
            if hit[k]:
                lr, lc = lr[:-1], lc[:-1]
                hit_cells.append(int(rr[k]) * w + int(cc[k]))
            ok = (lr >= 0) & (lr < h) & (lc >= 0) & (lc < w)
            free_cells.append(lr[ok] * w + lc[ok])
        if free_cells:
            f = np.unique(np.concatenate(free_cells))
            L[f] += lo.free
        if hit_cells:
            hc = np.array(hit_cells)
            hc = hc[(hc >= 0) & (hc < h * w)]
            L[np.unique(hc)] += lo.occupied
        np.clip(L, lo.lo, lo.hi, out=L)
    L = L.reshape(h, w)
    state = np.full((h, w), CellState.UNKNOWN, np.uint8)
    state[L > lo.occupied_above] = CellState.OCCUPIED
    state[L < lo.free_below] = CellState.FREE
    return OccupancyGrid.from_state(state, resolution, grid.origin), L

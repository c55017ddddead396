"""Candidate objects to explore (SPEC section 11): connected occupied regions of the map,
their convex hulls, kept when the footprint is between ``min_size_m`` and ``max_size_m``
on both sides of its smallest enclosing rectangle. Larger regions (walls, furniture
blocks) are too heavy or are structure; smaller ones fall over or belong to something
larger."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from robot_app.planning.grid import CellState, OccupancyGrid


@dataclass(frozen=True)
class Candidate:
    """A footprint polygon (k, 2) in world m, its centre (m) and its size: the sides of
    its smallest enclosing rectangle (m), shorter first."""

    footprint: np.ndarray
    centre: tuple[float, float]
    size_m: tuple[float, float]
    cells: int


def find_candidates(grid: OccupancyGrid, min_size_m: float = 0.1, max_size_m: float = 0.7
                    ) -> list[Candidate]:
    """Candidates in a map, ordered by position (top-left first)."""
    occupied = grid.state == CellState.OCCUPIED
    labels, n = ndimage.label(occupied, structure=np.ones((3, 3)))
    out = []
    res = grid.resolution
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if max(h, w) * res > max_size_m * 1.5 + 2 * res:
            continue                         # cannot fit even diagonally: structure
        rows, cols = np.nonzero(labels[sl] == k)
        rows, cols = rows + sl[0].start, cols + sl[1].start
        # cell corners, so a footprint covers its cells, not just their centres
        corners = np.concatenate([np.stack([cols + dc, rows + dr], axis=1)
                                  for dr in (0, 1) for dc in (0, 1)]).astype(np.float32)
        hull = cv2.convexHull(corners).reshape(-1, 2)
        (_, _), (a, b), _ = cv2.minAreaRect(hull)
        small, large = sorted((a * res, b * res))
        if small < min_size_m or large > max_size_m:
            continue
        # a hull corner (c, r) is the top-left corner of cell (r, c): half a cell up
        # and left of that cell's centre
        xs, ys = grid.cell_to_world(hull[:, 1] - 0.5, hull[:, 0] - 0.5)
        foot = np.stack([xs, ys], axis=1)
        out.append(Candidate(footprint=foot, centre=(float(foot[:, 0].mean()),
                                                    float(foot[:, 1].mean())),
                             size_m=(float(small), float(large)), cells=int(len(rows))))
    return out


def candidate_id(centre: tuple[float, float]) -> str:
    """A candidate's id from its centre (map m): ``obj_X_Y`` at 0.1 m, ``m`` for a minus,
    so the same map gives the same ids after a restart."""
    return f"obj_{centre[0]:.1f}_{centre[1]:.1f}".replace("-", "m")

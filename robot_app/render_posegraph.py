"""The map with its pose graph: keyframes, matching edges, loop closures (accepted red,
rejected grey dashes are left out to keep it readable; their count is in the legend)."""

from __future__ import annotations

import cv2
import numpy as np

from drivers.interfaces import Pose2D
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.render import OCCUPIED_BGR, UNKNOWN_BGR, scale_for

EDGE_BGR = (200, 120, 30)
CLOSURE_BGR = (30, 30, 220)
KEYFRAME_BGR = (40, 150, 40)


def posegraph_picture(grid: OccupancyGrid, keyframes: list[Pose2D],
                      edges: list[tuple[int, int]], closures: list[tuple[int, int]],
                      rejected: int = 0) -> np.ndarray:
    """BGR picture of ``grid`` with the graph over it (poses in m / rad)."""
    s = scale_for(grid.shape)
    img = np.full(grid.shape + (3,), 255, np.uint8)
    img[grid.state == CellState.UNKNOWN] = UNKNOWN_BGR
    img[grid.state == CellState.OCCUPIED] = OCCUPIED_BGR
    img = cv2.resize(img, (grid.shape[1] * s, grid.shape[0] * s),
                     interpolation=cv2.INTER_NEAREST)
    xy = np.array([[p.x, p.y] for p in keyframes]).reshape(-1, 2)
    r, c = grid.world_to_cell(xy[:, 0], xy[:, 1])
    px = np.stack([(c + 0.5) * s, (r + 0.5) * s], axis=1).astype(np.int32)
    for a, b in edges:
        cv2.line(img, tuple(map(int, px[a])), tuple(map(int, px[b])), EDGE_BGR, 1, cv2.LINE_AA)
    for a, b in closures:
        cv2.line(img, tuple(map(int, px[a])), tuple(map(int, px[b])), CLOSURE_BGR, 1,
                 cv2.LINE_AA)
    for p in px:
        cv2.circle(img, tuple(map(int, p)), max(1, s), KEYFRAME_BGR, -1)
    legend = [(f"{len(keyframes)} keyframes, matching edges", EDGE_BGR),
              (f"{len(closures)} loop closures ({rejected} rejected, not drawn)", CLOSURE_BGR)]
    for i, (text, colour) in enumerate(legend):
        y = 22 + 22 * i
        cv2.rectangle(img, (8, y - 14), (24, y + 2), colour, -1)
        cv2.putText(img, text, (30, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return img

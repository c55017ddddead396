"""Distance map ``md`` and cost map ``mc`` (SPEC section 8 steps 2 and 3)."""

from __future__ import annotations

import cv2
import numpy as np

from robot_app.planning.grid import CellState


def distance_map(state: np.ndarray, resolution: float, edge_occupied: bool = False
                 ) -> np.ndarray:
    """``md``: distance (m) from each cell centre to the nearest occupied cell centre.

    Exact Euclidean distance (OpenCV's precise mask). Occupied cells are 0; with no
    occupied cell at all, every cell is ``inf``. With ``edge_occupied`` the cells just
    outside the grid count as occupied: what lies beyond a whole map is not known to be
    free (a window cut from a map wants the default: its neighbours exist).
    """
    occupied = state == CellState.OCCUPIED
    if edge_occupied:
        occupied = np.pad(occupied, 1, constant_values=True)
    if not occupied.any():
        return np.full(state.shape, np.inf)
    d = cv2.distanceTransform((~occupied).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    if edge_occupied:
        d = d[1:-1, 1:-1]
    return d.astype(np.float64) * resolution


def cost_map(md: np.ndarray, state: np.ndarray, r_rob: float, v_min: float, v_max: float
             ) -> np.ndarray:
    """``mc``: inverse speed (s/m) per cell.

    ``inf`` where ``md < r_rob`` and on unknown cells; ``1/v_min`` at ``md = r_rob``
    falling linearly to ``1/v_max`` at ``md = 3 r_rob``; ``1/v_max`` beyond.
    """
    if not (r_rob > 0 and 0 < v_min <= v_max):
        raise ValueError(f"cost_map: need r_rob > 0 and 0 < v_min <= v_max, got r_rob={r_rob}, "
                         f"v_min={v_min}, v_max={v_max}")
    slow, fast = 1.0 / v_min, 1.0 / v_max
    frac = np.clip((md - r_rob) / (2.0 * r_rob), 0.0, 1.0)
    mc = slow + frac * (fast - slow)
    mc[md < r_rob] = np.inf
    mc[state != CellState.FREE] = np.inf
    return mc

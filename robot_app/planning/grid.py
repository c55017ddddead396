"""The occupancy grid: map_server cell values, the trivalent state, world <-> cell.

Arrays are stored in image order: row 0 is the top edge of the map image, so world y
grows as the row index falls. A cell centre (row, col) lies at
``origin_xy + R(yaw) @ ((col + 0.5) * res, (H - 1 - row + 0.5) * res)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np

#: map_server cell values
OCC_FREE = 0
OCC_OCCUPIED = 100
OCC_UNKNOWN = -1


class CellState(IntEnum):
    """Trivalent cell state (SPEC section 8 step 1)."""

    FREE = 0
    OCCUPIED = 1
    UNKNOWN = 2


#: world points beyond this many cells from the origin are clipped to it (still outside)
FAR_CELLS = 1e12

@dataclass(frozen=True)
class OccupancyGrid:
    """An occupancy grid as map_server delivers it.

    Attributes
    ----------
    data : (H, W) int8
        map_server values: 0 free, 100 occupied, 1..99 partly occupied (scale/raw modes),
        -1 unknown.
    resolution : float
        Cell size (m).
    origin : (x, y, yaw)
        Pose of the lower-left corner of the lower-left cell in the world (m, m, rad).
    source : str
        Where the grid came from, for messages.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = "<memory>"

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape  # type: ignore[return-value]

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @cached_property
    def state(self) -> np.ndarray:
        """Trivalent state per cell, ``CellState`` values as uint8.

        100 is occupied, 0 is free; unknown (-1) and the in-between values of scale and
        raw maps are unknown: a cell that is only partly known to be free is not free.
        """
        s = np.full(self.data.shape, CellState.UNKNOWN, dtype=np.uint8)
        s[self.data == OCC_FREE] = CellState.FREE
        s[self.data == OCC_OCCUPIED] = CellState.OCCUPIED
        s.flags.writeable = False
        return s

    @classmethod
    def from_state(cls, state: np.ndarray, resolution: float,
                   origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
                   source: str = "<memory>") -> OccupancyGrid:
        """Build a grid from a trivalent ``CellState`` array."""
        data = np.full(state.shape, OCC_UNKNOWN, dtype=np.int8)
        data[state == CellState.FREE] = OCC_FREE
        data[state == CellState.OCCUPIED] = OCC_OCCUPIED
        return cls(data=data, resolution=float(resolution),
                   origin=tuple(float(v) for v in origin), source=source)  # type: ignore[arg-type]

    # --- world <-> cell -------------------------------------------------------------

    def _rot(self) -> tuple[float, float]:
        yaw = self.origin[2]
        return float(np.cos(yaw)), float(np.sin(yaw))

    def cell_to_world(self, row: np.ndarray | int, col: np.ndarray | int
                      ) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates (m) of cell centres; vectorised over ``row``/``col``."""
        row = np.asarray(row, dtype=float)
        col = np.asarray(col, dtype=float)
        lx = (col + 0.5) * self.resolution
        ly = (self.height - 1 - row + 0.5) * self.resolution
        c, s = self._rot()
        return self.origin[0] + c * lx - s * ly, self.origin[1] + s * lx + c * ly

    def world_to_cell(self, x: np.ndarray | float, y: np.ndarray | float
                      ) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of the cells containing world points (m).

        Points outside the map give indices outside ``[0, H) x [0, W)``; see
        :meth:`contains`.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            dx = np.asarray(x, dtype=float) - self.origin[0]
            dy = np.asarray(y, dtype=float) - self.origin[1]
            c, s = self._rot()
            fx = (c * dx + s * dy) / self.resolution
            fy = (-s * dx + c * dy) / self.resolution
        # a point far off (or not finite) lands far outside, not in an integer overflow
        fx = np.where(np.isfinite(fx), np.clip(fx, -FAR_CELLS, FAR_CELLS), -FAR_CELLS)
        fy = np.where(np.isfinite(fy), np.clip(fy, -FAR_CELLS, FAR_CELLS), -FAR_CELLS)
        col = np.floor(fx).astype(np.int64)
        row = self.height - 1 - np.floor(fy).astype(np.int64)
        return row, col

    def contains(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray:
        """True where (row, col) is a cell of this grid."""
        row = np.asarray(row)
        col = np.asarray(col)
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)

    def crop(self, r0: int, r1: int, c0: int, c1: int) -> OccupancyGrid:
        """The rows r0..r1-1 and columns c0..c1-1 as a grid at the same place in the
        world (its origin moved to the window's lower-left corner)."""
        c, s = self._rot()
        lx, ly = c0 * self.resolution, (self.height - r1) * self.resolution
        origin = (self.origin[0] + c * lx - s * ly, self.origin[1] + s * lx + c * ly,
                  self.origin[2])
        return OccupancyGrid(self.data[r0:r1, c0:c1].copy(), self.resolution, origin,
                             self.source)

    def extent(self) -> tuple[float, float, float, float]:
        """Axis-aligned bounding box of the map in the world: (xmin, ymin, xmax, ymax)."""
        h, w = self.shape
        corners_lx = np.array([0, w, w, 0]) * self.resolution
        corners_ly = np.array([0, 0, h, h]) * self.resolution
        c, s = self._rot()
        xs = self.origin[0] + c * corners_lx - s * corners_ly
        ys = self.origin[1] + s * corners_lx + c * corners_ly
        return float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())


def distance_to_segment(p, a, b) -> float:
    """Distance (m) from point ``p`` to the segment ``a``-``b`` (world m)."""
    p, a, b = (np.asarray(v, float) for v in (p, a, b))
    d = b - a
    u = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0))
    return float(np.hypot(*(p - a - u * d)))

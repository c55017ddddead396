"""The small office map that ships with the project (``robot_app/data/maps/office``).

Drawn here from rectangles and discs in metres: an 18 m x 11 m floor with a corridor,
six rooms with doors, furniture, a pillar (a loop in the graph) and a round bin, inside
a band of unknown cells as a SLAM map would have. ``python -m
robot_app.planning.demo_map OUT.yaml`` writes it in map_saver form.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.mapio import save_map

DEMO_MAP = Path(__file__).resolve().parent.parent / "data" / "maps" / "office.yaml"
#: a start and a goal for the demo route (world m): bottom-left room -> top-right room
DEMO_START = (1.2, 3.0)
DEMO_GOAL = (16.5, 9.5)

RES = 0.05
MARGIN_M = 0.5
WIDTH_M, HEIGHT_M = 18.0, 11.0
WALL_M = 0.15


class _Canvas:
    def __init__(self) -> None:
        w = int(round((WIDTH_M + 2 * MARGIN_M) / RES))
        h = int(round((HEIGHT_M + 2 * MARGIN_M) / RES))
        self.state = np.full((h, w), CellState.UNKNOWN, dtype=np.uint8)
        self.origin = (-MARGIN_M, -MARGIN_M, 0.0)

    def _rc(self, x: float, y: float) -> tuple[int, int]:
        col = int(round((x - self.origin[0]) / RES))
        row = self.state.shape[0] - int(round((y - self.origin[1]) / RES))
        return row, col

    def rect(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        r1, c0 = self._rc(x0, y0)
        r0, c1 = self._rc(x1, y1)
        self.state[max(r0, 0):r1, max(c0, 0):c1] = value

    def disc(self, x: float, y: float, r: float, value: int) -> None:
        h, w = self.state.shape
        rows, cols = np.mgrid[0:h, 0:w]
        cx = self.origin[0] + (cols + 0.5) * RES
        cy = self.origin[1] + (h - rows - 0.5) * RES
        self.state[(cx - x) ** 2 + (cy - y) ** 2 <= r * r] = value

    def hwall(self, y: float, x0: float, x1: float, doors: list[tuple[float, float]]) -> None:
        self.rect(x0, y - WALL_M / 2, x1, y + WALL_M / 2, CellState.OCCUPIED)
        for d0, d1 in doors:
            self.rect(d0, y - WALL_M, d1, y + WALL_M, CellState.FREE)

    def vwall(self, x: float, y0: float, y1: float, doors: list[tuple[float, float]]) -> None:
        self.rect(x - WALL_M / 2, y0, x + WALL_M / 2, y1, CellState.OCCUPIED)
        for d0, d1 in doors:
            self.rect(x - WALL_M, d0, x + WALL_M, d1, CellState.FREE)


def make_office_map() -> OccupancyGrid:
    """The demo office as an occupancy grid (0.05 m cells)."""
    cv = _Canvas()
    occ, free = CellState.OCCUPIED, CellState.FREE
    cv.rect(-WALL_M, -WALL_M, WIDTH_M + WALL_M, HEIGHT_M + WALL_M, occ)
    cv.rect(0, 0, WIDTH_M, HEIGHT_M, free)
    # corridor between y 4.5 and 6.3, rooms below and above
    cv.hwall(4.5, 0, WIDTH_M, [(1.8, 2.7), (7.8, 8.7), (13.8, 14.7)])
    cv.hwall(6.3, 0, WIDTH_M, [(2.5, 3.4), (9.5, 10.4), (15.0, 15.9)])
    cv.vwall(6.0, 0, 4.5, [])
    cv.vwall(12.0, 0, 4.5, [(1.0, 1.9)])
    cv.vwall(7.0, 6.3, HEIGHT_M, [])
    cv.vwall(13.0, 6.3, HEIGHT_M, [])
    # furniture
    cv.rect(2.2, 1.2, 3.8, 2.0, occ)            # table, bottom-left room
    cv.rect(0.0, 3.6, 1.0, 4.4, occ)            # shelf by the bottom-left door
    cv.rect(9.8, 8.4, 10.2, 8.8, occ)           # pillar, top-middle room: a loop
    cv.disc(9.0, 2.5, 0.2, occ)                 # round paper bin, bottom-middle room
    cv.rect(6.1, 0.0, 7.0, 2.0, occ)            # cabinet against the wall
    cv.rect(14.5, 8.0, 16.5, 9.0, occ)          # table, top-right room
    cv.rect(0.5, 9.5, 2.0, 11.0, occ)           # desk, top-left room
    cv.disc(4.5, 8.5, 0.25, occ)                # stool, top-left room
    cv.rect(15.0, 0.0, 18.0, 0.6, occ)          # bench, bottom-right room
    return OccupancyGrid.from_state(cv.state, RES, cv.origin, source="demo office")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else DEMO_MAP
    save_map(make_office_map(), out)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

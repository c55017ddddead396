"""Push planning (SPEC section 10): contact point, straight push, target point.

The object's footprint is replaced by its circumscribed circle (radius ``r_obj``, centre
assumed the centre of mass). Contact points lie on the circling path at ``r_rob`` from it,
in free space (``md > r_rob`` in the map without the object) and reachable; the push runs
straight from the contact through the centre (this platform has no lateral control).
A target ``y`` is valid by Eqn. 7: ``md(y) > r_obj`` and at most one sub-path of the
circle ``pi(y)`` at ``r_rob`` around the placed object is blocked (it may rest against one
wall, never between two obstacles, which would block a passage such as a door); it lies
within ``r_mani``; the object and the robot behind it stay clear along the whole push;
and the object ends clear of its old place so the passage it blocked opens.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from robot_app.planning.costmap import distance_map
from robot_app.planning.grid import CellState, OccupancyGrid


@dataclass(frozen=True)
class PushPlan:
    """Where to stand (contact, m), where the object goes (target, m), how far (m)."""

    contact: tuple[float, float]
    target: tuple[float, float]
    push_length_m: float
    direction: tuple[float, float]


@dataclass(frozen=True)
class PushProblem:
    """The map without the object, ready for queries."""

    grid: OccupancyGrid
    md: np.ndarray                     # distance map without the object (m)
    centre: tuple[float, float]
    r_obj: float
    r_rob: float


def footprint_mask(grid: OccupancyGrid, polygon: np.ndarray) -> np.ndarray:
    """Cells whose centres fall inside a world polygon (k, 2)."""
    rows, cols = grid.world_to_cell(polygon[:, 0], polygon[:, 1])
    mask = np.zeros(grid.shape, np.uint8)
    cv2.fillPoly(mask, [np.stack([cols, rows], axis=1).astype(np.int32)], 1)
    return mask.astype(bool)


def prepare(grid: OccupancyGrid, polygon: np.ndarray, r_rob: float) -> PushProblem:
    """Remove the object from the map (its cells and a one-cell rim become free)."""
    polygon = np.asarray(polygon, dtype=float)
    centre = polygon.mean(axis=0)
    mask = cv2.dilate(footprint_mask(grid, polygon).astype(np.uint8), np.ones((3, 3))) > 0
    state = grid.state.copy()
    state[mask & (state == CellState.OCCUPIED)] = CellState.FREE
    md = distance_map(state, grid.resolution)
    r_obj = float(np.max(np.hypot(*(polygon - centre).T)))
    return PushProblem(OccupancyGrid.from_state(state, grid.resolution, grid.origin),
                       md, (float(centre[0]), float(centre[1])), r_obj, r_rob)


def _md_at(pp: PushProblem, pts: np.ndarray) -> np.ndarray:
    rows, cols = pp.grid.world_to_cell(pts[:, 0], pts[:, 1])
    inside = pp.grid.contains(rows, cols)
    out = np.zeros(len(pts))
    out[inside] = pp.md[rows[inside], cols[inside]]
    known = np.zeros(len(pts), dtype=bool)
    known[inside] = pp.grid.state[rows[inside], cols[inside]] == CellState.FREE
    return np.where(known, out, 0.0)


def blocked_subpaths(pp: PushProblem, y: np.ndarray, samples: int = 72) -> int:
    """Eqn. 7's count: contiguous blocked stretches of the circle pi(y) around an object
    placed at ``y`` (blocked where md < r_rob)."""
    a = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    rad = pp.r_obj + pp.r_rob
    ring = np.stack([y[0] + rad * np.cos(a), y[1] + rad * np.sin(a)], axis=1)
    blocked = _md_at(pp, ring) < pp.r_rob
    if blocked.all():
        return 2
    # count rising edges around the circle
    return int(np.sum(blocked & ~np.roll(blocked, 1)))


def m_goal(pp: PushProblem, y: np.ndarray) -> bool:
    """Eqn. 7: the object fits at ``y`` and at most one sub-path of pi(y) is blocked."""
    return bool(_md_at(pp, y[None])[0] > pp.r_obj) and blocked_subpaths(pp, y) <= 1


def plan_push(pp: PushProblem, r_mani: float, reachable=None, directions: int = 36,
              step_m: float | None = None) -> PushPlan | str:
    """The shortest valid straight push, or the reason none exists.

    ``reachable(x, y) -> bool`` says whether the robot can drive to a contact point
    (default: any free point counts)."""
    c = np.array(pp.centre)
    # clearance is checked every half cell, so no cell on the way is skipped
    step = step_m or 0.5 * pp.grid.resolution
    stand = pp.r_obj + pp.r_rob
    reasons = {"contact": 0, "reach": 0, "sweep": 0, "target": 0}
    best: PushPlan | None = None
    min_len = pp.r_obj + pp.r_rob            # the old place must clear for the passage
    for a in np.linspace(0, 2 * np.pi, directions, endpoint=False):
        u = np.array([math.cos(a), math.sin(a)])   # push direction
        contact = c - stand * u
        if _md_at(pp, contact[None])[0] <= pp.r_rob:
            reasons["contact"] += 1
            continue
        if reachable is not None and not reachable(*contact):
            reasons["reach"] += 1
            continue
        lengths = np.arange(step, r_mani + 1e-9, step)
        obj_path = c + lengths[:, None] * u
        rob_path = contact + lengths[:, None] * u
        clear = (_md_at(pp, obj_path) > pp.r_obj) & (_md_at(pp, rob_path) > pp.r_rob)
        free_until = len(lengths) if clear.all() else int(np.argmin(clear))
        found = False
        for k in range(free_until):
            if lengths[k] < min_len:
                continue
            if m_goal(pp, obj_path[k]):
                if best is None or lengths[k] < best.push_length_m:
                    best = PushPlan((float(contact[0]), float(contact[1])),
                                    (float(obj_path[k, 0]), float(obj_path[k, 1])),
                                    float(lengths[k]), (float(u[0]), float(u[1])))
                found = True
                break
        if not found:
            blocked_early = free_until == 0 or lengths[free_until - 1] < min_len
            reasons["sweep" if blocked_early else "target"] += 1
    if best is not None:
        return best
    return (f"no push: of {directions} directions, {reasons['contact']} have no free "
            f"contact point, {reasons['reach']} no reachable one, {reasons['sweep']} are "
            f"blocked along the push, {reasons['target']} reach no valid target (Eqn. 7) "
            f"within r_mani = {r_mani:g} m")

"""Push planning (SPEC section 10): contact point, straight push, target point.

The object's footprint is replaced by its circumscribed circle (radius ``r_obj``, centre
assumed the centre of mass). Contact points lie on the circling path at ``r_rob`` from it,
in free space (``md > r_rob`` in the map without the object) and reachable; the push runs
straight from the contact through the centre (this platform has no lateral control).
A target ``y`` is valid by Eqn. 7: ``md(y) > r_obj`` and at most one sub-path of the
circle ``pi(y)`` at ``r_rob`` around the placed object is blocked (it may rest against one
wall, never between two obstacles, which would block a passage such as a door); it lies
within ``r_mani``; the object and the robot behind it stay clear along the whole push;
and the passage it blocked opens: with the object at ``y``, the robot can reach every
place around the old one that it could reach with no object at all, but for those the
object now covers (:func:`opens`). An object pushed just clear of a doorway, with no room
left to get round it, opens nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from robot_app.planning.costmap import distance_map
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.steps import Steps, run_steps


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
    #: unit normals of the footprint's sides (k, 2): a push square onto a side is stable
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: the footprint (k, 2), world m
    polygon: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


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
    sides = np.roll(polygon, -1, axis=0) - polygon
    length = np.hypot(*sides.T)
    sides = sides[length > 1e-9] / length[length > 1e-9, None]
    normals = np.stack([-sides[:, 1], sides[:, 0]], axis=1)
    return PushProblem(OccupancyGrid.from_state(state, grid.resolution, grid.origin),
                       md, (float(centre[0]), float(centre[1])), r_obj, r_rob, normals,
                       polygon)


#: what pushing off square costs, in metres of push per unit of (1 - cos) of the angle
#: between the push and the nearest side's normal: 20 degrees onto a box weighs like
#: 6 cm more push, 45 degrees like 0.3 m (an oblique push turns the object)
OBLIQUE_M = 1.0


def obliquity(pp: PushProblem, u: np.ndarray) -> float:
    """1 - |cos| of the angle between push direction ``u`` and the nearest side normal
    (0 square onto a side; 0 for any direction when the footprint has no sides)."""
    if not len(pp.normals):
        return 0.0
    return float(1.0 - np.max(np.abs(pp.normals @ u)))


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


def _crop_around(pp: PushProblem, centre: np.ndarray, half_m: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
    """md and the world x, y of the cell centres in a window around ``centre`` (m)."""
    g = pp.grid
    r, c = (int(v) for v in g.world_to_cell(*centre))
    h = int(math.ceil(half_m / g.resolution))
    r0, r1 = max(r - h, 0), min(r + h + 1, g.height)
    c0, c1 = max(c - h, 0), min(c + h + 1, g.width)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    xs, ys = g.cell_to_world(rows, cols)
    return pp.md[r0:r1, c0:c1], xs, ys, (r0, c0)


def _object_distance(pp: PushProblem, y: np.ndarray, corner: tuple[int, int],
                     shape: tuple[int, int], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Distance (m) from each cell of a window (top-left ``corner``, ``shape``; cell
    centres ``xs``, ``ys``) to the object's footprint moved to centre ``y``; a disc of
    ``r_obj`` when the footprint is not known."""
    if not len(pp.polygon):
        return np.hypot(xs - y[0], ys - y[1]) - pp.r_obj
    r0, c0 = corner
    win = pp.grid.crop(r0, r0 + shape[0], c0, c0 + shape[1])
    poly = np.asarray(pp.polygon, float) - np.asarray(pp.centre) + y
    state = np.full(shape, CellState.FREE, dtype=pp.grid.state.dtype)
    state[footprint_mask(win, poly)] = CellState.OCCUPIED
    return distance_map(state, pp.grid.resolution)


def opens(pp: PushProblem, y: np.ndarray, samples: int = 36) -> bool:
    """Whether an object moved from its centre to ``y`` opens the place it stood: on the
    ring of radius ``r_obj + 2 r_rob`` around the old centre, every point the robot could
    stand at with no object and that the object at ``y`` leaves free is connected to the
    old centre in the robot's free space with the object at ``y`` (its footprint moved
    there), with room to spare: ``2 r_rob`` from anything (or what the passage itself
    has, if less), so the robot gets round it at more than a crawl. Checked within a
    window around the two places; a way round outside it is not seen, so the answer errs
    on the side of "no"."""
    c = np.asarray(pp.centre, float)
    y = np.asarray(y, float)
    ring_r = pp.r_obj + 2.0 * pp.r_rob
    half = float(np.hypot(*(y - c))) + ring_r + 3.0 * pp.r_rob
    md, xs, ys, (r0, c0) = _crop_around(pp, c, half)
    d_obj = _object_distance(pp, y, (r0, c0), md.shape, xs, ys)
    # the room asked for: 2 r_rob, but never more than the passage itself gives (its
    # clearance where the object stood, less a cell for the grid's rounding)
    hr, hc = (int(v) for v in pp.grid.world_to_cell(*c))
    around = pp.md[max(hr - 1, 0):hr + 2, max(hc - 1, 0):hc + 2]
    room = max(pp.r_rob, min(2.0 * pp.r_rob, float(around.max(initial=0.0))
                             - pp.grid.resolution))
    free = (np.minimum(md, d_obj) > room) & (pp.grid.state[r0:r0 + md.shape[0],
                                                               c0:c0 + md.shape[1]]
                                                  == CellState.FREE)
    lab, _ = ndimage.label(free, structure=np.ones((3, 3)))

    def label_at(pts: np.ndarray) -> np.ndarray:
        rows, cols = pp.grid.world_to_cell(pts[:, 0], pts[:, 1])
        rows, cols = rows - r0, cols - c0
        ok = (rows >= 0) & (rows < lab.shape[0]) & (cols >= 0) & (cols < lab.shape[1])
        out = np.zeros(len(pts), int)
        out[ok] = lab[rows[ok], cols[ok]]
        return out

    # the old place: its cell of the most clearance (the passage's middle, when the
    # object's centre sits off it)
    k = int(np.argmax(around))
    ar, ac = max(hr - 1, 0) + k // around.shape[1], max(hc - 1, 0) + k % around.shape[1]
    home = lab[ar - r0, ac - c0] if 0 <= ar - r0 < lab.shape[0] and \
        0 <= ac - c0 < lab.shape[1] else 0
    if home == 0:
        return False
    a = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    ring = c + ring_r * np.stack([np.cos(a), np.sin(a)], axis=1)
    was_free = _md_at(pp, ring) > room
    rr, rc = pp.grid.world_to_cell(ring[:, 0], ring[:, 1])
    rr, rc = rr - r0, rc - c0
    inside = (rr >= 0) & (rr < md.shape[0]) & (rc >= 0) & (rc < md.shape[1])
    left_free = np.zeros(len(ring), bool)
    left_free[inside] = d_obj[rr[inside], rc[inside]] > room
    want = was_free & left_free
    return bool(np.all(label_at(ring[want]) == home))


def plan_push(pp: PushProblem, r_mani: float, reachable=None, directions: int = 36,
              step_m: float | None = None) -> PushPlan | str:
    """The best valid straight push (the shortest, square pushes preferred: see
    :data:`OBLIQUE_M`), or the reason none exists (see :func:`plan_pushes`)."""
    found = plan_pushes(pp, r_mani, reachable, directions, step_m)
    return found if isinstance(found, str) else found[0]


#: beyond a direction's first valid target, further ones every this much (m): pushing
#: an object further than it must go can leave more room for the drive on
FURTHER_STEP_M = 0.2


#: the nominal costs (work units, see :mod:`robot_app.planning.steps`) of a direction's
#: clearance checks and of one target's Eqn.-7 and opening checks
DIRECTION_UNITS = 0.3
TARGET_UNITS = 1.5


def plan_pushes(pp: PushProblem, r_mani: float, reachable=None, directions: int = 36,
                step_m: float | None = None, further: bool = False
                ) -> list[PushPlan] | str:
    """Every valid straight push, one per direction, best first (the shortest, square
    pushes preferred: see :data:`OBLIQUE_M`), or the reason none exists. Pushes from
    different sides suit robots coming from different sides. With ``further``, each
    direction also offers valid targets beyond its first, every :data:`FURTHER_STEP_M`
    up to ``r_mani``, after all the first ones.

    ``reachable(x, y) -> bool`` says whether the robot can drive to a contact point
    (default: any free point counts)."""
    return run_steps(push_steps(pp, r_mani, reachable, directions, step_m, further))


def push_steps(pp: PushProblem, r_mani: float, reachable=None, directions: int = 36,
               step_m: float | None = None, further: bool = False
               ) -> Steps[list[PushPlan] | str]:
    """:func:`plan_pushes` a slice at a time: yields :data:`DIRECTION_UNITS` per
    direction and :data:`TARGET_UNITS` per target checked."""
    c = np.array(pp.centre)
    # clearance is checked every half cell, so no cell on the way is skipped
    step = step_m or 0.5 * pp.grid.resolution
    stand = pp.r_obj + pp.r_rob
    reasons = {"contact": 0, "reach": 0, "sweep": 0, "target": 0}
    valid: list[tuple[float, PushPlan]] = []
    beyond: list[tuple[float, PushPlan]] = []
    min_len = pp.r_obj + pp.r_rob            # the old place must clear for the passage
    for a in np.linspace(0, 2 * np.pi, directions, endpoint=False):
        u = np.array([math.cos(a), math.sin(a)])   # push direction
        contact = c - stand * u
        if _md_at(pp, contact[None])[0] <= pp.r_rob:
            reasons["contact"] += 1
            continue
        yield DIRECTION_UNITS
        if reachable is not None and not reachable(*contact):
            reasons["reach"] += 1
            continue
        lengths = np.arange(step, r_mani + 1e-9, step)
        obj_path = c + lengths[:, None] * u
        rob_path = contact + lengths[:, None] * u
        clear = (_md_at(pp, obj_path) > pp.r_obj) & (_md_at(pp, rob_path) > pp.r_rob)
        free_until = len(lengths) if clear.all() else int(np.argmin(clear))
        found = None              # the next further length to try, once one is valid
        for k in range(free_until):
            if lengths[k] < min_len or (found is not None and lengths[k] < found):
                continue
            ok = m_goal(pp, obj_path[k]) and opens(pp, obj_path[k])
            yield TARGET_UNITS
            if ok:
                (beyond if found is not None else valid).append((
                    lengths[k] + OBLIQUE_M * obliquity(pp, u), PushPlan(
                        (float(contact[0]), float(contact[1])),
                        (float(obj_path[k, 0]), float(obj_path[k, 1])),
                        float(lengths[k]), (float(u[0]), float(u[1])))))
                if not further:
                    break
            if ok or found is not None:
                # further ones are tried at their own spacing only, not searched between
                found = lengths[k] + FURTHER_STEP_M - 0.5 * step
        if found is None:
            blocked_early = free_until == 0 or lengths[free_until - 1] < min_len
            reasons["sweep" if blocked_early else "target"] += 1
    if valid:
        return [p for _, p in sorted(valid, key=lambda sp: sp[0])
                + sorted(beyond, key=lambda sp: sp[0])]
    return (f"no push: of {directions} directions, {reasons['contact']} have no free "
            f"contact point, {reasons['reach']} no reachable one, {reasons['sweep']} are "
            f"blocked along the push, {reasons['target']} reach no valid target (Eqn. 7) "
            f"within r_mani = {r_mani:g} m")

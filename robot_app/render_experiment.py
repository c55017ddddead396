"""Pictures of an experiment run: the map with both executed trajectories and the planned
routes, each pushed object before and after, and a timeline of the machine's states with
the measured foam force."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from robot_app.experiment import Experiment
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.render import write_png

PHASE_COLOURS = {"visual": (200, 120, 0), "haptic": (200, 0, 200), "explore": (0, 160, 0),
                 "return": (150, 150, 150)}


def _scale(grid: OccupancyGrid) -> int:
    return max(2, min(8, 900 // max(grid.shape)))


def _base(grid: OccupancyGrid) -> tuple[np.ndarray, int]:
    s = _scale(grid)
    img = np.full(grid.shape + (3,), 205, np.uint8)
    img[grid.state == CellState.FREE] = (255, 255, 255)
    img[grid.state == CellState.OCCUPIED] = (40, 40, 40)
    return cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_NEAREST), s


def _px(grid: OccupancyGrid, s: int, xy) -> np.ndarray:
    p = np.asarray(xy, float).reshape(-1, 2)
    r, c = grid.world_to_cell(p[:, 0], p[:, 1])
    return np.stack([(c + 0.5) * s, (r + 0.5) * s], axis=1).astype(np.int32)


def _outline(obj, pose: tuple[float, float, float]) -> np.ndarray:
    x, y, th = pose
    if getattr(obj, "radius_m", None):
        a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        return np.stack([x + obj.radius_m * np.cos(a), y + obj.radius_m * np.sin(a)], axis=1)
    v = np.asarray(obj.vertices, float)
    c, s_ = math.cos(th), math.sin(th)
    return v @ np.array([[c, s_], [-s_, c]]) + (x, y)


def trajectories_picture(e: Experiment) -> np.ndarray:
    """The map; planned routes thin, executed trajectories (simulator truth) thick, per
    phase: visual blue, haptic magenta, exploration green."""
    img, s = _base(e.grid)
    tr = e.trace
    truth = np.asarray(tr.truth, float)
    for phase, colour in PHASE_COLOURS.items():
        for route in e.planned.get(phase, []):
            cv2.polylines(img, [_px(e.grid, s, route)], False, colour, 1, cv2.LINE_AA)
        sel = np.array([p == phase for p in tr.phase], bool)
        if sel.any():
            pts = _px(e.grid, s, truth[sel, :2])
            cv2.polylines(img, [pts], False, colour, 3 if phase in ("visual", "haptic")
                          else 1, cv2.LINE_AA)
    y = 18
    for phase, colour in PHASE_COLOURS.items():
        cv2.putText(img, phase, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
        y += 18
    return img


#: how much of the map shows round an object's two places in its picture (m)
PUSHED_MARGIN_M = 0.6


def pushed_picture(e: Experiment, object_id: str) -> np.ndarray:
    """One object before (grey) and after (red) the run, with the map around it."""
    obj = next(o for o in e.scene_objects if o.id == object_id)
    img, s = _base(e.grid)
    corners = []
    for pose, colour in ((e.objects_before[object_id], (160, 160, 160)),
                         (e.objects_after[object_id], (0, 0, 220))):
        px = _px(e.grid, s, _outline(obj, pose))
        corners.append(px)
        cv2.polylines(img, [px], True, colour, 2, cv2.LINE_AA)
    # both places and what lies around them: PUSHED_MARGIN_M beyond their outlines
    pts = np.concatenate(corners)
    pad = int(round(PUSHED_MARGIN_M / e.grid.resolution * s))
    h, w = img.shape[:2]
    x0, y0 = pts.min(axis=0) - pad
    x1, y1 = pts.max(axis=0) + pad
    crop = img[max(y0, 0):min(y1, h), max(x0, 0):min(x1, w)]
    return crop.copy() if crop.size else img


def timeline_picture(e: Experiment, width: int = 1000) -> np.ndarray:
    """The machine's states over simulated time (one row per state) with the foam force
    (N) below."""
    tr = e.trace
    states = sorted(set(tr.state))
    row_h, force_h, left = 16, 160, 230
    h = row_h * len(states) + force_h + 40
    img = np.full((h, width, 3), 255, np.uint8)
    if len(tr.t_s) < 2:
        return img
    t0, t1 = tr.t_s[0], tr.t_s[-1]

    def x(t: float) -> int:
        return int(left + (t - t0) / max(t1 - t0, 1e-9) * (width - left - 10))

    for i, name in enumerate(states):
        cv2.putText(img, name, (4, row_h * i + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0),
                    1, cv2.LINE_AA)
    for k in range(len(tr.t_s) - 1):
        i = states.index(tr.state[k])
        colour = PHASE_COLOURS.get(tr.phase[k], (90, 90, 90))
        cv2.rectangle(img, (x(tr.t_s[k]), row_h * i + 3), (max(x(tr.t_s[k + 1]),
                      x(tr.t_s[k]) + 1), row_h * i + 13), colour, -1)
    top = row_h * len(states) + 20
    fmax = max(max(tr.force_n), 1.0)
    pts = np.array([[x(t), int(top + force_h - f / fmax * force_h)]
                    for t, f in zip(tr.t_s, tr.force_n, strict=True)], np.int32)
    cv2.line(img, (left, top + force_h), (width - 10, top + force_h), (0, 0, 0), 1)
    cv2.polylines(img, [pts], False, (0, 0, 200), 1, cv2.LINE_AA)
    cv2.putText(img, f"foam force, 0..{fmax:.1f} N", (4, top + force_h // 2),
                cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 200), 1, cv2.LINE_AA)
    cv2.putText(img, f"{t0:.0f} s", (left, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{t1:.0f} s", (width - 60, h - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (0, 0, 0), 1, cv2.LINE_AA)
    return img


def write_pictures(e: Experiment, out: str | Path) -> list[Path]:
    """Every picture of the run into ``out``; returns their paths."""
    out = Path(out)
    paths = [write_png(out / "trajectories.png", trajectories_picture(e)),
             write_png(out / "timeline.png", timeline_picture(e))]
    moved = [oid for oid in e.objects_before
             if math.dist(e.objects_before[oid][:2], e.objects_after[oid][:2]) > 0.05]
    for oid in moved:
        paths.append(write_png(out / f"pushed_{oid}.png", pushed_picture(e, oid)))
    planner = e.planner
    if planner is not None:
        from robot_app.render_plan import plan_picture
        paths.append(write_png(out / "haptic_graph.png",
                               plan_picture(planner.nav, planner.haptic_graph, None)))
    return paths

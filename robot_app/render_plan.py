"""Pictures of plans over the visuo-haptic graph: the visual and haptic routes with
their pushes, and a pushed object's valid targets (Eqn. 7)."""

from __future__ import annotations

import cv2
import numpy as np

from robot_app.planning.haptic_graph import HapticGraph, ManipulationParams
from robot_app.planning.navgraph import NavGraph
from robot_app.planning.planner import NavigateStep, Plan
from robot_app.planning.push import m_goal, prepare
from robot_app.render import cell_px, draw_graph, map_image, scale_for


def plan_picture(nav: NavGraph, gh: HapticGraph, haptic: Plan | None) -> np.ndarray:
    """Graph, manipulation nodes (blue rings) with their links, and the haptic plan
    (magenta) with its pushes (arrows, contact -> target)."""
    img = map_image(nav)
    s = scale_for(nav.grid.shape)
    draw_graph(img, nav, s, skeleton=False)
    img = cv2.addWeighted(img, 0.6, np.full_like(img, 255), 0.4, 0)

    def px(pts):
        p = np.asarray(pts, dtype=float)
        r, c = nav.grid.world_to_cell(p[:, 0], p[:, 1])
        return cell_px(np.stack([r, c], axis=1), s)

    for mn in gh.manipulation.values():
        (x, y), = px([[gh.graph.nodes[mn.id]["x"], gh.graph.nodes[mn.id]["y"]]])
        cv2.circle(img, (int(x), int(y)), max(8, 2 * s), (200, 90, 0), 2, cv2.LINE_AA)
        for k in mn.neighbours:
            (a, b), = px([[nav.graph.nodes[k]["x"], nav.graph.nodes[k]["y"]]])
            cv2.line(img, (int(x), int(y)), (int(a), int(b)), (220, 150, 60), 1, cv2.LINE_AA)
    for st in haptic.steps if haptic is not None else ():
        if isinstance(st, NavigateStep):
            cv2.polylines(img, [px(st.route_xy)], False, (200, 0, 200), max(2, s // 2),
                          cv2.LINE_AA)
        else:
            (a, b), (c, d) = px([st.contact_xy, st.target_xy])
            cv2.arrowedLine(img, (int(a), int(b)), (int(c), int(d)), (200, 90, 0),
                            max(2, s // 2), cv2.LINE_AA, tipLength=0.3)
    return img


def push_picture(nav: NavGraph, gh: HapticGraph, object_id: str) -> np.ndarray:
    """The valid targets (green, Eqn. 7 within r_mani) around a pushed object and the
    chosen push (Fig. 6)."""
    mn = gh.manipulation[object_id]
    pp = prepare(nav.grid, mn.obstacle.polygon, nav.params.radius_m)
    img = map_image(nav)
    s = scale_for(nav.grid.shape)
    c = np.array(pp.centre)
    rmani = ManipulationParams().r_mani_m
    step = max(nav.grid.resolution * 2, 0.05)
    for dx in np.arange(-rmani, rmani + 1e-9, step):
        for dy in np.arange(-rmani, rmani + 1e-9, step):
            y = c + [dx, dy]
            if dx * dx + dy * dy > rmani ** 2:
                continue
            r, col = nav.grid.world_to_cell(*y)
            if not nav.grid.contains(r, col):
                continue
            colour = (0, 170, 0) if m_goal(pp, y) else (180, 180, 230)
            (px_, py_), = cell_px(np.array([[int(r), int(col)]]), s)
            cv2.circle(img, (int(px_), int(py_)), max(1, s // 3), colour, -1)
    (a, b), = cell_px(np.stack(nav.grid.world_to_cell(*mn.push.contact))[None], s)
    (e, f), = cell_px(np.stack(nav.grid.world_to_cell(*mn.push.target))[None], s)
    cv2.arrowedLine(img, (int(a), int(b)), (int(e), int(f)), (200, 90, 0), max(2, s // 2),
                    cv2.LINE_AA, tipLength=0.3)
    return img

"""Pictures for people: the map with its graph, the regions, routes (PNG via OpenCV).

Small maps are scaled up so every picture is at least about 800 px on its long side.
Colours are BGR.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from robot_app.errors import RobotAppError
from robot_app.planning.grid import CellState
from robot_app.planning.navgraph import NAVIGATION, NavGraph

MIN_LONG_SIDE_PX = 800
OCCUPIED_BGR = (30, 30, 30)
UNKNOWN_BGR = (170, 170, 170)
FREE_BGR = np.array([255, 255, 255], dtype=np.float64)
NEAR_BGR = np.array([200, 200, 245], dtype=np.float64)   # free but closer than r_rob
FAR_BGR = np.array([235, 200, 150], dtype=np.float64)    # deep in free space
BOUNDARY_BGR = (40, 140, 40)
SKELETON_BGR = (120, 190, 250)
EDGE_BGR = (160, 80, 20)
NAV_NODE_BGR = (20, 20, 210)
CONN_NODE_BGR = (170, 60, 170)
ROUTE_BGR = (200, 0, 200)


def scale_for(shape: tuple[int, int]) -> int:
    """Integer up-scaling factor so the long side reaches ``MIN_LONG_SIDE_PX``."""
    return max(1, int(np.ceil(MIN_LONG_SIDE_PX / max(shape))))


def cell_px(cells: np.ndarray, s: int) -> np.ndarray:
    """(row, col) cells -> integer (x, y) pixel centres in an image scaled by ``s``."""
    cells = np.asarray(cells).reshape(-1, 2)
    return np.stack([(cells[:, 1] + 0.5) * s, (cells[:, 0] + 0.5) * s],
                    axis=1).astype(np.int32)


def map_image(nav: NavGraph, shading: bool = True) -> np.ndarray:
    """The map: obstacles dark, unknown gray, free space shaded by distance ``md``."""
    state = nav.grid.state
    img = np.empty(state.shape + (3,), dtype=np.uint8)
    if shading:
        r = nav.params.radius_m
        t = np.clip((nav.md - r) / (4.0 * r), 0.0, 1.0)[..., None]
        shade = FREE_BGR * (1 - t) + FAR_BGR * t
        shade[nav.md < r] = NEAR_BGR
        img[:] = shade.astype(np.uint8)
    else:
        img[:] = FREE_BGR.astype(np.uint8)
    img[state == CellState.OCCUPIED] = OCCUPIED_BGR
    img[state == CellState.UNKNOWN] = UNKNOWN_BGR
    s = scale_for(state.shape)
    return cv2.resize(img, (state.shape[1] * s, state.shape[0] * s),
                      interpolation=cv2.INTER_NEAREST)


def _draw_boundary(img: np.ndarray, nav: NavGraph, s: int) -> None:
    mask = nav.reachable.astype(np.uint8)
    big = cv2.resize(mask, (mask.shape[1] * s, mask.shape[0] * s),
                     interpolation=cv2.INTER_NEAREST)
    contours, _ = cv2.findContours(big, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(img, contours, -1, BOUNDARY_BGR, 1)


def draw_graph(img: np.ndarray, nav: NavGraph, s: int, skeleton: bool = True) -> None:
    """Draw the graph's edges and nodes (and the skeleton) into ``img``, a picture of the
    map scaled by ``s``."""
    if skeleton:
        # each skeleton cell becomes a dot of about a third of the cell in the middle
        dot = np.zeros((s, s), dtype=bool)
        k = max(1, s // 3)
        lo = (s - k) // 2
        dot[lo:lo + k, lo:lo + k] = True
        img[np.kron(nav.skeleton, dot).astype(bool)] = SKELETON_BGR
    thick = max(1, s // 4)
    cv2.polylines(img, [cell_px(d["cells"], s) for _, _, d in nav.graph.edges(data=True)],
                  False, EDGE_BGR, thick, cv2.LINE_AA)
    for _, d in nav.graph.nodes(data=True):
        (x, y), = cell_px(np.array([d["cell"]]), s)
        if d["kind"] == NAVIGATION:
            cv2.circle(img, (int(x), int(y)), max(3, s), NAV_NODE_BGR, -1, cv2.LINE_AA)
        else:
            cv2.circle(img, (int(x), int(y)), max(2, s // 2 + 1), CONN_NODE_BGR, -1, cv2.LINE_AA)


def _legend(img: np.ndarray, lines: list[tuple[str, tuple[int, int, int]]]) -> None:
    y = 18
    for text, colour in lines:
        cv2.putText(img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 3,
                    cv2.LINE_AA)
        cv2.putText(img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, colour, 1, cv2.LINE_AA)
        y += 18


def graph_picture(nav: NavGraph) -> np.ndarray:
    """Map, distance shading, reachable boundary, skeleton, nodes and edges (Fig. 4a/b)."""
    img = map_image(nav)
    s = scale_for(nav.grid.shape)
    _draw_boundary(img, nav, s)
    draw_graph(img, nav, s)
    g = nav.graph
    n_nav = sum(1 for _, k in g.nodes(data="kind") if k == NAVIGATION)
    _legend(img, [(f"r_rob {nav.params.radius_m:g} m: {n_nav} navigation nodes", NAV_NODE_BGR),
                  (f"{g.number_of_nodes() - n_nav} connection nodes", CONN_NODE_BGR),
                  (f"{g.number_of_edges()} edges", EDGE_BGR),
                  ("reachable boundary", BOUNDARY_BGR)])
    return img


def region_colours(n: int) -> np.ndarray:
    """n distinct-looking BGR colours (golden-ratio hues), stable for a given n."""
    hue = (np.arange(n) * 0.618033988749895 % 1.0 * 179).astype(np.uint8)
    sat = np.where(np.arange(n) % 2 == 0, 150, 110).astype(np.uint8)
    val = np.where(np.arange(n) % 3 == 0, 235, 205).astype(np.uint8)
    hsv = np.stack([hue, sat, val], axis=1)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0]


def regions_picture(nav: NavGraph) -> np.ndarray:
    """Each node's region in its own colour, with the graph on top."""
    state = nav.grid.state
    reg = nav.regions.region
    img = np.full(state.shape + (3,), 255, dtype=np.uint8)
    colours = region_colours(max(1, nav.graph.number_of_nodes()))
    inside = reg >= 0
    img[inside] = colours[reg[inside]]
    img[state == CellState.OCCUPIED] = OCCUPIED_BGR
    img[state == CellState.UNKNOWN] = UNKNOWN_BGR
    s = scale_for(state.shape)
    img = cv2.resize(img, (state.shape[1] * s, state.shape[0] * s),
                     interpolation=cv2.INTER_NEAREST)
    draw_graph(img, nav, s, skeleton=False)
    _legend(img, [(f"{nav.graph.number_of_nodes()} regions (one per node)", (0, 0, 0))])
    return img


def route_picture(nav: NavGraph, polyline: np.ndarray, label: str = "") -> np.ndarray:
    """The graph picture, faded, with a route polyline (world m) and its ends."""
    img = map_image(nav)
    s = scale_for(nav.grid.shape)
    draw_graph(img, nav, s, skeleton=False)
    img = cv2.addWeighted(img, 0.55, np.full_like(img, 255), 0.45, 0)
    rows, cols = nav.grid.world_to_cell(polyline[:, 0], polyline[:, 1])
    pts = cell_px(np.stack([rows, cols], axis=1), s)
    cv2.polylines(img, [pts], False, ROUTE_BGR, max(2, s // 2), cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[0]), max(5, s), (0, 160, 0), -1, cv2.LINE_AA)
    cv2.circle(img, tuple(int(v) for v in pts[-1]), max(5, s), (0, 0, 200), -1, cv2.LINE_AA)
    _legend(img, [("start", (0, 160, 0)), ("goal", (0, 0, 200))]
            + ([(label, ROUTE_BGR)] if label else []))
    return img


def write_png(path: str | os.PathLike[str], img: np.ndarray) -> Path:
    """Write a PNG, creating its folder; errors name the file."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        ok, buf = cv2.imencode(".png", img)
        if not ok:
            raise OSError("PNG encoding failed")
        path.write_bytes(buf.tobytes())
    except OSError as exc:
        raise RobotAppError(f"{path}: cannot write picture ({exc})") from None
    return path

"""Pictures of the foam sensor: a frame with both snakes, the delta(s) plot, the forces
and the fitted primitives drawn on it."""

from __future__ import annotations

import cv2
import numpy as np

from robot_app.perception.camera import Camera
from robot_app.perception.primitives import Primitive
from robot_app.perception.snake import Measurement
from robot_app.plot import Chart

INNER_BGR = (255, 120, 0)
OUTER_BGR = (0, 220, 0)
CONTACT_BGR = (0, 0, 255)
PRIM_BGR = (255, 0, 255)


def primitive_points(p: Primitive) -> np.ndarray:
    """A polyline (n, 2) in the foam frame (m) that draws the primitive."""
    q = p.params
    if p.kind in ("line", "segment"):
        a, b = np.array(q["p1"]), np.array(q["p2"])
        if p.kind == "line":       # a line runs on beyond the contact
            d = b - a
            a, b = a - 0.5 * d, b + 0.5 * d
        return np.stack([a, b])
    if p.kind == "corner":
        apex = np.array(q["apex"])
        u1 = np.array([np.cos(q["angle1_rad"]), np.sin(q["angle1_rad"])])
        u2 = np.array([np.cos(q["angle2_rad"]), np.sin(q["angle2_rad"])])
        return np.stack([apex + 0.03 * u1, apex, apex + 0.03 * u2])
    c, r = np.array(q["centre"]), q["radius_m"]
    a = np.linspace(0, 2 * np.pi, 90)
    return np.stack([c[0] + r * np.cos(a), c[1] + r * np.sin(a)], axis=1)


def overlay(frame: np.ndarray, cam: Camera, m: Measurement,
            primitives: list[Primitive | None], title: str = "") -> np.ndarray:
    """The frame with inner (blue) and outer (green) snakes, contact regions (red), the
    primitives (magenta) and forces, above a plot of delta(s)."""
    img = frame.copy()
    cv2.polylines(img, [np.round(m.inner_px).astype(np.int32)], False, INNER_BGR, 1,
                  cv2.LINE_AA)
    cv2.polylines(img, [np.round(m.outer_px).astype(np.int32)], False, OUTER_BGR, 1,
                  cv2.LINE_AA)
    for k, c in enumerate(m.contacts):
        seg = np.round(m.outer_px[c.i0:c.i1 + 1]).astype(np.int32)
        cv2.polylines(img, [seg], False, CONTACT_BGR, 2, cv2.LINE_AA)
        prim = primitives[k] if k < len(primitives) else None
        label = f"{c.force_n:.2f} N" + (" SAT" if c.saturated else "")
        if prim is not None:
            uv = cam.plane_to_pixel(primitive_points(prim))
            ok = np.all(np.isfinite(uv), axis=1) & (np.abs(uv) < 1e5).all(axis=1)
            if ok.sum() >= 2:
                cv2.polylines(img, [np.round(uv[ok]).astype(np.int32)], False, PRIM_BGR, 2,
                              cv2.LINE_AA)
            label += f" {prim.kind} {prim.score:.2f}"
        x, y = np.round(m.outer_px[(c.i0 + c.i1) // 2]).astype(int)
        cv2.putText(img, label, (int(x) - 60, int(y) - 40), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                    (255, 255, 255), 3, cv2.LINE_AA)
        cv2.putText(img, label, (int(x) - 60, int(y) - 40), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                    CONTACT_BGR, 2, cv2.LINE_AA)
    s_mm = m.s_m * 1000
    d_mm = m.delta_m * 1000
    top = max(1.0, float(d_mm.max()) * 1.15)
    # the plot runs the way the rod runs across the image
    xlim = (float(s_mm[0]), float(s_mm[-1]))
    if m.outer_px[-1, 0] < m.outer_px[0, 0]:
        xlim = xlim[::-1]
    chart = Chart(xlim, (min(-0.2, float(d_mm.min())), top),
                  "s (mm)", "delta (mm)", title or "deformation along the rod",
                  size=(img.shape[1], 260))
    for c in m.contacts:
        chart.band(c.s1_m * 1000, c.s2_m * 1000, (220, 220, 255))
    chart.line(s_mm, d_mm, (0, 140, 0), 2).points(s_mm, d_mm, (0, 90, 0), 2)
    return np.vstack([img, chart.render()])

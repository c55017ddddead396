"""A small chart renderer (axes, ticks, points, lines) for PNG pictures via OpenCV."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX


def nice_ticks(lo: float, hi: float, n: int = 6) -> np.ndarray:
    """Round tick values covering [lo, hi]."""
    if not hi > lo:
        hi = lo + 1.0
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    return np.arange(np.ceil(lo / step) * step, hi + step * 1e-9, step)


def _fmt(v: float) -> str:
    return f"{v:.6g}" if abs(v) < 1e4 else f"{v:.3g}"


@dataclass
class Chart:
    """A chart with data ranges; ``panel`` draws it into part of an image."""

    xlim: tuple[float, float]
    ylim: tuple[float, float]
    xlabel: str = ""
    ylabel: str = ""
    title: str = ""
    size: tuple[int, int] = (800, 520)          # width, height (px)
    _items: list = field(default_factory=list)

    def points(self, x, y, colour, radius: int = 3) -> Chart:
        self._items.append(("points", np.asarray(x, float), np.asarray(y, float), colour,
                            radius))
        return self

    def line(self, x, y, colour, thickness: int = 2) -> Chart:
        self._items.append(("line", np.asarray(x, float), np.asarray(y, float), colour,
                            thickness))
        return self

    def band(self, x0: float, x1: float, colour) -> Chart:
        self._items.append(("band", x0, x1, colour, 0))
        return self

    def vline(self, x: float, colour, thickness: int = 1) -> Chart:
        self._items.append(("vline", x, None, colour, thickness))
        return self

    def render(self) -> np.ndarray:
        img = np.full((self.size[1], self.size[0], 3), 255, np.uint8)
        self.panel(img, (0, 0, self.size[0], self.size[1]))
        return img

    def panel(self, img: np.ndarray, box: tuple[int, int, int, int]) -> None:
        x0, y0, w, h = box
        left, right, top, bottom = 70, 15, 28, 45
        px0, px1, py0, py1 = x0 + left, x0 + w - right, y0 + top, y0 + h - bottom
        (a, b), (c, d) = self.xlim, self.ylim

        def X(v):
            return (px0 + (np.asarray(v) - a) / (b - a) * (px1 - px0)).astype(np.int32)

        def Y(v):
            return (py1 - (np.asarray(v) - c) / (d - c) * (py1 - py0)).astype(np.int32)

        for kind, u, v, colour, _ in self._items:
            if kind == "band":
                ua, ub = np.clip(X([u, v]), px0, px1)
                cv2.rectangle(img, (int(ua), py0), (int(ub), py1), colour, -1)
        for t in nice_ticks(min(a, b), max(a, b)):
            cv2.line(img, (int(X(t)), py0), (int(X(t)), py1), (235, 235, 235), 1)
            cv2.putText(img, _fmt(t), (int(X(t)) - 14, py1 + 16), FONT, 0.4, (60, 60, 60), 1,
                        cv2.LINE_AA)
        for t in nice_ticks(c, d):
            cv2.line(img, (px0, int(Y(t))), (px1, int(Y(t))), (235, 235, 235), 1)
            cv2.putText(img, _fmt(t), (x0 + 4, int(Y(t)) + 4), FONT, 0.4, (60, 60, 60), 1,
                        cv2.LINE_AA)
        cv2.rectangle(img, (px0, py0), (px1, py1), (90, 90, 90), 1)
        clip = img[py0:py1 + 1, px0:px1 + 1]
        for kind, u, v, colour, k in self._items:
            if kind == "points":
                for x, y in zip(X(u) - px0, Y(v) - py0, strict=True):
                    cv2.circle(clip, (int(x), int(y)), k, colour, -1, cv2.LINE_AA)
            elif kind == "line" and len(u) > 1:
                pts = np.stack([X(u) - px0, Y(v) - py0], axis=1).astype(np.int32)
                cv2.polylines(clip, [pts], False, colour, k, cv2.LINE_AA)
            elif kind == "vline":
                xx = int(X(u)) - px0
                cv2.line(clip, (xx, 0), (xx, py1 - py0), colour, k, cv2.LINE_AA)
        cv2.putText(img, self.title, (px0, y0 + 18), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, self.xlabel, ((px0 + px1) // 2 - 40, y0 + h - 10), FONT, 0.45,
                    (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, self.ylabel, (px0 + 6, py0 + 16), FONT, 0.45, (0, 0, 0), 1,
                    cv2.LINE_AA)

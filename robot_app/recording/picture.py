"""A picture of a recorded run, as a person would see it in the live view: the foam
overlay at the moment of the largest force, beside plots of the foam force and of the
machine's state over the run (``robot-app replay RECORDING.mcap --picture PNG``)."""

from __future__ import annotations

import os

import cv2
import numpy as np

from robot_app.plot import Chart
from robot_app.recording.channels import TOPICS
from robot_app.recording.probes import _image_fields
from robot_app.recording.reader import RecordingError, iter_recording

WIDTH = 1200


def run_picture(path: str | os.PathLike[str]) -> np.ndarray:
    """BGR image: the overlay (or, without one, the last camera frame), the force (N)
    against time (s) and the state timeline."""
    try:
        return _draw(path)
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingError(f"{path}: a message is not as the recorder writes it "
                             f"({type(exc).__name__}: {exc})") from None


def _draw(path) -> np.ndarray:
    t0 = None
    force_t, force = [], []
    states: list[tuple[float, str]] = []
    best: tuple[float, bytes] | None = None
    camera: bytes | None = None
    for m in iter_recording(path):
        t0 = m.log_time_ns if t0 is None else t0
        t = (m.log_time_ns - t0) / 1e9
        if m.topic == TOPICS["foam"]:
            f = float(m.json()["force_n"])
            force_t.append(t)
            force.append(f)
        elif m.topic == TOPICS["state"]:
            s = m.json()["state"]
            if not states or states[-1][1] != s:
                states.append((t, s))
        elif m.topic == TOPICS["overlay"]:
            recent = force[-1] if force else 0.0
            if best is None or recent > best[0]:
                best = (recent, _image_fields(m.data)[1])
        elif m.topic == TOPICS["camera"]:
            camera = _image_fields(m.data)[1]
    if t0 is None:
        raise RecordingError(f"{path}: no messages to draw")
    data = best[1] if best is not None else camera
    panels = []
    if data is not None:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is not None:
            panels.append(cv2.resize(img, (WIDTH, int(img.shape[0] * WIDTH / img.shape[1]))))
    end = max([force_t[-1] if force_t else 0.0] + [t for t, _ in states] + [1.0])
    top = max(force, default=1.0) * 1.15 or 1.0
    chart = Chart((0.0, end), (0.0, top), "t (s)", "force (N)", "foam force over the run",
                  size=(WIDTH, 300))
    if force_t:
        chart.points(force_t, force, (0, 0, 200), 2)
    panels.append(chart.render())
    panels.append(_lanes(states, end))
    return np.vstack(panels)


def _lanes(states: list[tuple[float, str]], end_s: float) -> np.ndarray:
    """One lane per state, named on the left, a bar where the machine was in it."""
    names = sorted({s for _, s in states})
    lane, left, pad = 22, 260, 10
    img = np.full((pad * 3 + lane * max(1, len(names)) + 16, WIDTH, 3), 255, np.uint8)
    cv2.putText(img, "machine state", (pad, pad + 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5,
                (0, 0, 0), 1, cv2.LINE_AA)
    span = max(end_s, 1e-9)
    x_of = lambda t: int(left + (WIDTH - left - pad) * t / span)  # noqa: E731
    for k, name in enumerate(names):
        y = pad * 2 + 10 + k * lane
        cv2.putText(img, name, (pad, y + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (60, 60, 60),
                    1, cv2.LINE_AA)
        cv2.line(img, (left, y + lane // 2), (WIDTH - pad, y + lane // 2), (230, 230, 230), 1)
    for k, (t, s) in enumerate(states):
        t1 = states[k + 1][0] if k + 1 < len(states) else end_s
        y = pad * 2 + 10 + names.index(s) * lane
        cv2.rectangle(img, (x_of(t), y + 4), (max(x_of(t1), x_of(t) + 2), y + lane - 4),
                      (150, 60, 0), -1)
    cv2.putText(img, f"0 .. {end_s:.1f} s", (left, img.shape[0] - 6),
                cv2.FONT_HERSHEY_SIMPLEX, 0.45, (60, 60, 60), 1, cv2.LINE_AA)
    return img

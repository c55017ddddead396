"""Probe recordings and their replay into a haptic tag.

A probe recording is a folder that the robot writes for every probe and that other tools
can write too::

    PROBE_DIR/
      camera.toml  foam.toml   the sensor's two calibration files
      probe.toml               push_capability_n (N), speed_m_s (m/s)
      frames/*.png             camera frames in name order; the first shows the idle rod
      frames.csv               header frame,t_s: one row per frame
      odometry.csv             header t_s,x_m,y_m,theta_rad: at least once per frame

:func:`acquire` replays one through the foam tracker, the scene tracking and the tag
segmenter; a malformed folder is a :class:`ProbeError` naming the file and the row.
:class:`ProbeSession` is the same, one frame at a time, for a behaviour driving a probe
live: each :class:`ProbeStep` says whether a stop condition holds.
"""

from __future__ import annotations

import csv
import math
import os
import queue
import shutil
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from robot_app.calibfile import Fields, read_table, toml_value
from robot_app.errors import RobotAppError
from robot_app.haptic_tag import HapticTag
from robot_app.perception.camera import Camera, load_camera, save_camera
from robot_app.perception.foam import Contact, Foam, load_foam, save_foam
from robot_app.perception.platform_travel import PlatformTravel
from robot_app.perception.primitives import best_primitive
from robot_app.perception.scene_tracking import ObjectMotion, SceneParams, mask_rays
from robot_app.perception.snake import FoamTracker, Measurement
from robot_app.perception.tag_acquisition import Event, ProbeParams, TagSegmenter


class ProbeError(RobotAppError):
    """A probe recording is malformed."""


@dataclass
class Probe:
    camera: Camera
    foam: Foam
    push_capability_n: float
    speed_m_s: float
    frames: list[Path]
    t_s: np.ndarray
    odometry: np.ndarray            # (n, 4): t_s, x_m, y_m, theta_rad

    def pose_at(self, t: float) -> tuple[float, float]:
        """Odometry position (m) at time ``t`` (s), interpolated."""
        o = self.odometry
        return float(np.interp(t, o[:, 0], o[:, 1])), float(np.interp(t, o[:, 0], o[:, 2]))

    def heading_at(self, t: float) -> float:
        """Odometry heading (rad) at time ``t`` (s), interpolated (unwrapped)."""
        o = self.odometry
        return float(np.interp(t, o[:, 0], np.unwrap(o[:, 3])))


def _csv(path: Path, header: list[str]) -> np.ndarray:
    if not path.is_file():
        raise ProbeError(f"{path}: missing (a probe recording needs it)")
    rows = []
    n = 1
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            first = next(reader, None)
            if first is None or [c.strip() for c in first] != header:
                raise ProbeError(f"{path}: line 1: header must be {','.join(header)}, got "
                                 f"{','.join(first or [])!r}")
            for n, row in enumerate(reader, 2):
                if not row:
                    continue
                if len(row) != len(header):
                    raise ProbeError(f"{path}: line {n}: {len(header)} fields expected, "
                                     f"got {len(row)}")
                rows.append(row)
    except UnicodeDecodeError as exc:
        raise ProbeError(f"{path}: after line {n}: not UTF-8 text (byte "
                         f"{exc.object[exc.start]:#04x} at offset {exc.start} of a block)"
                         ) from None
    except csv.Error as exc:
        raise ProbeError(f"{path}: line {n + 1}: not CSV ({exc})") from None
    if not rows:
        raise ProbeError(f"{path}: no rows")
    return rows


def _num(path: Path, n: int, v: str, what: str) -> float:
    try:
        x = float(v)
    except ValueError:
        raise ProbeError(f"{path}: line {n}: {what} = {v!r} is not a number") from None
    if not math.isfinite(x):
        raise ProbeError(f"{path}: line {n}: {what} = {v!r} must be finite")
    return x


def read_probe(folder: str | os.PathLike[str]) -> Probe:
    """Read and check a probe folder."""
    d = Path(folder)
    if not d.is_dir():
        raise ProbeError(f"{d}: no such probe folder")
    cam = load_camera(d / "camera.toml")
    foam = load_foam(d / "foam.toml")
    f = Fields(read_table(d / "probe.toml"), str(d / "probe.toml"))
    cap = f.number("push_capability_n", above=0)
    speed = f.number("speed_m_s", above=0)
    f.reject_unknown()
    rows = _csv(d / "frames.csv", ["frame", "t_s"])
    frames, ts = [], []
    for n, (name, t) in enumerate(rows, 2):
        p = d / "frames" / name.strip()
        if not p.is_file():
            raise ProbeError(f"{d / 'frames.csv'}: line {n}: frame {name!r} not in "
                             f"{d / 'frames'}")
        tv = _num(d / "frames.csv", n, t, "t_s")
        if ts and tv <= ts[-1]:
            raise ProbeError(f"{d / 'frames.csv'}: line {n}: t_s = {tv} must be after "
                             f"{ts[-1]}")
        frames.append(p)
        ts.append(tv)
    order = sorted(range(len(frames)), key=lambda i: frames[i].name)
    if order != list(range(len(frames))):
        raise ProbeError(f"{d / 'frames.csv'}: frames must be listed in name order")
    odo = []
    for n, row in enumerate(_csv(d / "odometry.csv", ["t_s", "x_m", "y_m", "theta_rad"]), 2):
        odo.append([_num(d / "odometry.csv", n, v, k)
                    for v, k in zip(row, ("t_s", "x_m", "y_m", "theta_rad"), strict=True)])
        if len(odo) > 1 and odo[-1][0] <= odo[-2][0]:
            raise ProbeError(f"{d / 'odometry.csv'}: line {n}: t_s must increase")
    odo_a = np.array(odo)
    if len(odo_a) < len(frames) or odo_a[0, 0] > ts[0] + 1e-6 or odo_a[-1, 0] < ts[-1] - 1e-6:
        raise ProbeError(f"{d / 'odometry.csv'}: must cover the frames' times "
                         f"({ts[0]} to {ts[-1]} s) at least once per frame")
    return Probe(cam, foam, cap, speed, frames, np.array(ts), odo_a)


class ProbeSink(Protocol):
    """Somewhere else a probe goes as it is written (a recording): the folder's small
    files (name -> text), each frame's PNG bytes with its name and time (s), each
    odometry row (s, m, m, rad), and the end with the number of frames. ``frame`` and
    ``end`` are called from the writer thread."""

    def begin(self, folder: str, files: dict[str, str]) -> None: ...
    def frame(self, name: str, t_s: float, png: bytes) -> None: ...
    def odometry(self, t_s: float, x_m: float, y_m: float, theta_rad: float) -> None: ...
    def end(self, frames: int) -> None: ...


SMALL_FILES = ("camera.toml", "foam.toml", "probe.toml")


#: how long (s) an abandoned writer is given to finish the frame it is encoding
ABANDON_WAIT_S = 10.0


class ProbeWriter:
    """Writes a probe folder while the probe runs: frames go to a writer thread (PNG
    encoding costs more than a control period), so the caller never waits for the disk.
    Everything lands in ``<folder>.partial`` and the folder gets its name only when
    :meth:`close` has written the last file, so a crash leaves no half recording under
    the real name. A ``sink`` gets the same probe as it is written (each frame encoded
    once)."""

    def __init__(self, folder: str | os.PathLike[str], cam: Camera, foam: Foam,
                 push_capability_n: float, speed_m_s: float, queue_frames: int = 64,
                 sink: ProbeSink | None = None) -> None:
        self.folder = Path(folder)
        self.tmp = self.folder.with_name(self.folder.name + ".partial")
        (self.tmp / "frames").mkdir(parents=True, exist_ok=True)
        save_camera(cam, self.tmp / "camera.toml")
        save_foam(foam, self.tmp / "foam.toml")
        (self.tmp / "probe.toml").write_text(
            f"push_capability_n = {toml_value(push_capability_n)}\n"
            f"speed_m_s = {toml_value(speed_m_s)}\n", encoding="utf-8")
        self.frames: list[tuple[str, float]] = []
        self.odometry: list[tuple[float, float, float, float]] = []
        self.dropped = 0
        self.error: str | None = None
        self.done: Path | None = None
        self._limit = queue_frames
        self.sink = sink
        self.sink_error: str | None = None
        if sink is not None:
            self._to_sink("begin", self.folder.name,
                          {n: (self.tmp / n).read_text(encoding="utf-8") for n in SMALL_FILES})
        self._queue: queue.Queue = queue.Queue()
        self._abandoned = threading.Event()
        self._thread = threading.Thread(target=self._write, name="probe-writer", daemon=True)
        self._thread.start()

    def frame(self, t_s: float, image: np.ndarray) -> None:
        """Queue a frame (a copy is not taken: frames are never written to after)."""
        if self._queue.qsize() >= self._limit:
            self.dropped += 1            # the disk is slower than the camera: say so
            return
        name = f"frame{len(self.frames):06d}.png"
        self._queue.put((name, t_s, image))
        self.frames.append((name, t_s))

    def add_odometry(self, t_s: float, x_m: float, y_m: float, theta_rad: float) -> None:
        self.odometry.append((t_s, x_m, y_m, theta_rad))
        self._to_sink("odometry", t_s, x_m, y_m, theta_rad)

    def _to_sink(self, what: str, *args) -> None:
        """One call into the sink; the first failure ends the sink, never the probe or
        its folder (a recording is a copy)."""
        if self.sink is None:
            return
        try:
            getattr(self.sink, what)(*args)
        except Exception as exc:
            self.sink_error = f"{type(exc).__name__}: {exc}"
            self.sink = None

    def _write(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                break
            name, t_s, img = item
            path = self.tmp / "frames" / name
            if self._abandoned.is_set():
                left = 1 + self._queue.qsize()
                self.error = (f"{self.tmp}: abandoned with {left} frame(s) not written "
                              f"(the disk was too slow)")
                break
            try:
                ok, png = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                if not ok:
                    self.error = f"{path}: cannot encode"
                    continue
                path.write_bytes(png.tobytes())
                self._to_sink("frame", name, t_s, png.tobytes())
            except (cv2.error, OSError) as exc:
                self.error = f"{path}: cannot write ({exc})"
        self._to_sink("end", len(self.frames))
        if self.error is None:
            try:
                self.done = self._finish()
            except OSError as exc:
                self.error = f"{self.tmp}: cannot finish the recording ({exc})"

    def _finish(self) -> Path:
        with open(self.tmp / "frames.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "t_s"])
            for name, t in self.frames:
                w.writerow([name, f"{t:.6f}"])
        with open(self.tmp / "odometry.csv", "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "x_m", "y_m", "theta_rad"])
            for row in self.odometry:
                w.writerow([f"{v:.6f}" for v in row])
        if self.folder.exists():
            shutil.rmtree(self.folder)
        os.replace(self.tmp, self.folder)
        return self.folder

    def close_async(self) -> None:
        """No more frames: the writer thread writes what is queued, then the CSVs, and
        renames the folder; the caller does not wait (a control loop must not)."""
        self._queue.put(None)

    def close(self, timeout_s: float | None = None) -> Path:
        """Finish the folder and wait for it; raises ProbeError when a frame or the folder
        could not be written. Past ``timeout_s`` the writer is abandoned: it stops after
        the frame it is encoding and leaves the ``.partial`` folder (a thread cut off by
        the interpreter's exit in the middle of OpenCV's encoder would abort the
        process)."""
        self.close_async()
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            self._abandoned.set()
            self._thread.join(ABANDON_WAIT_S)
            raise ProbeError(f"{self.tmp}: the recording took longer than {timeout_s:g} s "
                             f"to write and was left unfinished")
        if self.error:
            raise ProbeError(self.error)
        if self.done is None:
            raise ProbeError(f"{self.tmp}: the recording is still being written")
        return self.done


def write_probe(folder: str | os.PathLike[str], cam: Camera, foam: Foam,
                push_capability_n: float, speed_m_s: float, frames: list[np.ndarray],
                t_s: list[float], odometry: list[tuple[float, float, float, float]]) -> Path:
    """Write a probe folder (frames as PNG, frame000000.png ...)."""
    w = ProbeWriter(folder, cam, foam, push_capability_n, speed_m_s,
                    queue_frames=max(1, len(frames)))
    for img, t in zip(frames, t_s, strict=True):
        w.frame(t, img)
    for row in odometry:
        w.add_odometry(*row)
    return w.close()


@dataclass
class Timeline:
    """What the timeline picture shows, per frame: time (s), force (N), peak deformation
    (m), platform travel (m) and the object's travel (m)."""

    t_s: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    delta_m: list[float] = field(default_factory=list)
    platform_m: list[float] = field(default_factory=list)
    object_m: list[float] = field(default_factory=list)


@dataclass
class Acquired:
    tag: HapticTag
    events: list[Event]
    timeline: Timeline
    textureless: bool
    refused: str | None = None       # why the tag is a failure (too little evidence, ...)
    #: why the camera did not measure the platform's travel, when it was not trusted
    travel_note: str | None = None


@dataclass(frozen=True)
class ProbeStep:
    """What one frame of a probe gave: its time (s); the total force over the contacts
    (N); the main (largest-force) contact's peak deformation (m, 0 without contact); the
    contacts; the main contact's primitive kind (None without contact or fit); the events
    fired so far, in order; ``stop``, the stop condition holding now
    (:meth:`TagSegmenter.stop_reason`: "densification", "capability", "moved_past_width",
    "fall" or None); the platform's distance from its start (m) and the object's tracked
    travel (m)."""

    t_s: float
    force_n: float
    delta_m: float
    contacts: tuple[Contact, ...]
    primitive: str | None
    events: tuple[Event, ...]
    stop: str | None
    platform_m: float
    object_m: float


class ProbeSession:
    """A probe, one frame at a time: the foam tracker, the platform's and the object's
    scene tracking and the tag segmenter. Feed :meth:`step` every camera frame, the
    first showing the idle rod; a behaviour stops the platform when a step's ``stop`` is
    not None and ends with :meth:`result`. :func:`acquire` is a loop over :meth:`step`.

    The platform's travel is :class:`PlatformTravel`'s: the camera's ego-motion from the
    first touch on, the odometry where the camera cannot measure it; the tag says how
    much of its travel came from there (``HapticTag.odometry_travel_m``)."""

    def __init__(self, cam: Camera, foam: Foam, params: ProbeParams | None = None,
                 scene: SceneParams | None = None) -> None:
        self.params = params or ProbeParams(width_m=foam.width_m)
        self.foam = foam
        self.scene = scene or SceneParams()
        self.tracker = FoamTracker(cam, foam)
        self.objects = ObjectMotion(cam, self.scene)
        mask_rays(cam, 0.0)     # now, not at the contact, where the object's mask is made
        self.travel = PlatformTravel(cam, foam, self.scene, self.params.push_capability_n)
        self.segmenter = TagSegmenter(self.params)
        self.timeline = Timeline()
        self._start: tuple[float, float] | None = None
        self._obj_travel = 0.0
        self._tracking = False
        self._last: ProbeStep | None = None
        #: the latest frame and what the foam tracker made of it (for pictures of it)
        self.last_image: np.ndarray | None = None
        self.last_measurement: Measurement | None = None

    def step(self, t_s: float, image: np.ndarray, odometry_xy: tuple[float, float],
             heading_rad: float | None = None) -> ProbeStep:
        """One frame: its time (s), the BGR image, the platform's odometry position (m)
        and heading (rad; without it the odometry's axes are taken as the platform's at
        the start, which holds for a probe driven straight)."""
        tracker, seg, tl = self.tracker, self.segmenter, self.timeline
        first = tracker.t_idle is None
        if first:
            tracker.initialise(image)
        m = tracker.track(image)
        self.last_image, self.last_measurement = image, m
        centres, prim, step = [], None, None
        last = len(m.s_m) - 1
        for c in m.contacts:
            sl = slice(c.i0, c.i1 + 1)
            w = np.maximum(m.delta_m[sl], 0)
            # a contact over an end of the rod (a face wider than it) has no place along
            # it to follow: its weighted centre moves with the face's tilt, not the object
            centres.append(None if c.i0 <= 0 or c.i1 >= last else
                           float(np.sum(m.s_m[sl] * w) / max(w.sum(), 1e-12)))
        main = None
        if m.contacts:
            main = max(m.contacts, key=lambda c: c.force_n)
            sl = slice(main.i0, main.i1 + 1)
            p = best_primitive(m.contour_m[sl], m.delta_m[sl], tracker.normals[sl])
            prim = p.kind if p is not None else None
            if not self._tracking and p is not None:
                circle = ((*p.params["centre"], p.params["radius_m"])
                          if p.kind == "circle" else None)
                self.objects.start(self.foam.width_m, main.s1_m, main.s2_m, circle)
                self._tracking = True
        if self._tracking:
            step = self.objects.update(image)
            if step.motion is not None:
                self._obj_travel += math.hypot(step.motion.dx_m, step.motion.dy_m)
        if main is not None:
            self.travel.touch(main, p, last)
        force = sum(c.force_n for c in m.contacts)
        xy, from_odometry = self.travel.step(image, odometry_xy, heading_rad, force)
        if first:
            self._start = xy
        seg.update(t_s, xy, m.contacts, centres, any(c.saturated for c in m.contacts), prim,
                   step, from_odometry)
        platform = math.dist(self._start, xy)
        tl.t_s.append(t_s)
        tl.force_n.append(force)
        tl.delta_m.append(max((c.peak_delta_m for c in m.contacts), default=0.0))
        tl.platform_m.append(platform)
        tl.object_m.append(self._obj_travel)
        self._last = ProbeStep(t_s, float(force), main.peak_delta_m if main else 0.0,
                               tuple(m.contacts), prim, tuple(seg.events), seg.stop_reason(),
                               platform, self._obj_travel)
        return self._last

    def result(self) -> Acquired:
        """The probe so far: its tag, events, timeline and whether it was textureless."""
        seg, tl = self.segmenter, self.timeline
        return Acquired(seg.tag(), list(seg.events),
                        Timeline(list(tl.t_s), list(tl.force_n), list(tl.delta_m),
                                 list(tl.platform_m), list(tl.object_m)),
                        seg.textureless, seg.refused, self.travel.scale_note)

    @property
    def last(self) -> ProbeStep | None:
        """The latest step (None before the first frame)."""
        return self._last

    @property
    def events(self) -> list[Event]:
        """The events fired so far, in order (the segmenter's own list: do not change)."""
        return self.segmenter.events

    @property
    def in_contact(self) -> bool:
        """The rod touches something on the latest frame."""
        return self.segmenter.in_contact

    @property
    def moving(self) -> bool:
        """Object motion was detected: the ``motion`` event fired (the object gave way)."""
        return self.segmenter.has("motion")

    @property
    def stop(self) -> str | None:
        """The stop condition holding on the latest frame (see ``ProbeStep.stop``)."""
        return self.segmenter.stop_reason()


def acquire(cam: Camera, foam: Foam, frames, params: ProbeParams | None = None,
            scene: SceneParams | None = None) -> Acquired:
    """Replay ``frames``, an iterable of (t_s, BGR image, odometry (x_m, y_m) or (x_m,
    y_m, heading_rad)), the first showing the idle rod, into a tag:
    :meth:`ProbeSession.step` on each."""
    session = ProbeSession(cam, foam, params, scene)
    for t, img, pose in frames:
        session.step(t, img, pose[:2], pose[2] if len(pose) > 2 else None)
    return session.result()


def acquire_probe(probe: Probe, scene: SceneParams | None = None) -> Acquired:
    """:func:`acquire` on a recording read by :func:`read_probe`; unreadable or wrong-size
    frames are errors naming the frame."""
    def frames():
        for path, t in zip(probe.frames, probe.t_s, strict=True):
            img = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if img is None:
                raise ProbeError(f"{path}: unreadable frame")
            if (img.shape[1], img.shape[0]) != (probe.camera.width, probe.camera.height):
                raise ProbeError(f"{path}: frame is {img.shape[1]}x{img.shape[0]}, the camera "
                                 f"file says {probe.camera.width}x{probe.camera.height}")
            yield float(t), img, (*probe.pose_at(float(t)), probe.heading_at(float(t)))
    params = ProbeParams(push_capability_n=probe.push_capability_n, width_m=probe.foam.width_m)
    return acquire(probe.camera, probe.foam, frames(), params, scene)

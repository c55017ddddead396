"""``explore.probe`` and its phases ``approach``, ``contact``, ``motion``, ``stop`` and
``retreat``: learning one object's haptic tag by pushing it (SPEC section 7).

The parent feeds every new camera frame to the probe session (the foam tracker, the
object's scene tracking and the tag segmenter) and to the recording; the phases drive:

- ``approach``: straight at the object at the approach speed, slowing to the probe speed
  when the laser sees it near; the segmenter's contact event ends it.
- ``contact`` and ``motion``: on at the probe speed until the segmenter's stop rule holds
  (densification, the push capability, moved past the rod's width, a fall).
- ``stop``: standing long enough to see a coasting object come to rest (a door's HI).
- ``retreat``: backing off the rod's reach, then the tag is ready for ``explore.record``.

A probe that never touches its object, or whose camera goes silent, fails: it is stored
as a failed exploration, never as a tag. The recording goes to the state directory's
``probes/<object>-<time>/`` in the probe layout, so ``robot-app tag`` replays it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from behaviors.base import Behavior
from behaviors.context import Context, Inputs
from drivers.interfaces import Pose2D
from robot_app.config import DEFAULT_CAMERA, DEFAULT_FOAM
from robot_app.names import is_file_name
from robot_app.perception.camera import Camera, load_camera
from robot_app.perception.foam import Foam, load_foam
from robot_app.perception.probe import Acquired, ProbeSession, ProbeWriter
from robot_app.perception.scene_tracking import warm_mask_grid
from robot_app.perception.tag_acquisition import ProbeParams

APPROACH_M_S = 0.08
PROBE_M_S = 0.03
SLOW_WITHIN_M = 0.12          # the laser sees the object this near the rod: probe speed
MISS_AFTER_M = 1.0            # driven this far without a contact: the probe failed
CAMERA_SILENT_S = 1.0
#: a camera that repeats one image this many frames while the platform drives this far
#: is frozen (a real sensor's noise never repeats; a renderer may, standing still)
FROZEN_FRAMES = 8
FROZEN_M = 0.01
WAIT_S = 1.5                  # standing after the push (a door swings on about 0.6 s)
RETREAT_M = 0.10


@dataclass(frozen=True)
class ProbeSettings:
    """How a probe is driven: its speed (m/s), how long it stands after the push (s, the
    door's swing), and how far short of the object it starts (m). A process or a tool
    may set its own in ``ctx.extra["probe_settings"]``."""

    speed_m_s: float = PROBE_M_S
    wait_s: float = WAIT_S
    gap_m: float = 0.05


def probe_settings(ctx: Context) -> ProbeSettings:
    """The probe settings in force (the defaults unless the process set others)."""
    return ctx.extra.get("probe_settings") or ProbeSettings()


@dataclass
class ProbeTarget:
    """What to probe: its id and footprint (map m), and its centre."""

    object_id: str
    footprint: list[tuple[float, float]]

    @property
    def centre(self) -> tuple[float, float]:
        a = np.asarray(self.footprint, float)
        return float(a[:, 0].mean()), float(a[:, 1].mean())


@dataclass
class ProbeRun:
    """One probe's state across its phases."""

    target: ProbeTarget
    session: ProbeSession
    writer: ProbeWriter | None
    started_s: float
    start_xy: tuple[float, float] | None = None
    last_frame_s: float | None = None
    failed: str | None = None
    result: Acquired | None = None
    phase_t0: float = 0.0
    phase_xy: tuple[float, float] | None = None
    folder: str | None = None
    extra: dict = field(default_factory=dict)
    #: the last image's fingerprint, how many frames in a row showed it, and where the
    #: platform was (odometry m) at the first of them
    same: tuple[bytes, int, tuple[float, float]] | None = None


def sensor_models(ctx: Context) -> tuple[Camera, Foam]:
    """The camera and foam calibration the probe reads the rod with (loaded once)."""
    models = ctx.extra.get("sensor_models")
    if models is None:
        models = (load_camera(DEFAULT_CAMERA), load_foam(DEFAULT_FOAM))
        ctx.extra["sensor_models"] = models
    return models


def warm_sensor(ctx: Context) -> bool:
    """One slice of a probe's one-off sensor work, done ahead of the first probe a tick
    at a time: the camera and foam files, then the rays of the object masks' grid. True
    when nothing is left (or it cannot be done: the probe will say why)."""
    if ctx.extra.get("sensor_warm_failed"):
        return True
    try:
        if "sensor_models" not in ctx.extra:
            sensor_models(ctx)
            return False
        cam, _ = ctx.extra["sensor_models"]
        if ctx.extra.get("sensor_warm") is cam:       # done for these models
            return True
        if warm_mask_grid(cam, 0.0):
            ctx.extra["sensor_warm"] = cam
            return True
        return False
    except Exception as exc:    # a bad camera file: the first probe stops on it, and says so
        ctx.extra["sensor_warm_failed"] = repr(exc)
        return True


def _xy(inputs: Inputs) -> tuple[float, float] | None:
    fb = inputs.feedback
    return None if fb is None else (fb.odometry.x, fb.odometry.y)


class Probe(Behavior):
    def enter(self, now: float) -> None:
        target: ProbeTarget = self.ctx.extra["probe_target"]
        cam, foam = sensor_models(self.ctx)
        params = ProbeParams(push_capability_n=self.ctx.config.robot.push_capability_n,
                             width_m=foam.width_m)
        writer = self._writer(target, cam, foam, params) \
            if self.ctx.config.process.record_probes else None
        self.ctx.extra["probe"] = ProbeRun(target, ProbeSession(cam, foam, params), writer,
                                           now, folder=None if writer is None
                                           else str(writer.folder))
        self.ctx.emit(f"probing {target.object_id}")
        self.ctx.extra["odometry_only"] = True     # the probed object may move

    def _writer(self, target: ProbeTarget, cam: Camera, foam: Foam,
                params: ProbeParams) -> ProbeWriter:
        """The probe's recording in the state directory, old ones pruned to the limit."""
        removed = self.ctx.state_dir.prune_probes(
            int(self.ctx.config.process.probes_max_mb * 1e6))
        if removed:
            self.ctx.emit(f"deleted {len(removed)} old probe recording(s) to stay within "
                          f"[process] probes_max_mb: {', '.join(removed)}")
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
        # an id that could lead out of probes/ (one a store was given from outside) is
        # not a folder name
        name = target.object_id if is_file_name(target.object_id) else "object"
        tm = self.ctx.telemetry
        return ProbeWriter(self.ctx.state_dir.probes / f"{name}-{stamp}", cam, foam,
                           params.push_capability_n, probe_settings(self.ctx).speed_m_s,
                           sink=None if tm is None else tm.probe_channel(target.object_id))

    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: ProbeRun = self.ctx.extra["probe"]
        fb = inputs.feedback
        if fb is not None:
            # the pose the session takes for a frame is recorded at the frame's time too,
            # so a replay reads the same (frame and feedback times differ a little)
            for t in sorted({fb.t_s} | ({inputs.frame.t_s} if inputs.frame else set())):
                _record_odometry(run, t, fb.odometry)
        if inputs.frame is not None and fb is not None:
            frozen = _frozen(run, inputs.frame.image, (fb.odometry.x, fb.odometry.y))
            if frozen:
                run.failed = frozen
                return "probe_failed"
            run.last_frame_s = now
            run.session.step(inputs.frame.t_s, inputs.frame.image,
                             (fb.odometry.x, fb.odometry.y), fb.odometry.theta)
            if run.writer is not None:
                run.writer.frame(inputs.frame.t_s, inputs.frame.image)
        silent_since = run.last_frame_s if run.last_frame_s is not None else run.started_s
        if now - silent_since > CAMERA_SILENT_S:
            run.failed = f"no camera frame for {now - silent_since:.1f} s"
            return "probe_failed"
        return None

    def exit(self, now: float) -> None:
        self.ctx.motors.stop()
        self.ctx.extra.pop("odometry_only", None)
        run: ProbeRun = self.ctx.extra["probe"]
        if run.result is None and run.failed is None:
            run.failed = "the probe was interrupted"
        if run.writer is not None:
            # written in the background; the process waits for it only when it stops
            run.writer.close_async()
            self.ctx.extra.setdefault("writers", []).append(run.writer)
            run.writer = None


def _frozen(run: ProbeRun, image: np.ndarray, xy: tuple[float, float]) -> str | None:
    """Why the camera counts as frozen now, or None: :data:`FROZEN_FRAMES` frames in a row
    alike (a sparse fingerprint of the image) while the platform drove
    :data:`FROZEN_M` or more."""
    mark = np.ascontiguousarray(image[::31, ::29]).tobytes()
    if run.same is None or run.same[0] != mark:
        run.same = (mark, 1, xy)
        return None
    _, n, at = run.same
    run.same = (mark, n + 1, at)
    moved = math.dist(at, xy)
    if n + 1 >= FROZEN_FRAMES and moved >= FROZEN_M:
        return (f"the camera repeats one image ({n + 1} frames while the platform drove "
                f"{moved * 100:.0f} cm): frozen")
    return None


def _record_odometry(run: ProbeRun, t_s: float, o: Pose2D) -> None:
    """One odometry row (s, m, rad), kept only when later than the last one."""
    w = run.writer
    if w is not None and (not w.odometry or t_s > w.odometry[-1][0]):
        w.add_odometry(t_s, o.x, o.y, o.theta)


class _Phase(Behavior):
    def enter(self, now: float) -> None:
        run: ProbeRun = self.ctx.extra["probe"]
        run.phase_t0 = now
        fb = self.ctx.base.latest()
        run.phase_xy = None if fb is None else (fb.odometry.x, fb.odometry.y)

    @staticmethod
    def travelled(run: ProbeRun, inputs: Inputs) -> float:
        xy = _xy(inputs)
        return 0.0 if xy is None or run.phase_xy is None else math.dist(xy, run.phase_xy)


class Approach(_Phase):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: ProbeRun = self.ctx.extra["probe"]
        last = run.session.last
        if last is not None and run.session.segmenter.has("contact"):
            return "contact"
        if self.travelled(run, inputs) > MISS_AFTER_M:
            run.failed = f"no contact within {MISS_AFTER_M} m"
            return "probe_failed"
        if last is None:                     # the idle rod is not seen yet: stand
            self.ctx.motors.stop()
            return None
        speed = probe_settings(self.ctx).speed_m_s
        self.ctx.motors.drive(speed if self._near(inputs) else max(speed, APPROACH_M_S), 0.0)
        return None

    def _near(self, inputs: Inputs) -> bool:
        scan = self.ctx.laser.latest()
        if scan is None:
            return True
        ahead = np.abs(np.asarray(scan.angles_rad)) < math.radians(12)
        r = np.asarray(scan.ranges_m)[ahead]
        r = r[np.isfinite(r)]
        gap = (r.min() if len(r) else np.inf) + self.ctx.config.laser.mount_x_m \
            - self.ctx.config.robot.radius_m
        return gap < SLOW_WITHIN_M


class Motion(_Phase):
    """Pushing at the probe speed until the stop rule holds (phase (b), the object
    moving; :class:`Contact` is phase (a), which also watches for the motion event)."""

    watch_motion = False

    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: ProbeRun = self.ctx.extra["probe"]
        last = run.session.last
        if last is not None and last.stop is not None:
            return "stop_rule"
        if self.watch_motion and run.session.moving:
            return "motion"
        self.ctx.motors.drive(probe_settings(self.ctx).speed_m_s, 0.0)
        return None


class Contact(Motion):
    watch_motion = True


class Stop(_Phase):
    def enter(self, now: float) -> None:
        super().enter(now)
        run: ProbeRun = self.ctx.extra["probe"]
        self.ctx.motors.stop()
        self.ctx.emit(f"probe {run.target.object_id}: stop ({run.session.last.stop})")

    def tick(self, now: float, inputs: Inputs) -> str | None:
        self.ctx.motors.stop()
        run: ProbeRun = self.ctx.extra["probe"]
        return "waited" if now - run.phase_t0 >= probe_settings(self.ctx).wait_s else None


class Retreat(_Phase):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        run: ProbeRun = self.ctx.extra["probe"]
        if self.travelled(run, inputs) >= RETREAT_M:
            self.ctx.motors.stop()
            run.result = run.session.result()
            return "retreated"
        self.ctx.motors.drive(-2.0 * probe_settings(self.ctx).speed_m_s, 0.0)
        return None


#: metres of walk one unit of obliquity is worth when choosing where to probe from
OBLIQUE_PROBE_M = 3.0


def probe_start(target: ProbeTarget, here: Pose2D, radius_m: float, gap_m: float = 0.05,
                free: Callable[[float, float], bool] | None = None) -> Pose2D:
    """Where a probe starts (map m, rad): facing the object's centre, the rod ``gap_m``
    short of the footprint's near side. Of the headings square onto one of the
    footprint's sides and the one straight from ``here``, the best by the walk there
    (m) plus :data:`OBLIQUE_PROBE_M` per unit of obliquity (1 - cos of the angle to the
    nearest side's normal: a rod meeting a corner reads its strain, not the object's
    friction), among the starts ``free(x, y)`` accepts (default: all)."""
    cx, cy = target.centre
    a = np.asarray(target.footprint, float) - (cx, cy)
    sides = np.roll(a, -1, axis=0) - a
    length = np.hypot(*sides.T)
    sides = sides[length > 1e-9] / length[length > 1e-9, None]
    normals = np.stack([sides[:, 1], -sides[:, 0]], axis=1)   # either way round: |cos|
    heads = [math.atan2(cy - here.y, cx - here.x)]
    heads += [math.atan2(n[1], n[0]) for n in normals] + \
        [math.atan2(-n[1], -n[0]) for n in normals]
    best, best_score = None, math.inf
    for h in heads:
        u = np.array([math.cos(h), math.sin(h)])
        near = max(-(a @ u))
        back = near + gap_m + radius_m
        pose = Pose2D(cx - back * u[0], cy - back * u[1], h)
        if free is not None and not free(pose.x, pose.y):
            continue
        oblique = 1.0 - float(np.max(np.abs(normals @ u))) if len(normals) else 0.0
        score = math.hypot(pose.x - here.x, pose.y - here.y) + OBLIQUE_PROBE_M * oblique
        if score < best_score:
            best, best_score = pose, score
    if best is None:            # no start is free: the straight one, for the error
        h = heads[0]
        u = np.array([math.cos(h), math.sin(h)])
        back = max(-(a @ u)) + gap_m + radius_m
        best = Pose2D(cx - back * u[0], cy - back * u[1], h)
    return best

"""What the running robot shows: each loop tick, :class:`Telemetry` looks at the robot's
inputs and context and logs what is new on the channels (scans, transforms, pose, map,
route, path, camera, foam overlay and forces, states, commands, faults, tags); the
recorder and the live view are the context's sinks. It reads, never changes, the robot,
and costs the loop little: images are encoded on a worker thread, everything else is a
check for news and a message."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import foxglove
import numpy as np
import structlog

from robot_app.config import Config
from robot_app.planning.grid import CellState
from robot_app.recording.channels import Channels, transform
from robot_app.recording.encoder import JpegWorker
from robot_app.recording.recorder import McapRecorder
from robot_app.render_foam import overlay

log = structlog.get_logger("telemetry")

PATH_STEP_M = 0.02            # the executed path keeps a point each this far
PATH_POINTS = 2000            # ... and this many of the newest
SLOW_S = 1.0                  # the path, the state and the fixed transforms this often
REPEAT_S = 30.0               # the map, route, faults and tags again this often, for a
                              # viewer that joined late and a reader that seeks
ROUTE_RGBA = (0.1, 0.45, 0.95, 1.0)
PUSH_RGBA = (0.95, 0.45, 0.1, 1.0)
PATH_RGBA = (0.8, 0.1, 0.8, 1.0)
READS_ROD = ("explore.probe", "navigate.push")


class ProbeChannel:
    """One probe's frames (PNG, lossless), odometry and files on the ``probe`` channels,
    so ``robot-app tag RECORDING.mcap --object ID`` rebuilds the probe folder. Frame and
    odometry messages carry the probe's own clock (its ``t_s``) in their timestamps."""

    def __init__(self, telemetry: Telemetry, object_id: str) -> None:
        self.tm, self.object_id = telemetry, object_id
        self.folder = ""

    def begin(self, folder: str, files: dict[str, str]) -> None:
        self.folder, self.files = folder, files
        self.tm.open_probes.add(self)
        self.tm.channels.log_json("probe", self.tm.t_ns_now(), {
            "event": "start", "object": self.object_id, "folder": folder, "files": files})

    def frame(self, name: str, t_s: float, png: bytes) -> None:
        ch = self.tm.channels
        if ch.on("probe"):
            ch.log_image("probe_frames", self.tm.t_ns_now(), png, fmt="png",
                         frame_id=f"{self.folder}/{name}@{t_s:.6f}")

    def odometry(self, t_s: float, x_m: float, y_m: float, theta_rad: float) -> None:
        self.tm.channels.log_json("probe_odometry", self.tm.t_ns_now(), {
            "object": self.object_id, "t_s": t_s, "x_m": x_m, "y_m": y_m,
            "theta_rad": theta_rad})

    def end(self, frames: int) -> None:
        self.tm.open_probes.discard(self)
        self.tm.channels.log_json("probe", self.tm.t_ns_now(), {
            "event": "end", "object": self.object_id, "folder": self.folder,
            "frames": frames})


class Telemetry:
    """The channels of one process (``monotonic``: its loop clock, s); records to
    ``<state_root>/recordings`` when ``[recording] enabled``. :meth:`serve` adds the live
    view. ``wall`` gives the Unix time the loop clock's start stands for."""

    def __init__(self, cfg: Config, state_root: Path, monotonic: Callable[[], float],
                 wall: Callable[[], float] = time.time) -> None:
        self.cfg = cfg
        self.monotonic = monotonic
        self.context = foxglove.Context()
        self.channels = Channels(self.context, cfg.recording.channels_off)
        self._mono0 = monotonic()
        self._wall0_ns = int(wall() * 1e9)
        self.jpeg = JpegWorker(cfg.recording.jpeg_quality)
        self.server = None
        self.recorder = McapRecorder(Path(state_root) / "recordings", cfg.recording,
                                     self.context, wall, self._new_file) \
            if cfg.recording.enabled else None
        self._reset_news()
        self._path: list[tuple[float, float]] = []
        self._due = {"camera": -np.inf, "overlay": -np.inf, "slow": -np.inf}
        self._foam_t: float | None = None
        self._path_sent = 0
        self.open_probes: set[ProbeChannel] = set()
        self.state = "boot"
        if self.recorder is not None:
            self.recorder.open()

    def _reset_news(self) -> None:
        self._map_sent = None
        self._plan_sent = None
        self._faults_sent: tuple | None = None
        self._tags_sent: int | None = None

    def _new_file(self, _path: Path) -> None:
        self._reset_news()            # a file holds the map and the rest from its start
        self._due["slow"] = -np.inf

    def t_ns(self, loop_s: float) -> int:
        """Unix time (ns) of a loop time (s)."""
        return self._wall0_ns + int(round((loop_s - self._mono0) * 1e9))

    def t_ns_now(self) -> int:
        return self.t_ns(self.monotonic())

    def serve(self, host: str, port: int) -> str | None:
        """Start the live view (a Foxglove WebSocket server) on ``host:port``; None, or
        why it could not (a port in use): the robot runs on without it."""
        try:
            self.server = foxglove.start_server(name="robot-app", host=host, port=port,
                                                context=self.context)
        except (OSError, RuntimeError) as exc:
            return f"the live view cannot listen on {host}:{port}: {exc}"
        log.info("live view", url=f"ws://{host}:{self.server.port}")
        return None

    # --- from the robot --------------------------------------------------------------

    def state_changed(self, now: float, src: str, dst: str, trigger: str) -> None:
        self.state = dst
        self.channels.log_json("state", self.t_ns(now), {"state": dst, "src": src,
                                                          "trigger": trigger})

    def command(self, now: float, line: str, reply: str) -> None:
        self.channels.log_json("commands", self.t_ns(now), {
            "line": line, "reply": reply, "ok": reply.startswith("ok")})

    def event(self, now: float, text: str) -> None:
        self.channels.log_text(self.t_ns(now), text)

    def probe_channel(self, object_id: str) -> ProbeChannel | None:
        return ProbeChannel(self, object_id) if self.channels.on("probe") else None

    def tick(self, robot, now: float, inputs) -> None:
        """Log what is new since the last tick (``robot``: the process's Robot)."""
        try:
            self._tick(robot, now, inputs)
        finally:
            if self.recorder is not None:
                # a probe's frames stay in the file its start is in
                self.recorder.tick(hold=bool(self.open_probes))

    def _tick(self, robot, now: float, inputs) -> None:
        t = self.t_ns(now)
        ctx, ch = robot.ctx, self.channels
        fb = inputs.feedback
        if inputs.scan is not None:
            ts = self.t_ns(inputs.scan.t_s)
            ch.log_scan(ts, inputs.scan.ranges_m, inputs.scan.angles_rad)
            if fb is not None:
                off, odo = ctx.pose_offset, fb.odometry
                ch.log_transforms(ts, [transform(ts, "map", "odom", off.x, off.y, off.theta),
                                       transform(ts, "odom", "base_link", odo.x, odo.y,
                                                 odo.theta)])
                p = robot.pose()
                ch.log_pose(ts, p.x, p.y, p.theta)
                if not self._path or np.hypot(p.x - self._path[-1][0],
                                              p.y - self._path[-1][1]) >= PATH_STEP_M:
                    self._path.append((p.x, p.y))
                    del self._path[:-PATH_POINTS]
        if now >= self._due["slow"]:
            self._due["slow"] = now + SLOW_S
            self._slow(t, robot)
        if now >= self._due.setdefault("repeat", now + REPEAT_S):
            self._due["repeat"] = now + REPEAT_S
            self._reset_news()
        self._map(t, ctx)
        self._route(t, ctx)
        self._images(now, t, inputs)
        self._foam(t, robot)
        faults = tuple((f.kind, f.message) for f in robot.faults.active)
        if faults != self._faults_sent:
            if faults:
                for kind, msg in set(faults) - set(self._faults_sent or ()):
                    ch.log_text(t, f"fault {kind}: {msg}", "error")
            self._faults_sent = faults
            ch.log_json("faults", t, {"faults": [f.to_json() for f in robot.faults.active]})

    def _slow(self, t: int, robot) -> None:
        ch, cfg = self.channels, self.cfg
        ch.log_transforms(t, [transform(t, "base_link", "laser", cfg.laser.mount_x_m, 0, 0,
                                        0.2),
                              transform(t, "base_link", "camera", 0, 0, 0, 0.4)])
        ch.log_json("state", t, {"state": robot.state, "src": robot.state, "trigger": ""})
        if len(self._path) != self._path_sent or self._map_sent is None:
            self._path_sent = len(self._path)
            ch.log_lines("path", t, [("executed", np.array(self._path), PATH_RGBA)])
        store = robot.ctx.extra.get("store")
        if store is not None and getattr(store, "revision", 0) != self._tags_sent:
            self._tags_sent = store.revision
            try:
                tags = {o.id: o.tag.to_json() for o in store.objects() if o.tag is not None}
            except Exception as exc:        # a damaged store says so elsewhere
                log.warning("tags not recorded", error=str(exc))
                return
            ch.log_json("tags", t, {"tags": tags})

    def _map(self, t: int, ctx) -> None:
        planner = ctx.extra.get("planner")
        grid = planner.grid if planner is not None and \
            ctx.extra.get("planner_map") is ctx.current_map else ctx.current_map
        if grid is None or grid is self._map_sent or not self.channels.on("map"):
            return
        self._map_sent = grid
        occ = np.full(grid.shape, 255, np.uint8)
        occ[grid.state == CellState.FREE] = 0
        occ[grid.state == CellState.OCCUPIED] = 100
        self.channels.log_map(t, occ, grid.resolution, grid.origin)

    def _route(self, t: int, ctx) -> None:
        nav = ctx.extra.get("navigation")
        plan = None if nav is None else nav.plan
        if plan is self._plan_sent:
            return
        self._plan_sent = plan
        lines = [("route", np.zeros((0, 2)), ROUTE_RGBA)]
        if plan is not None:
            route = [s.route_xy for s in plan.steps if s.kind == "navigate"]
            lines = [("route", np.vstack(route) if route else np.zeros((0, 2)), ROUTE_RGBA)]
            lines += [(f"push {s.object_id}", np.array(s.push_line), PUSH_RGBA)
                      for s in plan.push_steps]
        self.channels.log_lines("route", t, lines, replace=True)

    def _images(self, now: float, t: int, inputs) -> None:
        frame, rc = inputs.frame, self.cfg.recording
        if frame is None:
            return
        if rc.camera_hz > 0 and now >= self._due["camera"] and self.channels.on("camera"):
            self._due["camera"] = now + 1.0 / rc.camera_hz
            image = frame.image
            self.jpeg.submit(lambda: image, self.t_ns(frame.t_s),
                             lambda data, tn: self.channels.log_image("camera", tn, data))

    def _foam(self, t: int, robot) -> None:
        if not robot.state.startswith(READS_ROD):
            return
        run = robot.ctx.extra.get("probe" if robot.state.startswith("explore") else "push")
        session = getattr(run, "session", None)
        step = getattr(session, "last", None)
        if step is None or step.t_s == self._foam_t:
            return
        self._foam_t = step.t_s
        self.channels.log_json("foam", t, {
            "t_s": step.t_s, "force_n": step.force_n, "delta_m": step.delta_m,
            "platform_m": step.platform_m, "object_m": step.object_m, "stop": step.stop,
            "primitive": step.primitive, "events": [e.name for e in step.events],
            "contacts": [{"s1_m": c.s1_m, "s2_m": c.s2_m, "force_n": c.force_n,
                          "peak_delta_m": c.peak_delta_m, "saturated": c.saturated}
                         for c in step.contacts]})
        rc = self.cfg.recording
        m, image = session.last_measurement, session.last_image
        now = self.monotonic()
        if rc.overlay_hz > 0 and m is not None and image is not None \
                and now >= self._due["overlay"] and self.channels.on("overlay"):
            self._due["overlay"] = now + 1.0 / rc.overlay_hz
            cam = session.tracker.cam
            label = f"{robot.state}: {step.force_n:.2f} N"
            self.jpeg.submit(lambda: overlay(image, cam, m, [], label),
                             self.t_ns(step.t_s),
                             lambda data, tn: self.channels.log_image("overlay", tn, data))

    def close(self) -> None:
        """Encode what is queued, finish the recording, stop the live view."""
        self.jpeg.close()
        if self.recorder is not None:
            self.recorder.close()
        if self.server is not None:
            try:
                self.server.stop()
            except Exception as exc:
                log.warning("live view did not stop cleanly", error=str(exc))
            self.server = None

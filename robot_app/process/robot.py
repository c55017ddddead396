"""The robot: the state machine's model and the owner of everything the loop does.

Each base period (50 Hz, the Kobuki's feedback rate) :meth:`Robot.tick` reads the
drivers' newest data without blocking, runs the safety checks (which may zero the motors
before anything else runs), turns debounced button presses into events, and ticks the
active state's behaviours, parent first; the first event a behaviour returns goes to the
machine. Commands from the port arrive as posted lines and get one reply each.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from typing import Any

import structlog

from behaviors import BEHAVIORS
from behaviors.context import Context, Inputs
from behaviors.probe import warm_sensor
from drivers.interfaces import Base, Camera, Laser, Pose2D, between, compose
from robot_app.config import Config
from robot_app.faults import Faults
from robot_app.process import machine as table
from robot_app.process.buttons import Debouncer
from robot_app.process.notify import Notifier
from robot_app.process.operator import build_dispatcher
from robot_app.process.reactor import Reactor
from robot_app.process.safety import MotorGate, Safety
from robot_app.statedir import StateDir

log = structlog.get_logger("robot")

BASE_PERIOD_S = 0.02          # the Kobuki's feedback rate, 50 Hz
READS_FRAMES = ("explore.probe", "navigate.push")   # states that read every frame
IDLE_FRAME_S = 0.2            # the camera's period in every other state (s)


class Robot:
    """Build, then :meth:`start`; the reactor runs it."""

    def __init__(self, cfg: Config, base: Base, laser: Laser, camera: Camera | None,
                 state_dir: StateDir, reactor: Reactor, notifier: Notifier | None = None,
                 start_s: float | None = None) -> None:
        self.cfg = cfg
        self.reactor = reactor
        self.notifier = notifier or Notifier({})
        self.faults = Faults()
        self.gate = MotorGate(base)
        self.safety = Safety(self.gate, self.faults, cfg.base.feedback_timeout_s,
                             cfg.process.laser_silent_s)
        self.ctx = Context(config=cfg, motors=self.gate, base=base, laser=laser,
                           camera=camera, state_dir=state_dir, faults=self.faults,
                           emit=self.emit, request_exit=self.request_exit)
        self.behaviors = {}
        self._build_behaviors(table.STATES)
        self.state = "boot"
        self.machine = table.build_machine(self, self._hooks, self._on_exception,
                                           self._after_change)
        self.debouncer = Debouncer(cfg.buttons.debounce_s)
        self.listeners: list[Callable[[str], None]] = []
        self.exit_requested = False
        self.started_s = reactor.monotonic() if start_s is None else start_s
        self.last_inputs = Inputs(self.started_s, "boot", None)
        self.history: list[tuple[float, str]] = []
        self.counters = {"ticks": 0, "scans": 0, "frames": 0, "frames_dropped": 0,
                         "lines": 0, "button_presses": 0, "scans_matched": 0,
                         "scans_unmatched": 0}
        self._scan_t: float | None = None
        self._frame_index: int | None = None
        self._new_frame = None
        self._due = {"tick": 0.0, "camera": 0.0}
        self._timers: list = []
        self.dispatcher = build_dispatcher(self)
        self.telemetry = None
        self._telemetry_failed = False
        self._low_since: float | None = None
        self._recording_failed = False

    def attach_telemetry(self, telemetry) -> None:
        """Show the robot on ``telemetry``'s channels (recording, live view)."""
        self.telemetry = self.ctx.telemetry = telemetry

    def _show(self, what: str, *args) -> None:
        """One call into the telemetry. Seeing the robot must never stop it: a failure is
        logged once and the recording and live view go on without that message."""
        if self.telemetry is None:
            return
        try:
            getattr(self.telemetry, what)(*args)
        except Exception:
            if not self._telemetry_failed:
                self._telemetry_failed = True
                log.error("telemetry failed; the robot runs on", call=what,
                          traceback=traceback.format_exc())

    # --- machine wiring -----------------------------------------------------------

    def _build_behaviors(self, states: list[dict], prefix: str = "") -> None:
        for s in states:
            full = prefix + s["name"]
            self.behaviors[full] = BEHAVIORS[s["behavior"]](self.ctx)
            self._build_behaviors(s.get("children", []), full + ".")

    def _hooks(self, full: str) -> dict[str, Any]:
        b = self.behaviors[full]
        return {"on_enter": [lambda _e: b.enter(self.reactor.monotonic())],
                "on_exit": [lambda _e: b.exit(self.reactor.monotonic())]}

    def causes_cleared(self, event: object = None) -> bool:
        """RESET's condition: no fault whose cause is still there."""
        return not self.faults.remaining(self.last_inputs)

    def _after_change(self, event) -> None:
        src = event.transition.source if event.transition else "?"
        dst = self.state
        self.history.append((self.reactor.monotonic(), dst))
        if src == "boot" and dst != "boot":
            # up and answering, whether boot found its drivers or not: systemd's start
            # is over and its watchdog starts counting
            self.notifier.ready(f"state {dst}")
        if src == dst:
            return
        structlog.contextvars.bind_contextvars(state=dst)
        log.info("state changed", src=src, dst=dst, trigger=event.event.name)
        self._show("state_changed", self.reactor.monotonic(), src, dst, event.event.name)
        self.notifier.status(f"state {dst}")
        self.emit(f"state {src} -> {dst} ({event.event.name})")

    def _on_exception(self, event) -> None:
        err = event.error
        where = f"{event.event.name} in {self.state}"
        self.gate.close_gate(f"internal error ({where})")
        log.error("exception in a transition", trigger=event.event.name, state=self.state,
                  error=repr(err), traceback="".join(traceback.format_exception(err)))
        self.faults.add("internal", f"{type(err).__name__} during {where}: {err}",
                        self.reactor.monotonic())
        if self.state not in ("fault", "shutdown"):
            self.machine.set_state("fault")
            self.behaviors["fault"].enter(self.reactor.monotonic())
            self.notifier.status("state fault")
            self.emit(f"state -> fault (internal error during {where})")

    def fire(self, event: str) -> bool:
        """Give ``event`` to the machine; False (and nothing happens) when the current
        state does not take it."""
        if not self.may_trigger(event):
            log.debug("event refused", event_name=event, state=self.state,
                      why=self.refusal(event))
            return False
        self.trigger(event)
        return True

    def refusal(self, event: str) -> str:
        return table.REFUSALS.get((self.state, event), "not in the table")

    # --- the loop's callbacks -----------------------------------------------------------

    def start(self) -> None:
        """Enter boot and register the timers."""
        now = self.reactor.monotonic()
        self._due = {"tick": now - BASE_PERIOD_S, "camera": now - 1.0 / self.cfg.camera.fps}
        structlog.contextvars.bind_contextvars(state="boot")
        self.behaviors["boot"].enter(now)
        self.notifier.status("state boot")
        self._timers.append(self.reactor.register_timer(self.tick, now, "base tick"))
        cam = self.ctx.camera
        if cam is not None:
            self._timers.append(self.reactor.register_timer(
                self.camera_tick, now, "camera", budget_s=1.0 / self.cfg.camera.fps))
        interval = self.notifier.watchdog_interval_s()
        if interval:
            self._timers.append(self.reactor.register_timer(
                lambda t: (self.notifier.watchdog(), t + interval)[1], now, "watchdog"))

    def _next(self, which: str, now: float, period: float) -> float:
        """The next wake time on a fixed grid (no drift), restarting the grid from ``now``
        after a stall longer than one period."""
        nxt = self._due[which] + period
        if nxt < now:
            nxt = now + period
        self._due[which] = nxt
        return nxt

    def inputs(self, now: float) -> Inputs:
        fb = self.ctx.base.latest()
        scan = self.ctx.laser.latest()
        new_scan = None
        if scan is not None and scan.t_s != self._scan_t:
            self._scan_t = scan.t_s
            new_scan = scan
            self.counters["scans"] += 1
        frame, self._new_frame = self._new_frame, None
        return Inputs(now=now, state=self.state, feedback=fb, scan=new_scan, frame=frame,
                      scan_age_s=now - scan.t_s if scan is not None else float("inf"),
                      feedback_age_s=now - fb.t_s if fb is not None else float("inf"),
                      laser_fault=getattr(self.ctx.laser, "fault", None))

    def tick(self, now: float) -> float:
        """One base period; returns the next wake time."""
        self.counters["ticks"] += 1
        inputs = self.last_inputs = self.inputs(now)
        if self.state == "shutdown":
            self.gate.stop()
            return self._next("tick", now, BASE_PERIOD_S)
        if self.safety.check(inputs, booting=self.state == "boot"):
            self.fire("fault")
        if inputs.feedback is not None:
            for name in self.debouncer.update(now, inputs.feedback.buttons):
                self.button(name)
            self._battery(now, inputs.feedback.battery_v)
        self._localise(inputs)
        path = self.state.split(".")
        for k in range(1, len(path) + 1):
            state = ".".join(path[:k])
            event = self.behaviors[state].tick(now, inputs)
            if event is not None:
                self.fire(event)
                break
        if not self._plan_ahead():
            warm_sensor(self.ctx)
        self._show("tick", self, now, inputs)
        self._watch_writers()
        return self._next("tick", now, BASE_PERIOD_S)

    def _plan_ahead(self) -> bool:
        """A slice of the planner's missing graphs (its default budget of work units,
        about half a tick; then those of the planner for the world after a push under
        way), so a behaviour that plans finds them built and no tick builds a whole
        graph. A build that fails is kept by the planner and raised to the behaviour that
        plans next, which says so. True if this tick did a slice (a tick that did not
        has room for a slice of the probe's sensor work instead)."""
        for key in ("planner", "next_planner"):      # the one in use first
            planner = self.ctx.extra.get(key)
            if planner is None or planner.ready():
                continue
            try:
                planner.warm_step()
            except Exception as exc:
                log.warning("planner build failed", planner=key, error=repr(exc))
            return True
        return False

    def _watch_writers(self) -> None:
        """Probe recordings finish on their own thread after the probe: a finished one is
        let go, one that failed (a full disk) is said on the port, once; so is a run
        recording given up. The tags are in the store either way."""
        writers = self.ctx.extra.get("writers")
        for w in list(writers or ()):
            if w.error is not None:
                writers.remove(w)
                log.warning("probe recording failed", folder=str(w.folder), error=w.error)
                self.emit(f"probe recording {w.folder.name} failed: {w.error}; the tag is "
                          f"stored, the recording is not")
            elif w.done is not None:
                writers.remove(w)
        if self.telemetry is not None and not self._recording_failed:
            error = getattr(getattr(self.telemetry, "recorder", None), "error", None)
            if isinstance(error, str):
                self._recording_failed = True
                self.emit(f"recording stopped: {error}")

    def _localise(self, inputs: Inputs) -> None:
        """Odometry and each new scan to the localiser while a map is loaded and the
        mapper is not running; the map pose follows its estimate. A behaviour that moves
        an object in view (a push, a probe) asks for odometry alone meanwhile."""
        loc, fb = self.ctx.localiser, inputs.feedback
        if loc is None or fb is None or self.ctx.mapper is not None:
            return
        loc.add_odometry(fb.t_s, fb.odometry)
        if inputs.scan is not None and not self.ctx.extra.get("odometry_only"):
            res = loc.add_scan(inputs.scan)
            self.counters["scans_matched" if res.matched else "scans_unmatched"] += 1
        self.ctx.pose_offset = compose(loc.pose(), between(fb.odometry, Pose2D()))

    def _battery(self, now: float, volts: float) -> None:
        """Low battery, held ``battery_low_s``: exploring stops (``battery_low`` in the
        context, which explore.select and EXPLORE read) and a line says so; cleared once
        the voltage is back above the limit plus the hysteresis."""
        pc = self.cfg.process
        low = self.ctx.extra.get("battery_low")
        if low is None:
            if volts < pc.battery_low_v:
                if self._low_since is None:
                    self._low_since = now
                if now - self._low_since >= pc.battery_low_s:
                    self.ctx.extra["battery_low"] = volts
                    self.emit(f"battery low: {volts:.2f} V, below [process] battery_low_v "
                              f"{pc.battery_low_v:g} V for {pc.battery_low_s:g} s; exploring "
                              f"stops until it is charged")
            else:
                self._low_since = None
        elif volts > pc.battery_low_v + pc.battery_hysteresis_v:
            self.ctx.extra.pop("battery_low")
            self._low_since = None
            self.emit(f"battery charged again: {volts:.2f} V; exploring may go on")

    def use_map(self, grid, name: str | None) -> None:
        """Make ``grid`` the current map and localise on it from the robot's pose now."""
        self.ctx.use_map(grid, name, self.pose() or Pose2D())

    def set_pose(self, pose: Pose2D) -> None:
        """The operator's POSE: the map pose now, and the localiser's new start."""
        fb = self.last_inputs.feedback
        odo = fb.odometry if fb is not None else Pose2D()
        self.ctx.pose_offset = compose(pose, between(odo, Pose2D()))
        if self.ctx.localiser is not None:
            self.ctx.localiser.set_pose(pose)

    def camera_tick(self, now: float) -> float:
        """Take the camera's newest frame for the next base tick; frames it skipped are
        counted as dropped. Every frame only while a state reads the rod (probing,
        pushing); otherwise a few a second, enough to see that the camera lives."""
        watching = self.state.startswith(READS_FRAMES)
        frame = self.ctx.camera.latest()
        if frame is not None and frame.index != self._frame_index:
            if watching and self._frame_index is not None \
                    and frame.index > self._frame_index + 1:
                self.counters["frames_dropped"] += frame.index - self._frame_index - 1
            self._frame_index = frame.index if watching else None
            if watching:
                # the pixels are taken here, in the camera's callback, not in the tick
                # that reads them (a simulated frame is drawn when first looked at)
                _ = frame.image
            self._new_frame = frame
            self.counters["frames"] += 1
        period = 1.0 / self.cfg.camera.fps
        return self._next("camera", now, period if watching else max(period, IDLE_FRAME_S))

    def button(self, name: str) -> None:
        """A debounced press of ``name``: its configured event, acknowledged by a sound."""
        self.counters["button_presses"] += 1
        action = getattr(self.cfg.buttons, name)
        if action == "none":
            return
        if action == "mapping_toggle":
            action = "mapping_stop" if self.state == "teleop.mapping" else "mapping_start"
        if action == "stop":
            self.emergency_stop("button " + name)
            taken = True
        elif action == "reset":
            taken = self.try_reset()[0]
        else:
            taken = self.fire(action)
        self.ctx.base.sound("button" if taken else "error")
        outcome = "done" if taken else "refused: " + self.refusal(action)
        self.emit(f"button {name}: {action} {outcome}")

    def callback_failed(self, name: str, exc: BaseException) -> None:
        """The reactor's error hook: any exception in a callback stops the motors and puts
        the robot in fault (the traceback is already logged)."""
        self.gate.close_gate(f"internal error in {name}")
        self.faults.add("internal", f"{type(exc).__name__} in {name}: {exc}",
                        self.reactor.monotonic())
        if self.state not in ("fault", "shutdown"):
            self.fire("fault")

    # --- operator actions ---------------------------------------------------------------

    def emergency_stop(self, who: str) -> None:
        """Zero the motors now (any thread may call this part) and go to fault."""
        self.gate.close_gate(f"STOP ({who})")
        self.faults.add("stop", f"STOP from {who}", self.reactor.monotonic())
        self.fire("fault")

    def try_reset(self) -> tuple[bool, str]:
        """RESET: (done, why not)."""
        if self.state != "fault":
            return False, self.refusal("reset")
        remaining = self.faults.remaining(self.last_inputs)
        if remaining:
            return False, "; ".join(f"{f.kind}: {f.message}" for f in remaining)
        self.gate.open_gate()
        self.fire("reset")
        return self.state != "fault", "a cause came back"

    def request_exit(self) -> None:
        self.exit_requested = True
        self.reactor.end()

    def handle_line(self, now: float, raw: bytes) -> str:
        """Answer one line from the port (or a test); the reply goes to the listeners."""
        self.counters["lines"] += 1
        t0 = time.perf_counter()
        try:
            reply = self.dispatcher.handle(raw)
        except Exception as exc:        # a handler's bug: still one reply, then fault
            log.error("command failed", line=raw[:80].decode("utf-8", "replace"),
                      traceback=traceback.format_exc())
            reply = f"!! internal error: {type(exc).__name__}: {exc} (the log has the " \
                    f"traceback; the robot is in fault)"
            self.callback_failed("command", exc)
        log.info("command", line=raw[:80].decode("utf-8", "replace"), reply=reply[:120],
                 ms=round(1000 * (time.perf_counter() - t0), 2))
        self._show("command", now, raw[:200].decode("utf-8", "replace"), reply)
        for write in self.listeners:
            write(reply)
        return reply

    def emit(self, text: str) -> None:
        """An asynchronous ``// `` line to every listener (and the log)."""
        log.info("event", text=text)
        self._show("event", self.reactor.monotonic(), text)
        for write in self.listeners:
            write("// " + " ".join(text.split()))

    def status(self) -> dict[str, Any]:
        inp = self.last_inputs
        fb = inp.feedback
        pose = self.pose()
        store = self.ctx.extra.get("store")
        return {
            "state": self.state,
            "pose": None if pose is None else {"x": round(pose.x, 4), "y": round(pose.y, 4),
                                               "theta": round(pose.theta, 4)},
            "battery_v": None if fb is None else round(fb.battery_v, 2),
            "battery_low": "battery_low" in self.ctx.extra,
            "faults": [f.to_json() for f in self.faults.active],
            "loop": self.reactor.stats.percentiles_ms() | {
                "over_budget": self.reactor.stats.over_budget,
                "errors": self.reactor.stats.errors},
            "maps": len(self.ctx.state_dir.map_names()),
            "tags": 0 if store is None else sum(o.tag is not None for o in store.objects()),
            "probes": self.ctx.state_dir.probe_count(),
            "current_map": self.ctx.current_map_name if self.ctx.current_map is not None
            else None,
            "localisation": None if self.ctx.localiser is None else {
                "matched": self.ctx.localiser.matched,
                "rejected": self.ctx.localiser.rejected,
                "acquiring": self.ctx.localiser.acquiring},
            "drivers": {"base": self.ctx.base.fault, "laser": self.ctx.laser.fault,
                        "camera": None if self.ctx.camera is None else self.ctx.camera.fault},
            "command": list(self.gate.command),
            "recording": self._recording_status(),
            "counters": dict(self.counters),
            "uptime_s": round(self.reactor.monotonic() - self.started_s, 3),
        }

    def _recording_status(self) -> dict | None:
        from robot_app.recording.telemetry import Telemetry
        tm = self.telemetry
        if not isinstance(tm, Telemetry):
            return None
        rec = tm.recorder
        return {"path": None if rec is None or rec.path is None else str(rec.path),
                "error": None if rec is None else rec.error,
                "images_dropped": tm.jpeg.dropped, "image_errors": tm.jpeg.errors,
                "live_view": None if tm.server is None else tm.server.port}

    def pose(self) -> Pose2D | None:
        """The robot's pose in the map frame (m, rad): the map offset after odometry."""
        fb = self.last_inputs.feedback
        if fb is None:
            return None
        return compose(self.ctx.pose_offset, fb.odometry)

    def stop_timers(self) -> None:
        for t in self._timers:
            self.reactor.unregister_timer(t)
        self._timers.clear()

"""``robot-app run``: build the robot from its configuration, serve it until SHUTDOWN or a
signal, and leave it safe.

Exit codes: 0 after SHUTDOWN, SIGTERM or SIGINT; 78 for a configuration error (systemd
does not restart it: ``RestartPreventExitStatus=78``); 1 when the process could not start
(the state directory, the command port). A corrupt store, a missing driver or a bad
command never ends the process: it goes to ``fault`` and says why.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import os
import signal
import sys
from collections.abc import Mapping
from pathlib import Path

import structlog

from drivers.factory import make_base, make_camera, make_laser
from drivers.interfaces import DriverError
from robot_app.config import Config
from robot_app.errors import RobotAppError
from robot_app.process.command_port import CommandPort, open_transport
from robot_app.process.notify import Notifier
from robot_app.process.reactor import Reactor, TimeSource, WallTime
from robot_app.process.robot import Robot
from robot_app.recording.telemetry import Telemetry
from robot_app.statedir import StateDir, StateDirError, resolve_state_dir

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_CONFIG = 78                  # sysexits EX_CONFIG
#: how long (s) a stop waits for probe recordings still being written before it gives
#: them up (their .partial folders stay; the tags are in the store): a probe's frames
#: take seconds to encode on a busy machine, and the unit's TimeoutStopSec=40 leaves
#: room for it before systemd kills the process (the motors are stopped at once)
RECORDING_STOP_WAIT_S = 30.0

log = structlog.get_logger("run")


class Process:
    """Everything one run owns; :meth:`close` is the one way out and is idempotent."""

    def __init__(self, cfg: Config, state_dir: Path, sim=None,
                 env: Mapping[str, str] | None = None, port: str | None = None,
                 time_source: TimeSource | None = None) -> None:
        self.env = os.environ if env is None else env
        self.state = StateDir(state_dir)
        self.notifier = Notifier(self.env)
        self.sim = sim
        if sim is not None:
            cfg = sim.adapt(cfg, self.state)
        self.cfg = cfg
        if time_source is None:
            time_source = sim.time_source() if sim is not None else WallTime()
        self.reactor = Reactor(time_source, budget_s=cfg.process.budget_s)
        clock = self.reactor.monotonic
        provider = sim.provider if sim is not None else None
        self.base = make_base(cfg.base, clock, sim=provider)
        self.laser = make_laser(cfg.laser, clock, sim=provider)
        self.camera = make_camera(cfg.camera, clock, sim=provider)
        self._closed = False
        self.drivers = [d for d in (self.base, self.laser, self.camera) if d is not None]
        for d in self.drivers:
            try:
                d.open()
            except DriverError as exc:
                log.warning("driver did not open", driver=type(d).__name__, error=str(exc))
        self.robot = Robot(cfg, self.base, self.laser, self.camera, self.state,
                           self.reactor, self.notifier)
        self.reactor.on_error = self.robot.callback_failed
        transport = open_transport(cfg.commands.port if port is None else port,
                                   cfg.commands.baud, self.state.tty)
        self.port = CommandPort(
            transport, on_line=lambda raw: self.reactor.post(self.robot.handle_line, raw,
                                                             name="command"),
            on_emergency=lambda: self.robot.gate.close_gate("STOP (command port)"))
        self.robot.listeners.append(self.port.write_line)
        self.telemetry = None
        if cfg.recording.enabled or cfg.viewer.enabled:
            self.telemetry = Telemetry(cfg, self.state.root, clock)
            self.robot.attach_telemetry(self.telemetry)
            if cfg.viewer.enabled:
                why = self.telemetry.serve(cfg.viewer.host, cfg.viewer.port)
                if why is not None:
                    log.warning("no live view", why=why)

    def serve(self) -> int:
        """Run until the robot asks to exit; the motors are left at zero."""
        try:
            self.port.open()
            self.robot.start()
            log.info("robot running", port=self.port.name, state_dir=str(self.state.root))
            self.reactor.run()
        finally:
            self.close()
        return EXIT_OK

    def on_signal(self, signum: int, _frame: object = None) -> None:
        """SIGTERM / SIGINT: motors to zero at once, then a clean shutdown through the
        machine; a second signal leaves the loop straight away."""
        self.robot.gate.close_gate(f"signal {signal.Signals(signum).name}")
        if self.robot.exit_requested:
            self.reactor.end()
            return
        self.robot.exit_requested = True
        self.reactor.post(lambda now: self.robot.fire("shutdown") or self.reactor.end(),
                          name="signal")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.notifier.stopping()
        for step in (self.robot.gate.stop, self.port.close,
                     *[d.close for d in self.drivers], self._finish_recordings,
                     self._close_telemetry, self._close_store,
                     *([self.sim.close] if self.sim is not None else []),
                     self.reactor.close):
            try:
                step()
            except Exception:
                log.exception("shutdown step failed", step=getattr(step, "__qualname__", ""))

    def _finish_recordings(self) -> None:
        for w in self.robot.ctx.extra.get("writers", []):
            try:
                w.close(timeout_s=RECORDING_STOP_WAIT_S)
            except RobotAppError as exc:
                log.warning("probe recording not finished", error=str(exc))

    def _close_telemetry(self) -> None:
        if self.telemetry is not None:
            self.telemetry.close()

    def _close_store(self) -> None:
        store = self.robot.ctx.extra.get("store")
        if store is not None:
            store.close()


def run(cfg: Config, state_dir: str | None, scene: str | None = None,
        real_time: bool = False, env: Mapping[str, str] | None = None) -> int:
    """The service's main: build, serve, exit code."""
    env = os.environ if env is None else env
    # a hung loop is killed by the watchdog with SIGABRT: leave its stack in the journal
    faulthandler.enable()
    sim = None
    try:
        root = resolve_state_dir(state_dir, env)
        if scene is not None:
            from robot_app.process.sim_setup import SimSetup
            sim = SimSetup(scene, cfg, real_time)
        proc = Process(cfg, root, sim, env)
    except StateDirError as exc:
        print(f"robot-app run: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    except (RobotAppError, OSError) as exc:
        if sim is not None:
            sim.close()
        print(f"robot-app run: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    old = {s: signal.signal(s, proc.on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return proc.serve()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def replace_section(cfg: Config, name: str, **changes: object) -> Config:
    """``cfg`` with some keys of one section changed."""
    return dataclasses.replace(cfg, **{name: dataclasses.replace(getattr(cfg, name),
                                                                   **changes)})

"""Running the robot's process in a test: fake drivers, a simulated clock the loop
advances itself, and lines handed to the robot as the port would hand them."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from robot_app.config import Config, load_config
from robot_app.process.reactor import SimTime
from robot_app.process.run import Process


def fake_config(**sections: dict) -> Config:
    """The default configuration with every driver fake, and ``sections``' keys changed."""
    cfg = load_config()
    changes = {"base": {"driver": "fake"}, "laser": {"driver": "fake"},
               "camera": {"driver": "fake"}}
    for name, kv in sections.items():
        changes.setdefault(name, {}).update(kv)
    return dataclasses.replace(cfg, **{n: dataclasses.replace(getattr(cfg, n), **kv)
                                       for n, kv in changes.items()})


class ManualClock:
    """Simulated seconds that only the loop moves."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def advance(self, seconds: float) -> None:
        self.t += seconds


def fake_process(tmp_path: Path, cfg: Config | None = None, env: dict | None = None,
                 time_source=None) -> Process:
    """A process on fakes and a manual clock, started (in boot), its port not read."""
    clock = ManualClock()
    ts = time_source or SimTime(clock, clock.advance, step_s=0.005)
    proc = Process(cfg or fake_config(), tmp_path / "state", env=env or {}, time_source=ts)
    proc.robot.start()
    return proc


def run_for(proc: Process, seconds: float) -> None:
    end = proc.reactor.monotonic() + seconds
    while proc.reactor.monotonic() < end:
        proc.reactor.run_once()


def run_until(proc: Process, cond, max_s: float = 5.0) -> bool:
    end = proc.reactor.monotonic() + max_s
    while not cond():
        if proc.reactor.monotonic() > end:
            return False
        proc.reactor.run_once()
    return True


def send(proc: Process, line: str | bytes) -> str:
    raw = line.encode() if isinstance(line, str) else line
    return proc.robot.handle_line(proc.reactor.monotonic(), raw)


def status(proc: Process) -> dict:
    reply = send(proc, "STATUS")
    assert reply.startswith("ok "), reply
    return json.loads(reply[3:])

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
    # no live view unless a test asks: tests must not contend for one TCP port
    changes = {"base": {"driver": "fake"}, "laser": {"driver": "fake"},
               "camera": {"driver": "fake"}, "viewer": {"enabled": False}}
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


def sim_process(tmp_path: Path, scene: str | Path, map_objects=None, camera_fps: float | None
                = None, wired: bool = False, base_timeout_s: float | None = None,
                **sections: dict) -> tuple[Process, object]:
    """The process in-process on a scene's simulator (``scene`` a file, or TOML text),
    its map the scene's walls and ``map_objects(objects)`` (default: all) rasterised and
    loaded, the pose set to the scene's start; ``sections`` change config keys as in
    :func:`fake_config`; returns (process, SimSetup). ``wired``: the real Kobuki and
    URG-04LX drivers over the emulators' ptys (``SimSetup.emulators``: base, laser), in
    real time; ``base_timeout_s`` the emulated base firmware's command timeout."""
    from robot_app.mapping.localise import grid_from_segments
    from robot_app.process.sim_setup import SimSetup
    from robot_app.statedir import StateDir
    if isinstance(scene, str) and "\n" in scene:          # the scene's text
        path = tmp_path / "scene.toml"
        path.write_text(str(scene))
        scene = path
    drivers = {"base": {"driver": "kobuki" if wired else "sim"},
               "laser": {"driver": "hokuyo" if wired else "sim"}}
    if camera_fps is not None:
        drivers["camera"] = {"driver": "sim", "fps": camera_fps}
    cfg = fake_config(**drivers, **sections)
    sim = SimSetup(str(scene), cfg)
    sim.base_command_timeout_s = base_timeout_s
    objs = sim.scene.objects if map_objects is None else map_objects(sim.scene.objects)
    StateDir(tmp_path / "state").save_map(grid_from_segments(sim.scene.walls, objs), "m")
    proc = Process(cfg, tmp_path / "state", sim=sim, env={})
    proc.robot.start()
    assert run_until(proc, lambda: proc.robot.state == "idle", 5.0)
    assert send(proc, "MAP LOAD NAME=m").startswith("ok ")
    s = sim.scene.start
    assert send(proc, f"POSE X={s.x} Y={s.y} A={s.theta}").startswith("ok")
    return proc, sim


def trip_base(emu, bits_attr: str, bits: int):
    """Make the emulated Kobuki report ``bits`` in its ``bits_attr`` flag byte while
    ``trip["on"]`` (set ``trip["armed"]`` to turn it on in the first period the base
    moves, so a loaded machine cannot trip it just after a stop); ``trip["trace"]``
    records per 20 ms period the speed it moved by (mm/s, the last Base Control received)
    and whether that period's frame carried them."""
    trip = {"on": False, "armed": False, "trace": []}
    real = emu._integrate

    def integrate(dt):
        speed = emu.state.speed_mm_s
        if trip["armed"] and speed != 0:
            trip["on"] = True           # armed: trips in the first period it moves
        real(dt)
        if trip["on"]:
            setattr(emu.state, bits_attr, getattr(emu.state, bits_attr) | bits)
        trip["trace"].append((speed, trip["on"]))

    emu._integrate = integrate
    return trip


def after_trip(trace) -> list[int]:
    """The speeds (mm/s) the base moved by from the first period whose frame carried the
    trip: that period's own, then the following ones."""
    k = next(i for i, (_, on) in enumerate(trace) if on)
    return [s for s, _ in trace[k:]]

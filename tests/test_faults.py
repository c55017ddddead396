"""Faults injected into the running robot: a full disk while a probe is recorded or a map
is saved (the run goes on, the port and the log say what failed, and nothing already
stored is damaged), a frozen camera mid-probe, and sensors unplugged or tripped with the
real drivers over the emulators' ptys."""

import errno
import json
import math
import pathlib
from pathlib import Path

from tests.process_helpers import (
    after_trip,
    fake_process,
    run_until,
    send,
    sim_process,
    status,
    trip_base,
)

TWO_ROOMS = Path(__file__).resolve().parent.parent / "config" / "scenes" / "two_rooms.toml"


def test_a_full_disk_while_a_probe_is_recorded_loses_the_recording_not_the_tag(
        tmp_path, monkeypatch):
    real = pathlib.Path.write_bytes

    def full(self, data):
        if ".partial" in str(self) and self.parent.name == "frames":
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, data)

    proc, _sim = sim_process(tmp_path, TWO_ROOMS, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        reply = send(proc, "PROBE ID=nothing")
        target = reply.split("(objects: ")[1].rstrip(")").split(", ")[0]
        monkeypatch.setattr(pathlib.Path, "write_bytes", full)
        assert send(proc, f"PROBE ID={target}").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault") and any(
            "probe recording" in x and "failed" in x for x in lines), 120.0), lines[-8:]
        assert proc.robot.state == "idle", status(proc)["faults"]
        failed = next(x for x in lines if "probe recording" in x and "failed" in x)
        assert "No space left on device" in failed and "the tag is stored" in failed
        tag = json.loads(send(proc, f"TAGS ID={target}")[3:])[0]["tag"]
        assert tag is not None and tag["explorations"] == 1
        assert not [d for d in proc.state.probes.iterdir() if not d.name.endswith(".partial")]
        assert send(proc, "STATUS").startswith("ok")
    finally:
        monkeypatch.undo()
        proc.close()


def test_a_full_disk_on_map_save_keeps_the_map_saved_before(tmp_path, monkeypatch):
    proc = fake_process(tmp_path)
    try:
        run_until(proc, lambda: proc.robot.state == "idle")
        from robot_app.planning.demo_map import DEMO_MAP
        from robot_app.planning.mapio import load_map
        proc.robot.use_map(load_map(DEMO_MAP), "office")
        assert send(proc, "MAP SAVE NAME=office").startswith("ok")
        saved = {p.name: p.read_bytes() for p in proc.state.maps.iterdir()}

        def full(path, data, *a, **k):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

        import robot_app.planning.mapio as mapio
        monkeypatch.setattr(mapio, "write_atomic", full)
        reply = send(proc, "MAP SAVE NAME=office")
        assert reply.startswith("!! MAP SAVE:") and "No space left on device" in reply
        assert {p.name: p.read_bytes() for p in proc.state.maps.iterdir()} == saved
        assert proc.robot.state == "idle" and send(proc, "STATUS").startswith("ok")
    finally:
        proc.close()


def test_a_camera_frozen_mid_probe_aborts_it_and_stores_no_tag(tmp_path):
    import dataclasses
    proc, _sim = sim_process(tmp_path, TWO_ROOMS, camera_fps=20.0)
    lines = []
    proc.robot.listeners.append(lines.append)
    cam = proc.camera
    real = cam.latest
    frozen = {}

    def latest():
        f = real()
        if f is None or not proc.robot.state.startswith("explore.probe"):
            return f
        # the driver still counts frames, but every one shows the first image of the probe
        img = frozen.setdefault("image", f.image)
        return dataclasses.replace(f, image=img)

    try:
        reply = send(proc, "PROBE ID=nothing")
        target = reply.split("(objects: ")[1].rstrip(")").split(", ")[0]
        cam.latest = latest
        assert send(proc, f"PROBE ID={target}").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault")
                         and "image" in frozen, 120.0), lines[-8:]
        said = [x for x in lines if "frozen" in x]
        assert said and "the camera repeats one image" in said[0], lines[-10:]
        # counted as a failed exploration, never as a measurement
        tag = json.loads(send(proc, f"TAGS ID={target}")[3:])[0]["tag"]
        assert tag == {"explorations": 1, "failures": 1}
    finally:
        cam.latest = real
        proc.close()


def _moving(sim) -> bool:
    v, w = sim.world.vel
    return abs(v) > 0.05 or abs(w) > 0.05


def test_a_laser_unplugged_mid_navigation_stops_the_robot_then_replug_reset_and_arrive(
        tmp_path):
    """The real URG-04LX and Kobuki drivers over the emulators' ptys, in real time: the
    laser's pty goes away while the robot drives to a goal. Its driver reports the lost
    port, so the robot stops at once and faults naming the laser; RESET is
    refused while it is gone; once it is plugged in again and scanning, RESET clears the
    fault and the goal, asked again, is reached."""
    proc, sim = sim_process(tmp_path, TWO_ROOMS, wired=True)
    base_emu, laser_emu = sim.emulators
    lines = []
    proc.robot.listeners.append(lines.append)
    try:
        assert send(proc, "GOTO X=3.2 Y=1.2 MODE=visual").startswith("ok navigating")
        assert run_until(proc, lambda: _moving(sim) and proc.robot.state == "navigate.follow",
                         20.0), (proc.robot.state, lines[-6:])
        laser_emu.inject("unplug")
        assert run_until(proc, lambda: proc.robot.state == "fault", 5.0)
        assert run_until(proc, lambda: sim.world.cmd == (0.0, 0.0), 1.0)   # on the wire
        # stopped on the driver's word, not after [process] laser_silent_s of silence
        # (how soon, in seconds, the reliability campaign measures)
        f = status(proc)["faults"][0]
        assert f["kind"] == "laser" and f["message"].startswith("laser lost while moving: "), f
        assert send(proc, "RESET").startswith("!! RESET: laser")
        laser_emu.inject("replug")
        assert run_until(proc, lambda: proc.laser.fault is None and
                         proc.robot.last_inputs.scan_age_s < 0.3, 10.0), proc.laser.fault
        assert send(proc, "RESET") == "ok reset"
        assert send(proc, "GOTO X=3.2 Y=1.2 MODE=visual").startswith("ok navigating")
        assert run_until(proc, lambda: proc.robot.state in ("idle", "fault"), 60.0)
        assert proc.robot.state == "idle", (status(proc)["faults"], lines[-6:])
        t = sim.world.robot_pose
        assert math.hypot(t.x - 3.2, t.y - 1.2) < 0.15
        assert proc.laser.counters["reconnects"] >= 2          # the first connect, and again
    finally:
        proc.close()


def _wired_with_a_trip(tmp_path, sensor: str, base_timeout_s: float | None = None):
    """The process over the real drivers in two_rooms, the camera at 20 fps, the base's
    centre ``sensor`` ("bumper" or "cliff") ready to trip: (process, Kobuki emulator,
    trip, the lines it said)."""
    from drivers.kobuki.protocol import BUMPER_BITS, CLIFF_BITS, bits_of
    proc, sim = sim_process(tmp_path, TWO_ROOMS, camera_fps=20.0, wired=True,
                            base_timeout_s=base_timeout_s)
    base_emu, _ = sim.emulators
    table = {"bumper": BUMPER_BITS, "cliff": CLIFF_BITS}[sensor]
    trip = trip_base(base_emu, sensor, bits_of({"centre"}, table))
    lines: list[str] = []
    proc.robot.listeners.append(lines.append)
    return proc, base_emu, trip, lines


def _trips_to_a_stop(proc, trip, kind: str) -> None:
    """Trip the base's ``kind`` sensor (see ``trip_base``) while it moves: the machine
    faults naming it, and once stopped the base never moves again. (That the stop is the
    driver's answer to that very frame is the driver test's and the campaign's to show:
    here the machine's own gate would stop it a tick later anyway.)"""
    trip["armed"] = True
    assert run_until(proc, lambda: proc.robot.state == "fault", 2.0)
    run_until(proc, lambda: False, 0.5)
    speeds = after_trip(trip["trace"])
    assert speeds[0] > 0                       # it was moving when the sensor tripped
    zero = speeds.index(0)                     # the answer to the frame, a period on
    assert all(s == 0 for s in speeds[zero:]), str(speeds)
    faults = status(proc)["faults"]
    assert faults[0]["kind"] == kind and "centre" in faults[0]["message"], faults


def _probe_until_touching(proc, lines) -> None:
    """PROBE the bin in two_rooms and run until the rod touches it."""
    assert send(proc, "PROBE ID=obj_4.0_2.0").startswith("ok exploring 1")
    assert run_until(proc, lambda: proc.robot.state in (
        "explore.probe.contact", "explore.probe.motion", "idle", "fault"), 90.0)
    assert proc.robot.state.startswith("explore.probe"), (proc.robot.state, lines[-6:])


def test_a_bumper_mid_push_zeroes_the_wheels_and_the_probe_is_no_tag(tmp_path):
    """Over the real drivers: the bumper closes while the probe pushes the bin. The
    wheels stop, the robot faults naming the bumper and never moves again on its own,
    and the probe counts as a failure, not as a tag."""
    proc, base_emu, trip, lines = _wired_with_a_trip(tmp_path, "bumper")
    try:
        _probe_until_touching(proc, lines)
        assert run_until(proc, lambda: base_emu.state.speed_mm_s > 0, 2.0)   # pushing
        _trips_to_a_stop(proc, trip, "bumper")
        tag = json.loads(send(proc, "TAGS ID=obj_4.0_2.0")[3:])[0]["tag"]
        assert tag == {"explorations": 1, "failures": 1}, tag
    finally:
        proc.close()


def test_a_cliff_ahead_while_exploring_zeroes_the_wheels_and_faults(tmp_path):
    """Over the real drivers: the front cliff sensor sees no floor while the robot drives
    to the object it is to explore. The wheels stop for good, a fault names the cliff,
    and no tag is stored."""
    proc, base_emu, trip, lines = _wired_with_a_trip(tmp_path, "cliff")
    try:
        assert send(proc, "EXPLORE IDS=obj_4.0_2.0").startswith("ok exploring 1")
        assert run_until(proc, lambda: proc.robot.state == "explore.goto" and
                         base_emu.state.speed_mm_s > 0, 30.0), (proc.robot.state, lines[-6:])
        _trips_to_a_stop(proc, trip, "cliff")
        # never probed: the store does not even know the object
        assert send(proc, "TAGS ID=obj_4.0_2.0").startswith("!! TAGS: no object")
    finally:
        proc.close()


def test_the_kobuki_unplugged_mid_push_is_a_failed_probe_and_the_driver_reconnects(tmp_path):
    """Over the real drivers: the Kobuki's pty goes away while the probe pushes the bin.
    The base's firmware stops the wheels by its own command timeout (0.6 s here, as
    kobuki_node's); the robot faults on the silent base, the probe counts as a failure
    (never a tag); once the base is plugged in again its driver reconnects by itself, the
    first command on the new port is a stop, and RESET clears the fault."""
    proc, base_emu, _trip, lines = _wired_with_a_trip(tmp_path, "bumper", base_timeout_s=0.6)
    try:
        _probe_until_touching(proc, lines)
        reconnects = proc.base.counters["reconnects"]
        assert run_until(proc, lambda: base_emu.state.speed_mm_s > 0, 2.0)   # pushing
        base_emu.inject("unplug")
        assert run_until(proc, lambda: proc.robot.state == "fault", 5.0), lines[-6:]
        assert status(proc)["faults"][0]["kind"] == "base"
        # the wheels stopped by the firmware's timeout, counted in emulated time, and stay
        assert run_until(proc, lambda: base_emu.state.timeout_stops, 3.0)
        st = base_emu.state
        assert st.timeout_stops[0] - st.last_command_ms <= 600 + 20, st.timeout_stops
        assert st.speed_mm_s == 0
        assert run_until(proc, lambda: max(map(abs, st.wheel_speeds)) < 1e-3, 1.0), \
            st.wheel_speeds
        tag = json.loads(send(proc, "TAGS ID=obj_4.0_2.0")[3:])[0]["tag"]
        assert tag == {"explorations": 1, "failures": 1}, tag
        mark = len(base_emu.state.commands)
        base_emu.inject("replug")
        assert run_until(proc, lambda: proc.base.counters["reconnects"] > reconnects
                         and proc.base.fault is None, 10.0), proc.base.fault
        assert run_until(proc, lambda: len(base_emu.state.commands) > mark, 2.0)
        assert base_emu.state.speed_mm_s == 0
        assert run_until(proc, lambda: send(proc, "RESET") == "ok reset", 3.0)
        assert proc.robot.state == "idle"
    finally:
        proc.close()

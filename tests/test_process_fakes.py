"""The robot's process end to end on fake drivers: boot, commands, safety, faults,
exceptions, persistence; the loop, machine and behaviours are the firmware's own."""

import json
import threading
import time

import pytest

from behaviors.teleop import Manual
from robot_app.process.reactor import WallTime
from tests.process_helpers import fake_config, fake_process, run_for, run_until, send, status
from tests.test_kobuki_driver import wait_for


@pytest.fixture
def proc(tmp_path):
    p = fake_process(tmp_path)
    yield p
    p.close()


def test_boot_idle_drive_bumper_fault_reset_idle(proc):
    base = proc.base
    assert proc.robot.state == "boot"
    assert run_until(proc, lambda: proc.robot.state == "idle")
    assert send(proc, "DRIVE V=0.2 W=0.1 T=5").startswith("ok driving")
    run_for(proc, 0.3)
    assert proc.robot.state == "teleop.manual"
    assert base.cmd == (0.2, 0.1)
    # a bumper: zero velocity in the very feedback period that shows it
    base.bumpers = {"centre"}
    pressed_at = proc.reactor.monotonic()
    run_for(proc, 0.025)
    zero = [t for t, v, w in base.log if t >= pressed_at and (v, w) == (0.0, 0.0)]
    assert zero and zero[0] - pressed_at <= 0.02 + 1e-6     # within one base period
    assert not [1 for t, v, w in base.log if t > zero[0] and (v, w) != (0.0, 0.0)]
    assert proc.robot.state == "fault"
    st = status(proc)
    assert st["faults"][0]["kind"] == "bumper" and "centre" in st["faults"][0]["message"]
    # RESET refuses while the cause is there, names it, and nothing moves
    reply = send(proc, "RESET")
    assert reply.startswith("!! RESET: bumper: bumper centre pressed")
    assert send(proc, "DRIVE V=0.1 W=0").startswith("!! DRIVE: not in state fault")
    base.bumpers = set()
    run_for(proc, 0.05)
    assert send(proc, "RESET") == "ok reset"
    assert proc.robot.state == "idle" and status(proc)["faults"] == []
    assert send(proc, "DRIVE V=0.1 W=0 T=0.2").startswith("ok")
    run_for(proc, 0.1)
    assert base.cmd == (0.1, 0.0)


def test_a_drive_runs_out_and_the_robot_goes_back_to_idle(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    send(proc, "DRIVE V=0.2 W=0")          # no T: the base's command timeout, 0.6 s
    run_for(proc, 0.3)
    assert proc.robot.state == "teleop.manual"
    assert run_until(proc, lambda: proc.robot.state == "idle", max_s=2.0)
    assert proc.base.cmd == (0.0, 0.0)


def test_commands_are_refused_where_they_do_not_apply(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    assert send(proc, "MAPPING STOP").startswith("!! MAPPING: not in state idle (applies in "
                                                 "teleop.mapping; mapping is not running)")
    assert send(proc, "RESET") == "!! RESET: there is no fault to reset"
    assert send(proc, "DRIVE V=9 W=0").startswith("!! DRIVE: V=9: must be at most 0.5")
    assert send(proc, "DRIVE V=0.1").startswith("!! DRIVE: parameter W= is required")
    assert send(proc, "DRIVE V=0.1 W=0 X=1") == ("!! DRIVE: unknown parameter X (known: V=, "
                                                 "W=, T=)")
    assert send(proc, "MAPPING SIDEWAYS").startswith("!! MAPPING: expected one of START | STOP")
    listed = set(json.loads(send(proc, "HELP")[3:]))
    assert send(proc, "FLY") == f"!! unknown command 'FLY' (commands: {', '.join(sorted(listed))})"
    assert proc.robot.state == "idle"


def test_help_status_and_tags_answer_in_every_state(proc):
    for target in ("boot", "idle", "fault"):
        if target == "fault":
            send(proc, "STOP")
        else:
            run_until(proc, lambda t=target: proc.robot.state == t)
        assert proc.robot.state == target
        assert set(json.loads(send(proc, "HELP")[3:])) >= {"STATUS", "STOP", "DRIVE", "TAGS"}
        assert status(proc)["state"] == target
        tags = send(proc, "TAGS")
        assert tags == "ok []" or tags.startswith("!! TAGS: the tag store is not open")


def test_stop_is_obeyed_in_every_state_and_reset_clears_it(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    send(proc, "MAPPING START")
    assert proc.robot.state == "teleop.mapping"
    assert send(proc, "stop").startswith("ok stopped")
    assert proc.robot.state == "fault" and proc.base.cmd == (0.0, 0.0)
    assert send(proc, "STOP").startswith("ok")           # again, in fault
    assert send(proc, "RESET") == "ok reset" and proc.robot.state == "idle"


def test_an_exception_in_a_behaviour_stops_the_motors_and_faults(proc, monkeypatch):
    run_until(proc, lambda: proc.robot.state == "idle")
    send(proc, "DRIVE V=0.2 W=0 T=5")
    run_for(proc, 0.1)

    def broken(self, now, inputs):
        raise ZeroDivisionError("a behaviour's bug")

    monkeypatch.setattr(Manual, "tick", broken)
    run_for(proc, 0.1)
    assert proc.robot.state == "fault" and proc.base.cmd == (0.0, 0.0)
    f = status(proc)["faults"][0]
    assert f["kind"] == "internal" and "ZeroDivisionError" in f["message"]
    monkeypatch.undo()
    assert send(proc, "RESET") == "ok reset" and proc.robot.state == "idle"


def test_a_silent_laser_stops_a_moving_robot(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    send(proc, "DRIVE V=0.2 W=0 T=10")
    run_for(proc, 0.2)
    proc.laser.fault = "unplugged"
    # the driver says it lost the laser: stopped in the next tick, not after the silence
    assert run_until(proc, lambda: proc.robot.state == "fault", max_s=0.05)
    assert proc.base.cmd == (0.0, 0.0)
    f = status(proc)["faults"][0]
    assert f["kind"] == "laser" and f["message"] == "laser lost while moving: unplugged"
    proc.laser.fault = None
    run_for(proc, 0.2)
    assert send(proc, "RESET") == "ok reset"


def test_a_laser_that_goes_quiet_without_a_fault_stops_the_robot_after_the_silence(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    send(proc, "DRIVE V=0.2 W=0 T=10")
    run_for(proc, 0.2)
    last = proc.laser.latest()
    proc.laser.latest = lambda: last          # the same old scan, and no fault said
    silent = proc.robot.ctx.config.process.laser_silent_s
    run_for(proc, silent - 0.15)
    assert proc.robot.state != "fault"
    assert run_until(proc, lambda: proc.robot.state == "fault", max_s=0.3)
    assert proc.base.cmd == (0.0, 0.0)
    f = status(proc)["faults"][0]
    assert f["kind"] == "laser" and f["message"].startswith("laser silent for ")


def test_a_lost_base_is_a_fault_that_clears_when_it_talks_again(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    proc.base.fault = "cable pulled"
    assert run_until(proc, lambda: proc.robot.state == "fault", max_s=1.0)
    assert send(proc, "RESET").startswith("!! RESET: base: no base feedback")
    proc.base.fault = None
    run_for(proc, 0.1)
    assert send(proc, "RESET") == "ok reset"


def test_boot_without_a_base_reports_a_fault_and_stays_up(tmp_path):
    proc = fake_process(tmp_path, fake_config(process={"boot_timeout_s": 0.5}))
    try:
        proc.base.fault = "no such port /dev/kobuki"
        assert run_until(proc, lambda: proc.robot.state == "fault", max_s=2.0)
        msg = status(proc)["faults"][0]
        assert msg["kind"] == "boot" and "base" in msg["message"]
        proc.base.fault = None
        run_for(proc, 0.1)
        assert send(proc, "RESET") == "ok reset" and proc.robot.state == "idle"
    finally:
        proc.close()


def test_a_damaged_store_is_a_fault_and_is_left_untouched(tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    bad = b"this is not a database" * 100
    (state / "tags.sqlite").write_bytes(bad)
    proc = fake_process(tmp_path)
    try:
        assert run_until(proc, lambda: proc.robot.state == "fault")
        f = status(proc)["faults"][0]
        assert f["kind"] == "store" and "tags.sqlite" in f["message"]
        assert send(proc, "TAGS").startswith("!! TAGS: the tag store is not open")
        assert (state / "tags.sqlite").read_bytes() == bad
        (state / "tags.sqlite").unlink()
        run_for(proc, 0.05)
        assert send(proc, "RESET") == "ok reset"
    finally:
        proc.close()


def test_buttons_map_to_events_with_a_sound(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    proc.base.buttons = {"B2"}                 # mapping_toggle
    run_for(proc, 0.2)
    proc.base.buttons = set()
    run_for(proc, 0.2)
    assert proc.robot.state == "teleop.mapping"
    proc.base.buttons = {"B0"}                 # stop
    run_for(proc, 0.2)
    proc.base.buttons = set()
    run_for(proc, 0.2)
    assert proc.robot.state == "fault"
    proc.base.buttons = {"B2"}                 # refused in fault: the error sound
    run_for(proc, 0.2)
    proc.base.buttons = set()
    run_for(proc, 0.2)
    assert proc.base.sounds[-1] == "error" and "button" in proc.base.sounds


def test_map_save_and_load_through_the_state_dir(proc):
    run_until(proc, lambda: proc.robot.state == "idle")
    assert send(proc, "MAP SAVE NAME=office").startswith("!! MAP SAVE: no map yet")
    assert send(proc, "MAP LOAD NAME=office").startswith("!! MAP LOAD: no map 'office'")
    assert send(proc, "MAP SAVE NAME=../etc").startswith("!! MAP SAVE: map name '../etc'")
    send(proc, "MAPPING START")
    run_for(proc, 1.0)
    send(proc, "MAPPING STOP")
    reply = send(proc, "MAP SAVE NAME=room")
    assert reply.startswith("ok "), reply
    assert (proc.state.maps / "room.yaml").exists() and (proc.state.maps / "room.pgm").exists()
    assert send(proc, "MAP LOAD NAME=room").startswith("ok ")
    assert status(proc)["maps"] == 1 and status(proc)["current_map"] == "room"


def test_stop_during_a_slow_planner_call_zeroes_the_motors_at_once(tmp_path, monkeypatch):
    """A deliberately slow synchronous call inside a tick; STOP arrives on the real pty and
    the reader thread zeroes the motors before the call returns."""
    proc = fake_process(tmp_path, time_source=WallTime())
    runner = threading.Thread(target=proc.serve, daemon=True)
    runner.start()
    try:
        assert wait_for(lambda: proc.robot.state == "idle")
        slow = threading.Event()

        def planner(self, now, inputs):
            slow.set()
            time.sleep(1.0)
            return None

        proc.reactor.post(lambda now: send(proc, "DRIVE V=0.2 W=0 T=10"))
        assert wait_for(lambda: proc.robot.state == "teleop.manual")
        assert wait_for(lambda: proc.base.cmd == (0.2, 0.0))
        monkeypatch.setattr(Manual, "tick", planner)
        assert slow.wait(2.0)
        t_sent = time.monotonic()
        import os
        fd = os.open(proc.state.tty, os.O_RDWR | os.O_NOCTTY)
        os.write(fd, b"STOP\n")
        assert wait_for(lambda: proc.base.cmd == (0.0, 0.0), 0.5)
        stopped = [t for t, v, w in proc.base.log if t >= t_sent and (v, w) == (0.0, 0.0)]
        busy_until = t_sent + 0.5
        assert stopped and stopped[0] < busy_until       # while the planner still ran
        monkeypatch.undo()
        assert wait_for(lambda: proc.robot.state == "fault", 3.0)
        os.close(fd)
    finally:
        proc.reactor.post(lambda now: proc.robot.fire("shutdown"))
        runner.join(5.0)
    assert not runner.is_alive()



def test_an_exception_while_entering_a_state_goes_to_fault(proc, monkeypatch):
    """A failing on_enter runs inside the machine's transition: on_exception catches it."""
    from behaviors.mapping import Mapping
    run_until(proc, lambda: proc.robot.state == "idle")

    def broken(self, now):
        raise RuntimeError("mapper would not start")

    monkeypatch.setattr(Mapping, "enter", broken)
    send(proc, "MAPPING START")
    run_for(proc, 0.1)
    assert proc.robot.state == "fault" and proc.base.cmd == (0.0, 0.0)
    f = status(proc)["faults"][0]
    assert f["kind"] == "internal" and "mapper would not start" in f["message"]
    assert proc.reactor.stats.errors == 0          # handled by the machine, not the loop


def test_a_failing_command_handler_still_replies_once_and_faults(proc, monkeypatch):
    run_until(proc, lambda: proc.robot.state == "idle")

    def broken(cmd):
        raise KeyError("a handler's bug")

    entry = proc.robot.dispatcher.commands["TAGS"]
    monkeypatch.setitem(proc.robot.dispatcher.commands, "TAGS",
                        type(entry)(broken, entry.usage, entry.help, entry.params))
    reply = send(proc, "TAGS")
    assert reply.startswith("!! internal error: KeyError") and "\n" not in reply
    assert proc.robot.state == "fault" and proc.base.cmd == (0.0, 0.0)


def test_a_low_battery_stops_exploring_refuses_explore_and_clears_when_charged(proc):
    from types import SimpleNamespace

    from behaviors.explore import Select
    from behaviors.probe import ProbeTarget
    lines = []
    proc.robot.listeners.append(lines.append)
    run_until(proc, lambda: proc.robot.state == "idle")
    pc = proc.cfg.process
    proc.base.battery_v = pc.battery_low_v - 0.5
    run_for(proc, pc.battery_low_s * 0.5)
    assert not status(proc)["battery_low"]              # a dip shorter than the hold
    run_for(proc, pc.battery_low_s * 0.6)
    st = status(proc)
    assert st["battery_low"] and any(x.startswith("// battery low:") for x in lines)
    reply = send(proc, "MAP LOAD NAME=none")             # (no map: EXPLORE says so first)
    proc.robot.ctx.current_map = object()
    reply = send(proc, "EXPLORE")
    assert reply.startswith("!! EXPLORE: the battery is low") and "charge it" in reply
    # exploring under way stops at the next selection, saying what was left
    emitted = []
    ctx = SimpleNamespace(extra={"explore_queue": [ProbeTarget("a", [(0, 0), (1, 0), (0, 1)])],
                                 "battery_low": 13.4}, emit=emitted.append)
    assert Select(ctx).tick(0.0, None) == "explored"
    assert "stopped for a low battery (13.40 V)" in emitted[0] and "a" in emitted[0]
    # charged: above the limit plus the hysteresis it clears
    proc.base.battery_v = pc.battery_low_v + pc.battery_hysteresis_v / 2
    run_for(proc, 0.5)
    assert status(proc)["battery_low"]
    proc.base.battery_v = pc.battery_low_v + pc.battery_hysteresis_v + 0.1
    run_for(proc, 0.5)
    assert not status(proc)["battery_low"]
    assert any(x.startswith("// battery charged again") for x in lines)

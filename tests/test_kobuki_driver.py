"""The Kobuki driver against the emulator over a real pseudo-terminal."""

import struct
import threading
import time

import pytest

from drivers.kobuki.driver import KobukiBase
from drivers.kobuki.emulator import KobukiEmulator
from drivers.sections import BaseSection


def wait_for(cond, timeout=4.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def opened(port: str) -> KobukiBase:
    base = KobukiBase(BaseSection(port=port))
    base.open()
    return base


@pytest.fixture
def rig(tmp_path):
    emu = KobukiEmulator(str(tmp_path / "kobuki")).start()
    base = opened(emu.path)
    assert wait_for(lambda: base.connected and base.latest() is not None)
    yield emu, base
    base.close()
    emu.stop()


def test_connect_versions_and_gains(rig):
    emu, base = rig
    assert wait_for(lambda: base.versions.get("udid") and base.gains)
    assert base.versions["hardware"] == "1.0.4" and base.versions["firmware"] == "1.2.0"
    assert base.versions["udid"] == "97713968-842422349-1361404194"
    assert base.gains == {"type": "factory", "p": 100.0, "i": 0.1, "d": 2.0}
    fb = base.latest()
    assert fb.battery_v == 15.7 and not fb.safety_stop


def test_drive_round_trip_odometry_and_watchdog(rig):
    emu, base = rig
    base.drive(0.2, 0.0)
    assert wait_for(lambda: emu.state.speed_mm_s == 200 and emu.state.radius_mm == 0)
    for _ in range(20):                         # keep commanding for about 0.4 s
        base.drive(0.2, 0.0)
        time.sleep(0.02)
    assert wait_for(lambda: base.latest().odometry.x > 0.03)
    # no more commands: the host side zeroes the velocity after 0.6 s
    assert wait_for(lambda: emu.state.speed_mm_s == 0)
    x = emu.state.x
    assert base.latest().odometry.x == pytest.approx(x, abs=0.02)
    base.drive(0.0, 1.0)
    assert wait_for(lambda: (emu.state.speed_mm_s, emu.state.radius_mm) == (115, 1))
    base.stop()
    assert wait_for(lambda: emu.state.speed_mm_s == 0)


def test_bumper_stops_the_base_until_a_new_command(rig):
    emu, base = rig
    base.drive(0.1, 0.0)
    assert wait_for(lambda: emu.state.speed_mm_s == 100)
    emu.state.bumper = 0x02
    assert wait_for(lambda: base.latest().safety_stop and emu.state.speed_mm_s == 0)
    assert base.latest().bumpers == {"centre"}
    # a command while it is still pressed (from a behaviour that has not seen it) stays
    # a stop
    mark = len(emu.state.commands)
    base.drive(0.1, 0.0)
    frames = base.counters["frames"]
    assert wait_for(lambda: base.counters["frames"] >= frames + 3)
    speeds = [struct.unpack("<hh", c[2:6])[0] for c in emu.state.commands[mark:]
              if c[0] == 0x01]
    assert speeds and set(speeds) == {0}, speeds
    emu.state.bumper = 0
    # the driver must have seen the bumper clear before the new command (a loaded machine
    # may deliver that feedback late)
    assert wait_for(lambda: not base.latest().bumpers)
    base.drive(-0.05, 0.0)                     # back off: a new command after it cleared
    assert wait_for(lambda: emu.state.speed_mm_s == -50)


@pytest.mark.parametrize("fault", ["garbage", "bad_checksum", "truncated"])
def test_corrupt_bytes_are_survived_and_counted(rig, fault):
    emu, base = rig
    before = base.counters["frames"]
    for _ in range(5):
        emu.inject(fault)
        time.sleep(0.03)
    assert wait_for(lambda: base.counters["frames"] > before + 10)
    assert base.connected
    key = "garbage" if fault != "bad_checksum" else "bad_checksums"
    assert base.counters[key] > 0 or base.counters["garbage"] > 0


def test_stall_is_reported_and_clears(rig):
    emu, base = rig
    emu.inject("stall")
    assert wait_for(lambda: base.fault is not None and "no feedback" in base.fault)
    emu.inject("resume")
    assert wait_for(lambda: base.fault is None)


def test_unplug_reports_and_reconnects(rig):
    emu, base = rig
    emu.inject("unplug")
    assert wait_for(lambda: base.fault is not None)
    assert not base.connected
    time.sleep(0.3)
    emu.inject("replug")
    assert wait_for(lambda: base.connected, timeout=6)
    n = base.counters["frames"]
    assert wait_for(lambda: base.counters["frames"] > n + 5)
    base.drive(0.1, 0.0)
    assert wait_for(lambda: emu.state.speed_mm_s == 100)


def test_close_sends_zero(tmp_path):
    emu = KobukiEmulator(str(tmp_path / "k")).start()
    base = opened(emu.path)
    assert wait_for(lambda: base.connected)
    base.drive(0.15, 0.0)
    assert wait_for(lambda: emu.state.speed_mm_s == 150)
    base.close()
    assert wait_for(lambda: emu.state.speed_mm_s == 0)
    base.close()                               # idempotent
    emu.stop()


def test_missing_port_is_a_fault_not_a_crash(tmp_path):
    base = opened(str(tmp_path / "nothing"))
    assert wait_for(lambda: base.fault and "cannot open" in base.fault)
    base.drive(0.1, 0.0)                       # no port: ignored, no exception
    assert base.latest() is None
    base.close()


def test_sounds_and_leds_go_out_with_the_next_frame(rig):
    emu, base = rig
    base.sound("button")
    base.led("led1", "green")
    assert wait_for(lambda: bytes.fromhex("04 01 03") in emu.state.commands
                    and bytes.fromhex("0C 02 F0 02") in emu.state.commands)
    base.led("led2", "red")                    # the register holds both: led1 stays green
    assert wait_for(lambda: bytes.fromhex("0C 02 F0 06") in emu.state.commands)
    with pytest.raises(ValueError, match="sound sequence 'beep'"):
        base.sound("beep")
    with pytest.raises(ValueError, match="led3"):
        base.led("led3", "green")


def test_commands_from_several_threads_go_out_as_whole_frames(rig):
    emu, base = rig

    def hammer():
        for _ in range(50):
            base.drive(0.2, 0.0)
            time.sleep(0.001)
    threads = [threading.Thread(target=hammer) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert wait_for(lambda: emu.state.speed_mm_s == 200)
    stopper = threading.Thread(target=base.stop)     # an emergency stop from a reader
    stopper.start()
    stopper.join()
    assert wait_for(lambda: emu.state.speed_mm_s == 0)
    assert emu.state.bad_frames == 0 and base.connected


@pytest.mark.parametrize("timeout_s", [None, 0.6])
def test_the_emulated_firmware_timeout_stops_the_wheels_after_command_silence(tmp_path,
                                                                              timeout_s):
    """Stepped by hand (20 ms of emulated time a step): with a command timeout the wheels
    stop the first period the last Base Control is ``timeout_s`` old, and a new command
    drives again; without one the last command is kept, however long the silence."""
    import os

    from drivers.kobuki import protocol as kp
    emu = KobukiEmulator(str(tmp_path / "k"), real_time=False, command_timeout_s=timeout_s)
    port = os.open(emu.path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(port, kp.frame(kp.base_control_raw(200, 0)))
        emu.step()
        assert emu.state.speed_mm_s == 200 and emu.state.last_command_ms == 0
        for _ in range(100):                                     # 2 s of silence
            emu.step()
            if emu.state.speed_mm_s == 0:
                break
        if timeout_s is None:
            assert emu.state.speed_mm_s == 200 and emu.state.timeout_stops == []
        else:
            assert emu.state.timeout_stops == [600]
            x = emu.state.x
            emu.step()
            assert emu.state.x == x                              # stopped means stopped
            os.write(port, kp.frame(kp.base_control_raw(100, 0)))
            emu.step()
            assert emu.state.speed_mm_s == 100 and emu.state.x > x
    finally:
        os.close(port)
        emu.stop()


def test_the_emulated_firmware_timeout_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="command_timeout_s must be > 0"):
        KobukiEmulator(str(tmp_path / "k"), command_timeout_s=0.0)

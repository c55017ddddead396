import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

RULES = Path(__file__).resolve().parent.parent / "systemd" / "99-robot-app.rules"


def rules():
    return [line for line in RULES.read_text().splitlines()
            if line.strip() and not line.startswith("#")]


def rule_for(link):
    (r,) = [line for line in rules() if f'SYMLINK+="{link}"' in line]
    return r


def test_udev_rules_give_the_documented_names_and_access():
    k = rule_for("kobuki")
    for part in ('ATTRS{idVendor}=="0403"', 'ATTRS{idProduct}=="6001"', 'ATTRS{serial}=="kobuki*"',
                 'ATTR{device/latency_timer}="1"', 'MODE="0660"', 'GROUP="dialout"'):
        assert part in k
    h = rule_for("hokuyo")
    assert 'ATTRS{idVendor}=="15d1"' in h and 'ATTRS{idProduct}=="0000"' in h
    assert 'GROUP="dialout"' in h and 'MODE="0660"' in h
    c = rule_for("robot-camera")
    assert 'SUBSYSTEM=="video4linux"' in c and 'TAG+="systemd"' in c and 'GROUP="video"' in c
    for line in rules():          # every assignment and match is well formed
        for item in line.split(", "):
            assert re.fullmatch(r'[A-Z_]+(\{[^}]+\})?(==|\+=|=)"[^"]*"', item), item


@pytest.mark.skipif(shutil.which("udevadm") is None, reason="udevadm is not installed here")
def test_udevadm_verify():
    p = subprocess.run(["udevadm", "verify", str(RULES)], capture_output=True, text=True)
    if "Unknown command" in p.stderr or "unknown" in p.stderr.lower():
        pytest.skip("this udevadm has no verify verb")
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("device", ["kobuki", "hokuyo"])
def test_emulate_prints_the_tty_to_connect_to(tmp_path, device):
    link = tmp_path / device
    proc = subprocess.Popen([sys.executable, "-m", "robot_app", "--log-level", "warning",
                             "emulate", device, "--link", str(link), "--seconds", "3"],
                            stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert f"linked at {link}" in line and "/dev/pts/" in line
    import serial
    port = serial.Serial(str(link), 115200, timeout=0.5)
    if device == "hokuyo":
        port.write(b"VV\n")
    time.sleep(0.2)
    data = port.read(400)
    port.close()
    assert (b"\xaa\x55" in data) if device == "kobuki" else data.startswith(b"VV\n00P\n")
    proc.wait(timeout=10)
    assert proc.returncode == 0


def _encoders(port, seconds: float) -> list[int]:
    """The left encoder of each feedback frame read from ``port`` for ``seconds``."""
    from drivers.kobuki import protocol as kp
    finder, seen = kp.PacketFinder(), []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for payload in finder.feed(port.read(400)):
            subs, _ = kp.decode_payload(payload)
            seen.append(subs["basic_sensor_data"]["left_encoder"])
    return seen


def test_emulate_kobuki_with_a_command_timeout_stops_the_wheels_on_silence(tmp_path):
    """One Base Control, then silence: the encoders of the streamed feedback count while
    the command is fresh and stand still once the firmware timeout has stopped the
    wheels."""
    from drivers.kobuki import protocol as kp
    link = tmp_path / "kobuki"
    proc = subprocess.Popen([sys.executable, "-m", "robot_app", "--log-level", "warning",
                             "emulate", "kobuki", "--link", str(link), "--seconds", "4",
                             "--command-timeout", "0.3"], stdout=subprocess.PIPE, text=True)
    assert "linked at" in proc.stdout.readline()
    import serial
    port = serial.Serial(str(link), 115200, timeout=0.05)
    port.write(kp.frame(kp.base_control_raw(300, 0)))
    moving = _encoders(port, 0.2)
    time.sleep(0.5)
    port.reset_input_buffer()
    still = _encoders(port, 0.3)
    port.close()
    proc.wait(timeout=10)
    assert moving[-1] != moving[0], moving
    assert len(still) >= 3 and len(set(still)) == 1, still
    bad = subprocess.run([sys.executable, "-m", "robot_app", "emulate", "kobuki",
                          "--seconds", "0.1", "--command-timeout", "0"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--command-timeout" in bad.stderr, bad.stderr

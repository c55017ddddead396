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

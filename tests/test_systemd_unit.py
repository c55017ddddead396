"""The service's deployment files: the unit's settings, systemd's own checks of it
(verify, security), the sysusers entry it relies on, and install.sh into a staging root.

The systemd-analyze tests skip without systemd-analyze (Debian's ``systemd`` package).
``verify`` checks that ExecStart's binary exists and is executable; /opt/robot-app/venv
is absent on a build machine, so it verifies a copy of the unit whose ExecStart names
this venv's robot-app (or this interpreter) with the same arguments; nothing else in the
copy differs.
"""

from __future__ import annotations

import configparser
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SYSTEMD = REPO / "systemd"
UNIT = SYSTEMD / "robot-app.service"
SYSUSERS = SYSTEMD / "robot-app.sysusers"
RULES = SYSTEMD / "99-robot-app.rules"
README = SYSTEMD / "README.md"
INSTALL = SYSTEMD / "install.sh"
INSTALLED_EXEC = "/opt/robot-app/venv/bin/robot-app"
# systemd-analyze security: its figure (0.0-10.0) must not exceed this
MAX_EXPOSURE = 3.5

ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(
    ANALYZE is None, reason="systemd-analyze not on PATH (Debian package 'systemd')")


class _RepeatedKeys(dict):
    """configparser's option dict, keeping a repeated key's values: while reading it
    stores each value as a list of lines, which this extends instead of replacing; the
    parser then joins them with newlines."""

    def __setitem__(self, key, value):
        if key in self and isinstance(value, list):
            super().__getitem__(key).extend(value)
        else:
            super().__setitem__(key, value)


def _unit() -> configparser.ConfigParser:
    """The unit as INI; repeated keys (DeviceAllow=, ...) keep every value, in order."""
    parser = configparser.RawConfigParser(strict=False, dict_type=_RepeatedKeys,
                                          empty_lines_in_values=False,
                                          comment_prefixes=("#", ";"))
    parser.optionxform = str  # systemd keys are case-sensitive
    parser.read_string(UNIT.read_text())
    return parser


def _values(section: str, key: str) -> list[str]:
    raw = _unit()[section].get(key)
    if raw is None:
        return []
    return raw.splitlines() or [""]  # "Key=" (empty: resets the setting) is one value


def _value(section: str, key: str) -> str:
    vals = _values(section, key)
    assert vals, f"[{section}] {key}= missing from {UNIT.name}"
    return vals[-1]


# --- (a) the unit's settings ----------------------------------------------------------

def test_unit_sections_and_service_type() -> None:
    u = _unit()
    assert set(u.sections()) == {"Unit", "Service", "Install"}
    assert _value("Service", "Type") == "notify"
    assert _value("Service", "NotifyAccess") == "main"
    assert _value("Install", "WantedBy") == "multi-user.target"


def test_unit_runs_the_installed_program() -> None:
    assert _value("Service", "ExecStart").split() == [
        INSTALLED_EXEC, "--config", "/etc/robot-app/robot.toml", "run"]


def test_unit_restart_policy() -> None:
    assert _value("Service", "WatchdogSec") == "10"
    assert _value("Service", "Restart") == "on-failure"
    assert _value("Service", "RestartSec") == "2"
    assert _value("Service", "RestartPreventExitStatus").split() == ["78"]
    # a stop gives up on probe recordings still being written before systemd kills it
    from robot_app.process.run import RECORDING_STOP_WAIT_S
    assert RECORDING_STOP_WAIT_S + 2.0 <= float(_value("Service", "TimeoutStopSec"))
    assert int(_value("Unit", "StartLimitIntervalSec")) > 0
    assert int(_value("Unit", "StartLimitBurst")) > 0


def test_unit_identity_and_directories() -> None:
    assert _value("Service", "User") == "robot-app"
    assert _value("Service", "Group") == "robot-app"
    assert _value("Service", "SupplementaryGroups").split() == ["dialout", "video"]
    assert _value("Service", "StateDirectory") == "robot-app"
    assert "PYTHONUNBUFFERED=1" in _values("Service", "Environment")
    assert _value("Service", "UMask") == "0077"


def test_unit_hardening() -> None:
    expected = {
        "ProtectSystem": "strict", "ProtectHome": "yes", "PrivateTmp": "yes",
        "NoNewPrivileges": "yes", "DevicePolicy": "closed", "CapabilityBoundingSet": "",
        "AmbientCapabilities": "", "RestrictAddressFamilies": "AF_UNIX",
        "SystemCallArchitectures": "native", "ProtectKernelTunables": "yes",
        "ProtectKernelModules": "yes", "ProtectKernelLogs": "yes",
        "ProtectControlGroups": "yes", "ProtectClock": "yes", "ProtectHostname": "yes",
        "ProtectProc": "invisible", "ProcSubset": "pid", "LockPersonality": "yes",
        "RestrictRealtime": "yes", "RestrictSUIDSGID": "yes", "RestrictNamespaces": "yes",
        "PrivateNetwork": "yes", "MemoryDenyWriteExecute": "yes", "RemoveIPC": "yes",
        "KeyringMode": "private", "IPAddressDeny": "any", "SystemCallErrorNumber": "EPERM",
    }
    got = {key: _value("Service", key) for key in expected}
    assert got == expected
    assert _values("Service", "SystemCallFilter")[0] == "@system-service"
    # PrivateDevices= would hide the robot's devices; PrivateUsers= is off on purpose
    assert not _values("Service", "PrivateDevices")
    assert not _values("Service", "PrivateUsers")


def test_unit_device_allow_list() -> None:
    assert _values("Service", "DeviceAllow") == [
        "char-ttyUSB rw", "char-ttyACM rw", "char-video4linux rw",
        "/dev/ptmx rw", "char-pts rw"]


def test_udev_rules_groups_are_the_units_groups() -> None:
    rule_groups = set(re.findall(r'GROUP="([^"]+)"', RULES.read_text()))
    assert rule_groups <= set(_value("Service", "SupplementaryGroups").split())


# --- (e) the sysusers entry -----------------------------------------------------------

def _sysusers_lines() -> list[list[str]]:
    lines = []
    for line in SYSUSERS.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            # the GECOS field is quoted; shlex-like splitting is enough here
            lines.append(re.findall(r'"[^"]*"|\S+', line))
    return lines


def test_sysusers_declares_the_unit_user_and_groups() -> None:
    lines = _sysusers_lines()
    user = _value("Service", "User")
    users = [f[1] for f in lines if f[0] == "u"]
    assert users == [user]
    groups = {f[2] for f in lines if f[0] == "m" and f[1] == user}
    assert groups == set(_value("Service", "SupplementaryGroups").split())
    # "u name -" makes the group of the same name, which the unit's Group= names
    assert _value("Service", "Group") == user
    assert {f[0] for f in lines} <= {"u", "m"}


@pytest.mark.skipif(shutil.which("systemd-sysusers") is None,
                    reason="systemd-sysusers not on PATH (Debian package 'systemd')")
def test_sysusers_file_applies_to_an_empty_root(tmp_path: Path) -> None:
    (tmp_path / "etc").mkdir()
    r = subprocess.run(["systemd-sysusers", f"--root={tmp_path}", str(SYSUSERS)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    passwd = (tmp_path / "etc/passwd").read_text().splitlines()
    group = (tmp_path / "etc/group").read_text().splitlines()
    user = _value("Service", "User")
    assert any(line.startswith(f"{user}:") for line in passwd)
    for g in _value("Service", "SupplementaryGroups").split():
        members = next(line for line in group if line.startswith(f"{g}:")).split(":")[3]
        assert user in members.split(","), (g, members)


# --- (b) systemd-analyze verify -------------------------------------------------------

def _runnable_copy(tmp_path: Path) -> Path:
    """The unit with ExecStart's binary swapped for one that exists here."""
    exe = Path(sys.prefix) / "bin" / "robot-app"
    exe = exe if os.access(exe, os.X_OK) else Path(sys.executable)
    text = UNIT.read_text()
    assert f"ExecStart={INSTALLED_EXEC} " in text
    out = tmp_path / "unit" / UNIT.name  # the file name is the unit name: keep it
    out.parent.mkdir()
    out.write_text(text.replace(f"ExecStart={INSTALLED_EXEC} ", f"ExecStart={exe} "))
    return out


def _analyze(*args: str) -> subprocess.CompletedProcess[str]:
    assert ANALYZE is not None
    return subprocess.run([ANALYZE, *args], capture_output=True, text=True, timeout=120)


@needs_analyze
def test_systemd_analyze_verify_passes_without_warnings(tmp_path: Path) -> None:
    unit = _runnable_copy(tmp_path)
    r = _analyze("verify", "--recursive-errors=no", "--man=no", str(unit))
    # verify prints warnings (unknown keys, bad values) and may still exit 0; any line
    # about our unit is a failure
    ours = [line for line in (r.stdout + r.stderr).splitlines() if UNIT.name in line]
    assert r.returncode == 0 and not ours, r.stdout + r.stderr


@needs_analyze
def test_systemd_analyze_verify_catches_a_bad_key(tmp_path: Path) -> None:
    """The check above can fail: a misspelt key is reported."""
    unit = _runnable_copy(tmp_path)
    unit.write_text(unit.read_text().replace("WatchdogSec=", "WatchDogSec="))
    r = _analyze("verify", "--recursive-errors=no", "--man=no", str(unit))
    assert any("WatchDogSec" in line for line in (r.stdout + r.stderr).splitlines())


# --- (c) systemd-analyze security -----------------------------------------------------

_FIGURE = re.compile(r"Overall exposure level for \S+: (\d+\.\d)")


def _readme_figure() -> float:
    found = re.findall(r"Overall exposure level[^0-9\n]*(\d+\.\d)", README.read_text())
    assert len(found) == 1, f"{README} must state 'Overall exposure level ... N.N' once"
    return float(found[0])


@needs_analyze
def test_security_exposure_is_low_and_documented() -> None:
    # --threshold takes the internal 0-100 scale (tenths of the printed figure); systemd
    # 252 rejects "3.5" ("Failed to parse threshold")
    r = _analyze("security", "--offline=yes", f"--threshold={round(MAX_EXPOSURE * 10)}",
                 "--no-pager", str(UNIT))
    m = _FIGURE.search(r.stdout)
    assert m, r.stdout + r.stderr
    figure = float(m.group(1))
    assert r.returncode == 0, f"exposure {figure} > {MAX_EXPOSURE}\n{r.stdout}{r.stderr}"
    assert figure <= MAX_EXPOSURE
    assert figure == _readme_figure(), (
        f"systemd/README.md says {_readme_figure()}, systemd-analyze says {figure}")


@needs_analyze
def test_security_threshold_can_fail() -> None:
    """The gate above can fail: a threshold below the figure exits non-zero."""
    assert _analyze("security", "--offline=yes", "--threshold=0", "--no-pager",
                    str(UNIT)).returncode != 0


# --- (d) install.sh into a staging root -----------------------------------------------

def _install(destdir: Path, *args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["sh", str(INSTALL), "--no-venv", *args],
                          env={**os.environ, "DESTDIR": str(destdir), **env},
                          capture_output=True, text=True, timeout=60)


def test_install_puts_every_file_in_place(tmp_path: Path) -> None:
    r = _install(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    expected = {
        "etc/robot-app/robot.toml": REPO / "config" / "robot.toml",
        "etc/systemd/system/robot-app.service": UNIT,
        "etc/udev/rules.d/99-robot-app.rules": RULES,
        "usr/lib/sysusers.d/robot-app.conf": SYSUSERS,
    }
    for rel, source in expected.items():
        assert (tmp_path / rel).read_bytes() == source.read_bytes(), rel
        assert (tmp_path / rel).stat().st_mode & 0o777 == 0o644, rel
    files = {str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file()}
    assert files == set(expected)  # no venv with --no-venv, no leftovers
    assert "nothing activated" in r.stdout


def test_install_keeps_an_existing_config(tmp_path: Path) -> None:
    conf = tmp_path / "etc/robot-app/robot.toml"
    conf.parent.mkdir(parents=True)
    conf.write_text("# the operator's own\n")
    for _ in range(2):
        r = _install(tmp_path)
        assert r.returncode == 0, r.stdout + r.stderr
        assert conf.read_text() == "# the operator's own\n"
    assert (tmp_path / "etc/systemd/system/robot-app.service").exists()


def test_install_points_the_unit_at_prefix(tmp_path: Path) -> None:
    r = _install(tmp_path, PREFIX="/srv/robot/")
    assert r.returncode == 0, r.stdout + r.stderr
    text = (tmp_path / "etc/systemd/system/robot-app.service").read_text()
    assert "ExecStart=/srv/robot/venv/bin/robot-app --config" in text
    assert "/opt/robot-app" not in text


@pytest.mark.parametrize("prefix", ["relative/dir", "/", "/a|b"])
def test_install_rejects_a_bad_prefix(tmp_path: Path, prefix: str) -> None:
    r = _install(tmp_path, PREFIX=prefix)
    assert r.returncode == 2 and "PREFIX" in r.stderr
    assert not any(tmp_path.iterdir())


def test_install_rejects_unknown_arguments(tmp_path: Path) -> None:
    r = _install(tmp_path, "--frobnicate")
    assert r.returncode == 2 and "--frobnicate" in r.stderr

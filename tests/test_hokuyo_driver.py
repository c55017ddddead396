"""The Hokuyo driver against the SCIP 2.0 emulator over a real pseudo-terminal."""

import math
import time

import numpy as np
import pytest

from drivers.hokuyo.driver import HokuyoLaser, LaserError
from drivers.hokuyo.emulator import STEPS, HokuyoEmulator
from drivers.sections import LaserSection
from tests.test_kobuki_driver import wait_for


def profile():
    p = 1000 + 5 * np.arange(STEPS)
    p[100] = 7                                   # an error code (< 20 mm)
    return p


@pytest.fixture
def emu(tmp_path):
    e = HokuyoEmulator(str(tmp_path / "hokuyo"), profile()).start()
    yield e
    e.stop()


def test_connect_sequence_and_single_scan(emu):
    las = HokuyoLaser(LaserSection(port=emu.path))
    las.connect()
    assert emu.commands[:5] == ["SCIP2.0", "VV", "PP", "II", "BM"]
    assert las.info["PROT"] == "SCIP 2.0" and las.info["LASR"] == "OFF"
    assert (las.spec.amin, las.spec.amax, las.spec.afrt, las.spec.ares) == (44, 725, 384, 1024)
    s = las.scan()
    assert len(s.ranges_m) == 682 and s.angles_rad[0] == pytest.approx(
        (44 - 384) * 2 * math.pi / 1024)
    assert s.ranges_m[0] == pytest.approx((1000 + 5 * 44) / 1000)
    assert not s.valid[100 - 44] and math.isnan(s.ranges_m[100 - 44])
    assert s.valid.sum() == 681
    las.close()


def test_streamed_scans_and_recovery_from_corrupt_lines(emu):
    las = HokuyoLaser(LaserSection(port=emu.path)).stream()
    first = las.scan(timeout=3)
    second = las.scan(timeout=3)
    assert second.stamp_s > first.stamp_s
    assert np.allclose(second.ranges_m[:50], (1000 + 5 * np.arange(44, 94)) / 1000)
    for fault in ("bad_check", "garbage", "truncated"):
        emu.inject(fault)
        time.sleep(0.15)
    n = las.counters["scans"]
    assert wait_for(lambda: las.counters["scans"] > n + 3)
    assert las.counters["corrupt"] >= 1
    las.close()


def test_stalled_stream_is_reset_and_resumed(emu):
    las = HokuyoLaser(LaserSection(port=emu.path)).stream()
    las.scan(timeout=3)
    emu.inject("stall")
    assert wait_for(lambda: las.counters["resets"] >= 1)
    emu.inject("resume")
    n = las.counters["scans"]
    assert wait_for(lambda: las.counters["scans"] > n + 2)
    assert "RS" in emu.commands
    las.close()


def test_unplug_is_a_fault_then_reconnects(emu):
    las = HokuyoLaser(LaserSection(port=emu.path)).stream()
    las.scan(timeout=3)
    emu.inject("unplug")
    assert wait_for(lambda: las.fault is not None)
    with pytest.raises(LaserError):
        las.scan(timeout=0.3)
    emu.inject("replug")
    assert wait_for(lambda: las.fault is None and las.counters["reconnects"] >= 2, timeout=6)
    assert len(las.scan(timeout=3).ranges_m) == 682
    las.close()


def test_error_status_is_a_clear_error(emu):
    las = HokuyoLaser(LaserSection(port=emu.path, first_step=700, last_step=600))
    las.connect()
    with pytest.raises(LaserError, match="status 05"):
        las.scan()
    las.close()


def test_missing_port(tmp_path):
    las = HokuyoLaser(LaserSection(port=str(tmp_path / "none")))
    with pytest.raises(LaserError, match="cannot open"):
        las.connect()

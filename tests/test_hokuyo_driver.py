"""The Hokuyo driver against the SCIP 2.0 emulator over a real pseudo-terminal."""

import math
import time

import numpy as np
import pytest

from drivers.hokuyo.driver import HokuyoLaser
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


def opened(port: str, **section) -> HokuyoLaser:
    las = HokuyoLaser(LaserSection(port=port, **section))
    las.open()
    return las


def next_scan(las: HokuyoLaser, after=None, timeout: float = 3.0):
    """The first scan newer than ``after``, polled as an event loop would."""
    assert wait_for(lambda: las.latest() is not None and las.latest() is not after, timeout)
    return las.latest()


def test_connect_sequence_and_streamed_scan(emu):
    las = opened(emu.path)
    s = next_scan(las)
    assert emu.commands[:5] == ["SCIP2.0", "VV", "PP", "II", "BM"]
    assert emu.commands[5] == "MD0044072501000"
    assert las.info["PROT"] == "SCIP 2.0" and las.info["LASR"] == "OFF"
    assert (las.spec.amin, las.spec.amax, las.spec.afrt, las.spec.ares) == (44, 725, 384, 1024)
    assert len(s.ranges_m) == 682 and s.angles_rad[0] == pytest.approx(
        (44 - 384) * 2 * math.pi / 1024)
    assert s.ranges_m[0] == pytest.approx((1000 + 5 * 44) / 1000)
    assert not s.valid[100 - 44] and math.isnan(s.ranges_m[100 - 44])
    assert s.valid.sum() == 681
    assert las.fault is None
    las.close()
    las.close()                                  # idempotent


def test_latest_never_blocks(emu):
    las = opened(emu.path)
    t0 = time.monotonic()
    for _ in range(1000):
        las.latest()
    assert time.monotonic() - t0 < 0.1
    las.close()


def test_streamed_scans_and_recovery_from_corrupt_lines(emu):
    las = opened(emu.path)
    first = next_scan(las)
    second = next_scan(las, first)
    assert second.stamp_s > first.stamp_s and second.t_s > first.t_s
    assert np.allclose(second.ranges_m[:50], (1000 + 5 * np.arange(44, 94)) / 1000)
    for fault in ("bad_check", "garbage", "truncated"):
        emu.inject(fault)
        time.sleep(0.15)
    n = las.counters["scans"]
    assert wait_for(lambda: las.counters["scans"] > n + 3)
    assert las.counters["corrupt"] >= 1
    las.close()


def test_stalled_stream_is_reset_and_resumed(emu):
    las = opened(emu.path)
    next_scan(las)
    emu.inject("stall")
    assert wait_for(lambda: las.counters["resets"] >= 1)
    assert "stalled" in las.fault
    emu.inject("resume")
    n = las.counters["scans"]
    assert wait_for(lambda: las.counters["scans"] > n + 2)
    assert "RS" in emu.commands and las.fault is None
    las.close()


def test_unplug_is_a_fault_then_reconnects(emu):
    las = opened(emu.path)
    next_scan(las)
    emu.inject("unplug")
    assert wait_for(lambda: las.fault is not None)
    stale = las.latest()
    time.sleep(0.3)
    assert las.latest() is stale                 # nothing new while unplugged, no raise
    emu.inject("replug")
    assert wait_for(lambda: las.fault is None and las.counters["reconnects"] >= 2, timeout=6)
    assert len(next_scan(las, las.latest()).ranges_m) == 682
    las.close()


def test_error_status_is_a_clear_fault(emu):
    las = opened(emu.path, first_step=700, last_step=600)
    assert wait_for(lambda: las.fault is not None and "status 05" in las.fault)
    assert "MD failed" in las.fault and las.latest() is None
    las.close()


def test_missing_port_is_a_fault_not_an_exception(tmp_path):
    las = opened(str(tmp_path / "none"))
    assert wait_for(lambda: las.fault is not None and "cannot open" in las.fault)
    assert las.latest() is None
    las.close()

"""The soak's figures from its samples: RSS growth from the first and last 10 minutes'
medians (robust to a cycle's swing), the fitted slope, fds, and p99 first against last."""

import numpy as np
import pytest

from robot_app.reliability.soak import SoakReport


def _report(rss_of_t, seed=0) -> dict:
    rng = np.random.default_rng(seed)
    rep = SoakReport(simulated_s=7200.0, cycles=36, first_cycle_s=200.0)
    rep.samples.append((30.0, 400.0, 9, 30.0))            # warm-up: left out
    for k in range(1, 241):
        t = 30.0 * k
        rep.samples.append((t, rss_of_t(t) + rng.uniform(-25, 25), 14, 1.0 + t / 1800.0))
    return rep.summary()


def test_a_steady_process_swinging_by_tens_of_mb_shows_no_growth():
    for seed in range(5):
        s = _report(lambda t: 700.0, seed)
        assert abs(s["rss_growth_mb"]) < 10 and abs(s["rss_slope_mb_per_h"]) < 5, s
    assert s["fds_start"] == s["fds_end"] == 14


def test_a_leak_of_20_mb_an_hour_is_seen_in_both_figures():
    s = _report(lambda t: 700.0 + 20.0 * t / 3600.0)
    assert 25 < s["rss_growth_mb"] < 50 and 12 < s["rss_slope_mb_per_h"] < 28


def test_p99_compares_the_first_ten_minutes_with_the_last():
    s = _report(lambda t: 700.0)
    assert s["loop_p99_ms_first_10min"] < 1.3 and s["loop_p99_ms_last_10min"] > 4.0


def test_the_settled_rss_growth_is_fitted_over_the_cycles_after_the_warm_up():
    rep = SoakReport(simulated_s=7200.0, cycles=36, first_cycle_s=200.0)
    rep.settled = [(200.0, 650.0)] + [(200.0 + 200.0 * k, 700.0 + 0.5 * k) for k in range(1, 36)]
    s = rep.summary()
    # 0.5 MB a cycle over the 34 cycles after the warm-up, which the fit leaves out
    assert s["settled_rss_growth_mb"] == pytest.approx(17.0, abs=0.05)
    assert s["settled_rss_growth_se_mb"] == pytest.approx(0.0, abs=0.05)
    # a steady process scattering by +-20 MB from cycle to cycle reads no growth
    rng = np.random.default_rng(3)
    rep.settled = [(200.0 * k, 400.0 + rng.uniform(-20, 20)) for k in range(1, 37)]
    s = rep.summary()
    assert abs(s["settled_rss_growth_mb"]) < 2.5 * s["settled_rss_growth_se_mb"] < 25.0
    assert len(s["settled_rss_mb"]) == 36
    rep.settled = rep.settled[:4]                     # too few cycles to say
    assert rep.summary()["settled_rss_growth_mb"] is None


def test_settling_hands_freed_memory_back():
    """Half of 240 MB of small blocks freed, scattered through the heap: the allocator
    keeps the pages until it is told to give them back; settling does."""
    import sys

    import pytest

    from robot_app.reliability.soak import rss_mb, settled_rss_mb
    if not sys.platform.startswith("linux"):
        pytest.skip("malloc_trim is glibc's")
    blocks = [bytearray(8192) for _ in range(30_000)]
    del blocks[::2]
    before = rss_mb()
    assert before - settled_rss_mb() > 20.0

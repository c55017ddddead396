"""The soak's figures from its samples: RSS growth from the first and last 10 minutes'
medians (robust to a cycle's swing), the fitted slope, fds, and p99 first against last."""

import numpy as np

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

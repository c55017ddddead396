"""Accuracy on rendered frames, like the paper's Fig. 7.

Objects: a large plate, cylinders of 4 and 12 cm diameter, a 4 cm plate, a box corner,
pressed at 0.5 N to 7 N (the corner to 3 N: beyond, a 90-degree corner densifies the
rod), three frames each, camera noise giving about 70 um of static point noise.
"""

from collections import defaultdict

import numpy as np
import pytest

from tests.foam_study import kind_ok, study
from tests.sensor_helpers import NOISE, RADIUS, idle_frame, tracker


def test_static_point_noise_is_about_70_um():
    tr = tracker()
    d = np.array([tr.track(idle_frame(seed)).delta_m for seed in range(20, 28)])
    noise = d.std(axis=0, ddof=1).mean()
    assert 50e-6 < noise < 90e-6, noise
    assert NOISE["noise_sigma"] > 0


def test_force_rms_error_over_the_range():
    trials = study()
    assert all(t.measured_n is not None and not t.saturated for t in trials)
    err = np.array([t.measured_n - t.truth_n for t in trials])
    assert np.sqrt(np.mean(err ** 2)) <= 0.15
    assert np.abs(err).max() < 0.4


def test_standard_deviation_of_repeated_frames():
    groups = defaultdict(list)
    for t in study():
        groups[t.kind, t.force_n].append(t.measured_n)
    pooled = np.sqrt(np.mean([np.var(v, ddof=1) for v in groups.values()]))
    assert pooled <= 0.075


def test_primitive_kinds():
    trials = study()
    rate = np.mean([kind_ok(t) for t in trials])
    assert rate >= 0.95, rate
    strong = [t for t in trials if t.force_n >= 3.0]
    assert np.mean([kind_ok(t) for t in strong]) >= 0.95


@pytest.mark.parametrize("kind", sorted(RADIUS))
def test_circle_radius_within_10_percent_from_1_5_n(kind):
    circles = [t for t in study() if t.kind == kind and kind_ok(t) and t.force_n >= 1.5]
    assert len(circles) >= 11
    for t in circles:
        assert t.primitive.params["radius_m"] == pytest.approx(RADIUS[kind], rel=0.10)
        assert t.primitive.params["radius_uncertain"] is False


def test_below_1_5_n_a_radius_far_off_says_it_is_uncertain():
    """At 0.5 N the contact arc spans a few snake points and their noise alone moves the
    radius by 10-20 % (bench/radius_bound.py); each circle carries its standard error,
    and one more than 25 % off is flagged ``radius_uncertain``."""
    light = [t for t in study() if t.kind in RADIUS and kind_ok(t) and t.force_n < 1.5]
    assert len(light) >= 4
    for t in light:
        p = t.primitive.params
        assert 0 < p["radius_se_m"] < p["radius_m"]
        if abs(p["radius_m"] / RADIUS[t.kind] - 1) > 0.25:
            assert p["radius_uncertain"] is True


def test_the_zero_is_refined_by_idle_frames_only():
    from tests.sensor_helpers import frame
    tr = tracker()
    before = tr.width_idle_m.copy()
    for seed in (40, 41, 42):
        assert tr.track(idle_frame(seed)).contacts == []
    assert tr.zero_count == 4 and not np.allclose(tr.width_idle_m, before)
    kept = tr.width_idle_m.copy()
    img, _ = frame("cylinder_12cm", 3.0, 43)
    assert tr.track(img).contacts
    assert tr.zero_count == 4 and np.array_equal(tr.width_idle_m, kept)


def test_a_shallow_push_along_the_whole_rod_is_not_taken_for_idle():
    """A face wider than the rod at 0.3 N deforms every point by less than their noise
    and may show no contact region; its mean shift still says it is no idle frame, and
    the zero is left alone."""
    from tests.sensor_helpers import frame
    tr = tracker()
    kept, count = tr.width_idle_m.copy(), tr.zero_count
    img, truth = frame("large_plate", 0.3, 44)
    m = tr.track(img)
    assert m.contacts == []             # below the regions' noise floor ...
    assert tr.zero_count == count and np.array_equal(tr.width_idle_m, kept)
    # ... yet measured: the mean deformation is the true one
    assert abs(m.delta_m.mean() - truth.delta_at(m.s_m).mean()) < 3e-5

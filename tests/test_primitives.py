"""Primitives: Pratt's reference results, kinds on clean synthetic contours, Eqn. 4."""

import math

import numpy as np
import pytest

from robot_app.perception.primitives import best_primitive, pratt_circle, score


def test_pratt_reference_results():
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    cx, cy, r = pratt_circle(np.c_[1 + 3 * np.cos(a), 2 + 3 * np.sin(a)])
    assert (cx, cy, r) == pytest.approx((1, 2, 3), abs=1e-12)
    pts = np.array([(1, 7), (2, 6), (5, 8), (7, 7), (9, 5), (3, 7)], float)
    assert pratt_circle(pts) == pytest.approx(
        (4.615481516846648, 2.807354397193365, 4.911301596887329), rel=1e-12)


def test_score_is_eqn4():
    d = np.array([0.0, 1e-4, 2e-4, 9e-4])
    sigma = 2.5e-4
    expect = math.exp(-np.sum(d ** 2) / (2 * sigma ** 2 * 5)) * 3 / 5
    assert score(d, 5, sigma) == pytest.approx(expect)


def contour(x_of_s):
    s = np.arange(-0.06, 0.0601, 0.003)
    x = x_of_s(s)
    delta = 0.02 - x
    return np.c_[x, s], delta, np.tile([1.0, 0.0], (len(s), 1))


def test_kinds_on_clean_contours():
    line = contour(lambda s: np.full_like(s, 0.016))
    assert best_primitive(*line).kind == "line"
    r = 0.03
    circ = contour(lambda s: 0.012 + r - np.sqrt(np.maximum(r * r - s * s, 0)) + 0 * s)
    keep = np.abs(circ[0][:, 1]) < 0.02
    p = best_primitive(circ[0][keep], circ[1][keep], circ[2][keep])
    assert p.kind == "circle" and p.params["radius_m"] == pytest.approx(r, rel=0.01)
    corner = contour(lambda s: 0.008 + np.abs(s))
    assert best_primitive(*corner).kind == "corner"
    seg = contour(lambda s: np.where(np.abs(s) < 0.02, 0.012,
                                     0.012 + 0.5 * (np.abs(s) - 0.02) ** 1.0))
    assert best_primitive(*seg).kind == "segment"


def test_nothing_when_no_model_explains_the_points():
    rng = np.random.default_rng(3)
    s = np.arange(-0.03, 0.03, 0.003)
    pts = np.c_[0.012 + rng.uniform(-0.004, 0.004, len(s)), s]
    assert best_primitive(pts, 0.02 - pts[:, 0], np.tile([1.0, 0], (len(s), 1))) is None


def test_the_radius_carries_its_standard_error_and_a_short_arc_is_flagged():
    """The same 7 cm circle pressed deep (a long arc: a sure radius) and barely (an arc
    of a few points: the radius trades against the centre): the standard error is what
    the scatter of many noisy repeats shows, and only the short arc is flagged."""
    from robot_app.perception.primitives import radius_standard_error
    r, rng = 0.035, np.random.default_rng(8)
    for half_m, uncertain in ((0.02, False), (0.006, True)):
        s = np.arange(-half_m, half_m + 1e-9, 0.003)
        true = np.c_[0.012 + r - np.sqrt(r * r - s * s), s]
        fits, ses = [], []
        for _ in range(200):
            pts = true + rng.normal(0.0, 7e-5, true.shape) * [1, 0]
            cx, cy, rr = pratt_circle(pts)
            fits.append(rr)
            ses.append(radius_standard_error(pts, cx, cy, rr))
        assert np.median(ses) == pytest.approx(np.std(fits), rel=0.35), (half_m, np.std(fits))
        flags = []
        for _ in range(30):
            p = best_primitive(true + rng.normal(0.0, 7e-5, true.shape) * [1, 0],
                               0.02 - true[:, 0], np.tile([1.0, 0.0], (len(s), 1)))
            if p is not None and p.kind == "circle":    # a short arc may read as a line
                flags.append(p.params["radius_uncertain"])
                assert p.to_json()["params"]["radius_uncertain"] is flags[-1]
        assert flags and all(f is uncertain for f in flags), (half_m, flags)

"""The perception steps done once per probe or per fresh set of features (the rod's start
on the idle frame, the object's corners and their noise floor) are fast ways of computing
the same thing as the plain way: each is checked here against the plain way, written out."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_app.perception import scene_tracking
from robot_app.perception.snake import (
    FoamTracker,
    SnakeParams,
    _least_per_row,
    _median_smooth,
    _row_cumsum,
)
from sim.foam_camera import Scene, render
from tests.sensor_helpers import NOISE, camera, foam


def _walk_point_by_point(tr: FoamTracker, idle: np.ndarray) -> np.ndarray:
    """The inner snake's start as SPEC section 3 says it: the middle point searched
    widely, each next one searched afresh on the image near where its neighbour snapped."""
    k, mid = len(tr.s), len(tr.s) // 2
    r, near = tr.p.inner_search_px, tr.p.inner_track_px
    off = np.zeros(k)
    off[mid] = tr._edge_search(idle, tr.inner_model_px[mid:mid + 1], -r, r)[0][0]
    for order in (range(mid + 1, k), range(mid - 1, -1, -1)):
        prev = mid
        for i in order:
            o = tr.inner_model_px[i:i + 1] + off[prev] * tr.out_dir[i:i + 1]
            off[i] = off[prev] + tr._edge_search(idle, o, -near, near)[0][0]
            prev = i
    return _median_smooth(off, 5)


def _turned_camera(theta_rad: float):
    """The shipped camera with the rod turned in its plane: the rod's image leaves the
    model more and more towards its ends."""
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    cam = camera()
    return dataclasses.replace(cam, R=cam.R @ rz)


@pytest.mark.parametrize("theta_rad", [0.0, 0.04])
def test_the_inner_snake_starts_where_a_point_by_point_walk_puts_it(theta_rad):
    params = SnakeParams(inner_search_px=8.0)
    idle = render(_turned_camera(theta_rad), foam(), Scene(seed=3, **NOISE))[0]
    tr = FoamTracker(camera(), foam(), params)
    tr.frame_size = (idle.shape[1], idle.shape[0])
    got = tr._snap_inner(idle)
    want = _walk_point_by_point(tr, idle)
    # the two sample the image at points a fraction of a pixel apart
    assert np.abs(got - want).max() < 0.15
    band = params.inner_search_px + 2 * params.inner_track_px
    if theta_rad:
        # the rod's ends lie beyond the band sampled at once: the walk went on there
        assert np.abs(got).max() > band + 2


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(3, 70), st.integers(3, 70),
       st.floats(0.0, 1.0), st.booleans())
def test_the_noise_floor_is_the_median_of_the_filter_response(seed, h, w, share, smooth):
    rng = np.random.default_rng(seed)
    gray = (rng.normal(128, 20, (h, w)).clip(0, 255) if smooth
            else rng.integers(0, 256, (h, w))).astype(np.uint8)
    mask = (rng.random((h, w)) < share).astype(np.uint8)
    r = cv2.filter2D(gray, cv2.CV_32F, scene_tracking._NOISE_KERNEL)[mask > 0]
    want = 1.4826 * float(np.median(np.abs(r))) / 6.0 if len(r) else 0.0
    assert scene_tracking.noise_sigma(gray, mask) == pytest.approx(want, abs=1e-9)
    # a float image takes the general way, to the same figure
    assert scene_tracking.noise_sigma(gray.astype(np.float32), mask) == \
        pytest.approx(want, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(10, 80), st.integers(10, 80))
def test_the_corner_measure_at_a_few_points_is_the_whole_images(seed, h, w):
    rng = np.random.default_rng(seed)
    gray = cv2.GaussianBlur(rng.integers(0, 256, (h, w)).astype(np.uint8), (5, 5), 1.0)
    pts = np.stack([rng.integers(0, w, 12), rng.integers(0, h, 12)], axis=1).astype(
        np.float32)
    whole = cv2.cornerMinEigenVal(gray, 7)[pts[:, 1].astype(int), pts[:, 0].astype(int)]
    inner = (pts[:, 0] >= 4) & (pts[:, 0] < w - 4) & (pts[:, 1] >= 4) & (pts[:, 1] < h - 4)
    np.testing.assert_allclose(scene_tracking._min_eigenvalues(gray, pts[inner]),
                               whole[inner], rtol=1e-5, atol=1e-9)
    # points by the border (where a patch would cross it) read the whole image's
    np.testing.assert_allclose(scene_tracking._min_eigenvalues(gray, pts), whole,
                               rtol=1e-5, atol=1e-9)


def _corners_plainly(track, gray: np.ndarray, mask: np.ndarray) -> np.ndarray:
    found = cv2.goodFeaturesToTrack(gray, track.p.max_features, 0.01, 7, mask=mask,
                                    blockSize=7)
    if found is None:
        return np.zeros((0, 1, 2), np.float32)
    floor = max(track.min_eig, track.noise_eig * scene_tracking.noise_sigma(gray, mask) ** 2)
    eig = cv2.cornerMinEigenVal(gray, 7)
    r, c = found[:, 0, 1].astype(int), found[:, 0, 0].astype(int)
    return found[eig[r, c] >= floor].astype(np.float32)


@pytest.mark.parametrize("where", ["middle", "corner", "empty"])
def test_fresh_corners_are_those_of_the_whole_region(where):
    rng = np.random.default_rng(5)
    h, w = 300, 400
    gray = cv2.GaussianBlur(rng.integers(0, 256, (h, w)).astype(np.uint8), (7, 7), 2.0)
    mask = np.zeros((h, w), np.uint8)
    if where == "middle":
        mask[120:200, 90:310] = 1
    elif where == "corner":
        mask[:40, 350:] = 1              # at the image's edge: no margin around it
    params = scene_tracking.SceneParams()
    track = scene_tracking._FeatureTrack(params, mask, min_eig=params.object_min_corner_eig,
                                         noise_eig=params.object_noise_eig)
    got = track._corners(gray, mask)
    want = _corners_plainly(track, gray, mask)
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert (len(got) > 0) == (where != "empty")


def test_the_mask_grid_made_a_slice_at_a_time_is_the_one_made_at_once():
    cam = dataclasses.replace(camera())           # a camera of its own: nothing cached
    slices = 0
    while not scene_tracking.warm_mask_grid(cam, 0.0, points=7_000):
        slices += 1
        assert slices < 100
    rays, shape = scene_tracking.mask_rays(cam)
    assert slices >= len(rays) // 7_000           # it did come in slices
    uv, _ = scene_tracking._grid_pixels(cam)
    np.testing.assert_array_equal(rays, cam.rays(uv))
    np.testing.assert_array_equal(scene_tracking._plane_points(cam, 0.0),
                                  cam.rays_to_plane(cam.rays(uv), 0.0))
    assert scene_tracking.warm_mask_grid(cam, 0.0)      # nothing left to make


def test_the_process_makes_the_probes_sensor_work_ahead_while_idle(tmp_path):
    from tests.process_helpers import fake_process, run_for, run_until

    proc = fake_process(tmp_path)
    try:
        assert run_until(proc, lambda: proc.robot.state == "idle")
        run_for(proc, 1.0)
        cam, _ = proc.robot.ctx.extra["sensor_models"]
        got = scene_tracking.MASK_RAYS_CACHE.get(id(cam))
        assert got is not None and got[0] is cam and 0.0 in got[3]
    finally:
        proc.close()


_rows = st.integers(1, 6).flatmap(lambda n: st.integers(1, 40).flatmap(
    lambda k: st.lists(st.lists(st.floats(-1e3, 1e3), min_size=k, max_size=k),
                       min_size=n, max_size=n)))


@settings(max_examples=60, deadline=None)
@given(_rows, st.sampled_from([1, 3, 5, 7]))
def test_the_running_median_is_scipys(rows, width):
    from scipy.ndimage import median_filter
    x = np.array(rows)
    want = np.stack([median_filter(r, width, mode="nearest") for r in x])
    assert np.array_equal(_median_smooth(x, width), want)
    assert np.array_equal(_median_smooth(x[0], width), want[0])


@settings(max_examples=60, deadline=None)
@given(_rows)
def test_the_row_sums_are_a_cumulative_sum(rows):
    x = np.array(rows, np.float32)
    got = _row_cumsum(x)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, np.cumsum(x.astype(float), axis=1), rtol=1e-6,
                               atol=1e-3)


@settings(max_examples=60, deadline=None)
@given(_rows, st.integers(1, 12))
def test_the_chains_candidates_are_each_rows_least(rows, m):
    # costs on a grid far coarser than the tie-break's step (many equal ones)
    key = np.round(np.array(rows) / 50.0) * 1e-3
    m = min(m, key.shape[1])
    cand, val = _least_per_row(key, m)
    assert cand.shape == val.shape == (len(key), m)
    for r in range(len(key)):
        assert len(set(cand[r])) == m and np.all(np.diff(cand[r]) > 0)
        assert np.array_equal(val[r], key[r, cand[r]])
        # the m least (equal ones by their index)
        order = np.lexsort((np.arange(key.shape[1]), key[r]))[:m]
        assert set(cand[r]) == set(order)
    nan = key.copy()
    nan[0, 0] = np.nan
    cand, val = _least_per_row(nan, m)
    assert cand.shape == (len(key), m)

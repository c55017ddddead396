"""A foam whose rounded top edge shows two borders: a gray foam on a carpet of its own
gray, rendered by the independent mesh renderer. The rim is darker than both the foam's
top and the floor, so the edge of the top and the silhouette score about equally and
frame noise picks one or the other at a few points: those read idle, never contact."""

from dataclasses import replace

import numpy as np
import pytest

from robot_app.perception.snake import RIM_RUN, FoamTracker
from sim import mesh_camera as mc
from sim.sensor_matrix import _rig_files, mesh_objects

GRAY = (125, 125, 125)


def _shot(rig, seed, colour=GRAY, kind=None, force_n=0.0):
    things = mesh_objects(rig, kind, force_n) if kind else ()
    return mc.render(rig, things, replace(mc.Look(seed=seed), foam_colour=colour))


@pytest.fixture(scope="module")
def gray():
    rig = mc.Rig()
    cam, foam = _rig_files(rig)
    tr = FoamTracker(cam, foam)
    tr.initialise(_shot(rig, 1)[0])
    return rig, tr


def test_the_rim_of_a_gray_foam_has_two_borders_and_an_orange_one_has_one():
    rig = mc.Rig()
    cam, foam = _rig_files(rig)
    for colour, share in ((GRAY, (0.8, 1.0)), (mc.Look().foam_colour, (0.0, 0.05))):
        tr = FoamTracker(cam, foam)
        tr.initialise(_shot(rig, 1, colour)[0])
        got = float(np.mean(np.isfinite(tr.t_other)))
        assert share[0] <= got <= share[1], (colour, got)
    # the other border is the rim's other side: a distinct edge within 2 mm
    tr = FoamTracker(cam, foam)
    tr.initialise(_shot(rig, 1)[0])
    gap_m = np.abs(tr.t_other - tr.t_idle) * tr.m_per_px
    gap_m = gap_m[np.isfinite(gap_m)]
    assert np.all((gap_m > 0.0003) & (gap_m <= 0.002))


def test_a_gray_foam_on_its_own_gray_reads_no_contact_over_many_idle_frames(gray):
    rig, tr = gray
    found = [tr.track(_shot(rig, 100 + k)[0]).contacts for k in range(10)]
    assert not any(found), found


@pytest.mark.parametrize("kind", ["cylinder", "plate"])
@pytest.mark.parametrize("force_n", [0.5, 2.0])
def test_a_press_on_a_gray_foam_still_reads_its_force(gray, kind, force_n):
    rig, tr = gray
    img, truth = _shot(rig, 300, kind=kind, force_n=force_n)
    m = tr.track(img)
    assert len(m.contacts) == 1
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.12)


def test_only_short_runs_between_idle_points_read_their_other_border_as_idle(gray):
    _, tr = gray
    t = tr.t_idle.copy()
    delta = np.zeros_like(t)
    noise = 1e-4
    has = np.flatnonzero(np.isfinite(tr.t_other))

    def put(first: int, n: int) -> np.ndarray:
        idx = has[first:first + n]
        assert np.all(np.diff(idx) == 1)       # consecutive points with another border
        t[idx] = tr.t_other[idx]
        return idx
    short = put(10, RIM_RUN)
    long_ = put(30, RIM_RUN + 1)
    beside = put(60, 2)
    delta[beside[-1] + 1] = 10 * noise          # a dented neighbour: a contact's flank
    on = tr._on_other_border(t, delta, noise)
    assert on[short].all()
    assert not on[long_].any()
    assert not on[beside].any()
    assert on.sum() == len(short)

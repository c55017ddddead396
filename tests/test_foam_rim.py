"""A foam whose rounded top edge shows as a line darker than both its top and the floor:
a gray foam on a carpet of its own gray, rendered by the independent mesh renderer.
The line's two borders (the top's edge and the silhouette) score about equally, so
frame noise picks one or the other; the tracker reads the line's centre either way,
on idle frames (no contact) and beside a contact (no false flank)."""

from dataclasses import replace

import numpy as np
import pytest

from robot_app.calibfile import CalibrationError
from robot_app.perception.snake import RIM_RUN, FoamTracker
from sim import mesh_camera as mc
from sim.sensor_matrix import _rig_files, mesh_objects

GRAY = (125, 125, 125)
#: other robots' rigs: the camera higher and pitched, lower and nearer
RIGS = {
    "matrix rig": {},
    "25 cm up, pitched 20 deg": {"cam_height_m": 0.25, "pitch_deg": 20.0},
    "14 cm up, 3 cm back": {"cam_height_m": 0.14, "cam_back_m": 0.03},
}


def _shot(rig, seed, colour=GRAY, kind=None, force_n=0.0):
    things = mesh_objects(rig, kind, force_n) if kind else ()
    return mc.render(rig, things, replace(mc.Look(seed=seed), foam_colour=colour))


def _tracker(rig, colour=GRAY):
    cam, foam = _rig_files(rig)
    tr = FoamTracker(cam, foam)
    tr.initialise(_shot(rig, 1, colour)[0])
    return tr


@pytest.fixture(scope="module", params=sorted(RIGS))
def gray(request):
    rig = replace(mc.Rig(), **RIGS[request.param])
    return rig, _tracker(rig)


def test_a_gray_foams_rim_is_a_line_and_other_foams_have_none():
    rig = mc.Rig()
    tr = _tracker(rig)
    rim = np.isfinite(tr.rim_gap_px)
    assert rim.mean() >= 0.9
    gap_m = tr.rim_gap_px[rim] * tr.m_per_px[rim]
    assert np.all((gap_m > 0.0003) & (gap_m <= 0.002))
    # its outer border steps one way, the inner one the other: a sign per rim point
    assert np.all(np.abs(tr._rim_sign[rim]) == 1.0)
    assert np.all(tr._rim_sign[~rim] == 0.0)
    for colour in (mc.Look().foam_colour, (232, 236, 238), (38, 36, 36)):
        assert not np.isfinite(_tracker(rig, colour).rim_gap_px).any(), colour


def test_a_floor_pattern_beside_the_rod_is_no_rim():
    # a checker floor seen from 25 cm up: near every point a square's edge within 2 mm
    # of the foam's, stepping one way or the other as the squares alternate
    rig = replace(mc.Rig(), cam_height_m=0.25, pitch_deg=20.0)
    cam, foam = _rig_files(rig)
    tr = FoamTracker(cam, foam)
    img = mc.render(rig, (), replace(mc.Look(seed=1), floor="checker", floor_scale_m=0.01))[0]
    tr.initialise(img)
    assert not np.isfinite(tr.rim_gap_px).any()
    # two-border points are there all the same: they keep the short-run rule
    assert np.isfinite(tr.t_other).mean() > 0.5


def test_a_gray_foam_on_its_own_gray_reads_no_contact_over_many_idle_frames(gray):
    rig, tr = gray
    found = [tr.track(_shot(rig, 100 + k)[0]).contacts for k in range(8)]
    assert not any(found), found


@pytest.mark.parametrize("border", [-0.5, 0.5])
def test_whichever_border_a_frame_finds_a_rim_point_reads_its_centre(border):
    rig = mc.Rig()
    tr = _tracker(rig)
    rim = np.isfinite(tr.rim_gap_px)
    # the last frame's snake on one border pulls the chain there
    tr.t = tr.t_idle + border * np.nan_to_num(tr.rim_gap_px)
    t = tr._outer(_shot(rig, 7)[0], tr.inner_idle)[0]
    off = np.abs(t - tr.t_idle)[rim]
    assert np.mean(off <= 0.6) >= 0.9, np.round(off, 2)


@pytest.mark.parametrize("kind", ["cylinder", "plate"])
@pytest.mark.parametrize("force_n", [0.5, 2.0, 7.0])
def test_a_press_on_a_gray_foam_reads_its_force_and_its_dent(kind, force_n):
    rig = mc.Rig()
    tr = _tracker(rig)
    img, truth = _shot(rig, 300, kind=kind, force_n=force_n)
    m = tr.track(img)
    assert len(m.contacts) == 1
    assert sum(c.force_n for c in m.contacts) == pytest.approx(
        truth.force_n, rel=0.06, abs=0.04)
    # beside the object, where the rim is still the foam's: no rim's width as a dent
    true = np.interp(m.s_m, truth.y_m, truth.delta_m)
    shallow = (true < 0.0003) & tr.seen
    assert np.max(np.abs(m.delta_m - true)[shallow]) <= 0.00025


def test_only_short_runs_between_idle_points_read_their_other_border_as_idle():
    tr = _tracker(mc.Rig(), mc.Look().foam_colour)
    # a second edge 2 px beyond the idle one at every point (not a rim: no sign)
    tr.t_other = tr.t_idle + 2.0
    t = tr.t_idle.copy()
    delta = np.zeros_like(t)
    noise = 1e-4

    def put(first: int, n: int) -> np.ndarray:
        idx = np.arange(first, first + n)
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


def test_a_camera_that_does_not_see_the_rod_is_refused():
    rig = mc.Rig(cam_height_m=0.14, cam_back_m=0.03, pitch_deg=45.0)
    cam, foam = _rig_files(rig)
    tr = FoamTracker(cam, foam)
    with pytest.raises(CalibrationError, match=r"camera\.toml: the rod is not in the "
                                               r"1280x720 frame: 0 of its \d+ points"):
        tr.initialise(_shot(rig, 1)[0])


@pytest.mark.parametrize("kind", ["cylinder", "plate"])
def test_an_object_darker_than_the_rim_is_read_from_the_rims_centre(kind):
    # 1920x1080: the rim is some 4 px wide, and an object pressing in is darker than
    # it, so the rim's outer border steps the way its inner one does; the object's edge
    # is the rim's outer border, and the dent is read from the rim's centre as at idle
    rig = replace(mc.Rig(), width=1920, height=1080, hfov_deg=60.0)
    tr = _tracker(rig)
    assert np.isfinite(tr.rim_gap_px).mean() >= 0.9
    img, truth = _shot(rig, 300, kind=kind, force_n=3.0)
    m = tr.track(img)
    true = np.interp(m.s_m, truth.y_m, truth.delta_m)
    core = true > 0.6 * true.max()
    # (read from the rim's inner border, the core is a rim's half-width, ~0.2 mm, deep)
    assert abs(float(np.mean((m.delta_m - true)[core]))) <= 0.00008
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.08)


def test_a_dark_line_beside_a_pressed_object_is_not_the_rim():
    # 25 cm up, a plate pressed 7 mm in: beside its face a line much darker than the
    # rim (its shadow) steps back up the rim's width away; taken for the rim, the
    # contact's core read its half-width, 1 mm, shallow
    rig = replace(mc.Rig(), cam_height_m=0.25, pitch_deg=20.0)
    tr = _tracker(rig)
    img, truth = _shot(rig, 300, kind="plate", force_n=5.0)
    m = tr.track(img)
    true = np.interp(m.s_m, truth.y_m, truth.delta_m)
    core = true > 0.6 * true.max()
    assert abs(float(np.mean((m.delta_m - true)[core]))) <= 0.00015
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.05)

"""An object off the camera's axis hides the far flank of its own dent behind its wall
(the independent mesh renderer draws what a camera sees: objects in front of what lies
behind them). The tracker finds that flank from the geometry, reports it as hidden and
takes its deformation from the flank it sees, so the force holds."""

import numpy as np
import pytest

from robot_app.perception.snake import FoamTracker
from sim import mesh_camera as mc
from sim.sensor_matrix import _rig_files, mesh_objects


@pytest.fixture(scope="module")
def rig_tracker():
    rig = mc.Rig()
    cam, foam = _rig_files(rig)
    tr = FoamTracker(cam, foam)
    tr.initialise(mc.render(rig, (), mc.Look(seed=1))[0])
    return rig, tr


def _press(rig, tr, kind, y_m, force_n):
    img, truth = mc.render(rig, mesh_objects(rig, kind, force_n, y_m), mc.Look(seed=7))
    return tr.track(img), truth


@pytest.mark.parametrize("y_m", [-0.09, 0.09])
def test_a_cylinder_far_off_the_axis_reads_its_force(rig_tracker, y_m):
    # the wall's outline alone read +27 % at 5 N here
    rig, tr = rig_tracker
    m, truth = _press(rig, tr, "cylinder", y_m, 5.0)
    assert len(m.contacts) == 1
    c = m.contacts[0]
    assert c.force_n == pytest.approx(truth.force_n, rel=0.05)
    # the hidden stretch is the dent's far flank: beyond the object, away from the axis
    assert len(m.hidden) == 1
    s1, s2 = m.hidden[0]
    centre = 0.5 * (c.s1_m + c.s2_m)
    assert (s2 < centre) if y_m < 0 else (s1 > centre)


def test_a_plate_off_the_axis_reads_its_force(rig_tracker):
    # the wall's outline alone read +18 % at 5 N here
    rig, tr = rig_tracker
    m, truth = _press(rig, tr, "plate", -0.09, 5.0)
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.1)
    assert m.hidden


def test_an_object_in_front_of_the_camera_hides_nothing(rig_tracker):
    rig, tr = rig_tracker
    for kind in ("cylinder", "plate"):
        m, truth = _press(rig, tr, kind, 0.0, 5.0)
        assert m.hidden == [], kind
        assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.03)


def test_the_hidden_flank_only_ever_reads_shallower(rig_tracker, monkeypatch):
    rig, tr = rig_tracker
    seen = []
    find = tr._hidden_flanks

    def spy(delta, cts, noise_m):
        hidden, est = find(delta, cts, noise_m)
        seen.append((delta.copy(), hidden, est))
        return hidden, est
    monkeypatch.setattr(tr, "_hidden_flanks", spy)
    img, _ = mc.render(rig, mesh_objects(rig, "two", 7.0), mc.Look(seed=3))
    m = tr.track(img)
    assert len(m.hidden) == 2
    (delta, hidden, est), = seen
    assert np.array_equal(est[~hidden], delta[~hidden])
    assert np.all(est[hidden] < delta[hidden])
    assert np.array_equal(m.delta_m, est)

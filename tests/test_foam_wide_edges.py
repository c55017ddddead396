"""Edges wider than the jump term's guard: a 1920x1080 camera streaming MJPG at quality
50 blurs the foam's outline over some ten pixels, so the outline's own flank must not
count as an edge jumped on the way to it (the snake took a weak edge 1 mm inside)."""

from dataclasses import replace

import numpy as np
import pytest

from robot_app.perception.snake import FoamTracker
from sim import mesh_camera as mc
from sim.sensor_matrix import _rig_files, jpeg, mesh_objects

RIG = replace(mc.Rig(), width=1920, height=1080, hfov_deg=60.0)


def _shot(seed, kind=None, force_n=0.0):
    things = mesh_objects(RIG, kind, force_n) if kind else ()
    img, truth = mc.render(RIG, things, mc.Look(seed=seed))
    return jpeg(50)(img, seed), truth


@pytest.fixture(scope="module")
def tracker():
    cam, foam = _rig_files(RIG)
    tr = FoamTracker(cam, foam)
    tr.initialise(_shot(1)[0])
    return tr


def test_idle_frames_of_a_blurred_outline_read_no_contact(tracker):
    found = [tracker.track(_shot(100 + k)[0]) for k in range(4)]
    assert not any(m.contacts for m in found)
    # the idle outline stays on its edge: no point a millimetre off
    worst = max(float(np.max(np.abs(m.delta_m))) for m in found)
    assert worst < 0.0006, worst


@pytest.mark.parametrize("kind", ["cylinder", "plate"])
@pytest.mark.parametrize("force_n", [0.5, 3.0])
def test_a_press_on_a_blurred_outline_reads_its_force(tracker, kind, force_n):
    img, truth = _shot(400 + int(force_n), kind, force_n)
    m = tracker.track(img)
    assert len(m.contacts) == 1
    assert sum(c.force_n for c in m.contacts) == pytest.approx(truth.force_n, rel=0.08,
                                                               abs=0.05)

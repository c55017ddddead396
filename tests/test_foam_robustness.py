"""The tracker's robustness cases: an object of nearly the foam's colour, strong edges
inside an object, weak edges, several objects at once, a lighting change, camera shake."""

import numpy as np
import pytest

from sim.foam_camera import Scene, SceneObject, render
from sim.foam_objects import cylinder, small_plate
from tests.sensor_helpers import NOISE, camera, depth, foam, frame, tracker

#: nearly the foam's colour (40, 135, 250): the same orange family, 60 gray levels off in
#: blue; an object of exactly the foam's colour has no contour edge at all (the paper's
#: answer is a foam whose colour changes along the rod)
FOAM_BGR_NEAR = (100, 150, 240)


def force_of(m):
    return sum(c.force_n for c in m.contacts)


def truth_force(truth):
    return sum(r["force_n"] for r in truth.regions)


def test_object_of_nearly_the_foams_colour():
    img, truth = frame("cylinder_12cm", 3.0, 5, obj={"colour": FOAM_BGR_NEAR,
                                                     "texture": "none"})
    m = tracker().track(img)
    err = np.abs(m.delta_m - truth.delta_at(m.s_m))
    assert np.mean(err < 0.5e-3) >= 0.95
    assert force_of(m) == pytest.approx(truth_force(truth), abs=0.15)


def test_strong_edges_inside_the_object_do_not_capture_the_snake():
    for tex in ("stripes", "checker"):
        img, truth = frame("small_plate_4cm", 3.0, 6, obj={"texture": tex,
                                                           "colour": (250, 250, 250),
                                                           "texture_scale_m": 0.004})
        m = tracker().track(img)
        err = m.delta_m - truth.delta_at(m.s_m)
        assert np.abs(err).max() < 0.5e-3, tex
        assert force_of(m) == pytest.approx(truth_force(truth), abs=0.15)


def test_weak_edges_are_dragged_by_their_neighbours():
    # a mottled object around a foam-like colour: along the contour the edge comes and
    # goes, and the weak stretches are held by the strong ones
    img, truth = frame("large_plate", 3.0, 7, obj={"colour": FOAM_BGR_NEAR,
                                                   "texture": "noise",
                                                   "texture_scale_m": 0.01})
    m = tracker().track(img)
    err = m.delta_m - truth.delta_at(m.s_m)
    assert np.sqrt(np.mean(err ** 2)) < 0.15e-3
    assert force_of(m) == pytest.approx(truth_force(truth), abs=0.2)


def test_several_objects_at_once():
    f = foam()
    objs = (SceneObject("bin", cylinder(f, depth("cylinder_4cm", 3.0), -0.07, 0.04)),
            SceneObject("box", small_plate(f, depth("small_plate_4cm", 2.0), 0.06, 0.04),
                        colour=(200, 90, 50)))
    img, truth = render(camera(), f, Scene(objects=objs, seed=8, **NOISE))
    m = tracker().track(img)
    assert len(m.contacts) == 2 and len(truth.regions) == 2
    for c, r in zip(m.contacts, truth.regions, strict=True):
        assert c.force_n == pytest.approx(r["force_n"], abs=0.15)


@pytest.mark.parametrize("brightness", [0.6, 1.4])
def test_lighting_change(brightness):
    img, truth = frame("cylinder_12cm", 4.0, 9, brightness=brightness)
    m = tracker().track(img)
    # at 1.4 the foam's red channel clips, which shifts its edge a little
    assert force_of(m) == pytest.approx(truth_force(truth), rel=0.05)


@pytest.mark.parametrize("shake", [(3.0, -2.0), (-2.5, 2.5)])
def test_camera_shake_is_absorbed_by_the_inner_snake(shake):
    tr = tracker()
    img, truth = frame("small_plate_4cm", 4.0, 10, shake_px=shake)
    m = tr.track(img)
    assert abs(m.inner_shift_px) > 1.0               # the reference moved with the image
    assert force_of(m) == pytest.approx(truth_force(truth), abs=0.15)
    idle, _ = render(camera(), foam(), Scene(seed=11, shake_px=shake, **NOISE))
    assert tr.track(idle).contacts == []             # no phantom contact from the shake


def _highlights(img, seed, n=6):
    """A lamp's reflections: small saturated spots on the foam's top, inside the rod."""
    import cv2
    rng = np.random.default_rng(seed)
    f = foam()
    inner, nrm = f.inner_curve(rng.uniform(-0.4, 0.4, n) * f.length_m)
    out = img.copy()
    for (u, v), r in zip(camera().plane_to_pixel(inner + 0.35 * f.width_m * nrm),
                         rng.uniform(3.0, 7.0, n), strict=True):
        cv2.circle(out, (int(u), int(v)), int(r), (255, 255, 255), -1, cv2.LINE_AA)
    return cv2.GaussianBlur(out, (0, 0), 0.8)


@pytest.mark.parametrize("seed", [3, 4])
def test_highlights_on_the_foam_are_not_contacts(seed):
    """No edges inside the foam: a highlight has foam beyond it, so its edges are not the
    rod's outer edge, on an idle frame or beside a true contact."""
    tr = tracker()
    idle, _ = render(camera(), foam(), Scene(seed=seed + 20, **NOISE))
    assert tr.track(_highlights(idle, seed)).contacts == []
    img, truth = frame("cylinder_4cm", 2.0, seed + 30)
    m = tr.track(_highlights(img, seed))
    assert len(m.contacts) == 1
    assert force_of(m) == pytest.approx(truth_force(truth), abs=0.15)


def test_a_white_object_is_not_taken_for_a_highlight():
    """Brighter than the foam, but with no foam beyond it: its edge is the rod's edge."""
    tr = tracker()
    img, truth = frame("cylinder_12cm", 3.0, 12, obj={"colour": (250, 250, 250)})
    m = tr.track(img)
    assert len(m.contacts) == 1
    assert force_of(m) == pytest.approx(truth_force(truth), abs=0.15)


def _edge_highlight(img, s_m, r_px=8):
    """A lamp's reflection right past the inner edge, where each line reads the foam's
    colour: at rod positions ``s_m``."""
    import cv2
    f = foam()
    inner, nrm = f.inner_curve(np.asarray(s_m))
    out = img.copy()
    for u, v in camera().plane_to_pixel(inner + 0.1 * f.width_m * nrm):
        cv2.circle(out, (int(u), int(v)), r_px, (255, 255, 255), -1, cv2.LINE_AA)
    return cv2.GaussianBlur(out, (0, 0), 0.8)


@pytest.mark.parametrize("seed, offsets_m", [(14, (-0.003, 0.004)),
                                              (16, (-0.006, 0.0, 0.006))])
def test_a_highlight_where_the_foams_colour_is_read_does_not_spoil_a_contact(seed,
                                                                              offsets_m):
    # each line reads the foam's colour just past the inner edge; a reflection there
    # spoils a few lines' reading, not their neighbours', whose median is kept (read
    # line by line, the reflection is taken for the foam's colour: 11 mm deep, 5.4 N)
    tr = tracker()
    img, truth = frame("cylinder_4cm", 3.0, seed)
    s0 = float(np.mean([(r["s1_m"] + r["s2_m"]) / 2 for r in truth.regions]))
    m = tr.track(_edge_highlight(img, [s0 + o for o in offsets_m]))
    assert len(m.contacts) == 1
    assert force_of(m) == pytest.approx(truth_force(truth), rel=0.05)
    assert np.max(m.delta_m - truth.delta_at(m.s_m)) <= 0.001

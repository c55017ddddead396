"""The robustness matrix (sim/sensor_matrix.py) in the tests: every condition on both
renderers, the project's and the independent mesh renderer, meets every target on an
idle frame and on contacts of 1, 5 and 7 N (``bench/robustness.py`` runs 0.5-7 N)."""

import pytest

from sim.sensor_matrix import RMS_TARGET_N, WORST_TARGET, conditions, measure

CASES = [pytest.param(rd, name, id=f"{rd}: {name}")
         for rd in ("project", "mesh") for name in conditions(rd)]


@pytest.mark.parametrize(("renderer", "name"), CASES)
def test_every_condition_meets_the_targets(renderer, name):
    row = measure(name, conditions(renderer)[name], renderer, forces=(1.0, 5.0, 7.0),
                  idle_frames=1)
    assert not row.error, row.error
    assert row.idle_contacts == 0, "an idle frame read a contact"
    assert row.spurious == 0, row.spurious
    assert row.rms_n <= RMS_TARGET_N, row.rms_n
    assert row.worst <= WORST_TARGET, row.worst


def test_the_matrix_covers_what_a_user_meets():
    for rd in ("project", "mesh"):
        names = " ".join(conditions(rd))
        for part in ("white foam", "gray foam", "blue foam", "black foam", "floor gray",
                     "checker", "striped", "shadow", "specular", "MJPG q50", "MJPG q90",
                     "motion blur", "exposure +40", "exposure -40", "distortion",
                     "20 deg", "45 deg", "70 deg", "out of the image", "wider than",
                     "two objects"):
            assert part in names, (rd, part)


def test_another_robots_rig_for_the_mesh_renderer():
    from sim.sensor_matrix import on_rig, rig_overrides
    rig = rig_overrides(["cam_height_m=0.25", "width=1920", "principal_offset_px=2,-3"])
    assert rig == {"cam_height_m": 0.25, "width": 1920, "principal_offset_px": (2.0, -3.0)}
    for bad, rule in (("cam_hight=1", "NAME one of"), ("width=wide", "is not a int"),
                      ("pitch_deg", "NAME=VALUE")):
        with pytest.raises(ValueError, match=rule):
            rig_overrides([bad])
    cond = on_rig(conditions("mesh"), {"cam_height_m": 0.25, "pitch_deg": 20.0})["baseline"]
    assert cond.rig["cam_height_m"] == 0.25
    row = measure("baseline", cond, "mesh", forces=(1.0, 5.0), idle_frames=1)
    assert row.ok, row


def test_a_contact_is_scored_on_what_the_camera_sees_of_it():
    from sim.sensor_matrix import _Mesh, on_rig
    cond = conditions("mesh")["flat face wider than the rod"]
    _, regions = _Mesh(cond).shot(5, "wide plate", 3.0)
    (y1, y2, force, in_view), = regions
    assert in_view([]) == pytest.approx(force, rel=1e-3)
    # the face presses evenly: a quarter of the rod out of view takes a quarter away
    quarter = (y1, y1 + 0.25 * (y2 - y1))
    assert in_view([quarter]) == pytest.approx(0.75 * force, rel=0.03)
    assert in_view([(y1 - 1.0, y2 + 1.0)]) == 0.0
    # a wide lens that does not see the rod's ends: the face reads its force in view
    wide = on_rig({"f": cond}, {"width": 1920, "height": 1080, "hfov_deg": 60.0})["f"]
    row = measure("flat face, wide lens", wide, "mesh", forces=(2.0, 5.0), idle_frames=1)
    assert row.ok, row

"""The second, independent renderer: it shares no code with the project's renderer,
its camera and foam files are what the tracker reads, its physics is its own."""

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robot_app.perception.camera import load_camera
from robot_app.perception.foam import load_foam
from sim import mesh_camera as mc

REPO = Path(__file__).resolve().parent.parent


def test_it_imports_nothing_of_the_project():
    tree = ast.parse((REPO / "sim" / "mesh_camera.py").read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert names <= {"__future__", "functools", "math", "dataclasses", "pathlib", "cv2",
                     "numpy"}, names


def test_its_calibration_files_are_the_documented_ones(tmp_path):
    rig = mc.Rig()
    cp, fp = rig.write_calibration(tmp_path)
    cam, foam = load_camera(cp), load_foam(fp)
    assert (cam.width, cam.height) == (rig.width, rig.height)
    assert foam.length_m == rig.rod_length_m and foam.width_m == rig.rod_width_m
    assert foam.pressure(0.3) == pytest.approx(float(rig.pressure(np.array(0.3))))
    # the tracker's projection (Eqn. 3's inverse) and the renderer's camera agree: the
    # camera centre seen from the foam frame, and a rod corner's pixel
    assert -cam.R.T @ cam.P0 == pytest.approx(rig.centre, abs=1e-9)
    corner = np.array([[rig.rod_width_m, rig.rod_length_m / 2]])
    uv = cam.plane_to_pixel(corner)[0]
    back = cam.pixel_to_plane(uv[None])[0]
    assert back == pytest.approx(corner[0], abs=1e-7)


def test_the_rod_is_drawn_where_the_camera_file_puts_it(tmp_path):
    rig = mc.Rig()
    cam = load_camera(rig.write_calibration(tmp_path)[0])
    img, _ = mc.render(rig, (), mc.Look(noise_sigma=0.0, pores=False, vignette=0.0))
    look = mc.Look()
    for y in (-0.1, 0.0, 0.1):
        u, v = cam.plane_to_pixel(np.array([[0.5 * rig.rod_width_m, y]]))[0]
        bgr = img[int(round(v)), int(round(u))].astype(float)
        # the lit top of an orange rod: red above green above blue
        assert bgr[2] > bgr[1] > bgr[0], (y, bgr)
        assert np.linalg.norm(bgr / bgr.sum() - np.array(look.foam_colour) /
                              sum(look.foam_colour)) < 0.05
        # the floor just beyond the rod's face, the plate just behind its inner edge
        u2, v2 = cam.plane_to_pixel(np.array([[rig.rod_width_m + 0.004, y]]))[0]
        assert img[int(round(v2)), int(round(u2))][2] < 0.8 * bgr[2]
        u3, v3 = cam.plane_to_pixel(np.array([[-0.004, y]]))[0]
        assert img[int(round(v3)), int(round(u3))].max() < 80


def test_the_face_follows_a_press_and_relaxes_with_its_skin():
    rig = mc.Rig()
    press = 0.004
    plate = mc.Block(rig.rod_width_m - press + 0.015, 0.0, 0.03, 0.04)
    t = mc.indentation(rig, (plate,))
    inside = np.abs(t.y_m) < 0.019
    assert t.delta_m[inside] == pytest.approx(press, abs=1e-9)
    # beside the plate, exp(-distance / skin)
    for d in (0.002, 0.005, 0.01):
        at = np.interp(0.02 + d, t.y_m, t.delta_m)
        assert at == pytest.approx(press * math.exp(-d / rig.skin_m), rel=0.02)
    # Eqn. 1 with the rig's own pressure curve
    p = rig.pressure(t.delta_m / rig.rod_width_m)
    assert t.force_n == pytest.approx(rig.rod_height_m * np.trapezoid(p, t.y_m), rel=1e-3)
    assert t.object_force_n["block"] == pytest.approx(t.force_n, rel=1e-3)


def test_force_grows_with_the_press_and_two_objects_share_it():
    rig = mc.Rig()
    forces = [mc.indentation(rig, (mc.Cylinder(rig.rod_width_m - d + 0.02, 0.0, 0.02),)
                             ).force_n for d in (0.001, 0.003, 0.006, 0.01)]
    assert all(b > a for a, b in zip(forces, forces[1:], strict=False))
    a = mc.Cylinder(rig.rod_width_m - 0.004 + 0.02, -0.06, 0.02, name="a")
    b = mc.Block(rig.rod_width_m - 0.003 + 0.015, 0.07, 0.03, 0.04, name="b")
    t = mc.indentation(rig, (a, b))
    assert len(t.regions) == 2
    assert t.object_force_n["a"] + t.object_force_n["b"] == pytest.approx(t.force_n,
                                                                          rel=1e-3)


def test_an_object_is_drawn_in_front_of_the_floor_and_moves_with_its_place():
    rig = mc.Rig()
    quiet = mc.Look(noise_sigma=0.0)
    bin_ = mc.Cylinder(rig.rod_width_m + 0.05, 0.0, 0.03, colour=(40, 200, 40))
    a, _ = mc.render(rig, (bin_,), quiet)
    b, _ = mc.render(rig, (replace(bin_, y_m=0.05),), quiet)
    green = [np.mean((im[..., 1] > 120) & (im[..., 2] < 100), axis=0) for im in (a, b)]
    cols = [float(np.average(np.arange(rig.width), weights=g)) for g in green]
    # foam y is to the image's left: the bin moved left
    assert cols[1] < cols[0] - 50


def test_a_bad_floor_kind_is_refused():
    with pytest.raises(ValueError, match="floor 'marble'"):
        mc.render(mc.Rig(), (), mc.Look(floor="marble"))


def test_the_depth_for_a_force_and_a_force_beyond_reach():
    rig = mc.Rig()

    def plate(d):
        return mc.Block(rig.rod_width_m - d + 0.015, 0.0, 0.03, 0.04)
    d = mc.depth_for_force(rig, plate, 3.0, 0.015)
    assert mc.indentation(rig, (plate(d),)).force_n == pytest.approx(3.0, rel=1e-4)
    with pytest.raises(ValueError, match="beyond what the rig's rod takes"):
        mc.depth_for_force(rig, plate, 500.0, 0.015)

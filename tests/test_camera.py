"""Camera model and Eqn. 3, both ways; camera files."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_app.calibfile import CalibrationError
from robot_app.perception.camera import check_geometry, load_camera, look_down_camera, save_camera
from tests.sensor_helpers import camera


@settings(max_examples=50, deadline=None)
@given(x=st.floats(-0.05, 0.1), y=st.floats(-0.15, 0.15), tilt=st.floats(0, 25),
       k1=st.floats(-0.2, 0.1))
def test_plane_pixel_round_trip(x, y, tilt, k1):
    cam = look_down_camera(tilt_deg=tilt, dist=(k1, 0.0, 0.0, 0.0, 0.0))
    uv = cam.plane_to_pixel(np.array([[x, y]]))
    back = cam.pixel_to_plane(uv)
    assert np.allclose(back, [[x, y]], atol=1e-7)


def test_eqn3_by_hand_without_distortion():
    cam = look_down_camera(dist=(0, 0, 0, 0, 0), tilt_deg=0)
    uv = np.array([[800.0, 448.0]])                   # the principal point
    ray = np.linalg.solve(cam.K, [800, 448, 1])
    n = cam.normal
    P = (cam.P0 @ n) / (ray @ n) * ray
    assert np.allclose(cam.pixel_to_plane(uv)[0], ((P - cam.P0) @ cam.R)[:2])


def test_loading_refuses_a_plane_behind_the_camera(tmp_path):
    cam = camera()
    from dataclasses import replace
    save_camera(replace(cam, P0=-cam.P0), tmp_path / "c.toml")
    with pytest.raises(CalibrationError, match="c.toml: .*behind the camera"):
        load_camera(tmp_path / "c.toml")


def test_the_tracker_checks_the_rod_is_visible_as_a_plane():
    from dataclasses import replace

    from robot_app.perception.snake import FoamTracker
    from tests.sensor_helpers import foam
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    with pytest.raises(CalibrationError, match="parallel"):
        FoamTracker(replace(camera(), R=R, P0=np.array([0.0, 0.001, 0.2])), foam())


def test_vectorised():
    cam = camera()
    pts = np.random.default_rng(0).uniform([-0.01, -0.12], [0.05, 0.12], (1000, 2))
    assert np.allclose(cam.pixel_to_plane(cam.plane_to_pixel(pts)), pts, atol=1e-7)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_files_round_trip(tmp_path, suffix):
    cam = camera()
    if suffix == ".toml":
        save_camera(cam, tmp_path / "c.toml")
    else:
        (tmp_path / "c.json").write_text(json.dumps({
            "image_width": cam.width, "image_height": cam.height, "K": cam.K.tolist(),
            "dist": cam.dist.tolist(), "foam_origin_m": cam.P0.tolist(),
            "foam_rotation": cam.R.tolist()}))
    back = load_camera(tmp_path / f"c{suffix}")
    assert np.allclose(back.K, cam.K) and np.allclose(back.R, cam.R)


def test_plane_behind_the_camera_or_parallel_to_the_rays_is_an_error():
    cam = look_down_camera()
    corners = np.array([[0, -0.125], [0.02, 0.125]])
    from dataclasses import replace
    behind = replace(cam, P0=-cam.P0)
    with pytest.raises(CalibrationError, match="behind the camera"):
        check_geometry(behind, corners, "c.toml")
    # a plane seen edge-on: its normal perpendicular to the rays
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    edge_on = replace(cam, R=R, P0=np.array([0.0, 0.001, 0.2]))
    with pytest.raises(CalibrationError, match="parallel"):
        check_geometry(edge_on, corners, "c.toml")
    check_geometry(cam, corners, "c.toml")


@pytest.mark.parametrize("key,value,message", [
    ("K", [[1, 0, 0], [0, 1, 0]], "K: must be 3x3"),
    ("K", [[-5, 0, 1], [0, 5, 1], [0, 0, 1]], "fx, fy above 0"),
    ("dist", [0.1], "dist: must be k1, k2, p1, p2"),
    ("foam_rotation", [[1, 0, 0], [0, 1, 0], [0, 0, 2]], "must be a rotation"),
    ("image_width", 0, "image_width = 0: must be an integer above 0"),
])
def test_bad_camera_files(tmp_path, key, value, message):
    cam = camera()
    doc = {"image_width": cam.width, "image_height": cam.height, "K": cam.K.tolist(),
           "dist": cam.dist.tolist(), "foam_origin_m": cam.P0.tolist(),
           "foam_rotation": cam.R.tolist(), key: value}
    p = tmp_path / "c.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match=message):
        load_camera(p)

"""robot-app calibrate-camera on board pictures ray-cast through a known camera (not the
default one): K, the foam frame and the errors a user meets."""

import json

import cv2
import numpy as np
import pytest

from robot_app.cli import main
from robot_app.perception.camera import load_camera, look_down_camera, save_camera
from robot_app.perception.camera_calibration import Board
from tests.charuco_views import plate_pose, render_board, view_poses

BOARD = Board(9, 6, 0.02, 0.015)
SPEC = "charuco:9x6:0.02:0.015"
# another lens and mounting than config/camera.toml: narrower, higher, more tilted
TRUE = look_down_camera(960, 540, hfov_deg=64.0, height_m=0.22, tilt_deg=12.0,
                        dist=(-0.06, 0.02, 0.001, -0.0005, 0.0))


def _offset(cam, board: Board) -> np.ndarray:
    """A plate offset that puts the board in the middle of the view, 3 cm below the
    foam's top."""
    c = cam.pixel_to_plane(np.array([[cam.width / 2, cam.height / 2]]), z_m=-0.03)[0]
    w, h = board.size_m
    return np.array([c[0] + h / 2, c[1] + w / 2, -0.03])


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    root = tmp_path_factory.mktemp("charuco")
    views = root / "views"
    views.mkdir()
    for k, (R, t) in enumerate(view_poses(BOARD, 12, seed=4)):
        cv2.imwrite(str(views / f"view{k:02d}.png"), render_board(TRUE, BOARD, R, t, seed=k))
    offset = _offset(TRUE, BOARD)
    cv2.imwrite(str(root / "plate.png"), render_board(TRUE, BOARD, *plate_pose(TRUE, offset),
                                                      seed=50))
    return root, offset


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1.0, 1.0))))


def test_calibrate_camera_recovers_the_lens_and_the_foam_frame(shots, tmp_path, capsys):
    root, offset = shots
    out = tmp_path / "camera.toml"
    assert main(["calibrate-camera", "--images", str(root / "views"), "--board", SPEC,
                 "--plate", str(root / "plate.png"), "--plate-offset-m", *map(str, offset),
                 "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["views_used"] == 12 and doc["views_skipped"] == []
    assert doc["reprojection_rms_px"] < 0.5 and doc["plate_rms_px"] < 0.5
    cam = load_camera(out)
    assert (cam.width, cam.height) == (TRUE.width, TRUE.height)
    for (i, j) in ((0, 0), (1, 1), (0, 2), (1, 2)):
        assert abs(cam.K[i, j] - TRUE.K[i, j]) <= 0.01 * TRUE.K[i, j], (i, j, cam.K)
    assert np.linalg.norm(cam.P0 - TRUE.P0) <= 0.002, (cam.P0, TRUE.P0)
    assert _angle_deg(cam.R, TRUE.R) <= 0.5
    # the lens as a whole: the rod's pixels where the true camera puts them
    rod = np.array([[0.0, -0.1], [0.0, 0.1], [0.03, 0.0], [0.1, 0.12], [-0.02, -0.12]])
    assert np.abs(cam.plane_to_pixel(rod) - TRUE.plane_to_pixel(rod)).max() < 1.0
    # laid as documented, the board looks upright from the robot's camera: its origin
    # corner top left, its far corner bottom right
    w, h = BOARD.size_m
    (u0, v0), (u1, v1) = TRUE.plane_to_pixel(np.array([offset, offset - [h, w, 0]]))
    assert u0 < u1 and v0 < v1
    png = cv2.imread(doc["picture"])
    assert png is not None and png.shape[:2] == (TRUE.height, TRUE.width)


def test_without_a_plate_the_foam_frame_comes_from_the_camera_file(shots, tmp_path, capsys):
    root, _ = shots
    old = tmp_path / "old.toml"
    save_camera(TRUE.scaled(1.0), old)
    out = tmp_path / "camera.toml"
    assert main(["calibrate-camera", "--images", str(root / "views"), "--board", SPEC,
                 "--camera", str(old), "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert "picture" not in doc and "plate_rms_px" not in doc
    cam = load_camera(out)
    assert np.allclose(cam.R, TRUE.R, atol=1e-9) and np.allclose(cam.P0, TRUE.P0)
    assert abs(cam.K[0, 0] - TRUE.K[0, 0]) <= 0.01 * TRUE.K[0, 0]


def _fails(args: list[str], capsys) -> str:
    assert main(["calibrate-camera", *args]) == 2
    return capsys.readouterr().err


def test_too_few_views_and_a_plate_without_the_board_are_clear_errors(shots, tmp_path,
                                                                      capsys):
    root, offset = shots
    few = tmp_path / "few"
    few.mkdir()
    for f in sorted((root / "views").iterdir())[:3]:
        (few / f.name).write_bytes(f.read_bytes())
    cv2.imwrite(str(few / "floor.png"), np.full((TRUE.height, TRUE.width, 3), 110, np.uint8))
    err = _fails(["--images", str(few), "--board", SPEC, "--camera", "config/camera.toml",
                  "--out", str(tmp_path / "c.toml")], capsys)
    assert "found in 3 of 4 images; need at least 5 views" in err
    assert "floor.png: board not found" in err
    err = _fails(["--images", str(root / "views"), "--board", SPEC, "--plate",
                  str(few / "floor.png"), "--out", str(tmp_path / "c.toml")], capsys)
    assert "floor.png" in err and "board not found" in err
    assert not (tmp_path / "c.toml").exists()


def test_views_from_one_direction_are_refused(tmp_path, capsys):
    views = tmp_path / "flat"
    views.mkdir()
    for k, (R, t) in enumerate(view_poses(BOARD, 6, seed=2, tilt_deg=1.0)):
        cv2.imwrite(str(views / f"v{k}.png"), render_board(TRUE, BOARD, R, t, seed=k))
    err = _fails(["--images", str(views), "--board", SPEC, "--camera", "config/camera.toml",
                  "--out", str(tmp_path / "c.toml")], capsys)
    assert "nearly one direction" in err and "tilt the board" in err


@pytest.mark.parametrize("spec, says", [
    ("charuco:9x6:0.02", "must be charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT]"),
    ("charuco:9by6:0.02:0.015", "COLS and ROWS whole numbers"),
    ("charuco:9x6:0.015:0.02", "need 0 < MARKER_M < SQUARE_M"),
    ("charuco:9x6:0.02:0.015:DICT_6X6_999X", "not an OpenCV ArUco dictionary"),
    ("charuco:20x20:0.02:0.015:DICT_4X4_50", "need 200 markers; DICT_4X4_50 has 50"),
])
def test_a_bad_board_spec_says_the_rule(spec, says, tmp_path, capsys):
    err = _fails(["--images", str(tmp_path), "--board", spec, "--camera",
                  "config/camera.toml", "--out", str(tmp_path / "c.toml")], capsys)
    assert says in err and "--board" in err


def test_the_foam_frame_needs_a_plate_or_a_camera_file(tmp_path, capsys):
    err = _fails(["--images", str(tmp_path), "--board", SPEC, "--out",
                  str(tmp_path / "c.toml")], capsys)
    assert "give --camera" in err

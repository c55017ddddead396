"""The camera driver on the same code path as a device: image folders and video files."""

import time

import cv2
import numpy as np
import pytest

from drivers.camera.driver import CameraError, UsbCamera
from drivers.sections import CameraSection


def numbered(i, w=160, h=90):
    img = np.zeros((h, w, 3), np.uint8)
    cv2.putText(img, str(i), (10, 60), cv2.FONT_HERSHEY_SIMPLEX, 1.5, (255, 255, 255), 3)
    img[0, 0] = (i % 256, 0, 0)
    return img


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "frames"
    d.mkdir()
    for i in range(30):
        cv2.imwrite(str(d / f"f{i:03d}.png"), numbered(i))
    return d


def test_folder_frames_in_order_with_timestamps(folder):
    cam = UsbCamera(CameraSection(device=str(folder), width=160, height=90), pace_fps=200).open()
    frames = [cam.read(timeout=2) for _ in range(3)]
    assert [f.index for f in frames] == sorted({f.index for f in frames})
    assert frames[0].t_s < frames[1].t_s < frames[2].t_s
    cam.close()


def test_newest_frame_only(folder):
    cam = UsbCamera(CameraSection(device=str(folder), width=160, height=90), pace_fps=100).open()
    a = cam.read(timeout=2)
    time.sleep(0.15)                              # a slow consumer skips frames
    b = cam.read(timeout=2)
    assert b.index >= a.index + 3
    assert int(b.image[0, 0, 0]) == b.index - 1   # the frame is the newest one delivered
    cam.close()


def test_source_end_and_timeout_are_errors_naming_the_device(folder):
    cam = UsbCamera(CameraSection(device=str(folder), width=160, height=90)).open()
    with pytest.raises(CameraError, match=f"camera {folder}: the source ended"):
        for _ in range(100):
            cam.read(timeout=0.5)
    cam.close()


def test_video_file(tmp_path):
    path = tmp_path / "clip.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (160, 90))
    for i in range(20):
        wr.write(numbered(i))
    wr.release()
    cam = UsbCamera(CameraSection(device=str(path), width=160, height=90), pace_fps=100).open()
    assert cam.kind == "file" and cam.read(timeout=2).image.shape == (90, 160, 3)
    cam.close()


def test_wrong_size_names_the_setting(folder):
    cam = UsbCamera(CameraSection(device=str(folder), width=1600, height=896)).open()
    with pytest.raises(CameraError, match=r"width x height = 160x90, configured 1600x896"):
        cam.read(timeout=2)
    cam.close()


def test_missing_device(tmp_path):
    with pytest.raises(CameraError, match=r"camera /dev/no-such-camera: no such device"):
        UsbCamera(CameraSection(device="/dev/no-such-camera")).open()
    with pytest.raises(CameraError, match="no such device, video file or image folder"):
        UsbCamera(CameraSection(device=str(tmp_path / "nope.mp4"))).open()


class RefusingCapture:
    """Stands in for cv2.VideoCapture on a device that cannot do 1600 px."""

    def __init__(self):
        self.props = {}

    def set(self, prop, value):
        self.props[prop] = 1280.0 if prop == cv2.CAP_PROP_FRAME_WIDTH else value
        return True

    def get(self, prop):
        return self.props.get(prop, 0.0)


def test_a_refused_setting_names_device_and_setting():
    cam = UsbCamera(CameraSection(device="/dev/video7", focus=-1))
    cam._cap = RefusingCapture()
    with pytest.raises(CameraError, match=r"camera /dev/video7: width = 1600 refused "
                                          r"\(the device reports 1280.0\)"):
        cam._configure()


def test_frame_timeout_names_the_device(folder):
    cam = UsbCamera(CameraSection(device=str(folder), width=160, height=90), pace_fps=1).open()
    cam.read(timeout=2)
    with pytest.raises(CameraError, match=rf"camera {folder}: no frame within 0.2 s"):
        cam.read(timeout=0.2)
    cam.close()

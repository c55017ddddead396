"""The camera driver on the same code path as a device: image folders and video files."""

import time

import cv2
import numpy as np
import pytest

from drivers.camera.driver import UsbCamera
from drivers.interfaces import CameraError
from drivers.sections import CameraSection
from tests.test_kobuki_driver import wait_for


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


def opened(device, width=160, height=90, pace_fps=None, **section) -> UsbCamera:
    cam = UsbCamera(CameraSection(device=str(device), width=width, height=height, **section),
                    pace_fps=pace_fps)
    cam.open()
    return cam


def next_frame(cam, after=None, timeout=2.0):
    """The first frame newer than ``after``, polled as an event loop would."""
    assert wait_for(lambda: cam.latest() is not None and cam.latest() is not after, timeout)
    return cam.latest()


def test_folder_frames_in_order_with_timestamps(folder):
    cam = opened(folder, pace_fps=200)
    frames = [next_frame(cam)]
    for _ in range(2):
        frames.append(next_frame(cam, frames[-1]))
    assert frames[0].index < frames[1].index < frames[2].index
    assert frames[0].t_s < frames[1].t_s < frames[2].t_s
    assert cam.fault is None
    cam.close()
    cam.close()                                   # idempotent


def test_newest_frame_only(folder):
    cam = opened(folder, pace_fps=100)
    a = next_frame(cam)
    time.sleep(0.15)                              # a slow consumer skips frames
    b = cam.latest()
    assert b.index >= a.index + 3                 # and can count them
    assert int(b.image[0, 0, 0]) == b.index - 1   # the frame is the newest one delivered
    cam.close()


def test_latest_never_blocks(folder):
    cam = opened(folder, pace_fps=1)
    t0 = time.monotonic()
    for _ in range(1000):
        cam.latest()
    assert time.monotonic() - t0 < 0.1
    cam.close()


def test_source_end_is_a_fault_naming_the_device(folder):
    cam = opened(folder)
    assert wait_for(lambda: cam.fault is not None)
    assert cam.fault == f"camera {folder}: the source ended" and cam.ended
    assert int(cam.latest().image[0, 0, 0]) == 29     # the last frame stays readable
    cam.close()


def test_video_file(tmp_path):
    path = tmp_path / "clip.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (160, 90))
    for i in range(20):
        wr.write(numbered(i))
    wr.release()
    cam = opened(path, pace_fps=100)
    assert cam.kind == "file" and next_frame(cam).image.shape == (90, 160, 3)
    cam.close()


def test_wrong_size_names_the_setting(folder):
    cam = opened(folder, width=1600, height=896, pace_fps=100)
    assert wait_for(lambda: cam.fault is not None and "width x height" in cam.fault)
    assert cam.fault.endswith("width x height = 160x90, configured 1600x896")
    assert cam.latest() is None                   # such frames are not handed out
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
    cam = opened(folder, pace_fps=1, timeout_s=0.2)
    next_frame(cam)
    assert wait_for(lambda: cam.fault is not None)
    assert cam.fault == f"camera {folder}: no frame within 0.2 s"
    assert wait_for(lambda: cam.fault is None, timeout=2)    # the next frame clears it
    cam.close()

"""USB camera driver: OpenCV on V4L2, MJPG at the configured size, fixed focus and
exposure, the newest frame only.

:meth:`UsbCamera.open` opens and configures the source and starts a reader thread that
grabs continuously and keeps the latest frame (a camera's driver queue would otherwise
hand out stale frames); :meth:`~UsbCamera.latest` never blocks. ``device`` is a V4L2
device (``/dev/video0``, ``/dev/robot-camera`` or an index), a video file, or a folder of
images read in name order; the same code serves all three, so the driver is tested
without a camera. A missing device and a setting the device refuses are errors from
``open()`` naming the device and the setting; frames of the wrong size, the end of a
file or folder and no frame for ``timeout_s`` are reported in ``fault``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import structlog

from drivers.interfaces import CameraError, CameraFrame
from drivers.sections import CameraSection

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm")
FOURCC = "MJPG"          # what a USB camera streams Full HD at 30 Hz in


class _Folder:
    """A folder of images as a capture source (``read()`` like cv2.VideoCapture)."""

    def __init__(self, path: Path) -> None:
        self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        self.i = 0

    def isOpened(self) -> bool:  # noqa: N802 - cv2's name
        return bool(self.files)

    def read(self) -> tuple[bool, np.ndarray | None]:
        while self.i < len(self.files):
            img = cv2.imread(str(self.files[self.i]), cv2.IMREAD_COLOR)
            self.i += 1
            if img is not None:
                return True, img
        return False, None

    def release(self) -> None:
        pass


class UsbCamera:
    """Implements :class:`drivers.interfaces.Camera`; the ``[camera]`` section gives the
    device, size, rate, focus and exposure (-1: leave them to the device). Video files
    and image folders are delivered as fast as they decode, or at ``pace_fps``."""

    def __init__(self, section: CameraSection, clock: Callable[[], float] = time.monotonic,
                 pace_fps: float | None = None, *, fourcc: str = FOURCC) -> None:
        self.section = section
        self.clock = clock
        self.pace_fps = pace_fps
        self.fourcc = fourcc
        #: focus and exposure to set, in the device's units; None leaves them alone
        self.focus = None if section.focus < 0 else section.focus
        self.exposure = None if section.exposure < 0 else section.exposure
        self.log = structlog.get_logger().bind(driver="camera", device=section.device)
        self.kind = "device"
        self._cap = None
        self._latest: CameraFrame | None = None
        self._count = 0
        self._fault: str | None = "not open"
        self._last_frame_t = 0.0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False
        self.ended = False

    @property
    def fault(self) -> str | None:
        """What is wrong: not open, the source ended, frames of the wrong size, or no
        frame for ``timeout_s``; None while frames flow."""
        if self._fault is not None:
            return self._fault
        quiet = self.clock() - self._last_frame_t
        if quiet > self.section.timeout_s:
            return f"camera {self.section.device}: no frame within {self.section.timeout_s} s"
        return None

    def latest(self) -> CameraFrame | None:
        """The newest frame of the configured size (None before the first); never
        blocks. ``index`` counts the frames the camera delivered."""
        return self._latest

    def open(self) -> None:
        """Open and configure the source, start the reader; raises :class:`CameraError`
        for a device, file or folder that does not exist or refuses a setting."""
        if self._thread is not None or self._closed:
            return
        dev = self.section.device
        p = Path(dev)
        if p.is_dir():
            self.kind = "folder"
            self._cap = _Folder(p)
        elif p.is_file():
            self.kind = "file"
            self._cap = cv2.VideoCapture(str(p))
        elif dev.isdigit() or dev.startswith("/dev/"):
            if dev.startswith("/dev/") and not p.exists():
                raise CameraError(f"camera {dev}: no such device")
            self._cap = cv2.VideoCapture(int(dev) if dev.isdigit() else dev, cv2.CAP_V4L2)
        else:
            raise CameraError(f"camera {dev}: no such device, video file or image folder")
        if not self._cap.isOpened():
            raise CameraError(f"camera {dev}: cannot be opened (no frames, or not a camera)")
        if self.kind == "device":
            self._configure()
        self._last_frame_t = self.clock()
        self._fault = None
        self._thread = threading.Thread(target=self._run, name="camera-reader", daemon=True)
        self._thread.start()

    def _set(self, prop: int, value: float, name: str, tolerance: float = 0.5) -> None:
        self._cap.set(prop, value)
        got = self._cap.get(prop)
        if abs(got - value) > tolerance:
            raise CameraError(f"camera {self.section.device}: {name} = {value} refused (the "
                              f"device reports {got})")

    def _configure(self) -> None:
        c = self.section
        fourcc = cv2.VideoWriter_fourcc(*self.fourcc)
        self._set(cv2.CAP_PROP_FOURCC, fourcc, f"fourcc {self.fourcc}")
        self._set(cv2.CAP_PROP_FRAME_WIDTH, c.width, "width")
        self._set(cv2.CAP_PROP_FRAME_HEIGHT, c.height, "height")
        self._cap.set(cv2.CAP_PROP_FPS, c.fps)
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        if self.focus is not None:
            self._cap.set(cv2.CAP_PROP_AUTOFOCUS, 0)
            self._set(cv2.CAP_PROP_FOCUS, self.focus, "focus")
        if self.exposure is not None:
            self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)     # V4L2: 1 = manual
            self._set(cv2.CAP_PROP_EXPOSURE, self.exposure, "exposure")

    def _run(self) -> None:
        period = 1.0 / self.pace_fps if self.pace_fps and self.kind != "device" else 0
        next_t = self.clock()
        c = self.section
        while not self._stop.is_set():
            ok, img = self._cap.read()
            t = self.clock()
            if not ok or img is None:
                if self.kind != "device":
                    self.ended = True
                    self._fault = f"camera {c.device}: the source ended"
                    self.log.info("camera source ended")
                    return
                time.sleep(0.005)
                continue
            self._count += 1
            if (img.shape[1], img.shape[0]) != (c.width, c.height):
                why = (f"camera {c.device}: width x height = {img.shape[1]}x{img.shape[0]}, "
                       f"configured {c.width}x{c.height}")
                if why != self._fault:
                    self.log.warning("frame of unexpected size", fault=why)
                self._fault = why
            else:
                self._latest = CameraFrame(image=img, t_s=t, index=self._count)
                self._last_frame_t = t
                self._fault = None
            if period:
                next_t += period
                self._stop.wait(max(0.0, next_t - self.clock()))

    def close(self) -> None:
        """Stop the reader and release the source; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._cap is not None:
            self._cap.release()

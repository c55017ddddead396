"""USB camera driver: OpenCV on V4L2, MJPG at the configured size, fixed focus and
exposure, the newest frame only.

A reader thread grabs continuously and keeps the latest frame (a camera's driver queue
would otherwise hand out stale frames). ``device`` is a V4L2 device (``/dev/video0``,
``/dev/robot-camera`` or an index), a video file, or a folder of images read in name
order; the same code serves all three, so the driver is tested without a camera. A
missing device, a setting the device refuses and a frame timeout are errors that name
the device and the setting.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import structlog

from drivers.interfaces import CameraFrame
from drivers.sections import CameraSection

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm")
FOURCC = "MJPG"          # what a USB camera streams Full HD at 30 Hz in


class CameraError(RuntimeError):
    """The camera cannot deliver as configured."""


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
        self._read_index = 0
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.ended = False

    def open(self) -> UsbCamera:
        """Open and configure the source, start the reader; raises :class:`CameraError`."""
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
        self._thread = threading.Thread(target=self._run, name="camera-reader", daemon=True)
        self._thread.start()
        return self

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
        while not self._stop.is_set():
            ok, img = self._cap.read()
            t = self.clock()
            if not ok or img is None:
                if self.kind != "device":
                    self.ended = True
                    with self._cond:
                        self._cond.notify_all()
                    return
                time.sleep(0.005)
                continue
            if (img.shape[1], img.shape[0]) != (self.section.width, self.section.height):
                self.log.warning("frame of unexpected size", size=f"{img.shape[1]}x"
                                 f"{img.shape[0]}")
            with self._cond:
                self._count += 1
                self._latest = CameraFrame(image=img, t_s=t, index=self._count)
                self._cond.notify_all()
            if period:
                next_t += period
                self._stop.wait(max(0.0, next_t - self.clock()))

    def read(self, timeout: float | None = None) -> CameraFrame:
        """The newest frame not read before; waits for one up to ``timeout`` s."""
        timeout = self.section.timeout_s if timeout is None else timeout
        with self._cond:
            last = self._read_index
            self._cond.wait_for(lambda: (self._latest is not None and
                                         self._latest.index != last) or self.ended
                                or self._stop.is_set(), timeout)
            f = self._latest
            if f is None or f.index == last:
                why = "the source ended" if self.ended else f"no frame within {timeout} s"
                raise CameraError(f"camera {self.section.device}: {why}")
            if (f.image.shape[1], f.image.shape[0]) != (self.section.width, self.section.height):
                raise CameraError(f"camera {self.section.device}: width x height = "
                                  f"{f.image.shape[1]}x{f.image.shape[0]}, configured "
                                  f"{self.section.width}x{self.section.height}")
            self._read_index = f.index
            return f

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._cap is not None:
            self._cap.release()

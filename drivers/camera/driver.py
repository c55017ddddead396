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
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from drivers.interfaces import CameraFrame
from robot_app.log import get_logger

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm")


class CameraError(RuntimeError):
    """The camera cannot deliver as configured."""


@dataclass(frozen=True)
class CameraConfig:
    """The camera's config section; ``focus`` and ``exposure`` in the device's units,
    None to leave them."""

    device: str = "/dev/robot-camera"
    width: int = 1600
    height: int = 896
    fps: float = 30.0
    fourcc: str = "MJPG"
    focus: float | None = 0.0
    exposure: float | None = None
    timeout_s: float = 1.0
    pace_fps: float | None = None      # files and folders: deliver at this rate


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
    """Implements :class:`drivers.interfaces.Camera`."""

    def __init__(self, cfg: CameraConfig, clock: Callable[[], float] = time.monotonic) -> None:
        self.cfg = cfg
        self.clock = clock
        self.log = get_logger(driver="camera", device=cfg.device)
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
        dev = self.cfg.device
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
            raise CameraError(f"camera {self.cfg.device}: {name} = {value} refused (the "
                              f"device reports {got})")

    def _configure(self) -> None:
        c = self.cfg
        fourcc = cv2.VideoWriter_fourcc(*c.fourcc)
        self._set(cv2.CAP_PROP_FOURCC, fourcc, f"fourcc {c.fourcc}")
        self._set(cv2.CAP_PROP_FRAME_WIDTH, c.width, "width")
        self._set(cv2.CAP_PROP_FRAME_HEIGHT, c.height, "height")
        self._cap.set(cv2.CAP_PROP_FPS, c.fps)
        self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        if c.focus is not None:
            self._cap.set(cv2.CAP_PROP_AUTOFOCUS, 0)
            self._set(cv2.CAP_PROP_FOCUS, c.focus, "focus")
        if c.exposure is not None:
            self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)     # V4L2: 1 = manual
            self._set(cv2.CAP_PROP_EXPOSURE, c.exposure, "exposure")

    def _run(self) -> None:
        period = 1.0 / self.cfg.pace_fps if self.cfg.pace_fps and self.kind != "device" else 0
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
            if (img.shape[1], img.shape[0]) != (self.cfg.width, self.cfg.height):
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
        timeout = self.cfg.timeout_s if timeout is None else timeout
        with self._cond:
            last = self._read_index
            self._cond.wait_for(lambda: (self._latest is not None and
                                         self._latest.index != last) or self.ended
                                or self._stop.is_set(), timeout)
            f = self._latest
            if f is None or f.index == last:
                why = "the source ended" if self.ended else f"no frame within {timeout} s"
                raise CameraError(f"camera {self.cfg.device}: {why}")
            if (f.image.shape[1], f.image.shape[0]) != (self.cfg.width, self.cfg.height):
                raise CameraError(f"camera {self.cfg.device}: width x height = "
                                  f"{f.image.shape[1]}x{f.image.shape[0]}, configured "
                                  f"{self.cfg.width}x{self.cfg.height}")
            self._read_index = f.index
            return f

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        if self._cap is not None:
            self._cap.release()

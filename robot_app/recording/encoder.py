"""Image encoding off the control loop: a JPEG of a 1600 x 896 frame costs about a base
period, so frames go to one worker thread, and a frame that finds it busy is dropped and
counted (the recording's images are for people, not for replaying the sensor)."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

import cv2
import numpy as np

from robot_app.background import lower_this_thread

Job = tuple[Callable[[], np.ndarray], int, Callable[[bytes, int], None]]


class JpegWorker:
    """``submit(make, t_ns, done)``: ``make()`` (drawing included) and the JPEG encoding
    run on the worker; ``done(jpeg_bytes, t_ns)`` is called there with the result."""

    def __init__(self, quality: int, depth: int = 2) -> None:
        self.quality = int(quality)
        self.dropped = 0
        self.errors = 0
        self._queue: queue.Queue[Job | None] = queue.Queue(maxsize=depth)
        self._thread = threading.Thread(target=self._run, name="jpeg-encoder", daemon=True)
        self._thread.start()

    def submit(self, make: Callable[[], np.ndarray], t_ns: int,
               done: Callable[[bytes, int], None]) -> bool:
        """Queue one image; False (and counted) when the worker is still busy."""
        try:
            self._queue.put_nowait((make, t_ns, done))
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _run(self) -> None:
        lower_this_thread()
        while True:
            job = self._queue.get()
            if job is None:
                return
            make, t_ns, done = job
            try:
                ok, buf = cv2.imencode(".jpg", make(), [cv2.IMWRITE_JPEG_QUALITY, self.quality])
                if ok:
                    done(buf.tobytes(), t_ns)
                else:
                    self.errors += 1
            except Exception:          # a bad image must not end the worker
                self.errors += 1

    def close(self, timeout_s: float = 5.0) -> None:
        """Encode what is queued, then stop the worker."""
        try:
            self._queue.put(None, timeout=timeout_s)
        except queue.Full:
            return
        self._thread.join(timeout_s)

"""The drivers' configuration sections, ``[base]``, ``[laser]`` and ``[camera]``: each
key's type, bounds and meaning, declared once.

They live with the drivers, which take them directly; ``robot_app.config`` reads them
from the TOML file with the same checks as every other section. The defaults are the
shipped ``config/robot.toml`` (a test keeps them equal); the file must still give every
key. :meth:`check` rules that span keys raise :class:`ValueError` with the whole message.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field
from typing import Any


def key(doc: str, *, default: Any = MISSING, above: float | None = None,
        below: float | None = None, minval: float | None = None,
        maxval: float | None = None, choices: tuple[str, ...] | None = None) -> Any:
    """Declare a config key: its documentation, an optional default (for building a
    section in code), numeric bounds or allowed words."""
    return field(default=default,
                 metadata={"doc": doc, "above": above, "below": below, "minval": minval,
                           "maxval": maxval, "choices": choices})


@dataclass(frozen=True)
class BaseSection:
    """The mobile base."""

    driver: str = key("which base: kobuki (the serial driver), fake (in-process) or sim "
                      "(the simulator's)", default="kobuki", choices=("kobuki", "fake", "sim"))
    port: str = key("serial port of the Kobuki (udev link /dev/kobuki)", default="/dev/kobuki")
    cmd_timeout_s: float = key("zero velocity when no command came for this long (s)",
                               default=0.6, above=0, maxval=10)
    feedback_timeout_s: float = key("no feedback for this long is a fault (s)", default=0.5,
                                    above=0, maxval=10)
    reconnect_s: float = key("pause between attempts to reopen a lost port (s)", default=0.5,
                             above=0, maxval=60)


@dataclass(frozen=True)
class LaserSection:
    """The laser scanner."""

    driver: str = key("which laser: hokuyo (SCIP 2.0), fake or sim (the simulator's)",
                      default="hokuyo", choices=("hokuyo", "fake", "sim"))
    port: str = key("serial port of the URG-04LX (udev link /dev/hokuyo)",
                    default="/dev/hokuyo")
    first_step: int = key("first scan step (URG-04LX: 44)", default=44, minval=0, maxval=1080)
    last_step: int = key("last scan step (URG-04LX: 725)", default=725, minval=0, maxval=1080)
    stall_s: float = key("a stream silent this long is reset (s)", default=0.5, above=0,
                         maxval=10)
    mount_x_m: float = key("the laser's centre ahead of the base's centre, for mapping (m)",
                           default=0.1, minval=-1, maxval=1)
    max_range_m: float = key("farthest range the laser reports (URG-04LX: 5.6 m); beams "
                             "without a return clear the map up to it", default=5.6, above=0,
                             maxval=100)

    def check(self, where: str) -> None:
        if self.last_step < self.first_step:
            raise ValueError(f"{where} [laser] last_step = {self.last_step}: must not be "
                             f"below first_step = {self.first_step}")


@dataclass(frozen=True)
class CameraSection:
    """The USB camera."""

    driver: str = key("which camera: usb (OpenCV V4L2, also video files and image "
                      "folders), fake or sim (the simulator's)", default="usb",
                      choices=("usb", "fake", "sim"))
    device: str = key("V4L2 device (udev link /dev/robot-camera), video file or image folder",
                      default="/dev/robot-camera")
    width: int = key("frame width (px)", default=1600, minval=16, maxval=8192)
    height: int = key("frame height (px)", default=896, minval=16, maxval=8192)
    fps: float = key("frame rate (1/s)", default=30.0, above=0, maxval=240)
    focus: float = key("fixed focus in the device's units; -1 leaves it alone", default=0.0,
                       minval=-1, maxval=10000)
    exposure: float = key("fixed exposure in the device's units; -1 leaves auto exposure",
                          default=-1.0, minval=-1, maxval=100000)
    timeout_s: float = key("no frame for this long is an error (s)", default=1.0, above=0,
                           maxval=60)

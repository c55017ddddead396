"""Drivers built from their config sections; real, fake and simulated ones are
interchangeable because they implement the same interfaces.

The simulator's drivers live above the drivers (in ``sim/``, which needs perception and
the physics), so they come from a provider handed in by the caller: an object with
``base(section)``, ``laser(section)`` and ``camera(section)`` methods (``sim.provider.
SimDrivers``). Without one, ``driver = "sim"`` is an error naming the section.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any, Protocol

from drivers.camera.driver import UsbCamera
from drivers.fakes import FakeBase, FakeCamera, FakeLaser
from drivers.hokuyo.driver import HokuyoLaser
from drivers.interfaces import BaseError, CameraError, DriverError, LaserError
from drivers.kobuki.driver import KobukiBase
from drivers.sections import BaseSection, CameraSection, LaserSection

Clock = Callable[[], float]


class SimProvider(Protocol):
    """Builds the simulator's drivers from the same config sections."""

    def base(self, section: BaseSection) -> Any: ...
    def laser(self, section: LaserSection) -> Any: ...
    def camera(self, section: CameraSection) -> Any: ...


def _sim_only(name: str, error: type[DriverError]) -> DriverError:
    return error(f'[{name}] driver = "sim" runs only inside the simulator '
                 f"(robot-app run --sim SCENE)")


def _unknown(name: str, driver: str, choices: str, error: type[DriverError]) -> DriverError:
    return error(f"[{name}] driver = {driver!r}: must be one of {choices}")


def make_base(section: BaseSection, clock: Clock = time.monotonic,
              sim: SimProvider | None = None):
    """The base ``section.driver`` names: kobuki, fake or sim (from ``sim``); not yet
    open. Raises :class:`BaseError` (a :class:`DriverError`) for sim without ``sim``."""
    if section.driver == "kobuki":
        return KobukiBase(section, clock)
    if section.driver == "fake":
        return FakeBase(clock, section.cmd_timeout_s)
    if section.driver == "sim":
        if sim is None:
            raise _sim_only("base", BaseError)
        return sim.base(section)
    raise _unknown("base", section.driver, "kobuki, fake, sim", BaseError)


def make_laser(section: LaserSection, clock: Clock = time.monotonic,
               sim: SimProvider | None = None):
    """The laser ``section.driver`` names: hokuyo, fake or sim (from ``sim``); not yet
    open. Raises :class:`LaserError` for sim without ``sim``."""
    if section.driver == "hokuyo":
        return HokuyoLaser(section, clock)
    if section.driver == "fake":
        return FakeLaser(clock)
    if section.driver == "sim":
        if sim is None:
            raise _sim_only("laser", LaserError)
        return sim.laser(section)
    raise _unknown("laser", section.driver, "hokuyo, fake, sim", LaserError)


def make_camera(section: CameraSection, clock: Clock = time.monotonic,
                sim: SimProvider | None = None, frames: Iterable = ()):
    """The camera ``section.driver`` names: usb, fake (showing ``frames`` at ``[camera]
    fps``) or sim; not yet open. Raises :class:`CameraError` for sim without ``sim``."""
    if section.driver == "usb":
        return UsbCamera(section, clock)
    if section.driver == "fake":
        return FakeCamera(clock, frames, section.fps)
    if section.driver == "sim":
        if sim is None:
            raise _sim_only("camera", CameraError)
        return sim.camera(section)
    raise _unknown("camera", section.driver, "usb, fake, sim", CameraError)

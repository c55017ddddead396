"""What a behaviour sees: the robot's context (drivers, motors, store, maps, config) and
each tick's inputs. The process builds both; behaviours only read them, command the
motors, and return events."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from drivers.interfaces import Base, BaseFeedback, Camera, CameraFrame, Laser, LaserScan, Pose2D
from robot_app.config import Config
from robot_app.errors import RobotAppError
from robot_app.faults import Faults
from robot_app.mapping.localise import Localiser
from robot_app.planning.grid import OccupancyGrid
from robot_app.statedir import StateDir


class Motors(Protocol):
    """The base's motors behind the safety gate: a drive is refused while it is shut."""

    def drive(self, v_m_s: float, omega_rad_s: float) -> None: ...
    def stop(self) -> None: ...


@dataclass(frozen=True)
class Inputs:
    """One tick's data: the loop time (s), the machine's state, the newest base
    feedback, and the scan and frame that arrived since the last tick (None if none)."""

    now: float
    state: str
    feedback: BaseFeedback | None
    scan: LaserScan | None = None
    frame: CameraFrame | None = None
    scan_age_s: float = float("inf")
    feedback_age_s: float = float("inf")
    #: the laser driver's fault (its port lost, its stream stalled), None while it scans
    laser_fault: str | None = None


@dataclass
class DriveRequest:
    """A DRIVE: speeds (m/s, rad/s) held until ``until_s`` (loop time, s)."""

    v_m_s: float
    omega_rad_s: float
    until_s: float


@dataclass
class Context:
    config: Config
    motors: Motors
    base: Base
    laser: Laser
    camera: Camera | None
    state_dir: StateDir
    faults: Faults
    emit: Callable[[str], None]                 # a '//' line to the port and the log
    request_exit: Callable[[], None]
    drive: DriveRequest | None = None
    current_map: OccupancyGrid | None = None
    current_map_name: str | None = None
    pose_offset: Pose2D = field(default_factory=Pose2D)   # map frame <- odometry frame
    mapper: Any = None                          # the live mapper while mapping
    localiser: Any = None                       # scan-to-map matching on the current map
    telemetry: Any = None                       # the recording and live view, if any
    extra: dict[str, Any] = field(default_factory=dict)

    def use_map(self, grid: OccupancyGrid, name: str | None, pose: Pose2D) -> None:
        """Make ``grid`` the current map and localise on it from ``pose`` (map frame)."""
        self.current_map, self.current_map_name = grid, name
        try:
            self.localiser = Localiser(grid, pose, self.config.laser.mount_x_m,
                                       self.config.laser.max_range_m)
        except RobotAppError as exc:
            self.localiser = None
            self.emit(f"not localising on map {name or '(unsaved)'}: {exc}")

"""Configuration: ``config/robot.toml`` into typed, frozen dataclasses.

Every key is declared once, with its type, bounds and meaning: here, or, for the sections
the drivers take directly ([base], [laser], [camera]), in :mod:`drivers.sections`.
Unknown sections, unknown keys, missing keys, wrong types and out-of-range values are
errors of the form ``config/robot.toml [robot] radius_m = -0.1: must be above 0``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.sections import BaseSection, CameraSection, LaserSection, key
from robot_app.errors import ConfigError
from robot_app.files import read_text

#: Where the default configuration lives in a source checkout.
DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "config" / "robot.toml"
#: The sensor's calibration files beside it: the camera and the foam.
DEFAULT_CAMERA = DEFAULT_CONFIG_PATH.parent / "camera.toml"
DEFAULT_FOAM = DEFAULT_CONFIG_PATH.parent / "foam_pur.toml"


@dataclass(frozen=True)
class RobotConfig:
    """The platform."""

    radius_m: float = key("robot radius r_rob (m): the disc the planner keeps free", above=0,
                          maxval=5)
    v_max_m_s: float = key("top speed v_max in open space (m/s)", above=0, maxval=5)
    v_min_m_s: float = key("crawl speed v_min at r_rob from an obstacle (m/s)", above=0,
                           maxval=5)
    push_capability_n: float = key("the most the platform pushes (N): a probe stops there, "
                                   "and an object that needs more is fixed for it", above=0,
                                   maxval=1000)

    def check(self, where: str) -> None:
        if self.v_min_m_s > self.v_max_m_s:
            raise ConfigError(f"{where} [robot] v_min_m_s = {self.v_min_m_s}: must not be above "
                              f"v_max_m_s = {self.v_max_m_s}")


@dataclass(frozen=True)
class MapConfig:
    """How bare images without a map_server YAML (the ipa maps) are read."""

    bare_resolution_m: float = key("cell size of an image given without YAML (m/px)", above=0,
                                   maxval=10)
    bare_free_min_gray: int = key("gray level from which a bare image's pixel is free; darker "
                                  "pixels are occupied (0-255)", minval=0, maxval=255)


@dataclass(frozen=True)
class GraphConfig:
    """The global navigation graph (SPEC section 8)."""

    stub_length_m: float = key("skeleton stubs (dead ends) shorter than this are pruned (m)",
                               minval=0, maxval=100)
    connection_spacing_m: float = key("spacing of the connection nodes kept along long edges "
                                      "for display and local planning (m); 0 = none",
                                      minval=0, maxval=1000)


@dataclass(frozen=True)
class CandidatesSection:
    """Which occupied regions of the map are objects worth probing (SPEC section 11)."""

    min_size_m: float = key("smallest footprint side of a candidate (m)", above=0, maxval=10)
    max_size_m: float = key("largest footprint side of a candidate (m)", above=0, maxval=10)

    def check(self, where: str) -> None:
        if self.max_size_m < self.min_size_m:
            raise ConfigError(f"{where} [candidates] max_size_m = {self.max_size_m}: must not "
                              f"be below min_size_m = {self.min_size_m}")


@dataclass(frozen=True)
class SceneSection:
    """Scene tracking around the rod (SPEC section 6)."""

    approach_top: float = key("top of the band ahead watched for obstacles, as a fraction of "
                              "the image height (0 is the top row)", minval=0, maxval=1)
    approach_bottom: float = key("bottom of that band (fraction of the image height); a "
                                 "larger fraction than approach_top, the row lying below it",
                                 minval=0, maxval=1)
    approach_scale: float = key("the band is downscaled by this before the floor's "
                                "background model", above=0, maxval=1)
    floor_drop_m: float = key("the floor below the rod's top surface (m), for ego-motion",
                              minval=0, maxval=0.5)

    def check(self, where: str) -> None:
        if self.approach_bottom <= self.approach_top:
            raise ConfigError(f"{where} [scene] approach_bottom = {self.approach_bottom}: "
                              f"must be greater than approach_top = {self.approach_top} "
                              f"(the band's bottom row lies below its top row)")


#: What a base button may do: a machine event, or ``mapping_toggle`` (start mapping, or
#: stop it while it runs), or nothing.
BUTTON_ACTIONS = ("stop", "reset", "mapping_start", "mapping_stop", "mapping_toggle",
                  "shutdown", "none")


@dataclass(frozen=True)
class ProcessSection:
    """The robot process (``robot-app run``)."""

    boot_timeout_s: float = key("boot waits this long for base feedback and a laser scan, "
                                "then reports a fault and stays up (s)", above=0, maxval=600)
    laser_silent_s: float = key("a laser silent this long while the robot moves stops it (s)",
                                above=0, maxval=10)
    budget_s: float = key("a loop callback that runs longer than this is logged with its "
                          "name and duration (s)", above=0, maxval=10)
    battery_low_v: float = key("below this battery voltage (V) for battery_low_s the robot "
                               "stops exploring and refuses EXPLORE, until it is charged "
                               "back above it by battery_hysteresis_v", minval=0, maxval=60)
    battery_low_s: float = key("... held this long (s), so a current spike is no alarm",
                               minval=0, maxval=600)
    battery_hysteresis_v: float = key("... and cleared this far above it (V)", minval=0,
                                      maxval=10)
    probes_max_mb: float = key("probe recordings (camera frames, for replaying a probe) are "
                               "kept up to this much disk (MB), the oldest deleted first; "
                               "0 keeps every one", minval=0, maxval=1e7)
    record_probes: bool = key("record each probe's frames to the state directory (and the "
                              "recording's probe channel), for replaying it with robot-app "
                              "tag; false records none")


@dataclass(frozen=True)
class CommandsSection:
    """The operator's command port."""

    port: str = key("serial device of the command port, or \"pty\": a pseudo-terminal "
                    "linked at <state dir>/robot.tty")
    baud: int = key("baud rate of a serial command port", minval=300, maxval=4000000)


@dataclass(frozen=True)
class TeleopSection:
    """Driving by hand with DRIVE."""

    max_v_m_s: float = key("fastest DRIVE V accepted (m/s; the Kobuki reaches 0.7)", above=0,
                           maxval=2)
    max_omega_rad_s: float = key("fastest DRIVE W accepted (rad/s; the Kobuki reaches 3.1)",
                                 above=0, maxval=10)
    max_t_s: float = key("longest DRIVE T accepted (s)", above=0, maxval=3600)


@dataclass(frozen=True)
class ButtonsSection:
    """What the base's buttons do; a press counts after ``debounce_s`` of steady contact."""

    B0: str = key("button B0's action", choices=BUTTON_ACTIONS)
    B1: str = key("button B1's action", choices=BUTTON_ACTIONS)
    B2: str = key("button B2's action", choices=BUTTON_ACTIONS)
    debounce_s: float = key("a press or a release counts after this long steady (s)",
                            minval=0, maxval=1)


#: The recording's channels, by name (``[recording] channels_off`` takes these).
RECORDING_CHANNELS = ("scan", "tf", "pose", "map", "route", "path", "camera", "overlay",
                      "foam", "state", "commands", "log", "faults", "tags", "probe")
COMPRESSIONS = ("zstd", "lz4", "none")


@dataclass(frozen=True)
class RecordingSection:
    """MCAP recordings of every run, in <state dir>/recordings/."""

    enabled: bool = key("record every run as MCAP")
    compression: str = key("chunk compression", choices=COMPRESSIONS)
    flush_s: float = key("a chunk is closed and written at least this often (s): a crash "
                         "loses no more", above=0, maxval=2)
    max_file_mb: float = key("a recording is closed and a new one begun at this size (MB)",
                             above=0, maxval=1e6)
    max_file_age_s: float = key("... or after this long (s)", above=0, maxval=1e7)
    max_total_mb: float = key("recordings are kept up to this much disk (MB), the oldest "
                              "deleted first; 0 keeps every one", minval=0, maxval=1e8)
    camera_hz: float = key("camera frames recorded as JPEG this often (Hz; 0: none)",
                           minval=0, maxval=60)
    overlay_hz: float = key("the foam overlay image this often while the rod is read (Hz; "
                            "0: none)", minval=0, maxval=60)
    jpeg_quality: int = key("JPEG quality of the camera and overlay images (1..100)",
                            minval=1, maxval=100)
    channels_off: tuple = key("channels not recorded nor served: any of "
                              + ", ".join(RECORDING_CHANNELS), choices=RECORDING_CHANNELS)

    def check(self, where: str) -> None:
        if self.max_total_mb and self.max_file_mb > self.max_total_mb:
            raise ValueError(f"{where} [recording] max_file_mb = {self.max_file_mb:g}: must "
                             f"not be above max_total_mb = {self.max_total_mb:g} (the file "
                             f"being written counts too)")


@dataclass(frozen=True)
class ViewerSection:
    """The live view: a Foxglove WebSocket server."""

    enabled: bool = key("serve the live view")
    host: str = key("address to listen on (127.0.0.1: this machine only; 0.0.0.0: every "
                    "network)")
    port: int = key("TCP port (Foxglove's default: 8765)", minval=1, maxval=65535)


@dataclass(frozen=True)
class Config:
    """The whole robot configuration; one attribute per TOML section."""

    robot: RobotConfig
    map: MapConfig
    graph: GraphConfig
    candidates: CandidatesSection
    base: BaseSection
    laser: LaserSection
    camera: CameraSection
    scene: SceneSection
    process: ProcessSection
    commands: CommandsSection
    teleop: TeleopSection
    buttons: ButtonsSection
    recording: RecordingSection
    viewer: ViewerSection
    source: str = "<defaults>"


_SECTIONS: dict[str, type] = {"robot": RobotConfig, "map": MapConfig, "graph": GraphConfig,
                              "candidates": CandidatesSection, "base": BaseSection,
                              "laser": LaserSection, "camera": CameraSection,
                              "scene": SceneSection, "process": ProcessSection,
                              "commands": CommandsSection, "teleop": TeleopSection,
                              "buttons": ButtonsSection, "recording": RecordingSection,
                              "viewer": ViewerSection}


def _fmt(value: Any) -> str:
    return repr(value) if isinstance(value, str) else str(value).lower() \
        if isinstance(value, bool) else str(value)


def _check_value(where: str, section: str, f: dataclasses.Field, value: Any) -> Any:
    place = f"{where} [{section}] {f.name} = {_fmt(value)}"
    if f.type in ("float", float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{place}: must be a number")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{place}: must be finite")
    elif f.type in ("int", int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{place}: must be an integer")
    elif f.type in ("str", str):
        if not isinstance(value, str):
            raise ConfigError(f"{place}: must be a string")
        choices = f.metadata.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{place}: must be one of {', '.join(choices)}")
        if not value:
            raise ConfigError(f"{place}: must not be empty")
        return value
    elif f.type in ("tuple", tuple):
        # a list of words (TOML array of strings), each one of the key's choices
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{place}: must be a list of strings")
        choices = f.metadata.get("choices")
        for v in value:
            if choices and v not in choices:
                raise ConfigError(f"{place}: {v!r} is not one of {', '.join(choices)}")
        return tuple(value)
    elif f.type in ("bool", bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{place}: must be true or false")
        return value
    m = f.metadata
    if m.get("above") is not None and not value > m["above"]:
        raise ConfigError(f"{place}: must be above {_fmt(m['above'])}")
    if m.get("below") is not None and not value < m["below"]:
        raise ConfigError(f"{place}: must be below {_fmt(m['below'])}")
    if m.get("minval") is not None and value < m["minval"]:
        raise ConfigError(f"{place}: must be at least {_fmt(m['minval'])}")
    if m.get("maxval") is not None and value > m["maxval"]:
        raise ConfigError(f"{place}: must be at most {_fmt(m['maxval'])}")
    return value


def _reject_unknown(given: dict, known: dict, place: Callable[[str], str]) -> None:
    for k in given:
        if k not in known:
            raise ConfigError(f"{place(k)} (known: {', '.join(known)})")


def _build_section(where: str, name: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} [{name}]: must be a table of keys")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _reject_unknown(table, fields, lambda k: f"{where} [{name}] {k}: unknown key")
    values = {}
    for fname, f in fields.items():
        if fname not in table:
            raise ConfigError(f"{where} [{name}] {fname}: missing (required: "
                              f"{f.metadata['doc']})")
        values[fname] = _check_value(where, name, f, table[fname])
    obj = cls(**values)
    if hasattr(obj, "check"):
        try:
            obj.check(where)
        except ValueError as exc:
            # the drivers' sections cannot raise ConfigError (drivers/ stands below
            # robot_app): their rules raise ValueError with the whole message
            raise ConfigError(str(exc)) from None
    return obj


def parse_config(data: dict[str, Any], where: str) -> Config:
    """Validate a parsed TOML document; ``where`` names it in error messages."""
    _reject_unknown(data, _SECTIONS, lambda k: f"{where} [{k}]: unknown section")
    sections = {}
    for name, cls in _SECTIONS.items():
        if name not in data:
            raise ConfigError(f"{where} [{name}]: missing section")
        sections[name] = _build_section(where, name, cls, data[name])
    return Config(**sections, source=where)


def load_config(path: str | os.PathLike[str] | None = None) -> Config:
    """Load and validate a configuration file (default: the checkout's ``config/robot.toml``).

    ``$ROBOT_APP_CONFIG`` names the file when ``path`` is None.
    """
    if path is None:
        path = os.environ.get("ROBOT_APP_CONFIG") or DEFAULT_CONFIG_PATH
    where = str(path)
    text = read_text(path, ConfigError, "file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML ({exc})") from None
    return parse_config(data, where)


def documented_keys() -> dict[str, dict[str, str]]:
    """Every section and key with its documentation, for README and tests."""
    return {name: {f.name: f.metadata["doc"] for f in dataclasses.fields(cls)}
            for name, cls in _SECTIONS.items()}

"""Laser logs: CARMEN (FLASER, ODOM) and the MINES rover format (``../shared/logs``).

A scan carries its time (s), ranges (m, NaN where there was no return), beam angles
(rad, CCW, 0 ahead), the odometry pose of the robot and the laser's mounting offset
ahead of the robot's origin (m). A malformed line is an error naming the file and line.
"""

from __future__ import annotations

import gzip
import math
import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.interfaces import Pose2D, advance
from robot_app.errors import RobotAppError


class LogError(RobotAppError):
    """A log file cannot be read."""


@dataclass(frozen=True)
class LogScan:
    t_s: float
    ranges_m: np.ndarray
    angles_rad: np.ndarray
    odometry: Pose2D
    laser_offset_m: float = 0.0
    logged_pose: Pose2D | None = None        # CARMEN's corrected pose, when given
    max_range_m: float = 40.0


def _lines(path: Path):
    try:
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt", encoding="latin-1") as fh:
            yield from enumerate(fh, start=1)
    except FileNotFoundError:
        raise LogError(f"{path}: no such log file") from None
    except (OSError, EOFError) as exc:
        raise LogError(f"{path}: cannot read ({exc})") from None
    except zlib.error as exc:
        raise LogError(f"{path}: corrupt gzip data ({exc})") from None


def _floats(path: Path, n: int, toks: list[str], what: str) -> list[float]:
    try:
        vals = [float(t) for t in toks]
    except ValueError:
        raise LogError(f"{path}: line {n}: {what} holds a field that is not a number") \
            from None
    if not all(math.isfinite(v) for v in vals):
        raise LogError(f"{path}: line {n}: {what} holds a non-finite number")
    return vals


CARMEN_MAX_RANGE_M = 40.0
#: the farthest a logged pose may lie from the origin (m): a building, not a continent
MAX_POSITION_M = 1e5
#: how far a scan's time may fall behind the one before (s): real logs jitter by up to
#: a second (the Intel log by 0.86 s), more is a spliced log or a clock reset
BACKWARDS_S = 5.0


def read_carmen(path: str | os.PathLike[str]) -> list[LogScan]:
    """FLASER scans of a CARMEN log (plain or .gz); beam i of n at -90 deg + i * 180/n."""
    p = Path(path)
    scans = []
    for n, line in _lines(p):
        toks = line.split()
        if not toks or toks[0].startswith("#") or toks[0] != "FLASER":
            continue
        if len(toks) < 2:
            raise LogError(f"{p}: line {n}: FLASER without a beam count")
        try:
            k = int(toks[1])
        except ValueError:
            raise LogError(f"{p}: line {n}: FLASER beam count {toks[1]!r} is not a number") \
                from None
        if k <= 0 or len(toks) != 2 + k + 9:
            raise LogError(f"{p}: line {n}: FLASER with {k} beams needs {2 + k + 9} fields, "
                           f"got {len(toks)}")
        vals = _floats(p, n, toks[2:2 + k + 6] + [toks[2 + k + 6]], "FLASER")
        r = np.array(vals[:k])
        x, y, th, ox, oy, oth, t = vals[k:k + 7]
        for name, v in (("x", x), ("y", y), ("odom_x", ox), ("odom_y", oy)):
            if abs(v) > MAX_POSITION_M:
                raise LogError(f"{p}: line {n}: FLASER {name} = {v:g}: must be within "
                               f"{MAX_POSITION_M:g} m of the origin")
        if scans and t < scans[-1].t_s - BACKWARDS_S:
            raise LogError(f"{p}: line {n}: FLASER timestamp {t:.6f} is {scans[-1].t_s - t:g} "
                           f"s before the previous scan's: a log's time runs forwards (two "
                           f"logs spliced, or a clock reset?)")
        step = math.pi / k if k != 181 else math.pi / 180
        angles = -math.pi / 2 + step * np.arange(k)
        ranges = np.where((r > 0) & (r < CARMEN_MAX_RANGE_M), r, np.nan)
        scans.append(LogScan(t, ranges, angles, Pose2D(ox, oy, oth), 0.0, Pose2D(x, y, th),
                             CARMEN_MAX_RANGE_M))
    if not scans:
        raise LogError(f"{p}: no FLASER lines (is it a CARMEN log?)")
    return scans


ROVER_WHEEL_R_M = 0.077
ROVER_HALF_AXLE_M = 0.165
ROVER_TICKS_PER_REV = 2000
ROVER_LASER_OFFSET_M = 0.145
ROVER_BEAMS = 682
ROVER_BAD_END_BEAMS = 70       # at each end of the scan: unreliable on this rover
ROVER_MAX_RANGE_M = 5.6        # the URG-04LX's reach


def read_rover(path: str | os.PathLike[str]) -> list[LogScan]:
    """The MINES rover log: one scan a line, wheel ticks integrated to dead reckoning; the
    70 beams at each end of the scan, unreliable on that rover, read as no return."""
    p = Path(path)
    scans = []
    pose = Pose2D()
    last: tuple[float, float] | None = None
    angles = np.radians(-120.0 + np.arange(ROVER_BEAMS) * 240.0 / (ROVER_BEAMS - 1))
    k_rad = 2 * math.pi / ROVER_TICKS_PER_REV
    for n, line in _lines(p):
        toks = line.split()
        if not toks:
            continue
        if len(toks) < 24 + ROVER_BEAMS:
            raise LogError(f"{p}: line {n}: a rover line needs {24 + ROVER_BEAMS} fields, got "
                           f"{len(toks)}")
        vals = _floats(p, n, toks[:24 + ROVER_BEAMS], "the rover line")
        t = vals[0] / 1e6
        left, right = vals[2], vals[3]
        if last is not None:
            dl, dr = (left - last[0]) * k_rad, (right - last[1]) * k_rad
            ds = ROVER_WHEEL_R_M * (dl + dr) / 2
            dth = ROVER_WHEEL_R_M * (dr - dl) / (2 * ROVER_HALF_AXLE_M)
            pose = advance(pose, ds, dth)
            if not (abs(pose.x) <= MAX_POSITION_M and abs(pose.y) <= MAX_POSITION_M
                    and math.isfinite(pose.theta)):
                raise LogError(f"{p}: line {n}: the wheel ticks ({left:g}, {right:g}) put the "
                               f"robot beyond {MAX_POSITION_M:g} m from its start")
        last = (left, right)
        r = np.array(vals[24:24 + ROVER_BEAMS]) / 1000.0
        # 0 is the URG's "no return"; beyond its range a reading is no reading either
        ranges = np.where((r > 0) & (r <= ROVER_MAX_RANGE_M), r, np.nan)
        ranges[:ROVER_BAD_END_BEAMS] = ranges[-ROVER_BAD_END_BEAMS:] = np.nan
        scans.append(LogScan(t, ranges, angles, pose, ROVER_LASER_OFFSET_M, None,
                             ROVER_MAX_RANGE_M))
    if not scans:
        raise LogError(f"{p}: no scan lines")
    return scans

"""The haptic tag (SPEC section 7): what probing an object taught the robot.

Properties are None when undefined (the phase that measures them never happened), never
0 by accident. The JSON form uses the keys ``static_friction_n``, ``dynamic_friction_n``,
``deceleration_s``, ``drift``, ``deformability``, ``rotation_rad_per_m``, ``primitive``,
``fixed``, ``fall``, ``explorations``, ``failures``, and the evidence behind them,
``frames`` (camera frames in contact, up to the stop), ``travel_m`` (the platform's
travel from the touch to the stop, m) and ``odometry_travel_m`` (the part of it the
wheels' odometry measured where the camera could not see the floor, m), summed over the
explorations; a missing key is undefined (evidence: 0).
Refining with a new exploration keeps running means of the numeric properties (over the
explorations that measured them) and majority votes of the fixed and fall events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from robot_app.errors import RobotAppError

NUMERIC = ("static_friction_n", "dynamic_friction_n", "deceleration_s", "drift",
           "deformability", "rotation_rad_per_m")
EVENTS = ("fixed", "fall")
PRIMITIVES = ("line", "segment", "corner", "circle")


class TagError(RobotAppError):
    """A tag in a file or a request is malformed."""


@dataclass(frozen=True)
class HapticTag:
    """Static friction HF (N), dynamic friction HF' (N), deceleration HI (s), drift HS
    (m/m), deformability HD (0 rigid .. 1), rotation HR (rad/m), the fitted primitive's
    kind, fixed and fall events, and the exploration and failure counters."""

    static_friction_n: float | None = None
    dynamic_friction_n: float | None = None
    deceleration_s: float | None = None
    drift: float | None = None
    deformability: float | None = None
    rotation_rad_per_m: float | None = None
    primitive: str | None = None
    fixed: bool | None = None
    fall: bool | None = None
    explorations: int = 0
    failures: int = 0
    frames: int = 0             # camera frames in contact behind the tag
    travel_m: float = 0.0       # platform travel in contact behind the tag (m)
    odometry_travel_m: float = 0.0  # ... of it measured by odometry alone (m)
    # per-property sample counts and event counts behind the running estimates
    samples: dict[str, int] = field(default_factory=dict, compare=False)

    @property
    def measured(self) -> bool:
        """Some exploration of it measured something (not every one failed)."""
        return self.explorations > self.failures

    @property
    def movable(self) -> bool:
        """Known to move when pushed: explored, not fixed, does not fall."""
        return self.explorations > 0 and self.fixed is False and self.fall is not True

    @property
    def success_probability(self) -> float:
        """Laplace estimate from the counters: (successes + 1) / (explorations + 2)."""
        return (self.explorations - self.failures + 1) / (self.explorations + 2)

    # --- JSON -----------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {k: getattr(self, k) for k in NUMERIC + ("primitive",) + EVENTS
                               if getattr(self, k) is not None}
        out["explorations"] = self.explorations
        out["failures"] = self.failures
        if self.frames:
            out["frames"] = self.frames
            out["travel_m"] = self.travel_m
            if self.odometry_travel_m:
                out["odometry_travel_m"] = self.odometry_travel_m
        return out

    @classmethod
    def from_json(cls, doc: Any, where: str = "tag") -> HapticTag:
        if not isinstance(doc, dict):
            raise TagError(f"{where}: must be an object with tag keys")
        known = set(NUMERIC) | set(EVENTS) | {"primitive", "explorations", "failures",
                                               "frames", "travel_m", "odometry_travel_m"}
        extra = sorted(set(doc) - known)
        if extra:
            raise TagError(f"{where}: unknown key(s) {', '.join(extra)} (known: "
                           f"{', '.join(sorted(known))})")
        kw: dict[str, Any] = {}
        for k in NUMERIC:
            v = doc.get(k)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise TagError(f"{where}.{k} = {v!r}: must be a finite number or absent")
            if k not in ("drift", "rotation_rad_per_m") and v < 0:
                raise TagError(f"{where}.{k} = {v}: must not be negative")
            kw[k] = float(v)
        if kw.get("deformability", 0.0) > 1.0:
            raise TagError(f"{where}.deformability = {kw['deformability']}: must be 0 to 1")
        for k in EVENTS:
            v = doc.get(k)
            if v is not None and not isinstance(v, bool):
                raise TagError(f"{where}.{k} = {v!r}: must be true, false or absent")
            kw[k] = v
        p = doc.get("primitive")
        if isinstance(p, dict):
            p = p.get("kind")
        if p is not None and p not in PRIMITIVES:
            raise TagError(f"{where}.primitive = {p!r}: must be one of {', '.join(PRIMITIVES)}")
        kw["primitive"] = p
        for k in ("explorations", "failures", "frames"):
            v = doc.get(k, 0)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise TagError(f"{where}.{k} = {v!r}: must be a count (0 or more)")
            kw[k] = v
        for k in ("travel_m", "odometry_travel_m"):
            v = doc.get(k, 0.0)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v < 0:
                raise TagError(f"{where}.{k} = {v!r}: must be a finite distance (m, 0 or "
                               f"more)")
            kw[k] = float(v)
        if kw["odometry_travel_m"] > kw["travel_m"] * (1 + 1e-9) + 1e-12:
            raise TagError(f"{where}.odometry_travel_m = {kw['odometry_travel_m']}: must not "
                           f"exceed travel_m = {kw['travel_m']} (it is part of it)")
        if kw["failures"] > kw["explorations"]:
            raise TagError(f"{where}.failures = {kw['failures']}: must not exceed "
                           f"explorations = {kw['explorations']}")
        tag = cls(**kw)
        n = max(tag.explorations, 1)
        samples = {k: n for k in NUMERIC if getattr(tag, k) is not None}
        for k in EVENTS:
            if getattr(tag, k) is not None:
                samples[k] = n
                samples[k + "_yes"] = n if getattr(tag, k) else 0
        return replace(tag, samples=samples)

    # --- refinement ----------------------------------------------------------------

    def refine(self, new: HapticTag, failed: bool = False) -> HapticTag:
        """This tag after one more exploration measured ``new``."""
        s = dict(self.samples)
        kw: dict[str, Any] = {}
        for k in NUMERIC:
            old, val = getattr(self, k), getattr(new, k)
            if val is None:
                kw[k] = old
                continue
            n = s.get(k, 0)
            kw[k] = val if old is None or n == 0 else old + (val - old) / (n + 1)
            s[k] = n + 1
        for k in EVENTS:
            val = getattr(new, k)
            if val is None:
                kw[k] = getattr(self, k)
                continue
            s[k] = s.get(k, 0) + 1
            s[k + "_yes"] = s.get(k + "_yes", 0) + (1 if val else 0)
            kw[k] = 2 * s[k + "_yes"] > s[k]
        kw["primitive"] = new.primitive or self.primitive
        kw["explorations"] = self.explorations + 1
        kw["failures"] = self.failures + (1 if failed else 0)
        kw["frames"] = self.frames + new.frames
        kw["travel_m"] = self.travel_m + new.travel_m
        kw["odometry_travel_m"] = self.odometry_travel_m + new.odometry_travel_m
        return HapticTag(**kw, samples=s)

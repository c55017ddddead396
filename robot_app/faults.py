"""The robot's active faults: what stopped it, since when, and whether the cause is gone.

A fault is added with a check that says, from the robot's newest inputs, whether its
cause has cleared (a released bumper, a base that talks again). A fault without a check
(an operator's STOP, an internal error) clears when a person acknowledges it with RESET.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: What each kind of fault means and how a person clears it (README and HELP use it).
KINDS: dict[str, str] = {
    "stop": "an operator's STOP (command or button): RESET",
    "bumper": "a bumper is pressed: free the robot, then RESET",
    "cliff": "a cliff sensor sees no floor: carry the robot back, then RESET",
    "wheel_drop": "a wheel is lifted or fell: put the robot down, then RESET",
    "base": "no feedback from the base (cable, power, port): fix it, then RESET",
    "laser": "the laser is silent while moving: check its cable, then RESET",
    "store": "the tag store cannot be opened: the message says why; RESET retries",
    "boot": "a driver did not come up in time: fix it, then RESET",
    "navigation": "a goal was not reached after the recoveries: clear the way or choose "
                  "another goal, then RESET",
    "internal": "a bug (an exception in a callback, logged with its traceback): RESET",
}


@dataclass
class Fault:
    kind: str
    message: str
    since_s: float
    cleared: Callable[[Any], bool] | None = None

    def to_json(self) -> dict:
        return {"kind": self.kind, "message": self.message, "since_s": round(self.since_s, 3)}


class Faults:
    """The active faults; safe to add from another thread (an emergency stop)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._active: list[Fault] = []

    def add(self, kind: str, message: str, now: float,
            cleared: Callable[[Any], bool] | None = None) -> Fault:
        """Record a cause; a kind already active keeps its time and takes the new message
        (a stale feedback's age grows each period: still one fault)."""
        if kind not in KINDS:
            raise ValueError(f"fault kind {kind!r}: one of {', '.join(KINDS)}")
        with self._lock:
            for f in self._active:
                if f.kind == kind:
                    f.message = message
                    f.cleared = cleared
                    return f
            f = Fault(kind, message, now, cleared)
            self._active.append(f)
            return f

    @property
    def active(self) -> list[Fault]:
        with self._lock:
            return list(self._active)

    def remaining(self, inputs: Any) -> list[Fault]:
        """The faults whose cause is still there, judged on ``inputs``."""
        return [f for f in self.active if f.cleared is not None and not f.cleared(inputs)]

    def clear(self) -> None:
        with self._lock:
            self._active.clear()

    def __bool__(self) -> bool:
        return bool(self.active)

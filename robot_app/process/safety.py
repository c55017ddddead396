"""Safety below the state machine: the motor gate and the checks run on every base
feedback before any behaviour.

- A bumper, a cliff or a wheel drop shuts the gate and zeroes the motors in the same
  feedback period, then raises a fault for the machine.
- An operator's STOP shuts the gate from whatever thread it arrives on.
- Base feedback older than ``[base] feedback_timeout_s``, and, while the robot moves, a
  laser whose driver reports it lost (at once: the port went, the stream stalled) or
  that was silent for over ``[process] laser_silent_s``, stop it too.
While the gate is shut every drive is turned into a stop; RESET opens it again.
"""

from __future__ import annotations

import threading

from behaviors.context import Inputs
from drivers.interfaces import Base
from robot_app.faults import Faults

MOVING_M_S = 0.01             # a wheel faster than this (m/s) means the robot moves
SAFETY_INPUTS = (("bumper", "bumpers", "pressed"), ("cliff", "cliffs", "sees no floor"),
                 ("wheel_drop", "wheel_drops", "dropped"))


class MotorGate:
    """The only way behaviours reach the motors."""

    def __init__(self, base: Base) -> None:
        self.base = base
        self._shut = threading.Event()
        self.command = (0.0, 0.0)
        self.reason: str | None = None

    @property
    def shut(self) -> bool:
        return self._shut.is_set()

    def drive(self, v_m_s: float, omega_rad_s: float) -> None:
        if self._shut.is_set():
            self.stop()
            return
        self.command = (float(v_m_s), float(omega_rad_s))
        self.base.drive(*self.command)

    def stop(self) -> None:
        self.command = (0.0, 0.0)
        self.base.stop()

    def close_gate(self, reason: str) -> None:
        """Zero the motors now and refuse drives until :meth:`open_gate`. Any thread."""
        self._shut.set()
        self.reason = reason
        self.stop()

    def open_gate(self) -> None:
        self._shut.clear()
        self.reason = None


def _names(kind: str, attr: str):
    def cleared(inputs: Inputs) -> bool:
        fb = inputs.feedback
        return fb is not None and not getattr(fb, attr)
    return cleared


class Safety:
    """Checks one tick's inputs; returns True when it stopped the robot this tick."""

    def __init__(self, gate: MotorGate, faults: Faults, feedback_timeout_s: float,
                 laser_silent_s: float) -> None:
        self.gate = gate
        self.faults = faults
        self.feedback_timeout_s = feedback_timeout_s
        self.laser_silent_s = laser_silent_s
        self.stops = 0

    def moving(self, inputs: Inputs) -> bool:
        fb = inputs.feedback
        wheels = fb is not None and max(abs(v) for v in fb.wheel_speed_m_s) > MOVING_M_S
        return wheels or self.gate.command != (0.0, 0.0)

    def check(self, inputs: Inputs, booting: bool = False) -> bool:
        fb, now = inputs.feedback, inputs.now
        causes = []
        if fb is not None:
            for kind, attr, verb in SAFETY_INPUTS:
                names = getattr(fb, attr)
                if names:
                    causes.append((kind, f"{kind.replace('_', ' ')} {', '.join(sorted(names))} "
                                         f"{verb}", _names(kind, attr)))
        if not booting:
            if inputs.feedback_age_s > self.feedback_timeout_s:
                age = ("never" if fb is None else f"for {inputs.feedback_age_s:.2f} s")
                causes.append(("base", f"no base feedback {age}", lambda i: (
                    i.feedback is not None and i.feedback_age_s <= self.feedback_timeout_s)))
            def laser_ok(i: Inputs) -> bool:
                return i.laser_fault is None and i.scan_age_s <= self.laser_silent_s

            if inputs.laser_fault is not None and self.moving(inputs):
                causes.append(("laser", f"laser lost while moving: {inputs.laser_fault}",
                               laser_ok))
            elif inputs.scan_age_s > self.laser_silent_s and self.moving(inputs):
                causes.append(("laser", f"laser silent for {inputs.scan_age_s:.2f} s while "
                                        f"moving", laser_ok))
        if not causes:
            return False
        self.gate.close_gate(causes[0][1])
        self.stops += 1
        for kind, message, cleared in causes:
            self.faults.add(kind, message, now, cleared)
        return True

"""``teleop`` and ``teleop.manual``: driven by DRIVE commands.

A DRIVE holds its speeds until its ``T`` runs out, or, without ``T``, for the base's
command timeout (``[base] cmd_timeout_s``), so a person or a joystick bridge keeps the
robot moving by repeating DRIVE, and a lost link stops it. In ``teleop.manual`` the robot
goes back to idle once the last DRIVE has run out and it has stopped."""

from __future__ import annotations

from behaviors.base import Behavior
from behaviors.context import Inputs

STOPPED_M_S = 0.005          # wheel speeds below this are standing still


class Teleop(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        req = self.ctx.drive
        if req is not None and now < req.until_s:
            self.ctx.motors.drive(req.v_m_s, req.omega_rad_s)
        else:
            self.ctx.motors.stop()
        return None

    def exit(self, now: float) -> None:
        self.ctx.drive = None
        self.ctx.motors.stop()


class Manual(Behavior):
    def tick(self, now: float, inputs: Inputs) -> str | None:
        req = self.ctx.drive
        if req is not None and now < req.until_s:
            return None
        fb = inputs.feedback
        if fb is not None and max(abs(v) for v in fb.wheel_speed_m_s) > STOPPED_M_S:
            return None
        return "drive_done"

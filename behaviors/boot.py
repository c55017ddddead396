"""``boot``: the drivers are open; wait for the base's feedback and a laser scan, and
open the tag store. Past ``[process] boot_timeout_s`` without them the robot goes to
fault with the reason, and stays up so a person can read it (STATUS) and RESET once it
is fixed."""

from __future__ import annotations

from behaviors.base import Behavior
from behaviors.context import Inputs
from robot_app.errors import RobotAppError


class Boot(Behavior):
    def enter(self, now: float) -> None:
        self.t0 = now
        self.ctx.motors.stop()
        self.ctx.emit("booting")

    def tick(self, now: float, inputs: Inputs) -> str | None:
        ctx = self.ctx
        if ctx.extra.get("store") is None:
            try:
                ctx.extra["store"] = ctx.state_dir.open_store()
            except RobotAppError as exc:
                ctx.faults.add("store", str(exc), now, cleared=lambda _i: self._store_opens())
                return "fault"
        limit = ctx.config.base.feedback_timeout_s
        base_ok = inputs.feedback is not None and inputs.feedback_age_s <= limit
        laser_ok = inputs.scan_age_s <= ctx.config.process.laser_silent_s
        if base_ok and laser_ok:
            return "booted"
        if now - self.t0 > ctx.config.process.boot_timeout_s:
            missing = []
            if not base_ok:
                missing.append(f"base: {ctx.base.fault or 'no feedback'}")
            if not laser_ok:
                missing.append(f"laser: {ctx.laser.fault or 'no scan'}")
            ctx.faults.add("boot", "; ".join(missing), now, cleared=lambda i: (
                i.feedback is not None and i.feedback_age_s <= limit
                and i.scan_age_s <= ctx.config.process.laser_silent_s))
            return "fault"
        return None

    def _store_opens(self) -> bool:
        try:
            self.ctx.extra["store"] = self.ctx.state_dir.open_store()
        except RobotAppError:
            return False
        return True

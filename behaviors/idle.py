"""``idle``: standing with the motors at zero, ready for a command."""

from __future__ import annotations

from behaviors.base import Behavior


class Idle(Behavior):
    def enter(self, now: float) -> None:
        self.ctx.motors.stop()
        self.ctx.base.led("led1", "green")

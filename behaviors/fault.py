"""``fault``: the motors held at zero, the error sound, LED 1 red, until RESET finds
every cause gone (see :mod:`robot_app.faults` for what each kind means)."""

from __future__ import annotations

from behaviors.base import Behavior
from behaviors.context import Inputs


class Fault(Behavior):
    def enter(self, now: float) -> None:
        self.ctx.motors.stop()
        self.ctx.base.sound("error")
        self.ctx.base.led("led1", "red")
        for f in self.ctx.faults.active:
            self.ctx.emit(f"fault {f.kind}: {f.message}")

    def tick(self, now: float, inputs: Inputs) -> str | None:
        self.ctx.motors.stop()
        return None

    def exit(self, now: float) -> None:
        self.ctx.faults.clear()
        self.ctx.base.led("led1", "green")

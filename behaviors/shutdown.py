"""``shutdown``: motors to zero, then the process leaves its loop (the store and the
drivers are closed on the way out, and the process exits 0)."""

from __future__ import annotations

from behaviors.base import Behavior


class Shutdown(Behavior):
    def enter(self, now: float) -> None:
        self.ctx.motors.stop()
        self.ctx.base.sound("off")
        self.ctx.emit("shutting down")
        self.ctx.request_exit()

"""The one owner thread: timers and file descriptors on a selector, and a thread-safe
``post`` for driver and port reader threads (a queue and a self-pipe).

Every callback gets the loop's monotonic time (s) as its argument; timers return their
next wake time (or :data:`NEVER`). Each callback is timed: one over its budget is logged
with its name and duration, and every timer's lateness (how long after its wake time it
ran, wall seconds) feeds the loop-latency figures.

The time source is swappable. :class:`WallTime` is the host's monotonic clock;
:class:`SimTime` is a simulated clock that the loop advances itself while it has nothing
to do, so the same process runs in a simulator as fast as the host allows (or paced by
the simulator's own real-time option).
"""

from __future__ import annotations

import math
import os
import queue
import selectors
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import structlog

NEVER = math.inf

log = structlog.get_logger("reactor")


class TimeSource(Protocol):
    """Where the loop's time comes from and how it waits."""

    is_wall: bool

    def now(self) -> float: ...

    def wait(self, sel: selectors.BaseSelector, timeout_s: float) -> list: ...


class WallTime:
    """The host's monotonic clock; waiting is the selector's own timeout."""

    is_wall = True

    def now(self) -> float:
        return time.monotonic()

    def wait(self, sel: selectors.BaseSelector, timeout_s: float) -> list:
        return sel.select(None if math.isinf(timeout_s) else max(0.0, timeout_s))


class SimTime:
    """A simulated clock: ``now()`` reads it, ``advance(seconds)`` moves it (and the world
    with it) in steps of ``step_s``. Waiting polls the descriptors without blocking and,
    when none is ready, advances the clock to the next wake time (at most ``max_step_s``
    at a time, so posted work from other threads is seen often)."""

    is_wall = False

    def __init__(self, now: Callable[[], float], advance: Callable[[float], None],
                 step_s: float, max_step_s: float = 0.02) -> None:
        self._now = now
        self._advance = advance
        self.step_s = step_s
        self.max_step_s = max_step_s

    def now(self) -> float:
        return self._now()

    def wait(self, sel: selectors.BaseSelector, timeout_s: float) -> list:
        ready = sel.select(0)
        if ready or timeout_s <= 0:
            return ready
        span = min(timeout_s, self.max_step_s)
        steps = max(1, math.ceil(span / self.step_s - 1e-9))
        self._advance(steps * self.step_s)
        return sel.select(0)


@dataclass(eq=False)
class Timer:
    callback: Callable[[float], float]
    waketime: float
    name: str
    budget_s: float


@dataclass
class LoopStats:
    """Loop figures: timer lateness (wall s) over the last ``window`` timer runs, and how
    many callbacks ran over their budget."""

    window: int = 5000
    lateness: deque = field(default_factory=deque)
    over_budget: int = 0
    worst: tuple[str, float] = ("", 0.0)
    errors: int = 0

    def add(self, lateness_s: float) -> None:
        self.lateness.append(lateness_s)
        if len(self.lateness) > self.window:
            self.lateness.popleft()

    def percentiles_ms(self) -> dict[str, float | None]:
        if not self.lateness:
            return {"p50_ms": None, "p99_ms": None}
        a = np.fromiter(self.lateness, float) * 1000.0
        return {"p50_ms": round(float(np.percentile(a, 50)), 3),
                "p99_ms": round(float(np.percentile(a, 99)), 3)}


class Reactor:
    """Timers, descriptors and posted callbacks, served by :meth:`run` on one thread."""

    def __init__(self, time_source: TimeSource | None = None, budget_s: float = 0.02,
                 on_error: Callable[[str, BaseException], None] | None = None) -> None:
        self.time = time_source or WallTime()
        self.budget_s = budget_s
        self.on_error = on_error
        self.stats = LoopStats()
        self._timers: list[Timer] = []
        self._sel = selectors.DefaultSelector()
        self._posted: queue.SimpleQueue = queue.SimpleQueue()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._sel.register(self._wake_r, selectors.EVENT_READ, ("<wake>", self._drain_wake))
        self._running = False
        self._end_requested = False

    # --- registration (owner thread) ---------------------------------------------------

    def monotonic(self) -> float:
        """The loop's time now (s)."""
        return self.time.now()

    def register_timer(self, callback: Callable[[float], float], waketime: float = NEVER,
                       name: str | None = None, budget_s: float | None = None) -> Timer:
        t = Timer(callback, waketime, name or getattr(callback, "__qualname__", "timer"),
                  self.budget_s if budget_s is None else budget_s)
        self._timers.append(t)
        return t

    def update_timer(self, timer: Timer, waketime: float) -> None:
        timer.waketime = waketime

    def unregister_timer(self, timer: Timer) -> None:
        if timer in self._timers:
            self._timers.remove(timer)

    def register_fd(self, fd: int, callback: Callable[[float], None], name: str) -> None:
        """Call ``callback(now)`` whenever ``fd`` is readable."""
        self._sel.register(fd, selectors.EVENT_READ, (name, callback))

    def unregister_fd(self, fd: int) -> None:
        try:
            self._sel.unregister(fd)
        except (KeyError, ValueError):
            pass

    # --- from any thread -----------------------------------------------------------------

    def post(self, callback: Callable[..., Any], *args: Any, name: str | None = None) -> None:
        """Run ``callback(now, *args)`` on the loop thread soon. Thread-safe."""
        self._posted.put((name or getattr(callback, "__qualname__", "posted"), callback, args))
        try:
            os.write(self._wake_w, b"x")
        except (BlockingIOError, OSError):
            pass                       # the pipe is full: the loop is awake anyway

    def end(self) -> None:
        """Stop :meth:`run` after the current callback. Thread-safe."""
        self._end_requested = True
        self._running = False
        self.post(lambda now: None, name="<end>")

    # --- the loop ---------------------------------------------------------------------------

    def _drain_wake(self, now: float) -> None:
        try:
            while os.read(self._wake_r, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def _call(self, name: str, budget_s: float, fn: Callable, *args: Any) -> Any:
        start = time.perf_counter()
        try:
            return fn(*args)
        except Exception as exc:          # a callback's bug must not stop the loop
            self.stats.errors += 1
            log.error("callback failed", callback=name, error=repr(exc),
                      traceback=traceback.format_exc())
            if self.on_error is not None:
                try:
                    self.on_error(name, exc)
                except Exception:
                    log.error("error handler failed", callback=name,
                              traceback=traceback.format_exc())
            return None
        finally:
            took = time.perf_counter() - start
            if took > budget_s:
                self.stats.over_budget += 1
                if took > self.stats.worst[1]:
                    self.stats.worst = (name, took)
                log.warning("callback over budget", callback=name,
                            ms=round(took * 1000, 2), budget_ms=round(budget_s * 1000, 1))

    def _run_posted(self) -> None:
        while True:
            try:
                name, fn, args = self._posted.get_nowait()
            except queue.Empty:
                return
            self._call(name, self.budget_s, fn, self.monotonic(), *args)

    def _run_timers(self, t0: float, w0: float) -> None:
        for timer in [t for t in self._timers if t.waketime <= t0]:
            if timer not in self._timers or self._end_requested:
                continue
            late = time.perf_counter() - w0
            if self.time.is_wall:
                late += t0 - timer.waketime
            self.stats.add(late)
            nxt = self._call(timer.name, timer.budget_s, timer.callback, self.monotonic())
            # a failed timer is retried a period later rather than spinning
            timer.waketime = nxt if nxt is not None else self.monotonic() + 0.1

    def run_once(self) -> None:
        """One pass: wait for the next timer or descriptor, then serve what is due."""
        nxt = min((t.waketime for t in self._timers), default=NEVER)
        timeout = 0.0 if not self._posted.empty() else nxt - self.monotonic()
        for key, _ in self.time.wait(self._sel, timeout):
            name, cb = key.data
            self._call(name, self.budget_s, cb, self.monotonic())
        self._run_posted()
        self._run_timers(self.monotonic(), time.perf_counter())

    def run(self) -> None:
        """Serve until :meth:`end`."""
        self._running = not self._end_requested
        while self._running:
            self.run_once()

    def close(self) -> None:
        self._sel.close()
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass

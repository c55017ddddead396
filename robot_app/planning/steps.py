"""Long builds done a slice at a time.

A graph build on a running robot must not hold up the control loop, so the builds are
written as *steps generators*: after each slice of work the generator yields that
slice's nominal cost in work units, and returns its result at the end. The robot's loop
runs a budget of units per tick (:class:`~robot_app.planning.planner.Planner.warm_step`)
and goes on with its tick; a command-line tool or a test runs the same generator to the
end in one call (:func:`run_steps`).

One work unit is about a millisecond of computing on the reference machine (one 2 GHz
Xeon core). The costs are fixed estimates, not clock readings, so a simulated run slices
its builds the same way on every machine, however loaded.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Generic, TypeVar

T = TypeVar("T")

#: a steps generator: yields work units (float) per slice, returns the result
Steps = Generator[float, None, T]


def run_steps(steps: Steps[T]) -> T:
    """Run ``steps`` to the end; its result."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


class Sliced(Generic[T]):
    """A steps generator run a budget of work units at a time: :meth:`step` each tick
    until it returns True, then :attr:`result`. What the generator raises, :meth:`step`
    raises."""

    def __init__(self, steps: Steps[T]) -> None:
        self._steps = steps
        self.done = False
        self.result: T | None = None
        #: the work units done so far
        self.units = 0.0

    def step(self, units: float) -> bool:
        """Run about ``units`` work units (the slice that crosses the budget is
        finished); True once the generator has returned."""
        spent = 0.0
        while not self.done and spent < units:
            try:
                spent += next(self._steps)
            except StopIteration as stop:
                self.done = True
                self.result = stop.value
        self.units += spent
        return self.done

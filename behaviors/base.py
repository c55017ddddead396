"""The shape every behaviour has: ``enter``, ``tick`` and ``exit``, each given the loop
time (s). ``tick`` reads the inputs, commands the motors, calls perception and planning
synchronously, and returns an event for the machine (or None); the machine decides what
happens next."""

from __future__ import annotations

from behaviors.context import Context, Inputs


class Behavior:
    """A state's behaviour; subclasses override what they need."""

    def __init__(self, ctx: Context) -> None:
        self.ctx = ctx

    def enter(self, now: float) -> None:
        """The state was entered at ``now`` (s)."""

    def tick(self, now: float, inputs: Inputs) -> str | None:
        """One control period (the base's 50 Hz): an event name, or None."""
        return None

    def exit(self, now: float) -> None:
        """The state is being left at ``now`` (s)."""

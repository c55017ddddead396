"""The base's buttons B0, B1, B2: debounced presses mapped to machine events by the
``[buttons]`` config section.

A press counts once the button has read pressed for ``debounce_s`` without a gap, and
the next press only after it has read released for as long, so contact bounce and a
held button give one press each.
"""

from __future__ import annotations

from dataclasses import dataclass

BUTTONS = ("B0", "B1", "B2")


@dataclass
class _Button:
    pressed: bool = False          # the debounced level
    since: float | None = None     # when the raw level first differed from it


class Debouncer:
    """Raw button levels per feedback in, debounced presses out."""

    def __init__(self, debounce_s: float) -> None:
        self.debounce_s = debounce_s
        self._state = {b: _Button() for b in BUTTONS}

    def update(self, now: float, raw: frozenset[str]) -> list[str]:
        """The buttons whose press completed at ``now`` (s), given the raw pressed set."""
        presses = []
        for name, st in self._state.items():
            level = name in raw
            if level == st.pressed:
                st.since = None
                continue
            if st.since is None:
                st.since = now
            if now - st.since >= self.debounce_s:
                st.pressed, st.since = level, None
                if level:
                    presses.append(name)
        return presses

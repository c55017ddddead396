"""Button debouncing: bounce and holding give one press each."""

from robot_app.process.buttons import Debouncer


def _run(levels, period=0.02, debounce=0.05):
    d = Debouncer(debounce)
    out = []
    for k, level in enumerate(levels):
        out += [(k, b) for b in d.update(k * period, frozenset(level))]
    return out


def test_a_bouncing_press_counts_once():
    bounce = [{"B0"}, set(), {"B0"}, set(), {"B0"}] + [{"B0"}] * 6 + [set()] * 6
    presses = _run(bounce)
    assert [b for _, b in presses] == ["B0"]
    assert presses[0][0] == 4 + 3        # stable from frame 4, 50 ms later


def test_a_held_button_is_one_press_and_a_second_press_counts_again():
    levels = [{"B1"}] * 50 + [set()] * 5 + [{"B1"}] * 5
    assert [b for _, b in _run(levels)] == ["B1", "B1"]


def test_a_glitch_shorter_than_the_debounce_is_ignored():
    levels = [set()] * 3 + [{"B2"}] * 2 + [set()] * 10
    assert _run(levels) == []


def test_buttons_are_independent():
    levels = [{"B0", "B2"}] * 5
    assert sorted(b for _, b in _run(levels)) == ["B0", "B2"]

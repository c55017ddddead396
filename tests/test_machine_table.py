"""The state machine's table: complete, consistent, checked at start-up, drawable."""

import pytest

from robot_app.process import machine as table


class _Model:
    def causes_cleared(self, event=None):
        return True


def _built():
    model = _Model()
    m = table.build_machine(model, lambda s: {}, on_exception=lambda e: None,
                            after_state_change=lambda e: None)
    return model, m


def test_every_state_and_event_is_a_transition_or_a_documented_refusal():
    model, m = _built()
    for state in table.occupiable_states():
        takes = set(m.get_triggers(state))
        for event in table.EVENTS:
            refused = (state, event) in table.REFUSALS
            assert (event in takes) != refused, (
                f"{state} / {event}: {'both taken and refused' if refused else 'neither'}")
            if refused:
                assert table.REFUSALS[(state, event)], f"{state} / {event}: empty reason"


def test_refusals_name_only_real_states_and_events():
    states = set(table.occupiable_states())
    for state, event in table.REFUSALS:
        assert state in states and event in table.EVENTS


def test_the_machine_walks_the_documented_paths():
    model, m = _built()
    assert model.state == "boot"
    for event, expect in [("booted", "idle"), ("drive", "teleop.manual"),
                          ("drive", "teleop.manual"), ("mapping_start", "teleop.mapping"),
                          ("drive", "teleop.mapping"), ("fault", "fault"), ("fault", "fault"),
                          ("reset", "idle"), ("mapping_start", "teleop.mapping"),
                          ("mapping_stop", "idle"), ("drive", "teleop.manual"),
                          ("drive_done", "idle"), ("shutdown", "shutdown")]:
        model.trigger(event)
        assert model.state == expect, event


def test_there_are_no_automatic_to_state_transitions():
    model, _ = _built()
    assert not hasattr(model, "to_idle") and not hasattr(model, "to_fault")


def test_reset_needs_its_condition():
    class Stuck(_Model):
        def causes_cleared(self, event=None):
            return False

    model = Stuck()
    table.build_machine(model, lambda s: {}, lambda e: None, lambda e: None)
    model.trigger("booted")
    model.trigger("fault")
    model.trigger("reset")
    assert model.state == "fault"


def test_a_missing_condition_or_behaviour_fails_at_start_up(monkeypatch):
    with pytest.raises(RuntimeError, match="condition 'causes_cleared' is not a method"):
        table.build_machine(object(), lambda s: {}, lambda e: None, lambda e: None)
    states = [dict(s) for s in table.STATES]
    states[1] = {"name": "idle", "behavior": "idel"}
    monkeypatch.setattr(table, "STATES", states)
    with pytest.raises(RuntimeError, match="state idle: behaviour 'idel' is not in"):
        table.check_table(_Model())


def test_the_mermaid_diagram_shows_every_state_and_trigger():
    text = table.mermaid()
    assert text.startswith("---") or "stateDiagram" in text
    for name in ("boot", "idle", "teleop", "manual", "mapping", "fault", "shutdown"):
        assert name in text
    for event in table.EVENTS:
        assert event in text

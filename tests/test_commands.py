"""The line protocol: checking, parsing, typed parameters, one reply per line."""

import json

import pytest

from robot_app.process.commands import MAX_LINE, CommandError, Dispatcher, check_line, parse


def test_lines_are_checked_for_length_encoding_and_control_characters():
    assert check_line(b"STATUS\r") == "STATUS"
    assert check_line(b"DRIVE\tV=1") == "DRIVE V=1"
    with pytest.raises(CommandError, match=f"at most {MAX_LINE} bytes"):
        check_line(b"X" * (MAX_LINE + 1))
    with pytest.raises(CommandError, match=r"not UTF-8 text \(byte 0xff at column 3\)"):
        check_line(b"ST\xffATUS")
    with pytest.raises(CommandError, match="control character U\\+001B at column 1"):
        check_line(b"\x1b[A")
    with pytest.raises(CommandError, match="U\\+0000"):
        check_line(b"HELP\x00")


def test_parse_is_case_insensitive_with_words_then_parameters():
    c = parse("map save name=Office1")
    assert (c.name, c.words, c.params) == ("MAP", ["SAVE"], {"NAME": "Office1"})
    assert parse("   ") is None
    for bad, msg in [("DRIVE V=1 V=2", "given twice"), ("DRIVE V=", "has no value"),
                     ("DRIVE =3", "KEY=VALUE"), ("MAP NAME=a SAVE", "words come first")]:
        with pytest.raises(CommandError, match=msg):
            parse(bad)


def test_typed_parameters_name_the_key_and_the_rule():
    c = parse("DRIVE V=abc W=9 T=nan")
    with pytest.raises(CommandError, match="V=abc: must be a number"):
        c.get_float("V")
    with pytest.raises(CommandError, match="W=9: must be at most 3"):
        c.get_float("W", maxval=3)
    with pytest.raises(CommandError, match="T=nan: must be finite"):
        c.get_float("T")
    with pytest.raises(CommandError, match="X= is required"):
        c.get_float("X")
    assert c.get_float("Y", 1.5) == 1.5


def test_the_dispatcher_answers_every_line_once():
    d = Dispatcher()
    d.register("ECHO", lambda c: " ".join(c.words), "ECHO WORD...", "echo", ())
    d.register("DATA", lambda c: {"a": [1, 2]}, "DATA", "a structure", ("K",))

    def boom(c):
        raise CommandError("BOOM: refused")
    d.register("BOOM", boom, "BOOM", "refuses")
    assert d.handle(b"echo hi there") == "ok HI THERE"
    assert json.loads(d.handle(b"DATA K=1").removeprefix("ok ")) == {"a": [1, 2]}
    assert d.handle(b"DATA Q=1") == "!! DATA: unknown parameter Q (known: K=)"
    assert d.handle(b"BOOM") == "!! BOOM: refused"
    assert d.handle(b"NOPE").startswith("!! unknown command 'NOPE' (commands: BOOM, DATA, ECHO")
    assert d.handle(b"") == "ok"
    assert set(d.help()) == {"ECHO", "DATA", "BOOM"}
    with pytest.raises(ValueError):
        d.register("bad name", lambda c: None, "", "")

import io
import json

import structlog

from robot_app import log


def test_json_lines_when_not_on_a_terminal(monkeypatch):
    monkeypatch.setattr(log, "_configured", False)
    buf = io.StringIO()
    log.configure_logging("info", stream=buf)
    log.get_logger(driver="test").info("hello", n=3)
    log.get_logger().debug("filtered out")
    lines = buf.getvalue().splitlines()
    assert len(lines) == 1
    rec = json.loads(lines[0])
    assert rec["event"] == "hello" and rec["driver"] == "test" and rec["n"] == 3
    assert rec["level"] == "info" and "timestamp" in rec
    # configured once: a second call changes nothing
    log.configure_logging("debug", stream=io.StringIO())
    log.get_logger().info("again")
    assert len(buf.getvalue().splitlines()) == 2
    structlog.reset_defaults()
    monkeypatch.setattr(log, "_configured", False)


def test_console_renderer_on_a_terminal(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(log, "_configured", False)
    buf = Tty()
    log.configure_logging("info", stream=buf)
    log.get_logger().info("hello", n=3)
    out = buf.getvalue()
    assert "hello" in out and not out.lstrip().startswith("{")
    structlog.reset_defaults()
    monkeypatch.setattr(log, "_configured", False)

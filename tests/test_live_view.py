"""The live view: a Foxglove WebSocket client (the ``foxglove.sdk.v1`` subprotocol)
connects to a process running in the simulator, sees the advertised channels, subscribes
and receives a scan and a state message; a recording replayed to it arrives at its pace."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from pathlib import Path

import foxglove
import pytest

websockets = pytest.importorskip("websockets")

from robot_app.config import load_config  # noqa: E402
from robot_app.recording.channels import Channels  # noqa: E402
from robot_app.recording.replay import Replayer, summary  # noqa: E402
from tests.process_helpers import run_for, send, sim_process  # noqa: E402
from tests.test_recording import TWO_ROOMS, recorded_run  # noqa: E402

SUBPROTOCOL = "foxglove.sdk.v1"


def _client(port: int, wanted: set[str], seconds: float, got: dict, ready: threading.Event):
    """Connect, subscribe to ``wanted`` topics once advertised, and collect
    (topic -> payloads) for ``seconds``."""

    async def run():
        async with websockets.connect(f"ws://127.0.0.1:{port}",
                                      subprotocols=[SUBPROTOCOL]) as ws:
            ready.set()
            subs: dict[int, str] = {}
            end = time.time() + seconds
            while time.time() < end:
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.5)
                except TimeoutError:
                    continue
                if isinstance(msg, str):
                    op = json.loads(msg)
                    got.setdefault("ops", []).append(op["op"])
                    if op["op"] == "advertise":
                        got.setdefault("advertised", {}).update(
                            {c["topic"]: c for c in op["channels"]})
                        new = [c for c in op["channels"] if c["topic"] in wanted]
                        req = []
                        for c in new:
                            sid = len(subs) + 1
                            subs[sid] = c["topic"]
                            req.append({"id": sid, "channelId": c["id"]})
                        if req:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": req}))
                elif msg[0] == 0x01:                   # message data
                    sid, _t = struct.unpack_from("<IQ", msg, 1)
                    got.setdefault(subs[sid], []).append(bytes(msg[13:]))
    asyncio.run(run())


def test_a_foxglove_client_sees_the_channels_and_receives_a_scan_and_a_state(tmp_path):
    proc, _sim = sim_process(tmp_path, TWO_ROOMS, viewer={"enabled": True, "port": 0})
    try:
        server = proc.telemetry.server
        assert server is not None
        got: dict = {}
        ready = threading.Event()
        th = threading.Thread(target=_client, args=(server.port, {"/scan", "/state"}, 4.0,
                                                    got, ready))
        th.start()
        assert ready.wait(10)
        time.sleep(0.5)                                # the subscription goes out
        assert send(proc, "DRIVE V=0.1 W=0 T=1").startswith("ok")
        t_end = time.time() + 3.0
        while time.time() < t_end:                     # the loop runs while the client reads
            run_for(proc, 0.05)
            time.sleep(0.01)
        th.join(15)
    finally:
        proc.close()
    assert got["ops"][0] == "serverInfo"
    adv = got["advertised"]
    assert adv["/scan"]["schemaName"] == "foxglove.LaserScan"
    assert adv["/state"]["schemaName"] == "robot_app.state" and adv["/state"]["encoding"] == "json"
    assert {"/map", "/pose", "/tf", "/camera/image", "/foam/overlay", "/foam/contacts"} <= set(adv)
    assert got.get("/scan"), "no scan arrived"
    states = [json.loads(b) for b in got.get("/state", [])]
    assert states and all("state" in s for s in states)


def test_a_recording_replays_at_its_pace_with_its_channels(tmp_path):
    rec = recorded_run(tmp_path, 2.0)
    info = summary(rec)
    assert info["topics"]["/scan"]["schema"] == "foxglove.LaserScan"
    assert info["duration_s"] > 1.0 and info["truncated"] is None
    ctx = foxglove.Context()
    sink = tmp_path / "copy.mcap"
    w = foxglove.open_mcap(sink, context=ctx)
    slept: list[float] = []
    clock = [0.0]

    def sleep(s: float) -> None:
        slept.append(s)
        clock[0] += s
    sent = Replayer(ctx).play(rec, speed=2.0, sleep=sleep, clock=lambda: clock[0])
    w.close()
    assert sent == info["messages"]
    # at twice the pace the waits add up to half the recording's span
    assert sum(slept) == pytest.approx(info["duration_s"] / 2, rel=0.05)
    copy = summary(sink)
    assert copy["topics"] == info["topics"]            # same topics, schemas and counts


def test_the_channel_set_is_the_documented_one():
    ch = Channels(foxglove.Context(), load_config().recording.channels_off)
    assert {"scan", "tf", "pose", "map", "route", "path", "camera", "overlay", "foam",
            "state", "commands", "log", "faults", "tags", "probe"} <= set(ch.ch)


def test_the_shipped_layout_is_the_built_one_and_shows_only_published_topics():
    from robot_app.recording.channels import TOPICS
    from robot_app.recording.layout import layout_json
    shipped = (Path(__file__).resolve().parent.parent / "config" / "foxglove-layout.json")
    assert shipped.read_text() == layout_json(), \
        "config/foxglove-layout.json is stale: write layout_json() to it"
    text = shipped.read_text()
    import re
    used = set(re.findall(r'"(/[a-z/_]+)', text))
    assert used and used <= set(TOPICS.values())
    assert {"/map", "/scan", "/camera/image", "/foam/overlay", "/state"} <= used


def test_replay_on_the_command_line_serves_a_recording_and_refuses_bad_ones(tmp_path, capsys):
    from robot_app.cli import main
    rec = recorded_run(tmp_path, 1.0)
    assert main(["replay", str(rec), "--viewer", "--port", "0", "--speed", "0", "--wait", "0",
                 "--picture", str(tmp_path / "run.png")]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["sent"] == out["messages"] > 0 and (tmp_path / "run.png").stat().st_size > 1000
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(rec.read_bytes()[: rec.stat().st_size - 100])      # the footer gone
    assert main(["replay", str(cut)]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["truncated"]
    assert main(["replay", str(tmp_path / "none.mcap")]) == 2
    assert "none.mcap: cannot open" in capsys.readouterr().err

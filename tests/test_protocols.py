"""The real protocol vectors of ../shared/protocols decode to the documented values."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers import decode
from drivers.hokuyo.scip import (
    SensorSpec,
    check_char,
    parse_reply,
    parse_scan,
    ranges_m,
)
from drivers.hokuyo.scip import (
    decode as scip_decode,
)
from drivers.hokuyo.scip import (
    encode as scip_encode,
)
from drivers.kobuki import protocol as kp
from drivers.kobuki.odometry import Odometry, tick_delta
from tests.conftest import shared_path

FEEDBACK_A = bytes.fromhex(
    "AA 55 4D 01 0F A8 0B 00 00 00 FC FF EF F3 00 00 00 00 9D 00 03 03 00 00 00 04 07 9B E7 00"
    " 00 00 00 00 05 06 89 06 AD 07 49 06 06 02 00 00 0D 0E EE 06 2A 00 92 FF BC FF 23 00 98 FF"
    " B9 FF 10 10 00 00 FF 0F FF 0F FF 0F FF 0F F0 0F 00 00 00 00 62")


def vectors(name):
    return shared_path("protocols", name).read_text()


def test_the_shared_vector_a_is_the_one_tested_here():
    text = vectors("kobuki_vectors.txt").replace("\n", " ")
    assert " ".join(f"{b:02X}" for b in FEEDBACK_A) in text


def test_feedback_packet_field_by_field():
    (payload,) = kp.PacketFinder().feed(FEEDBACK_A)
    subs, unknown = kp.decode_payload(payload)
    assert unknown == []
    b = subs["basic_sensor_data"]
    assert b["timestamp_s"] == 2.984 and b["left_encoder"] == 65532
    assert b["right_encoder"] == 62447 and b["battery_v"] == 15.7
    assert b["bumpers"] == b["cliffs"] == b["wheel_drops"] == b["buttons"] == []
    assert b["charger"] == "discharging" and b["left_pwm"] == b["right_pwm"] == 0
    assert subs["docking_ir"] == {"right": [], "central": [], "left": []}
    assert subs["inertial"]["angle_rad"] == pytest.approx(math.radians(-62.45))
    assert subs["inertial"]["angle_rate_rad_s"] == 0
    assert subs["cliff_adc"] == {"right": 1673, "central": 1965, "left": 1609}
    assert subs["current"] == {"left_a": 0, "right_a": 0}
    g = subs["raw_gyro"]
    assert g["frame_id"] == 238 and len(g["samples_rad_s"]) == 2
    # robot x = -raw y, robot y = raw x: raw sample 0 = (42, -110, -68)
    assert g["samples_rad_s"][0] == pytest.approx(
        [math.radians(110 * 0.00875), math.radians(42 * 0.00875),
         math.radians(-68 * 0.00875)], abs=1e-6)
    gp = subs["gp_input"]
    assert gp["digital"] == 0 and gp["analog_v"] == pytest.approx([3.3] * 4)


COMMANDS = [
    (lambda: kp.base_control_raw(100, -100), "AA 55 06 01 04 64 00 9C FF 04"),
    (lambda: kp.base_control(0, 0), "AA 55 06 01 04 00 00 00 00 03"),
    (lambda: kp.base_control(0.1, 0), "AA 55 06 01 04 64 00 00 00 67"),
    (lambda: kp.base_control(-0.2, 0), "AA 55 06 01 04 38 FF 00 00 C4"),
    (lambda: kp.base_control(0, 1.0), "AA 55 06 01 04 73 00 01 00 71"),
    (lambda: kp.base_control(0, -1.0), "AA 55 06 01 04 8D FF 01 00 70"),
    (lambda: kp.base_control(0.2, 0.5), "AA 55 06 01 04 01 01 90 01 92"),
    (lambda: kp.base_control(0.2, -0.5), "AA 55 06 01 04 01 01 70 FE 8D"),
    (lambda: kp.sound_sequence("on"), "AA 55 03 04 01 00 06"),
    (lambda: kp.sound_sequence("button"), "AA 55 03 04 01 03 05"),
    (lambda: kp.sound_sequence("cleaning_end"), "AA 55 03 04 01 06 00"),
    (lambda: kp.sound(440, 100), "AA 55 05 03 03 3A 03 64 58"),
    (lambda: kp.request_extra(), "AA 55 04 09 02 0B 00 04"),
    (lambda: kp.outputs(), "AA 55 04 0C 02 F0 00 FA"),
    (lambda: kp.outputs(led1="green"), "AA 55 04 0C 02 F0 02 F8"),
    (lambda: kp.outputs(led1="red", led2="red"), "AA 55 04 0C 02 F0 05 FF"),
    (lambda: kp.get_gains(), "AA 55 03 0E 01 00 0C"),
    (lambda: kp.set_gains(100, 0.1, 2), "AA 55 0F 0D 0D 01 A0 86 01 00 64 00 00 00 D0 07 00 00 9A"),
    (lambda: kp.base_control(0, 0) + kp.sound_sequence("button"),
     "AA 55 09 01 04 00 00 00 00 04 01 03 0A"),
]


@pytest.mark.parametrize("make,expected", COMMANDS)
def test_commands_byte_for_byte(make, expected):
    assert kp.frame(make()) == bytes.fromhex(expected)


def test_the_shared_command_vectors_are_the_ones_tested_here():
    text = vectors("kobuki_vectors.txt")
    for _, expected in COMMANDS:
        assert expected in text


def test_extra_feedback_versions_udid_and_gains():
    data = bytes.fromhex("AA 55 1A 0A 04 04 00 01 00 0B 04 00 02 01 00 13 0C 30 FF D2 05 4D "
                         "58 36 32 22 61 25 51 3C AA 55 0F 15 0D 00 A0 86 01 00 64 00 00 00 "
                         "D0 07 00 00 83")
    out = decode.kobuki(data)
    assert out["errors"] == [] and len(out["frames"]) == 2
    s = out["frames"][0]["sub_payloads"]
    assert s["hardware_version"]["version"] == "1.0.4"
    assert s["firmware_version"]["version"] == "1.2.0"
    assert s["unique_id"]["udid"] == "97713968-842422349-1361404194"
    assert out["frames"][1]["sub_payloads"]["controller_info"] == {
        "type": "factory", "p": 100.0, "i": 0.1, "d": 2.0}


def test_docking_ir_and_garbage_and_split_reads():
    f1 = bytes.fromhex("AA 55 05 03 03 01 00 00 04")
    f2 = bytes.fromhex("AA 55 05 03 03 04 00 00 01")
    pf = kp.PacketFinder()
    assert pf.feed(bytes.fromhex("00 55 00") + f1[:4]) == []
    (p1,) = pf.feed(f1[4:] + f2[:2])
    assert kp.decode_payload(p1)[0]["docking_ir"]["right"] == ["near_left"]
    (p2,) = pf.feed(f2[2:])
    assert kp.decode_payload(p2)[0]["docking_ir"]["right"] == ["near_right"]
    assert pf.garbage == 3


@settings(max_examples=60, deadline=None)
@given(chunks=st.lists(st.binary(max_size=40), min_size=1, max_size=6),
       cut=st.integers(1, 20))
def test_no_valid_frame_is_lost_around_garbage(chunks, cut):
    """Random garbage between valid frames, fed in arbitrary pieces: every valid frame
    comes out (a garbage run may happen to hold a valid frame too)."""
    stream = b""
    for g in chunks:
        stream += g.replace(b"\xaa", b"\x00") + FEEDBACK_A
    pf = kp.PacketFinder()
    got = []
    for i in range(0, len(stream), cut):
        got += pf.feed(stream[i:i + cut])
    assert got.count(FEEDBACK_A[3:-1]) == len(chunks)


def test_broken_frames_are_reported_with_their_offset():
    bad = bytearray(FEEDBACK_A)
    bad[-1] ^= 0xFF
    out = decode.kobuki(b"\x01\x02" + bytes(bad) + FEEDBACK_A + FEEDBACK_A[:20])
    assert len(out["frames"]) == 1 and out["frames"][0]["offset"] == 2 + len(FEEDBACK_A)
    assert out["errors"][0]["offset"] == 2 and "bad checksum" in out["errors"][0]["error"]
    assert "cut off" in out["errors"][-1]["error"]
    assert out["garbage_bytes"] >= 2


def test_unknown_sub_payloads_are_skipped_by_their_length():
    payload = kp.sub(0x77, b"\x01\x02\x03") + kp.sub(0x06, b"\x05\x07")
    subs, unknown = kp.decode_payload(payload)
    assert unknown == [0x77] and subs["current"] == {"left_a": 0.05, "right_a": 0.07}
    with pytest.raises(kp.FrameError, match="claims 9 bytes"):
        kp.decode_payload(kp.sub(0x06, b"\x05\x07") + b"\x01\x09\x00")


def test_odometry_with_wrap_and_gyro():
    assert tick_delta(5, 65530) == 11 and tick_delta(65530, 5) == -11
    od = Odometry(use_gyro=False)
    od.update(65500, 65500, 0)
    ticks = int(round(1.0 / (0.002436916871363930 * 0.035)))   # 1 m of wheel travel
    p = od.update((65500 + ticks) & 0xFFFF, (65500 + ticks) & 0xFFFF, 1000)
    assert p.x == pytest.approx(1.0, rel=1e-4) and abs(p.y) < 1e-9
    assert od.speeds == pytest.approx((1.0, 1.0), rel=1e-4)
    g = Odometry()
    g.update(0, 0, 0, gyro_rad=0.3)
    assert g.update(0, 0, 20, gyro_rad=0.8).theta == pytest.approx(0.5)


# --- SCIP -----------------------------------------------------------------------------

def test_scip_encodings_and_checksums():
    assert scip_decode("CB") == 1234 and scip_decode("1Dh") == 5432
    assert scip_decode("m2@0") == 16000000
    assert scip_encode(1234, 2) == "CB" and scip_encode(16000000, 4) == "m2@0"
    assert check_char("Hokuyo") == "o"
    assert [check_char(s) for s in ("00", "99", "10", "0E")] == ["P", "b", "Q", "e"]


def _block(text: str, start: str) -> bytes:
    """A reply block from the vectors file: from its echo line to the closing blank."""
    lines = text.splitlines()
    i = lines.index(start)
    out = []
    for line in lines[i:]:
        if not line:
            break
        out.append(line)
    return ("\n".join(out) + "\n").encode("latin-1")


def test_real_vv_pp_ii_replies():
    text = vectors("scip_vectors.txt")
    vv = parse_reply(_block(text, "VV"))
    assert vv.values()["PROT"] == "SCIP 2.0" and vv.values()["SERI"] == "H0614967"
    pp = parse_reply(_block(text, "PP"))
    spec = SensorSpec.from_pp(pp.values())
    assert (spec.dmin_m, spec.dmax_m, spec.amin, spec.amax, spec.afrt, spec.ares) == \
        (0.02, 5.6, 44, 725, 384, 1024)
    assert spec.angle(384) == 0 and spec.angle(725) == pytest.approx(341 * 2 * math.pi / 1024)
    ii_lines = text.splitlines()
    k = ii_lines.index("II")
    block = "\n".join(ii_lines[k:k + 9]) + "\n"
    ii = parse_reply(block.encode())
    assert ii.values()["TIME"] == "081615" and ii.values()["LASR"] == "OFF"


def test_gd_replies_decode_with_error_codes_marked():
    text = vectors("scip_vectors.txt")
    r = parse_reply(_block(text, "GD0384038701"))
    s = parse_scan(r)
    assert s.timestamp_ms == 4660 and s.ranges_mm.tolist() == [1000, 1234, 5432, 7]
    rng, valid = ranges_m(s)
    assert valid.tolist() == [True, True, True, False] and math.isnan(rng[3])


def test_full_682_step_scan_with_values_across_lines():
    text = vectors("scip_vectors.txt")
    body = re.search(r"-----BEGIN GD0044072500-----\n(.*?)-----END", text, re.S).group(1)
    raw = body.encode("latin-1")
    assert len(raw) == 2134
    out = decode.scip(raw)
    assert out["errors"] == []
    (rep,) = out["replies"]
    assert rep["timestamp_s"] == 16000.0 and len(rep["ranges_m"]) == 682
    i = np.arange(682)
    expect = 500 + (i % 200) * 10
    got = np.array([np.nan if v is None else v for v in rep["ranges_m"]])
    assert np.allclose(got[2:681], expect[2:681] / 1000)
    assert rep["invalid"] == 3


def test_md_stream_and_errors():
    text = vectors("scip_vectors.txt")
    lines = text.splitlines()
    k = lines.index("MD0384038701001")
    block = "\n".join(lines[k:k + 7]) + "\n\n"
    out = decode.scip(block.encode())
    assert [r["status"] for r in out["replies"]] == ["00", "99"]
    assert out["replies"][1]["remaining_scans"] == 0
    assert out["replies"][1]["timestamp_s"] == 4.76
    bad = decode.scip(b"GD0384038701\n00P\n018dm\n0?X0CB1Dh007a\n\n")
    assert bad["replies"] == [] and "check character mismatch" in bad["errors"][0]["error"]
    err = decode.scip(b"GD0044072501\n10Q\n\n")
    assert err["replies"][0]["ok"] is False and err["replies"][0]["status"] == "10"


def test_decode_cli(tmp_path, capsys):
    import json

    from robot_app.cli import main
    assert main(["decode", "kobuki", FEEDBACK_A.hex(" ")]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["frames"][0]["sub_payloads"]["basic_sensor_data"]["battery_v"] == 15.7
    cap = tmp_path / "cap.bin"
    cap.write_bytes(b"QT\n00P\n\nGD0384038701\n00P\n018dm\n0?X0CB1Dh007`\n\n")
    assert main(["decode", "scip", str(cap)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [r["command"] for r in out["replies"]] == ["QT", "GD"]
    assert main(["decode", "kobuki", "zz"]) == 2
    assert "not hex bytes" in capsys.readouterr().err
    # a long garbage line: the error keeps a readable head of it, not all 500 kB
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"MD0044072501000\n" + b"X" * 500_000 + b"\n\n")
    assert main(["decode", "scip", str(junk)]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["errors"] and all(len(e["error"]) < 300 for e in out["errors"])


def test_decode_scip_reads_no_more_than_a_capture_can_be(tmp_path, capsys, monkeypatch):
    import robot_app.cli as cli
    monkeypatch.setattr(cli, "MAX_CAPTURE_BYTES", 1000)
    big = tmp_path / "big.bin"
    big.write_bytes(b"\0" * 5000)
    assert cli.main(["decode", "scip", str(big)]) == 2
    assert "big.bin: more than 1,000 bytes" in capsys.readouterr().err
    # a device that never ends is read only up to the limit
    assert cli.main(["decode", "scip", "/dev/zero"]) == 2
    assert "/dev/zero: more than 1,000 bytes" in capsys.readouterr().err


REPLIES = [b"QT\n00P\n", b"BM\n02R\n", b"GD0384038701\n00P\n018dm\n0?X0CB1Dh007`\n",
           b"VV\n00P\nPROT:SCIP 2.0;N\n"]


@settings(max_examples=60, deadline=None)
@given(order=st.lists(st.sampled_from(range(len(REPLIES))), min_size=1, max_size=6),
       junk=st.lists(st.binary(max_size=12).map(
           lambda b: b.replace(b"\n", b"x")), min_size=6, max_size=6))
def test_no_scip_reply_is_lost_around_garbage(order, junk):
    stream = b""
    for k, j in zip(order, junk, strict=False):
        stream += (j + b"\n" if j else b"") + REPLIES[k] + b"\n"
    out = decode.scip(stream)
    assert [r["echo"] for r in out["replies"]] == [REPLIES[k].split(b"\n")[0].decode()
                                                  for k in order]

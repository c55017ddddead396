"""The protocol parsers fuzzed (the short form of the reliability campaign; the long one
is bench/reliability.py): random bytes, bit-flipped frames and frames spliced into
garbage full of false headers never make a parser raise, and every intact frame is
found, by the live packet finder fed in random pieces and by the offline decoders."""

import pytest

from drivers import decode
from drivers.kobuki import protocol as kp
from robot_app.reliability.parsers import (
    fuzz_kobuki,
    fuzz_scip,
    kobuki_frames,
    random_bytes_never_raise,
)


def _valid() -> bytes:
    import numpy as np
    return kobuki_frames(np.random.default_rng(3), 1)[0]


@pytest.mark.parametrize("prefix", [b"\xaa", b"\xaa\x55", b"\xaa\x55\xff", b"\xaa\x55\x50\x01"])
def test_a_false_header_cut_off_does_not_swallow_the_frame_after_it(prefix):
    v = _valid()
    out = decode.kobuki(prefix + v)
    assert [f["offset"] for f in out["frames"]] == [len(prefix)]


def test_the_live_finder_passes_over_a_false_header_at_once():
    v = _valid()
    pf = kp.PacketFinder()
    # a header claiming 255 bytes, its first "sub-payload" no feedback id: not waited on
    got = pf.feed(b"\xaa\x55\xff\x77\x00" + v)
    assert got == [v[3:-1]] and pf.false_headers == 1
    # a header whose first sub-payload has a length the protocol does not allow
    pf = kp.PacketFinder()
    assert pf.feed(b"\xaa\x55\x40\x01\x03" + v) == [v[3:-1]]
    # a real frame fed a byte at a time still comes out whole
    pf = kp.PacketFinder()
    assert sum((pf.feed(bytes([b])) for b in v), []) == [v[3:-1]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kobuki_parsers_find_every_intact_frame_in_hostile_streams(seed):
    r = fuzz_kobuki(100_000, seed)
    assert r.frames_planted > 500 and r.lost == 0


@pytest.mark.parametrize("seed", [0, 1])
def test_scip_decoder_finds_every_reply_between_junk(seed):
    r = fuzz_scip(100_000, seed)
    assert r.frames_planted > 1000 and r.lost == 0


def test_random_bytes_make_no_parser_raise():
    assert random_bytes_never_raise(300_000, seed=7) == 300_000

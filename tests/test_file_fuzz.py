"""Every kind of input file mutated (cut short, bits flipped, lines dropped or doubled,
numbers made huge, NaN, negative, strings, lists, booleans) and fed to the command that
reads it: exit 0 or a one-line ``robot-app: error:`` naming the file, never a traceback
or a hang; a damaged store is refused or its row reported, its bytes unchanged. The short
form of the reliability campaign (bench/reliability.py runs the long one)."""

import json

import pytest

from robot_app.reliability.files import make_store, mutate_files, mutate_store, small_probe
from tests.conftest import shared_path


def test_mutated_input_files_get_a_clear_error_or_work(tmp_path):
    probe = small_probe(tmp_path, frames=10)
    camp = mutate_files(tmp_path / "m", per_kind=4, seed=11, probe_folder=probe)
    kinds = camp.per_kind()
    assert {"map yaml", "map pgm", "robot config", "scene", "objects json",
            "probe camera.toml", "probe foam.toml", "probe frames.csv"} <= set(kinds)
    assert sum(o.code == 2 for o in camp.outcomes) >= len(camp.outcomes) // 3
    assert not camp.problems, json.dumps([o.to_json() for o in camp.problems], indent=1)


def test_a_damaged_store_is_refused_or_its_row_reported_and_left_as_it_was(tmp_path):
    camp = mutate_store(tmp_path, 50, seed=5)
    assert sum(o.code == 2 for o in camp.outcomes) > 12
    assert not camp.problems, json.dumps([o.to_json() for o in camp.problems], indent=1)


def test_a_store_too_damaged_to_check_is_refused_by_name(tmp_path):
    from robot_app.store import StoreError, TagStore
    p = tmp_path / "tags.sqlite"
    make_store(p)
    data = bytearray(p.read_bytes())
    data[4096 + 100:4096 + 300] = bytes(200)           # a page's cells zeroed
    p.write_bytes(bytes(data))
    before = p.read_bytes()
    try:
        st = TagStore(p)
        for ob in st.objects():
            st.tag_for(ob.id)
        st.close()
    except StoreError as exc:
        assert str(p) in str(exc)
    assert p.read_bytes() == before


def test_an_objects_file_the_map_cannot_hold_is_named(tmp_path, capsys):
    from robot_app.cli import main
    from robot_app.planning.demo_map import DEMO_MAP
    objects = tmp_path / "objects.json"
    objects.write_text(json.dumps([{"id": "far", "circle": {"x": 1e6, "y": 0, "r": 0.2}}]))
    assert main(["plan", str(DEMO_MAP), "--objects", str(objects), "--from", "1", "1",
                 "--to", "2", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(objects) in err and "lies outside the map" in err


def test_a_rover_log_range_beyond_the_sensor_is_no_return(tmp_path):
    from robot_app.mapping.logs import ROVER_MAX_RANGE_M, read_rover
    src = shared_path("logs", "breezyslam_exp2.dat")
    lines = src.read_bytes().split(b"\n")[:5]
    vals = lines[2].split()
    vals[24 + 300] = b"1e308"                        # beam 300 of the third scan
    lines[2] = b" ".join(vals)
    p = tmp_path / "huge.dat"
    p.write_bytes(b"\n".join(lines) + b"\n")
    scans = read_rover(p)
    r = scans[2].ranges_m
    assert r[300] != r[300] and scans[2].max_range_m == ROVER_MAX_RANGE_M   # NaN


@pytest.mark.parametrize("seed", [3])
def test_mutants_are_reproducible_from_their_seed(tmp_path, seed):
    import numpy as np

    from robot_app.reliability.files import mutants
    a = list(mutants(b"a = 1\nb = 2.5\n", np.random.default_rng(seed), 20))
    b = list(mutants(b"a = 1\nb = 2.5\n", np.random.default_rng(seed), 20))
    assert a == b and len({m for _, m in a}) > 5

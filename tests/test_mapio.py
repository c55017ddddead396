"""Map loading and saving: map_server's pixel rule, round trips, bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from robot_app.errors import MapError
from robot_app.planning.grid import CellState, OccupancyGrid
from robot_app.planning.mapio import (
    load_bare_image,
    load_map,
    occupancy_from_pixels,
    save_map,
)
from tests.conftest import shared_ipa_images, shared_map_yamls, shared_params, shared_path

YAML = """image: {image}
resolution: {res}
origin: [1.0, -2.0, 0.5]
negate: {negate}
occupied_thresh: {occ}
free_thresh: {free}
{extra}"""


def write_map(tmp_path, pixels, *, image="m.png", res=0.05, negate=0, occ=0.65, free=0.196,
              extra="", mode=None):
    Image.fromarray(pixels, mode=mode).save(tmp_path / image)
    y = tmp_path / "m.yaml"
    y.write_text(YAML.format(image=image, res=res, negate=negate, occ=occ, free=free,
                             extra=extra))
    return y


def _map_id(p):
    return p.stem if p.suffix == ".png" else p.parent.name


GRAYS = np.array([[0, 89, 90, 204, 205, 206, 254, 255]], dtype=np.uint8)


def test_trinary_pixel_rule(tmp_path):
    g = load_map(write_map(tmp_path, GRAYS))
    assert g.data.tolist() == [[100, 100, -1, -1, -1, 0, 0, 0]]
    assert g.state.tolist() == [[1, 1, 2, 2, 2, 0, 0, 0]]


def test_threshold_is_inclusive_and_free_thresh_decides_205(tmp_path):
    # p = 51/255 = 0.2 exactly: p <= free_thresh is free, p >= occupied_thresh occupied
    px = np.array([[204, 205]], dtype=np.uint8)
    assert load_map(write_map(tmp_path, px, free=0.2)).data.tolist() == [[0, 0]]
    assert load_map(write_map(tmp_path, px, free=0.1, occ=0.2)).data.tolist() == [[100, -1]]
    # nav2_depot's free_thresh 0.25 reads map_saver's 205 as free
    assert load_map(write_map(tmp_path, px, free=0.25)).data.tolist() == [[0, 0]]


def test_negate(tmp_path):
    g = load_map(write_map(tmp_path, GRAYS, negate=1))
    assert g.data.tolist() == [[0, -1, -1, 100, 100, 100, 100, 100]]


def test_scale_mode_interpolates_in_between(tmp_path):
    px = np.array([[0, 128, 254]], dtype=np.uint8)
    g = load_map(write_map(tmp_path, px, extra="mode: scale\n"))
    p = (255 - 128) / 255
    assert g.data.tolist() == [[100, int(np.rint((p - 0.196) / (0.65 - 0.196) * 100)), 0]]
    assert g.state.tolist() == [[1, 2, 0]]


def test_raw_mode_takes_values(tmp_path):
    px = np.array([[0, 50, 100, 101, 255]], dtype=np.uint8)
    g = load_map(write_map(tmp_path, px, extra="mode: raw\n"))
    assert g.data.tolist() == [[0, 50, 100, -1, -1]]


def test_rgb_is_averaged_and_alpha_below_255_is_unknown(tmp_path):
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (255, 255, 252, 255)   # mean 254: free
    rgba[0, 1] = (0, 30, 0, 255)        # mean 10: occupied
    rgba[0, 2] = (255, 255, 255, 254)   # translucent: unknown
    g = load_map(write_map(tmp_path, rgba))
    assert g.data.tolist() == [[0, 100, -1]]
    rgb = np.full((2, 2, 3), 254, dtype=np.uint8)
    rgb[0, 0] = (0, 0, 0)
    assert load_map(write_map(tmp_path, rgb)).data.tolist() == [[100, 0], [0, 0]]


def test_occupancy_from_pixels_matches_file_path():
    gray = GRAYS.astype(float)
    alpha = np.full(gray.shape, 255, dtype=np.uint8)
    d = occupancy_from_pixels(gray, alpha, negate=False, occupied_thresh=0.65,
                              free_thresh=0.196)
    assert d.tolist() == [[100, 100, -1, -1, -1, 0, 0, 0]]


def test_yaml_values_and_relative_image(tmp_path):
    (tmp_path / "img").mkdir()
    y = write_map(tmp_path, GRAYS, image="img/m.pgm")
    g = load_map(y)
    assert g.resolution == 0.05 and g.origin == (1.0, -2.0, 0.5)
    assert g.source == str(y)


def _state_strategy():
    return st.tuples(st.integers(1, 12), st.integers(1, 12)).flatmap(
        lambda hw: st.lists(st.sampled_from([0, 1, 2]), min_size=hw[0] * hw[1],
                            max_size=hw[0] * hw[1]).map(
            lambda v: np.array(v, dtype=np.uint8).reshape(hw)))


@settings(max_examples=40, deadline=None)
@given(state=_state_strategy(), res=st.floats(0.001, 2.0),
       x=st.floats(-1e3, 1e3), yaw=st.floats(-3.2, 3.2))
def test_trinary_round_trip_is_lossless(tmp_path_factory, state, res, x, yaw):
    d = tmp_path_factory.mktemp("rt")
    grid = OccupancyGrid.from_state(state, res, (x, -x / 3, yaw))
    y = save_map(grid, d / "saved.yaml")
    back = load_map(y)
    assert np.array_equal(back.state, grid.state)
    assert np.array_equal(back.data, grid.data)
    assert back.resolution == grid.resolution and back.origin == grid.origin
    pixels = np.asarray(Image.open(d / "saved.pgm"))
    assert set(np.unique(pixels)) <= {0, 205, 254}


@pytest.mark.parametrize("path", shared_params(shared_map_yamls()), ids=_map_id)
def test_every_shared_map_loads_and_round_trips(tmp_path, path):
    g = load_map(path)
    assert g.data.dtype == np.int8 and g.data.ndim == 2
    assert (g.state == CellState.FREE).any() and (g.state == CellState.OCCUPIED).any()
    back = load_map(save_map(g, tmp_path / "copy.yaml"))
    assert np.array_equal(back.state, g.state)


def test_shared_maps_present_or_skipped():
    shared_path("maps")
    assert len(shared_map_yamls()) == 8


def test_depot_205_is_free_and_stata_is_rgb():
    depot = load_map(shared_path("maps", "nav2_depot", "depot.yaml"))
    assert not (depot.state == CellState.UNKNOWN).any()
    stata = load_map(shared_path("maps", "mit_stata_basement", "stata_basement.yaml"))
    assert stata.origin[2] == 3.14 and stata.resolution == 0.0504
    assert (stata.state == CellState.UNKNOWN).sum() > 1e6


@pytest.mark.parametrize("path", shared_params(shared_ipa_images()), ids=_map_id)
def test_ipa_maps_load_with_the_bare_rule(path):
    g = load_bare_image(path)
    assert g.resolution == 0.05 and g.origin == (0.0, 0.0, 0.0)
    gray = np.asarray(Image.open(path).convert("RGB")).astype(float).mean(axis=2)
    assert np.array_equal(g.state == CellState.FREE, gray >= 250)


# --- bad input -------------------------------------------------------------------------

def test_missing_yaml(tmp_path):
    with pytest.raises(MapError, match=r"nope.yaml: no such map file"):
        load_map(tmp_path / "nope.yaml")


def test_missing_image(tmp_path):
    y = tmp_path / "m.yaml"
    y.write_text(YAML.format(image="gone.pgm", res=0.05, negate=0, occ=0.65, free=0.196,
                             extra=""))
    with pytest.raises(MapError, match=r"gone.pgm: no such image file"):
        load_map(y)


def test_unreadable_image(tmp_path):
    y = write_map(tmp_path, GRAYS, image="m.pgm")
    (tmp_path / "m.pgm").write_bytes(b"this is not an image at all")
    with pytest.raises(MapError, match=r"m.pgm: not a readable image"):
        load_map(y)


@pytest.mark.parametrize("suffix", ["pgm", "png"])
def test_truncated_image(tmp_path, suffix):
    px = np.random.default_rng(1).integers(0, 255, (120, 160), dtype=np.uint8)
    y = write_map(tmp_path, px, image=f"m.{suffix}")
    data = (tmp_path / f"m.{suffix}").read_bytes()
    (tmp_path / f"m.{suffix}").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapError, match=rf"m.{suffix}: truncated or corrupt image"):
        load_map(y)


def test_malformed_yaml(tmp_path):
    y = tmp_path / "m.yaml"
    y.write_text("image: [unclosed\nresolution: 0.05\n")
    with pytest.raises(MapError, match=r"m.yaml: malformed YAML"):
        load_map(y)
    y.write_text("- just\n- a list\n")
    with pytest.raises(MapError, match=r"m.yaml: must be a YAML mapping"):
        load_map(y)


def test_missing_keys(tmp_path):
    y = write_map(tmp_path, GRAYS)
    y.write_text("\n".join(line for line in y.read_text().splitlines()
                           if not line.startswith(("resolution", "negate"))))
    with pytest.raises(MapError, match=r"m.yaml: missing key\(s\) resolution, negate"):
        load_map(y)


@pytest.mark.parametrize("occ,free,message", [
    (1.2, 0.1, r"occupied_thresh = 1.2: must be within \[0, 1\]"),
    (0.65, -0.1, r"free_thresh = -0.1: must be within \[0, 1\]"),
    (0.5, 0.5, r"free_thresh = 0.5 must be below occupied_thresh = 0.5"),
    (0.4, 0.6, r"free_thresh = 0.6 must be below occupied_thresh = 0.4"),
])
def test_bad_thresholds(tmp_path, occ, free, message):
    with pytest.raises(MapError, match=message):
        load_map(write_map(tmp_path, GRAYS, occ=occ, free=free))


@pytest.mark.parametrize("res", [0, -0.05])
def test_bad_resolution(tmp_path, res):
    with pytest.raises(MapError, match=r"m.yaml: resolution = .*: must be above 0"):
        load_map(write_map(tmp_path, GRAYS, res=res))


def test_bad_origin_mode_and_negate(tmp_path):
    y = write_map(tmp_path, GRAYS)
    text = y.read_text()
    y.write_text(text.replace("origin: [1.0, -2.0, 0.5]", "origin: [1.0, 2.0]"))
    with pytest.raises(MapError, match=r"origin = \[1.0, 2.0\]: must be \[x, y, yaw\]"):
        load_map(y)
    y.write_text(text + "mode: fancy\n")
    with pytest.raises(MapError, match=r"mode = 'fancy': must be one of trinary"):
        load_map(y)
    y.write_text(text.replace("negate: 0", "negate: 2"))
    with pytest.raises(MapError, match=r"negate = 2: must be 0 or 1"):
        load_map(y)
    y.write_text(text.replace("resolution: 0.05", "resolution: fine"))
    with pytest.raises(MapError, match=r"resolution = 'fine': must be a number"):
        load_map(y)


def test_yaml_1_2_floats_are_numbers(tmp_path):
    y = write_map(tmp_path, GRAYS)
    y.write_text(y.read_text().replace("resolution: 0.05", "resolution: 5e-2")
                 .replace("origin: [1.0, -2.0, 0.5]", "origin: [1E+1, -2e0, .5]"))
    g = load_map(y)
    assert g.resolution == 0.05 and g.origin == (10.0, -2.0, 0.5)


@pytest.mark.parametrize("res", [1e308, 11.0, 0.0, -0.05])
def test_a_resolution_no_robot_can_plan_on_is_refused(tmp_path, res):
    y = write_map(tmp_path, np.full((10, 10), 254, np.uint8), res=res)
    with pytest.raises(MapError, match=r"m.yaml: resolution = .*: must be above 0 and at "
                                       r"most 10 \(m/px\)"):
        load_map(y)


@pytest.mark.parametrize("w, h", [(100_000, 100_000), (20_000, 6_000)])
def test_a_header_claiming_too_many_pixels_is_refused_before_decoding(tmp_path, w, h):
    (tmp_path / "m.pgm").write_bytes(f"P5\n{w} {h}\n255\n".encode() + bytes(64))
    (tmp_path / "m.yaml").write_text(YAML.format(image="m.pgm", res=0.05, negate=0,
                                                 occ=0.65, free=0.196, extra=""))
    with pytest.raises(MapError, match=r"m.pgm: .*(pixels|more pixels than a map may have)"):
        load_map(tmp_path / "m.yaml")

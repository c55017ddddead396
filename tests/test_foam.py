"""The foam file, Eqn. 1 and contact regions."""

import json

import numpy as np
import pytest

from robot_app.calibfile import CalibrationError
from robot_app.perception.foam import (
    Foam,
    contact_regions,
    contacts,
    load_foam,
    region_force,
    save_foam,
)
from tests.sensor_helpers import foam

GOOD = {"length_m": 0.25, "width_m": 0.02, "height_m": 0.01,
        "pressure_coeffs_pa": [0.0, 40000.0, -10000.0, 5000.0], "strain_range": [0.0, 0.6]}


def write(tmp_path, doc, name="foam.toml"):
    p = tmp_path / name
    if name.endswith(".json"):
        p.write_text(json.dumps(doc))
    else:
        p.write_text("\n".join(f"{k} = {json.dumps(v)}" for k, v in doc.items()))
    return p


@pytest.mark.parametrize("name", ["foam.toml", "foam.json"])
def test_documented_keys_in_toml_or_json(tmp_path, name):
    f = load_foam(write(tmp_path, GOOD, name))
    assert f.width_m == 0.02 and f.mounting_radius_m == 0.0
    assert f.pressure(0.1) == pytest.approx(4000 - 100 + 5)


def test_round_trip(tmp_path):
    f = foam()
    save_foam(f, tmp_path / "copy.toml")
    g = load_foam(tmp_path / "copy.toml")
    assert g.pressure_coeffs_pa == f.pressure_coeffs_pa and g.strain_range == f.strain_range


@pytest.mark.parametrize("change,message", [
    ({"width_m": -1}, "width_m = -1: must be above 0"),
    ({"strain_range": [0.5, 0.2]}, "strain_range = .*: must be \\[low, high\\]"),
    ({"pressure_coeffs_pa": [0, 10000, -40000]}, "f decreases within strain_range"),
    ({"colour": "orange"}, "unknown key\\(s\\) colour"),
    ({"mounting": "wavy"}, "mounting = 'wavy': must be"),
    ({"mounting_radius_m": 0.01}, "must be at least length_m / pi"),
    ({"length_m": 1e6}, r"foam.toml: length_m = 1000000.0: must be at most 2.0 \(a rod"),
    ({"width_m": 5.0}, r"width_m = 5.0: must be at most 0.2"),
])
def test_bad_foam_files(tmp_path, change, message):
    with pytest.raises(CalibrationError, match=message):
        load_foam(write(tmp_path, {**GOOD, **change}))


def test_missing_key_names_it(tmp_path):
    doc = dict(GOOD)
    del doc["height_m"]
    with pytest.raises(CalibrationError, match="foam.toml: height_m: missing"):
        load_foam(write(tmp_path, doc))


def test_eqn1_on_a_uniform_profile():
    f = Foam(0.25, 0.02, 0.01, (0.0, 30000.0), (0.0, 0.6))
    s = f.samples(0.003)
    delta = np.full(len(s), 0.004)           # strain 0.2 -> 6000 Pa everywhere
    assert region_force(f, s, delta, 0, len(s) - 1) == pytest.approx(0.01 * 0.25 * 6000)


def test_two_bumps_give_two_regions_and_forces():
    f = foam()
    s = f.samples(0.003)
    delta = 0.004 * np.exp(-((s + 0.06) / 0.008) ** 2) + 0.006 * np.exp(-((s - 0.06) / 0.01) ** 2)
    rng = np.random.default_rng(0)
    cts = contacts(f, s, delta + rng.normal(0, 7e-5, len(s)), 7e-5)
    assert len(cts) == 2
    assert cts[0].s1_m < -0.06 < cts[0].s2_m < cts[1].s1_m < 0.06 < cts[1].s2_m
    left, right = s < 0, s >= 0
    whole = [region_force(f, s[m], delta[m], 0, int(m.sum()) - 1) for m in (left, right)]
    assert [c.force_n for c in cts] == pytest.approx(whole, abs=0.05)


def test_noise_alone_is_no_contact_and_a_shallow_wide_press_is_one():
    rng = np.random.default_rng(1)
    noise = rng.normal(0, 7e-5, 83)
    assert contact_regions(noise, 7e-5) == []
    assert contact_regions(noise + 1.2e-4, 7e-5) == [(0, 82)]


def test_saturation_is_flagged_beyond_the_calibrated_range():
    f = foam()
    s = f.samples(0.003)
    delta = np.where(np.abs(s) < 0.01, f.strain_range[1] * f.width_m * 1.05, 0.0)
    (c,) = contacts(f, s, delta, 7e-5)
    assert c.saturated
    (c,) = contacts(f, s, delta * 0.5, 7e-5)
    assert not c.saturated


def test_arc_mounting_normals_point_outwards():
    f = Foam(0.25, 0.02, 0.01, (0.0, 30000.0), (0.0, 0.6), mounting_radius_m=0.3)
    pts, n = f.inner_curve(np.array([-0.1, 0.0, 0.1]))
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    assert np.allclose(pts[1], [0, 0]) and np.allclose(n[1], [1, 0])
    assert pts[0, 0] < 0 and n[0, 1] < 0 < n[2, 1]

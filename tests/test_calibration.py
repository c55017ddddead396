"""Calibration from plate-press samples (loading branch only, cubic f)."""

import numpy as np
import pytest

from robot_app.calibfile import CalibrationError
from robot_app.cli_sensor import DEFAULT_FOAM
from robot_app.perception.calibration import Samples, fit_foam, read_samples
from robot_app.perception.foam import load_foam
from robot_app.perception.foam_material import PURFoam, plate_press_samples, samples_csv


def samples(**kw):
    rows = plate_press_samples(PURFoam(), **kw)
    return Samples(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
                   np.array([r[2] == "loading" for r in rows]))


def test_fit_follows_the_loading_branch_and_ignores_unloading():
    s = samples()
    res = fit_foam(s, length_m=0.25, width_m=0.02, height_m=0.01)
    e = np.linspace(0.05, 0.6, 12)
    truth = PURFoam().loading(e)
    assert np.allclose(res.foam.pressure(e), truth, rtol=0.03, atol=150)
    assert res.monotone and res.foam.pressure_coeffs_pa[0] == 0.0
    only_loading = Samples(s.displacement_m[s.loading], s.force_n[s.loading],
                           s.loading[s.loading])
    again = fit_foam(only_loading, length_m=0.25, width_m=0.02, height_m=0.01)
    assert again.foam.pressure_coeffs_pa == pytest.approx(res.foam.pressure_coeffs_pa)
    assert res.residual_rms_pa < 150


def test_hysteresis_unloading_lies_below_loading():
    f = PURFoam()
    e = np.linspace(0.05, 0.5, 10)
    assert np.all(f.unloading(e, 0.6) < f.loading(e))
    assert f.unloading(0.6, 0.6) == pytest.approx(f.loading(0.6))


def test_non_monotone_fit_is_refused():
    s = samples()
    bad = Samples(s.displacement_m, s.force_n * np.where(s.displacement_m > 0.006, -1, 1),
                  np.ones_like(s.loading))
    with pytest.raises(CalibrationError, match="not monotone in the working strain range"):
        fit_foam(bad, length_m=0.25, width_m=0.02, height_m=0.01)


def test_samples_must_cover_the_working_range():
    s = samples(max_strain=0.3)
    with pytest.raises(CalibrationError, match="not the working range"):
        fit_foam(s, length_m=0.25, width_m=0.02, height_m=0.01)


def test_shipped_default_is_the_generators_calibration(tmp_path):
    shipped = load_foam(DEFAULT_FOAM)
    p = tmp_path / "s.csv"
    p.write_text(samples_csv(plate_press_samples(PURFoam())))
    res = fit_foam(read_samples(p), length_m=0.25, width_m=0.02, height_m=0.01)
    assert res.foam.pressure_coeffs_pa == pytest.approx(shipped.pressure_coeffs_pa, rel=1e-3)
    assert res.foam.strain_range == pytest.approx(shipped.strain_range, abs=1e-5)


@pytest.mark.parametrize("text,message", [
    ("", "empty"),
    ("d,f\n1,2\n", "line 1: header must name displacement_m, force_n, phase"),
    ("displacement_m,force_n,phase\n0.001,abc,loading\n", "line 2: displacement_m and force_n"),
    ("displacement_m,force_n,phase\n0.001,1.0,sideways\n", "line 2: phase 'sideways'"),
    ("displacement_m,force_n,phase\n0.001,1.0,loading\n0.002\n", "line 3: expected 3 columns"),
])
def test_bad_samples_files(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(CalibrationError, match=message):
        read_samples(p)

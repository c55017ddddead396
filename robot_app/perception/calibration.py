"""Foam calibration from plate-press samples (SPEC section 2).

Samples CSV, header ``displacement_m,force_n,phase`` (phase ``loading`` or
``unloading``; ``1``/``0`` and ``up``/``down`` are accepted too). Only loading samples
are used (hysteresis); strain is ``displacement / w`` and pressure is
``force / (h * contact_length)``; a third-order polynomial ``f(strain)`` with
``f(0) = 0`` is fitted by least squares.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
import os
from dataclasses import dataclass

import numpy as np

from robot_app.calibfile import CalibrationError
from robot_app.files import read_text
from robot_app.perception.foam import Foam, is_increasing
from robot_app.plot import Chart

LOADING = {"loading", "load", "up", "increasing", "1"}
UNLOADING = {"unloading", "unload", "down", "decreasing", "0"}


@dataclass(frozen=True)
class Samples:
    displacement_m: np.ndarray
    force_n: np.ndarray
    loading: np.ndarray      # bool per sample


def read_samples(path: str | os.PathLike[str]) -> Samples:
    """Read the samples CSV; a malformed row is an error naming file, line and column."""
    text = read_text(path, CalibrationError, "samples file")
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise CalibrationError(f"{path}: empty (expected header displacement_m,force_n,phase)")
    header = [h.strip() for h in rows[0]]
    need = ["displacement_m", "force_n", "phase"]
    if any(h not in header for h in need):
        raise CalibrationError(f"{path}: line 1: header must name {', '.join(need)} "
                               f"(got {','.join(header)})")
    ix = [header.index(h) for h in need]
    d, f, ld = [], [], []
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) < len(header):
            raise CalibrationError(f"{path}: line {n}: expected {len(header)} columns, "
                                   f"got {len(row)}")
        try:
            dv, fv = float(row[ix[0]]), float(row[ix[1]])
        except ValueError:
            raise CalibrationError(f"{path}: line {n}: displacement_m and force_n must be "
                                   f"numbers (got {row[ix[0]]!r}, {row[ix[1]]!r})") from None
        if not (math.isfinite(dv) and math.isfinite(fv)):
            raise CalibrationError(f"{path}: line {n}: values must be finite")
        ph = row[ix[2]].strip().lower()
        if ph not in LOADING | UNLOADING:
            raise CalibrationError(f"{path}: line {n}: phase {row[ix[2]]!r} must be loading "
                                   f"or unloading")
        d.append(dv)
        f.append(fv)
        ld.append(ph in LOADING)
    return Samples(np.array(d), np.array(f), np.array(ld, dtype=bool))


@dataclass(frozen=True)
class CalibrationResult:
    foam: Foam
    strain: np.ndarray        # loading samples used
    pressure_pa: np.ndarray
    residual_rms_pa: float
    monotone: bool            # over the valid strain range


def fit_foam(samples: Samples, *, length_m: float, width_m: float, height_m: float,
             contact_length_m: float | None = None, max_strain: float = 0.68,
             working_range: tuple[float, float] = (0.1, 0.5), material: str = "PUR foam",
             mounting_radius_m: float = 0.0, date: str | None = None) -> CalibrationResult:
    """Fit ``f(strain)`` to the loading samples with strain <= ``max_strain``.

    The valid strain range is that of the samples used. A fit that is not monotone in
    the working range is refused: it would give two strains for one force.
    """
    lc = length_m if contact_length_m is None else contact_length_m
    if not (width_m > 0 and height_m > 0 and lc > 0):
        raise CalibrationError("foam width, height and contact length must be above 0")
    strain = samples.displacement_m[samples.loading] / width_m
    pressure = samples.force_n[samples.loading] / (height_m * lc)
    keep = (strain >= 0) & (strain <= max_strain)
    strain, pressure = strain[keep], pressure[keep]
    if len(strain) < 8:
        raise CalibrationError(f"only {len(strain)} loading samples with strain in "
                               f"[0, {max_strain}]; need at least 8")
    lo, hi = float(strain.min()), float(strain.max())
    if lo > working_range[0] or hi < working_range[1]:
        raise CalibrationError(f"loading samples cover strain [{lo:.3f}, {hi:.3f}], not the "
                               f"working range {list(working_range)}")
    # f(0) = 0: an undeformed foam presses on nothing, so the cubic has no constant term
    basis = np.stack([strain, strain ** 2, strain ** 3], axis=1)
    coeffs = np.r_[0.0, np.linalg.lstsq(basis, pressure, rcond=None)[0]]
    resid = pressure - np.polynomial.polynomial.polyval(strain, coeffs)
    rms = float(np.sqrt(np.mean(resid ** 2)))
    if not is_increasing(coeffs, *working_range):
        raise CalibrationError(f"the fitted f is not monotone in the working strain range "
                               f"{list(working_range)}; check the samples (phase column, "
                               f"units) or narrow max_strain")
    rng = (max(0.0, lo), hi)
    foam = Foam(length_m=length_m, width_m=width_m, height_m=height_m,
                pressure_coeffs_pa=tuple(float(c) for c in coeffs), strain_range=rng,
                mounting_radius_m=mounting_radius_m, material=material,
                date=date or dt.date.today().isoformat(), residual_rms_pa=rms)
    return CalibrationResult(foam, strain, pressure, rms, is_increasing(coeffs, *rng))


def calibration_chart(samples: Samples, result: CalibrationResult, width_m: float,
                      height_m: float, contact_length_m: float) -> np.ndarray:
    """Points (loading orange, unloading blue) and the fitted curve (red), like Fig. 2."""
    e = samples.displacement_m / width_m
    p = samples.force_n / (height_m * contact_length_m)
    emax = float(max(e.max(), result.foam.strain_range[1]) * 1.05)
    pmax = float(max(p.max(), 1.0) * 1.05)
    curve_e = np.linspace(0, result.foam.strain_range[1], 200)
    chart = Chart((0.0, emax), (min(0.0, float(p.min())), pmax), "strain",
                  "pressure (Pa)", f"{result.foam.material}: f(strain), RMS residual "
                  f"{result.residual_rms_pa:.0f} Pa")
    chart.band(*result.foam.strain_range, (245, 240, 230))
    chart.points(e[~samples.loading], p[~samples.loading], (200, 120, 40), 2)
    chart.points(e[samples.loading], p[samples.loading], (0, 140, 255), 2)
    chart.line(curve_e, result.foam.pressure(curve_e), (20, 20, 220), 2)
    return chart.render()

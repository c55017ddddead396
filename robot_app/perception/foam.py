"""The foam rod: its geometry, its calibration f(strain) -> pressure, and Eqn. 1.

Foam frame (SPEC section 4): origin at the middle of the rod's inner
(mounting) edge on its top surface, x out of the robot through the foam, y along the
rod, z up. Idle, the rod's top surface spans x in [0, w], y in [-L/2, L/2]. A curved
mounting plate is an arc of radius ``mounting_radius_m`` through the origin, bulging
towards +x (0 = straight).

Foam file keys (TOML, or the same keys in JSON): ``length_m``, ``width_m``,
``height_m``, optional ``mounting_radius_m`` (0 = straight), ``pressure_coeffs_pa``
(pressure in Pa as a polynomial in strain, lowest order first), ``strain_range``
([low, high] where the calibration is valid), optional ``material``, ``date``,
``residual_rms_pa``, ``monotone``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from robot_app.calibfile import CalibrationError, Fields, read_table, write_toml


@dataclass(frozen=True)
class Foam:
    """Geometry (m) and calibration of the foam rod."""

    length_m: float
    width_m: float
    height_m: float
    pressure_coeffs_pa: tuple[float, ...]
    strain_range: tuple[float, float]
    mounting_radius_m: float = 0.0
    material: str = ""
    date: str = ""
    residual_rms_pa: float | None = None
    source: str = field(default="<memory>", compare=False)

    # --- Eqn. 1 ingredients -----------------------------------------------------------

    def pressure(self, strain: np.ndarray | float) -> np.ndarray:
        """f(strain): pressure (Pa) on the foam's side face; never negative."""
        p = np.polynomial.polynomial.polyval(np.asarray(strain, dtype=float),
                                             self.pressure_coeffs_pa)
        return np.maximum(p, 0.0)

    def pressure_integral(self, strain: np.ndarray | float) -> np.ndarray:
        """Integral of f from 0 to strain (Pa); the stored energy density per strain."""
        c = np.polynomial.polynomial.polyint(self.pressure_coeffs_pa)
        return np.polynomial.polynomial.polyval(np.asarray(strain, dtype=float), c)

    def is_monotone(self, lo: float, hi: float) -> bool:
        """True if f does not decrease anywhere on [lo, hi]."""
        return is_increasing(self.pressure_coeffs_pa, lo, hi)

    # --- geometry -------------------------------------------------------------------

    def inner_curve(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points on the inner (mounting) edge and the outward unit normals there, both
        (n, 2) in the foam frame's x-y plane, for arc-length positions ``s`` (m)."""
        s = np.asarray(s, dtype=float)
        r = self.mounting_radius_m
        if r == 0:
            pts = np.stack([np.zeros_like(s), s], axis=1)
            normals = np.tile([1.0, 0.0], (len(s), 1))
            return pts, normals
        a = s / r
        normals = np.stack([np.cos(a), np.sin(a)], axis=1)
        pts = np.stack([-r + r * np.cos(a), r * np.sin(a)], axis=1)
        return pts, normals

    def samples(self, spacing_m: float = 0.003) -> np.ndarray:
        """Arc-length positions (m) about ``spacing_m`` apart, half a spacing in from the
        rod's ends (a line along an end face sees foam and floor at once)."""
        n = max(2, int(round(self.length_m / spacing_m)))
        step = self.length_m / n
        return -self.length_m / 2 + step * (np.arange(n) + 0.5)


def is_increasing(coeffs, lo: float, hi: float) -> bool:
    """True if the polynomial (lowest order first) has a non-negative slope on [lo, hi]."""
    d = np.polynomial.polynomial.polyder(np.asarray(coeffs, dtype=float))
    if len(d) == 0:
        return True
    xs = [lo, hi]
    for r in np.polynomial.polynomial.polyroots(d) if len(d) > 1 else []:
        if abs(r.imag) < 1e-12 and lo < r.real < hi:
            xs.append(r.real)
    xs = np.sort(np.array(xs))
    mids = np.r_[xs, (xs[:-1] + xs[1:]) / 2]
    return bool(np.all(np.polynomial.polynomial.polyval(mids, d) >= -1e-9))


def load_foam(path: str | os.PathLike[str]) -> Foam:
    """Read a foam file (TOML, or JSON by suffix); errors name the file and key."""
    f = Fields(read_table(path), str(path))
    length = f.number("length_m", above=0, maxval=2.0, why="a rod on a small robot's bumper")
    width = f.number("width_m", above=0, maxval=0.2, why="the foam's depth towards the scene")
    height = f.number("height_m", above=0, maxval=0.5)
    radius = f.number("mounting_radius_m", 0.0, minval=0.0)
    if f.doc.get("mounting") not in (None, "straight", "arc"):
        raise CalibrationError(f"{path}: mounting = {f.doc['mounting']!r}: must be "
                               f"\"straight\" or \"arc\"")
    f.used.add("mounting")
    if f.doc.get("mounting") == "arc" and radius == 0:
        raise CalibrationError(f"{path}: mounting = \"arc\" needs mounting_radius_m above 0")
    if f.doc.get("mounting") == "straight":
        radius = 0.0
    coeffs = f.array("pressure_coeffs_pa")
    if coeffs.ndim != 1 or not 1 <= len(coeffs) <= 8:
        raise CalibrationError(f"{path}: pressure_coeffs_pa: must be a list of 1 to 8 numbers")
    rng = f.array("strain_range", (2,))
    if not 0 <= rng[0] < rng[1] <= 1:
        raise CalibrationError(f"{path}: strain_range = {rng.tolist()}: must be [low, high] "
                               f"with 0 <= low < high <= 1")
    if radius and radius < length / np.pi:
        raise CalibrationError(f"{path}: mounting_radius_m = {radius}: must be at least "
                               f"length_m / pi (the rod would bend round more than half a "
                               f"circle)")
    material = f.text("material", "")
    date = f.text("date", "")
    rms = f.number("residual_rms_pa", None, minval=0.0)
    f.used.add("monotone")   # written for people; recomputed, never trusted
    if not isinstance(f.doc.get("monotone", True), bool):
        raise CalibrationError(f"{path}: monotone = {f.doc['monotone']!r}: must be true or "
                               f"false")
    f.reject_unknown()
    foam = Foam(length_m=length, width_m=width, height_m=height,
                pressure_coeffs_pa=tuple(coeffs.tolist()),
                strain_range=(float(rng[0]), float(rng[1])), mounting_radius_m=radius,
                material=material or "", date=str(date or ""), residual_rms_pa=rms,
                source=str(path))
    if not foam.is_monotone(*foam.strain_range):
        raise CalibrationError(f"{path}: pressure_coeffs_pa: f decreases within strain_range "
                               f"{list(foam.strain_range)}; a foam's pressure must rise with "
                               f"strain")
    return foam


def save_foam(foam: Foam, path: str | os.PathLike[str], header: str = "") -> None:
    """Write a foam file in the documented TOML form."""
    items = {"material": foam.material, "date": foam.date, "length_m": foam.length_m,
             "width_m": foam.width_m, "height_m": foam.height_m,
             "mounting": "arc" if foam.mounting_radius_m else "straight",
             "mounting_radius_m": foam.mounting_radius_m,
             "pressure_coeffs_pa": list(foam.pressure_coeffs_pa),
             "strain_range": list(foam.strain_range)}
    if foam.residual_rms_pa is not None:
        items["residual_rms_pa"] = foam.residual_rms_pa
    items["monotone"] = foam.is_monotone(*foam.strain_range)
    write_toml(path, items, header)


# --- contact regions and Eqn. 1 ------------------------------------------------------

@dataclass(frozen=True)
class Contact:
    """One contact region: sample indices [i0, i1], its ends along the rod (m), the force
    by Eqn. 1 (N), whether any strain is beyond the calibrated range (densification),
    and the largest deformation (m)."""

    i0: int
    i1: int
    s1_m: float
    s2_m: float
    force_n: float
    saturated: bool
    peak_delta_m: float


#: the profile's smoothing along the rod: a Gaussian of 1.5 samples, and its noise gain
_SMOOTH = np.exp(-0.5 * (np.arange(-4, 5) / 1.5) ** 2)
_SMOOTH /= _SMOOTH.sum()
_SMOOTH_GAIN = float(np.sqrt(np.sum(_SMOOTH ** 2)))


def contact_regions(delta: np.ndarray, noise_m: float, k_core: float = 6.0,
                    max_gap: int = 3, valley: float = 0.1) -> list[tuple[int, int]]:
    """Maximal runs of samples whose deformation is real, not noise.

    The profile is smoothed along the rod (a Gaussian of 1.5 samples, which leaves
    ``0.4 noise_m`` of noise). A core is a run where the smoothed profile exceeds that
    noise level and whose mean is significant for its length,
    ``mean > k_core * noise_m / sqrt(n)``; each core then grows outwards while the
    smoothed profile stays above about zero (the smoothed flanks belong to the contact),
    across dips at noise level shorter than ``max_gap`` samples but not across longer
    ones (which separate two objects), and touching runs merge. A run is also split
    where its profile falls below ``valley`` of the smaller peak on either side, when
    both peaks are well above noise: two objects whose flanks meet. A wide shallow
    impression (a large plate at a small force) is thus found whole, where a per-point
    threshold would miss or split it; including a few noise-only samples costs nothing
    since Eqn. 1 averages their noise out.
    """
    delta = np.asarray(delta, dtype=float)
    n = len(delta)
    padded = np.concatenate((np.full(4, delta[0]), delta, np.full(4, delta[-1])))
    smooth = np.convolve(padded, _SMOOTH, mode="valid")
    noise_s = noise_m * _SMOOTH_GAIN
    runs = []
    low = smooth < noise_s
    # the walks read single samples: plain floats are faster
    sm, lo = smooth.tolist(), low.tolist()

    def grow(i: int, step: int) -> int:
        # outwards while about above zero, across dips shorter than max_gap samples
        quiet = 0
        while 0 <= i + step < n and sm[i + step] > -0.5 * noise_s:
            quiet = quiet + 1 if lo[i + step] else 0
            if quiet >= max_gap:
                return i - step * (quiet - 1)
            i += step
        return i - step * quiet

    for a, b in true_runs(~low):
        if smooth[a:b + 1].sum() / (b - a + 1) > k_core * noise_m / math.sqrt(b - a + 1):
            a, b = grow(a, -1), grow(b, 1)
            if runs and a <= runs[-1][1] + 1:
                runs[-1] = (runs[-1][0], max(b, runs[-1][1]))
            else:
                runs.append((a, b))
    out = []
    for a, b in runs:
        seg = smooth[a:b + 1]
        walls = np.minimum(np.maximum.accumulate(seg), np.maximum.accumulate(seg[::-1])[::-1])
        cut = (seg < valley * walls) & (walls > 10 * noise_m)
        out += [(a + i, a + j) for i, j in true_runs(~cut)]
    return out


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in a 1-D ``mask`` as (first, last) index pairs, inclusive."""
    m = np.zeros(len(mask) + 2, bool)
    m[1:-1] = mask
    edges = np.flatnonzero(m[1:] != m[:-1]).tolist()
    return [(a, b - 1) for a, b in zip(edges[0::2], edges[1::2], strict=True)]


def region_force(foam: Foam, s: np.ndarray, delta: np.ndarray, i0: int, i1: int) -> float:
    """Eqn. 1: ``F = h * integral of f(delta / w) ds`` over samples i0..i1, with half a
    sample spacing added at each end (N).

    Measured profiles carry noise around zero; f is evaluated as the fitted polynomial
    (f(0) = 0, negative just below), not clipped at zero, so noise averages out instead
    of adding a positive bias.
    """
    s = np.asarray(s, dtype=float)
    p = _poly(delta[i0:i1 + 1] / foam.width_m, foam.pressure_coeffs_pa)
    ss = s[i0:i1 + 1]
    if len(ss) == 1:
        ds = np.median(np.diff(s)) if len(s) > 1 else 0.0
        return float(foam.height_m * p[0] * ds)
    lo = ss[0] - 0.5 * (ss[1] - ss[0])
    hi = ss[-1] + 0.5 * (ss[-1] - ss[-2])
    edges = np.concatenate(([lo], 0.5 * (ss[1:] + ss[:-1]), [hi]))
    return float(foam.height_m * (p * np.diff(edges)).sum())


def contacts(foam: Foam, s: np.ndarray, delta: np.ndarray, noise_m: float) -> list[Contact]:
    """All contact regions of a deformation profile with their forces."""
    return [_contact(foam, s, delta, i0, i1, region_force(foam, s, delta, i0, i1))
            for i0, i1 in contact_regions(delta, noise_m)]


def _contact(foam: Foam, s: np.ndarray, delta: np.ndarray, i0: int, i1: int,
             force_n: float) -> Contact:
    peak = float(delta[i0:i1 + 1].max())
    return Contact(i0=i0, i1=i1, s1_m=float(s[i0]), s2_m=float(s[i1]), force_n=force_n,
                   saturated=peak / foam.width_m > foam.strain_range[1], peak_delta_m=peak)


def changed_contact(foam: Foam, s: np.ndarray, c: Contact, before: np.ndarray,
                    after: np.ndarray) -> Contact:
    """Contact ``c`` of a profile changed from ``before`` to ``after`` (both (K,) m, on
    the evenly spaced samples ``s``): Eqn. 1 is a sum over the samples' cells, so only
    the changed samples' terms change (an unchanged one's change is exactly zero)."""
    was, now = before[c.i0:c.i1 + 1], after[c.i0:c.i1 + 1]
    scale = 1.0 / foam.width_m
    dp = float(np.sum(_poly(now * scale, foam.pressure_coeffs_pa)
                      - _poly(was * scale, foam.pressure_coeffs_pa)))
    ds = float(s[1] - s[0]) if len(s) > 1 else 0.0
    return _contact(foam, s, after, c.i0, c.i1, c.force_n + foam.height_m * ds * dp)


def _poly(x: np.ndarray, coeffs) -> np.ndarray:
    """The polynomial with ``coeffs`` (lowest order first) at ``x``, by Horner's rule
    (as numpy's polyval, without its overhead on short arrays)."""
    out = np.full_like(x, coeffs[-1])
    for a in coeffs[-2::-1]:
        out *= x
        out += a
    return out

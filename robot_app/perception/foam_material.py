"""A documented three-region model of PUR foam under a pressing plate, with hysteresis.

This is the generator behind the shipped default calibration (``config/foam_pur.toml``)
and the plate-press samples the calibration is fitted to; real samples from a robot
arm with a force sensor go through the same fit.

Loading branch, pressure ``p(e)`` (Pa) over strain ``e``:
- linear elastic for ``e <= e_y``: ``p = E * e``;
- plateau for ``e_y < e <= e_d``: ``p = E e_y + H (e - e_y)``, a low slope ``H < E``
  where the foam is most sensitive (large strain change per pressure change);
- densification for ``e > e_d``: the plateau plus ``D ((e - e_d) / (1 - e_d))^3``,
  the cells collapsing and the pressure climbing steeply.
The corners are rounded over ``blend`` of strain so the curve is smooth.
Unloading from the largest strain reached ``e_max`` follows
``p_unload(e) = p(e) * (e / e_max)^k``: below the loading branch (hysteresis), meeting
it at ``e_max``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PURFoam:
    """Parameters of the three-region model (Pa, strain)."""

    e_modulus_pa: float = 50_000.0
    yield_strain: float = 0.06
    plateau_slope_pa: float = 36_000.0
    densification_strain: float = 0.70
    densification_pa: float = 400_000.0
    unloading_exponent: float = 3.0
    blend: float = 0.02

    def loading(self, strain: np.ndarray | float) -> np.ndarray:
        """Loading-branch pressure (Pa)."""
        e = np.clip(np.asarray(strain, dtype=float), 0.0, 0.99)
        return self._raw(e) - self._raw(np.zeros(1))[0]

    def _raw(self, e: np.ndarray) -> np.ndarray:
        ey, ed, b = self.yield_strain, self.densification_strain, self.blend
        # smooth minimum of the linear and plateau lines (softplus of their difference)
        lin = self.e_modulus_pa * e
        plat = self.e_modulus_pa * ey + self.plateau_slope_pa * (e - ey)
        k = b * self.e_modulus_pa
        base = lin - k * np.logaddexp(0.0, (lin - plat) / k)
        x = b * np.logaddexp(0.0, (e - ed) / b) / (1.0 - ed)
        return base + self.densification_pa * x ** 3

    def unloading(self, strain: np.ndarray | float, max_strain: float) -> np.ndarray:
        """Unloading-branch pressure (Pa) after reaching ``max_strain``."""
        e = np.asarray(strain, dtype=float)
        return self.loading(e) * np.clip(e / max_strain, 0.0, 1.0) ** self.unloading_exponent


def plate_press_samples(foam: PURFoam, width_m: float = 0.02, height_m: float = 0.01,
                        contact_length_m: float = 0.25, max_strain: float = 0.75,
                        cycles: int = 4, per_branch: int = 60, force_noise_n: float = 0.15,
                        position_noise_m: float = 2e-5, seed: int = 0
                        ) -> list[tuple[float, float, str]]:
    """Simulated plate presses: (displacement m, force N, "loading" | "unloading").

    Each cycle presses to a slightly different depth and back; forces carry the noise of
    a JR3-class reference sensor (SPEC section 2: 0.15 N).
    """
    rng = np.random.default_rng(seed)
    area = height_m * contact_length_m
    rows = []
    for c in range(cycles):
        top = max_strain * (1.0 - 0.04 * c)
        up = np.linspace(0.0, top, per_branch)
        down = up[::-1][1:]
        for phase, e, p in (("loading", up, foam.loading(up)),
                            ("unloading", down, foam.unloading(down, top))):
            d = e * width_m + rng.normal(0.0, position_noise_m, len(e))
            f = p * area + rng.normal(0.0, force_noise_n, len(e))
            rows += [(float(a), float(b), phase) for a, b in zip(d, f, strict=True)]
    return rows


def samples_csv(rows: list[tuple[float, float, str]]) -> str:
    """The documented samples CSV: header ``displacement_m,force_n,phase``."""
    out = io.StringIO()
    out.write("displacement_m,force_n,phase\n")
    for d, f, ph in rows:
        out.write(f"{d:.7f},{f:.5f},{ph}\n")
    return out.getvalue()

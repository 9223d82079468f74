"""The altitude band: a potential on each vehicle's height above its home that keeps a
formation of any shape around its mission altitude (docs/paper-mapping.md item 34).

    P^B = sum_i k_B H(e_i),   e_i = z_i - clip(z_i, z_home + lo', z_home + hi')

with H the Huber function (quadratic within ``sat_m``, linear beyond) and [lo', hi'] the
band [lo, hi] shrunk by ``inset_m`` on each side: inside it P^B is zero and the paper's
law is unchanged; outside it pulls the vehicle back at most k_B sat. It enters the law as
the slot term of item 24 does (in v_hat through (13), and -grad in u), ahead of the
safety layer, which keeps the floor, the ceiling, the pairs and the obstacles as before.
The inset makes a vehicle that returns (approaching the edge of the zero set
exponentially) enter [lo, hi] itself in finite time. Pure numpy, no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

INSET_FRACTION = 0.05       # of the band's width, on each side
INSET_MAX_M = 1.0


@dataclass(frozen=True)
class AltitudeBand:
    """Heights above home (m) every vehicle flies between, and the pull back into them."""

    lo_m: float
    hi_m: float
    gain_n_per_m: float = 0.3     # k_B
    sat_m: float = 3.0            # H: quadratic within this error, linear beyond

    @property
    def inset_m(self) -> float:
        return min(INSET_FRACTION * (self.hi_m - self.lo_m), INSET_MAX_M)

    @property
    def inner_m(self) -> tuple[float, float]:
        """[lo', hi']: where P^B is zero (heights above home)."""
        return self.lo_m + self.inset_m, self.hi_m - self.inset_m


def band_error_m(z_m, home_z_m, band: AltitudeBand) -> np.ndarray:
    """e_i: how far each height is above (+) or below (-) the inner band (0 inside)."""
    z = np.asarray(z_m, float)
    lo, hi = band.inner_m
    rel = z - np.asarray(home_z_m, float)
    return rel - np.clip(rel, lo, hi)


def band_gradient(z_m, home_z_m, band: AltitudeBand) -> np.ndarray:
    """grad_{p_i} P^B (n, 3): k_B sat(e_i) e3, bounded by k_B sat_m. NaN homes: zero."""
    e = np.nan_to_num(band_error_m(z_m, home_z_m, band))
    g = np.zeros((e.shape[0], 3))
    g[:, 2] = band.gain_n_per_m * np.clip(e, -band.sat_m, band.sat_m)
    return g


def band_potential(z_m, home_z_m, band: AltitudeBand) -> float:
    """P^B (for tests: its gradient is :func:`band_gradient`)."""
    x = np.abs(np.nan_to_num(band_error_m(z_m, home_z_m, band)))
    s = band.sat_m
    return float(band.gain_n_per_m * np.where(x <= s, 0.5 * x * x, s * (x - 0.5 * s)).sum())


def outside_band(height_m: float, band: AltitudeBand) -> bool:
    """A height above home that the formation cannot rest at: outside the inner band."""
    lo, hi = band.inner_m
    return not (math.isfinite(height_m) and lo <= height_m <= hi)


__all__ = ["AltitudeBand", "INSET_FRACTION", "INSET_MAX_M", "band_error_m", "band_gradient",
           "band_potential", "outside_band"]

"""The Earth model: WGS-84 normal gravity and the Earth's rotation rate (SI units, NED navigation frame)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["EARTH_RATE", "normal_gravity", "earth_rate_ned"]

#: Earth rotation rate (WGS-84) [rad/s].
EARTH_RATE = 7.292115e-5

# WGS-84 (NIMA TR8350.2): equatorial normal gravity, Somigliana constant, first eccentricity squared, semi-major
# axis, flattening, and m = ω² a² b / GM.
_GE = 9.7803253359
_K = 0.00193185265241
_E2 = 6.69437999013e-3
_A = 6378137.0
_F = 1.0 / 298.257223563
_M = 0.00344978650684


def normal_gravity(latitude_deg, height_m=0.0):
    """WGS-84 normal gravity [m/s²] at geodetic latitude [°] and ellipsoidal height [m].

    Somigliana's closed formula ``γ = γ_e (1 + k sin²L) / √(1 − e² sin²L)`` with the second-order height correction
    ``γ_h = γ [1 − 2 h/a (1 + f + m − 2 f sin²L) + 3 h²/a²]`` (NIMA TR8350.2, eqs. 4-1 and 4-3). Gives
    9.7803253359 m/s² at the equator and 9.8321849378 m/s² at the poles. Accepts arrays.
    """
    lat = np.asarray(latitude_deg, dtype=float)
    h = np.asarray(height_m, dtype=float)
    if np.any(np.abs(lat) > 90.0) or not np.all(np.isfinite(lat)):
        raise ValueError(f"latitude_deg must be finite and within ±90°, got {latitude_deg!r}")
    s2 = np.sin(np.deg2rad(lat)) ** 2
    g = _GE * (1.0 + _K * s2) / np.sqrt(1.0 - _E2 * s2)
    g = g * (1.0 - 2.0 * h / _A * (1.0 + _F + _M - 2.0 * _F * s2) + 3.0 * h * h / (_A * _A))
    return float(g) if g.ndim == 0 else g


def earth_rate_ned(latitude_deg) -> np.ndarray:
    """Earth rate in the N-frame, ``Ω (cos L, 0, −sin L)`` [rad/s]."""
    lat = math.radians(float(latitude_deg))
    return EARTH_RATE * np.array([math.cos(lat), 0.0, -math.sin(lat)])

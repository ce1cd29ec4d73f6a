"""Coarse alignment: roll and pitch from the specific force, and the initial rest it is taken over."""

from __future__ import annotations

import math

import numpy as np

from .lowpass import lowpass

__all__ = ["ALIGN_TAU", "ALIGN_RATE", "ALIGN_MAX", "coarse_alignment", "align_window"]

#: Initial-rest detection for the coarse alignment: low-pass time constant [s], rate threshold [rad/s], longest
#: window [s].
ALIGN_TAU = 0.1
ALIGN_RATE = math.radians(2.0)
ALIGN_MAX = 10.0


def coarse_alignment(acc):
    """Roll and pitch [rad] from specific force: ``(N, 3)`` arrays give arrays, a 3-vector gives floats.

    With body axes x forward, y right, z down, a sensor at rest measures ``f = −C_n^b g^n``:
    ``roll = atan2(−f_y, −f_z)``, ``pitch = atan2(f_x, √(f_y² + f_z²))``. Only the direction of ``f`` matters.

    Parameters
    ----------
    acc : array_like, shape (3,) or (N, 3)
        Specific force [m/s²] (any unit: only its direction is used).

    Returns
    -------
    (roll, pitch) : floats or ndarrays [rad]

    Raises
    ------
    ValueError
        For a wrong shape or non-finite values.
    """
    f = np.asarray(acc, dtype=float)
    if f.shape[-1:] != (3,) or f.ndim > 2:
        raise ValueError(f"acc must be a 3-vector or an (N, 3) array, got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ValueError("acc contains NaN or infinite values")
    roll = np.arctan2(-f[..., 1], -f[..., 2])
    pitch = np.arctan2(f[..., 0], np.hypot(f[..., 1], f[..., 2]))
    if f.ndim == 1:
        return float(roll), float(pitch)
    return roll, pitch


def align_window(gyro: np.ndarray, fs: float) -> int:
    """Number of samples of the initial rest: the prefix in which the gyro, low-passed with τ =
    :data:`ALIGN_TAU` s, stays below :data:`ALIGN_RATE` (at most :data:`ALIGN_MAX` s, at least one sample).

    Parameters
    ----------
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    int
    """
    n = len(gyro)
    head = gyro[: max(1, int(round(0.5 * fs)))].mean(axis=0)
    m = min(n, max(1, int(round(ALIGN_MAX * fs))))
    lp = lowpass(gyro[:m], ALIGN_TAU, 1.0 / fs, head)
    moving = np.linalg.norm(lp, axis=1) >= ALIGN_RATE
    return max(1, int(np.argmax(moving)) if moving.any() else m)

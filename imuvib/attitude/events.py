"""Events the gyro integration cannot bridge: gaps in the log and a saturated gyro.

Over a gap the rotation is unknown, and while a gyro axis sits at its rail it reports less than the true rate; in
both cases the gyro attitude afterwards is off by an unknown rotation. The open-loop mechanization takes the
rotation over a gap as zero; the closed loop (:func:`imuvib.attitude.mechanize` with a feedback) re-levels its
attitude from the accelerometers at the first sample after each event and restarts its error filter there, instead
of letting the slow loop remove a large error with its overshoot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["GAP_FACTOR", "SATURATION_MIN_RATE", "SATURATION_RUN", "gap_mask", "saturation_mask", "reset_mask"]

#: An interval longer than this many median sample periods is a gap.
GAP_FACTOR = 5.0
#: A gyro rail is recognised only above this rate [rad/s] (a quiet log's largest sample is not a rail).
SATURATION_MIN_RATE = math.radians(20.0)
#: Consecutive samples at the rail that make a saturation.
SATURATION_RUN = 3


def gap_mask(dt: np.ndarray) -> np.ndarray:
    """True for the sample intervals longer than :data:`GAP_FACTOR` median periods.

    Parameters
    ----------
    dt : ndarray, shape (N−1,)
        Sample intervals [s].

    Returns
    -------
    ndarray of bool, shape (N−1,)
    """
    dt = np.asarray(dt, float)
    return dt > GAP_FACTOR * float(np.median(dt))


def saturation_mask(gyro: np.ndarray) -> np.ndarray:
    """True where a gyro axis sits at its rail: at least :data:`SATURATION_RUN` consecutive samples equal to that
    axis's largest magnitude in the log, when that is above :data:`SATURATION_MIN_RATE`.

    Parameters
    ----------
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    g = np.ascontiguousarray(gyro, dtype=float)
    out = np.zeros(len(g), bool)
    _saturation(g, SATURATION_MIN_RATE, SATURATION_RUN, out)
    return out


@njit(cache=True)
def _saturation(g, min_rate, run, out):
    n = g.shape[0]
    for j in range(g.shape[1]):
        rail = 0.0
        for k in range(n):
            rail = max(rail, abs(g[k, j]))
        if rail <= min_rate:
            continue
        start = -1
        for k in range(n + 1):
            at = k < n and abs(g[k, j]) >= rail * (1.0 - 1e-9)
            if at and start < 0:
                start = k
            elif not at and start >= 0:
                if k - start >= run:
                    out[start:k] = True
                start = -1


def reset_mask(dt: np.ndarray, gyro: np.ndarray, gaps: np.ndarray | None = None) -> np.ndarray:
    """True at the first sample after each gap and after each saturated run (see :func:`gap_mask`,
    :func:`saturation_mask`).

    Parameters
    ----------
    dt : ndarray, shape (N−1,)
        Sample intervals [s].
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s].
    gaps : ndarray of bool, shape (N−1,), optional
        :func:`gap_mask` of ``dt``, if already computed.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    sat = saturation_mask(gyro)
    out = np.zeros(len(sat), bool)
    out[1:] = (gap_mask(dt) if gaps is None else gaps) | (sat[:-1] & ~sat[1:])
    return out

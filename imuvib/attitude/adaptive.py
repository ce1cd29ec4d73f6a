"""The adaptive gain's weight (``Feedback(adaptive=True)``, after Calusdian, Yun & Bachmann 2011)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .lowpass import lowpass
from .prepare import Prepared, prepare

__all__ = ["ADAPT_ACC", "ADAPT_RATE", "ADAPT_TAU", "gain_weight", "adaptive_weight"]

#: Adaptive gain (``adaptive=True``): the gain falls linearly to zero as ``|‖f‖ − g|/g`` goes from 0.02 to 0.06 and
#: as ``‖ω‖`` goes from 1.5 to 4.5 °/s, both low-passed with a time constant of ADAPT_TAU [s] before the norms are
#: taken, so that noise and vibration do not gate the loop. A coordinated turn of 15° of bank (‖f‖ = 1.035 g, a
#: turn rate of a few °/s) is where the accelerometer stops indicating the vertical.
ADAPT_ACC = (0.02, 0.06)
ADAPT_RATE = (math.radians(1.5), math.radians(4.5))
ADAPT_TAU = 0.5


def gain_weight(pre: Prepared) -> np.ndarray:
    """The adaptive weight [0, 1] per sample of a :class:`~imuvib.attitude.prepare.Prepared` log.

    Parameters
    ----------
    pre : Prepared
        The prepared log.

    Returns
    -------
    ndarray, shape (N,)
        ``w_acc · w_rate``: two linear ramps, in the low-passed specific-force-norm deviation ``|‖f‖ − g|/g`` over
        :data:`ADAPT_ACC` and in the norm of the low-passed rate over :data:`ADAPT_RATE` [rad/s]; both low-passes
        start at the first sample.
    """
    dt = 1.0 / pre.fs
    em = np.abs(np.linalg.norm(lowpass(pre.acc, ADAPT_TAU, dt, pre.acc[0]), axis=1) - pre.g) / pre.g
    rate = np.linalg.norm(lowpass(pre.gyro, ADAPT_TAU, dt, pre.gyro[0]), axis=1)
    wa = np.clip((ADAPT_ACC[1] - em) / (ADAPT_ACC[1] - ADAPT_ACC[0]), 0.0, 1.0)
    wr = np.clip((ADAPT_RATE[1] - rate) / (ADAPT_RATE[1] - ADAPT_RATE[0]), 0.0, 1.0)
    return wa * wr


def adaptive_weight(log, *, gyro_filter=None, acc_filter=None, calibration=None, latitude_deg: float = 50.08,
                    height_m: float = 0.0) -> pd.Series:
    """The weight [0, 1] that ``Feedback(adaptive=True)`` puts on the loop gain at each sample of ``log``.

    The same computation as inside :func:`imuvib.attitude.mechanize` (after the same filters and calibration); see
    :func:`gain_weight`.

    Parameters
    ----------
    log : DataFrame
        A log (see :func:`imuvib.attitude.mechanize`).
    gyro_filter, acc_filter, calibration, latitude_deg, height_m
        As for :func:`imuvib.attitude.mechanize`.

    Returns
    -------
    Series
        Named ``weight`` on the log's index.

    Raises
    ------
    ValueError
        For a bad log (see :func:`imuvib.attitude.prepare.prepare`).
    """
    pre = prepare(log, "trapezoidal", latitude_deg, height_m, 0.0, gyro_filter, acc_filter, calibration)
    return pd.Series(gain_weight(pre), index=log.index.copy(), name="weight")

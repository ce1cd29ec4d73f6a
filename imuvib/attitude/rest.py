"""Rest detection and the gyro bias taken while the sensor rests (after VQF's rest detection)."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from .lowpass import lowpass

__all__ = ["REST_TAU", "REST_GYRO", "REST_ACC", "REST_MIN", "REST_BIAS_TAU", "rest_deviation", "rest_mask",
           "rest_bias"]

#: Rest detection for the gyro bias (:class:`~imuvib.attitude.Feedback` with ``rest_bias=True``): low-pass τ [s],
#: thresholds on the gyro deviation and the low-passed gyro [rad/s] and on the specific-force deviation [m/s²],
#: minimum duration [s], bias-tracking low-pass τ [s].
REST_TAU = 0.5
REST_GYRO = math.radians(2.0)
REST_ACC = 0.5
REST_MIN = 1.5
REST_BIAS_TAU = 2.0


def rest_deviation(x, fs) -> tuple[np.ndarray, np.ndarray]:
    """The low-pass (τ = :data:`REST_TAU` s, started at the first sample) of a three-axis signal and the norm of
    the signal's deviation from it: what the rest detections compare with :data:`REST_GYRO` and :data:`REST_ACC`
    (:func:`rest_mask`, :func:`imuvib.attitude.scoring.still_mask`).

    Parameters
    ----------
    x : array_like, shape (N, 3)
        Angular rate [rad/s] or specific force [m/s²].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    low : ndarray, shape (N, 3)
        The low-passed signal, in the unit of ``x``.
    deviation : ndarray, shape (N,)
        ``|x − low|`` per sample, in the unit of ``x``.
    """
    x = np.asarray(x, dtype=float)
    low = lowpass(x, REST_TAU, 1.0 / fs, x[0])
    return low, np.linalg.norm(x - low, axis=1)


def rest_mask(gyro, acc, fs) -> np.ndarray:
    """Causal rest detection: True where the sensor has been at rest for at least :data:`REST_MIN` s.

    A sample is a rest candidate when the deviation of the gyro [rad/s] and of the specific force [m/s²] from their
    own low-pass (τ = :data:`REST_TAU` s) stays below :data:`REST_GYRO` and :data:`REST_ACC`, and each component of
    the low-passed gyro below :data:`REST_GYRO` (after VQF's rest detection).

    Parameters
    ----------
    gyro, acc : array_like, shape (N, 3)
        Angular rate [rad/s] and specific force [m/s²].
    fs : float
        Sample rate [Hz].

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    lg, dev_g = rest_deviation(gyro, fs)
    _, dev_a = rest_deviation(acc, fs)
    cand = (dev_g < REST_GYRO) & (np.abs(lg).max(axis=1) < REST_GYRO) & (dev_a < REST_ACC)
    # run length of consecutive candidates
    idx = np.arange(len(cand))
    last_break = np.maximum.accumulate(np.where(~cand, idx, -1))
    run = idx - last_break
    return run >= max(1, int(round(REST_MIN * fs)))


def rest_bias(gyro: np.ndarray, rest: np.ndarray, fs: float, init) -> np.ndarray:
    """Gyro bias tracked by a low-pass (τ = :data:`REST_BIAS_TAU` s) during rest and held otherwise.

    Parameters
    ----------
    gyro : ndarray, shape (N, 3)
        Angular rate [rad/s] (with the Earth rate removed).
    rest : ndarray of bool, shape (N,)
        :func:`rest_mask`.
    fs : float
        Sample rate [Hz].
    init : array_like, shape (3,)
        The estimate before the first rest [rad/s].

    Returns
    -------
    ndarray, shape (N, 3)
        The bias in use at each sample [rad/s].
    """
    n = len(gyro)
    out = np.empty_like(gyro)
    alpha = math.exp(-1.0 / (fs * REST_BIAS_TAU))
    b = np.asarray(init, dtype=float)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rest.astype(np.int8), [0]])))
    pos = 0
    for s, e in zip(edges[::2], edges[1::2]):
        out[pos:s] = b
        y, _ = signal.lfilter([1 - alpha], [1, -alpha], gyro[s:e], axis=0, zi=(alpha * b)[None, :])
        out[s:e] = y
        b = y[-1]
        pos = e
    out[pos:n] = b
    return out

"""First-order causal low-pass filters shared by the alignment, rest detection and the adaptive gain."""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

__all__ = ["lowpass", "moving_average"]


def lowpass(x: np.ndarray, tau: float, dt: float, init) -> np.ndarray:
    """First-order causal low-pass (zero-order-hold equivalent) along axis 0.

    Parameters
    ----------
    x : ndarray, shape (N, k)
        Samples.
    tau : float
        Time constant [s].
    dt : float
        Sample period [s].
    init : array_like, shape (k,)
        The state the filter starts from (the output it would hold for a constant input ``init``).

    Returns
    -------
    ndarray, shape (N, k)
        ``y_k = α y_{k−1} + (1 − α) x_k`` with ``α = exp(−dt/τ)``, ``y_{−1} = init``.
    """
    alpha = math.exp(-dt / tau)
    zi = (alpha * np.atleast_1d(np.asarray(init, dtype=float)))[None, :]
    y, _ = signal.lfilter([1 - alpha], [1, -alpha], x, axis=0, zi=zi)
    return y


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Causal moving average of ``n`` samples along axis 0; the first outputs average what has arrived (the
    thesis's ``mov_aver``).

    Parameters
    ----------
    x : ndarray, shape (N, k)
        Samples.
    n : int
        Window length [samples]; ``n ≤ 1`` returns ``x``.

    Returns
    -------
    ndarray, shape (N, k)
    """
    if n <= 1:
        return x
    c = np.cumsum(x, axis=0)
    y = np.empty_like(x)
    y[:n] = c[:n] / np.arange(1, min(n, len(x)) + 1)[:, None]
    y[n:] = (c[n:] - c[:-n]) / n
    return y

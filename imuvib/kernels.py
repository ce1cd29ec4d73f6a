"""Compiled numeric kernels shared by the analysis modules (numba; each is the textbook loop, written once).

* :func:`biquad_df1` — a direct-form-I biquad whose coefficients change from sample to sample, with optional
  re-initialisations of its history (what a firmware notch does when its centre moves), run along axis 0 of every
  column; it agrees with ``scipy.signal.lfilter`` run block by block to rounding;
* :func:`slew_limit` — a sequence of frequencies whose step from one update to the next is limited to a ratio (the
  5 % per update of ArduPilot's running harmonic notch), NaN (off) breaking the chain;
* :func:`running_median` — the median over a sliding window along axis 0 with the edges padded by their values,
  the same numbers as ``scipy.ndimage.median_filter(..., mode="nearest")`` along that axis, from a sorted window
  updated sample by sample (a few times faster for wide windows);
* :func:`longest_increasing` — the longest strictly increasing subsequence of a sequence (patience sorting with
  back-pointers, O(n log n)): the records of a damaged log whose timestamps agree with one another.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["biquad_df1", "slew_limit", "running_median", "longest_increasing"]


@numba.njit(cache=True, nogil=True)
def _df1(x, b, a, reset, gain):  # pragma: no cover - compiled
    n, m = x.shape
    y = np.empty((n, m))
    for j in range(m):
        x1 = x2 = y1 = y2 = 0.0
        for k in range(n):
            xk = x[k, j]
            if reset[k]:
                x1 = xk
                x2 = xk
                y1 = gain[k] * xk
                y2 = y1
            yk = b[k, 0] * xk + b[k, 1] * x1 + b[k, 2] * x2 - a[k, 1] * y1 - a[k, 2] * y2
            x2 = x1
            x1 = xk
            y2 = y1
            y1 = yk
            y[k, j] = yk
    return y


def biquad_df1(x, b, a, reset=None, gain=None) -> np.ndarray:
    """``y[k] = b0 x[k] + b1 x[k−1] + b2 x[k−2] − a1 y[k−1] − a2 y[k−2]`` with the coefficients of sample k.

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, m)
        Input, time along axis 0 (any units; the output has the same).
    b, a : ndarray, shape (N, 3)
        Numerator and denominator per sample, ``a[:, 0] = 1``.
    reset : ndarray of bool, shape (N,), optional
        Samples at which the history is re-initialised to the steady state of that sample's input:
        ``x[k−1] = x[k−2] = x[k]`` and ``y[k−1] = y[k−2] = gain[k]·x[k]``. Without any, the history starts at zero.
    gain : ndarray, shape (N,), optional
        The steady-state (DC) gain used at a reset (default 1, e.g. a notch).

    Returns
    -------
    ndarray, shape of ``x``
    """
    x = np.asarray(x, float)
    n = x.shape[0]
    x2d = x.reshape(n, -1)
    b = np.ascontiguousarray(b, float)
    a = np.ascontiguousarray(a, float)
    if b.shape != (n, 3) or a.shape != (n, 3):
        raise ValueError(f"b and a must have shape ({n}, 3), got {b.shape} and {a.shape}")
    rs = np.zeros(n, np.bool_) if reset is None else np.ascontiguousarray(reset, np.bool_)
    g = np.ones(n) if gain is None else np.ascontiguousarray(np.broadcast_to(gain, (n,)), float)
    return _df1(np.ascontiguousarray(x2d), b, a, rs, g).reshape(x.shape)


@numba.njit(cache=True, nogil=True)
def _slew(c, ratio):  # pragma: no cover - compiled
    out = c.copy()
    for j in range(1, out.shape[0]):
        for i in range(out.shape[1]):
            prev = out[j - 1, i]
            cur = out[j, i]
            if np.isfinite(prev) and np.isfinite(cur):
                out[j, i] = min(max(cur, ratio * prev), prev / ratio)
    return out


def slew_limit(c, ratio: float) -> np.ndarray:
    """Limit each step of ``c`` (updates along axis 0) to ``[ratio·prev, prev/ratio]``, prev the limited value before.

    Parameters
    ----------
    c : ndarray, shape (n,) or (n, k)
        Frequencies [Hz] per update (NaN: off; a value after a NaN starts afresh).
    ratio : float
        In (0, 1]: e.g. 0.95 for at most 5 % down (and 1/0.95 up) per update.

    Returns
    -------
    ndarray, shape of ``c``
    """
    c = np.asarray(c, float)
    return _slew(np.ascontiguousarray(c.reshape(c.shape[0], -1)), float(ratio)).reshape(c.shape)


@numba.njit(cache=True, nogil=True)
def _running_median(x, size):  # pragma: no cover - compiled
    n, m = x.shape
    h = size // 2
    out = np.empty((n, m))
    win = np.empty(size)
    for j in range(m):
        # the window of output 0: x[0] repeated h times (the padding) and x[0 .. h]
        for k in range(size):
            win[k] = x[min(max(k - h, 0), n - 1), j]
        win.sort()
        out[0, j] = win[h]
        for i in range(1, n):
            old = x[min(max(i - 1 - h, 0), n - 1), j]
            new = x[min(i + h, n - 1), j]
            # replace one copy of `old` by `new` and restore the order by shifting
            p = 0
            while win[p] != old:
                p += 1
            if new >= old:
                while p + 1 < size and win[p + 1] < new:
                    win[p] = win[p + 1]
                    p += 1
            else:
                while p > 0 and win[p - 1] > new:
                    win[p] = win[p - 1]
                    p -= 1
            win[p] = new
            out[i, j] = win[h]
    return out


def running_median(x, size: int) -> np.ndarray:
    """Median of every ``size``-sample window along axis 0 (centred; edges padded with the edge value).

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, ...)
        Finite values (NaN has no place in a sorted window).
    size : int
        Odd window length [samples].

    Returns
    -------
    ndarray, shape of ``x``
        ``scipy.ndimage.median_filter(x, size=(size, 1, ...), mode="nearest")``.
    """
    x = np.asarray(x, float)
    size = int(size)
    if size < 1 or size % 2 == 0:
        raise ValueError(f"size must be a positive odd number of samples, got {size}")
    if not np.isfinite(x).all():
        raise ValueError("running_median: the values must be finite")
    flat = np.ascontiguousarray(x.reshape(x.shape[0], -1))
    return _running_median(flat, size).reshape(x.shape)


@numba.njit(cache=True, nogil=True)
def _lis(x):  # pragma: no cover - compiled
    n = x.shape[0]
    tails = np.empty(n, np.int64)      # tails[k]: index of the smallest last element of an increasing run of k+1
    prev = np.full(n, -1, np.int64)
    size = 0
    for i in range(n):
        lo, hi = 0, size
        while lo < hi:                  # first k with x[tails[k]] >= x[i] (strict increase)
            mid = (lo + hi) // 2
            if x[tails[mid]] < x[i]:
                lo = mid + 1
            else:
                hi = mid
        if lo > 0:
            prev[i] = tails[lo - 1]
        tails[lo] = i
        if lo == size:
            size += 1
    keep = np.zeros(n, np.bool_)
    if size:
        i = tails[size - 1]
        while i >= 0:
            keep[i] = True
            i = prev[i]
    return keep


def longest_increasing(x) -> np.ndarray:
    """Mask of a longest strictly increasing subsequence of ``x`` (the earliest-ending one among equals).

    Parameters
    ----------
    x : array_like, shape (N,)
        Finite values (e.g. timestamps in record order).

    Returns
    -------
    ndarray of bool, shape (N,)
        True for the elements kept; ``x[mask]`` is strictly increasing and as long as any such subsequence.
    """
    x = np.ascontiguousarray(np.asarray(x, float))
    if x.ndim != 1 or not np.isfinite(x).all():
        raise ValueError("longest_increasing: x must be a finite 1-D sequence")
    return _lis(x)

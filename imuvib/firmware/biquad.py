"""The biquad core shared by the three firmware chains: the firmwares' own coefficient formulas and a
time-varying direct-form-I runner.

Coefficients are ``(b, a)`` arrays of shape ``(..., 3)`` with ``a[..., 0] = 1`` (the firmwares divide by their
``a0`` once, at design time). A first-order section (PT1) is a biquad with ``b2 = a2 = 0``.

All formulas follow the project's research notes on the firmware filters (read from each firmware's source):

* :func:`butter2` — PX4 and ArduPilot ``LowPassFilter2p`` (Ω = tan(π fc/fs)); it equals ``scipy.signal.butter(2,
  fc, fs=fs)``.
* :func:`px4_notch` — PX4 ``NotchFilter`` (α = tan(π bw/fs)): infinite depth, exact −3 dB width ``bw``; it equals
  ``scipy.signal.iirnotch(f0, f0/bw, fs)``.
* :func:`rbj_notch` — the Audio-EQ-cookbook notch with ArduPilot's finite depth ``A`` (gain ``A²`` at ``f0``) and
  Betaflight's (``A = 0``: infinite depth); the width is *not* pre-warped.
* :func:`notch_q` — ArduPilot's ``calculate_A_and_Q`` / Betaflight's ``filterGetNotchQ``.
* :func:`rbj_lowpass` — Betaflight's "BIQUAD" low-pass (Q = 1/√2).
* :func:`pt1` — Betaflight's PT1 (k = ω/(ω+1), ω = 2π fc/fs); :data:`PT_SCALE` the PT2/PT3 per-stage cutoff factors.

Betaflight computes sin/cos with its polynomial approximations (``sin_approx``); the exact functions are used here
(they differ by less than 1e-6 relative).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from ..kernels import biquad_df1

__all__ = ["IDENTITY", "PT_SCALE", "butter2", "px4_notch", "rbj_notch", "notch_q", "rbj_lowpass", "pt1",
           "weighted", "dc_gain", "frequency_response", "group_delay", "run_tv", "run_blocks"]

#: The pass-through section.
IDENTITY = (np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
#: Betaflight PT2/PT3: each of the n cascaded PT1 stages runs at fc·1/√(2^(1/n) − 1).
PT_SCALE = {1: 1.0, 2: 1.553773974, 3: 1.961459177}


def _stack(b0, b1, b2, a1, a2):
    b = np.stack(np.broadcast_arrays(b0, b1, b2), axis=-1).astype(float)
    a = np.stack(np.broadcast_arrays(np.ones_like(np.asarray(a1, float)), a1, a2), axis=-1).astype(float)
    return b, a


def butter2(fs: float, fc) -> tuple[np.ndarray, np.ndarray]:
    """Two-pole Butterworth low-pass of PX4/ArduPilot ``LowPassFilter2p`` (no enable logic: see the firmware modules).

    Parameters
    ----------
    fs : float
        Rate the filter runs at [Hz].
    fc : float or array
        Cutoff [Hz], 0 < fc < fs/2.

    Returns
    -------
    b, a : ndarray, shape ``fc.shape + (3,)``
    """
    om = np.tan(np.pi * np.asarray(fc, float) / fs)
    c = 1.0 + 2.0 * np.cos(np.pi / 4) * om + om * om
    b0 = om * om / c
    return _stack(b0, 2 * b0, b0, 2.0 * (om * om - 1.0) / c, (1.0 - 2.0 * np.cos(np.pi / 4) * om + om * om) / c)


def px4_notch(fs: float, f0, bw) -> tuple[np.ndarray, np.ndarray]:
    """PX4 ``NotchFilter::setParameters``: centre ``f0`` [Hz], −3 dB width ``bw`` [Hz], infinite depth.

    Returns
    -------
    b, a : ndarray, shape ``(..., 3)``
    """
    alpha = np.tan(np.pi * np.asarray(bw, float) / fs)
    beta = -np.cos(2 * np.pi * np.asarray(f0, float) / fs)
    g = 1.0 / (1.0 + alpha)
    return _stack(g, 2 * beta * g, g, 2 * beta * g, (1.0 - alpha) * g)


def rbj_notch(fs: float, f0, q, A=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Cookbook notch at ``f0`` [Hz] with quality ``q`` and depth ``A``: ``b = [1 + αA², −2cos ω, 1 − αA²]/(1+α)``,
    ``a = [1, −2cos ω/(1+α), (1−α)/(1+α)]``, ``α = sin ω/(2q)``, so the gain at ``f0`` is ``A²``.

    ArduPilot ``NotchFilter::init_with_A_and_Q`` uses ``A = 10^(−ATT/40)`` (−ATT dB at the centre); Betaflight's
    ``biquadFilterUpdate`` (``FILTER_NOTCH``, numerator ``[1, −2cos ω, 1]``) is ``A = 0``, infinite depth.

    Parameters
    ----------
    fs : float
        Rate the filter runs at [Hz].
    f0, q, A : float or array
        Centre [Hz], quality, depth (broadcast together).

    Returns
    -------
    b, a : ndarray, shape ``(..., 3)``
    """
    w = 2 * np.pi * np.asarray(f0, float) / fs
    alpha = np.sin(w) / (2 * np.asarray(q, float))
    A2 = np.asarray(A, float) ** 2
    n = 1.0 + alpha
    c = -2.0 * np.cos(w) / n
    return _stack((1.0 + alpha * A2) / n, c, (1.0 - alpha * A2) / n, c, (1.0 - alpha) / n)


def notch_q(f0, f1):
    """Quality of a notch centred at ``f0`` whose lower edge is ``f1`` [Hz]: ``f0·f1/(f0² − f1²)``.

    ArduPilot calls it with ``f1 = f0 − BW/2``; Betaflight's ``gyro_notch*_cutoff`` is ``f1``.
    """
    f0 = np.asarray(f0, float)
    f1 = np.asarray(f1, float)
    return f0 * f1 / (f0 * f0 - f1 * f1)


def rbj_lowpass(fs: float, fc, q=1 / np.sqrt(2)) -> tuple[np.ndarray, np.ndarray]:
    """Cookbook low-pass (Betaflight ``FILTER_LPF``): ``b = [(1−cos)/2, 1−cos, (1−cos)/2]/(1+α)``.

    Returns
    -------
    b, a : ndarray, shape ``(..., 3)``
    """
    w = 2 * np.pi * np.asarray(fc, float) / fs
    alpha = np.sin(w) / (2 * q)
    n = 1.0 + alpha
    cw = np.cos(w)
    return _stack((1 - cw) / 2 / n, (1 - cw) / n, (1 - cw) / 2 / n, -2 * cw / n, (1 - alpha) / n)


def pt1(fs: float, fc) -> tuple[np.ndarray, np.ndarray]:
    """Betaflight PT1, ``y += k(x − y)`` with ``k = ω/(ω + 1)``, ``ω = 2π fc/fs``, as a section ``b = [k, 0, 0]``,
    ``a = [1, k − 1, 0]``.

    Returns
    -------
    b, a : ndarray, shape ``(..., 3)``
    """
    om = 2 * np.pi * np.asarray(fc, float) / fs
    k = om / (om + 1.0)
    z = np.zeros_like(k)
    return _stack(k, z, z, k - 1.0, z)


def weighted(b, a, w):
    """The section ``y_out = w·y + (1 − w)·x`` (Betaflight's RPM-notch fade) as one biquad: numerator
    ``w·b + (1−w)·a`` (the same transfer function; the firmware's state, which holds the notch's own output, is
    modelled in :mod:`imuvib.firmware.betaflight`)."""
    w = np.asarray(w, float)[..., None]
    return w * np.asarray(b) + (1 - w) * np.asarray(a), np.asarray(a)


def dc_gain(b, a):
    """Gain at 0 Hz, ``Σb/Σa`` (the steady-state output per unit input)."""
    return np.sum(b, axis=-1) / np.sum(a, axis=-1)


def frequency_response(sections, f, fs: float) -> np.ndarray:
    """Product of the responses of ``sections`` (a list of ``(b, a)``) at frequencies ``f`` [Hz]."""
    f = np.atleast_1d(np.asarray(f, float))
    h = np.ones(f.shape, complex)
    for b, a in sections:
        h = h * signal.freqz(b, a, worN=f, fs=fs)[1]
    return h


def group_delay(sections, f, fs: float) -> np.ndarray:
    """Sum of the group delays ``−dφ/dω`` [s] of ``sections`` at frequencies ``f`` [Hz]."""
    import warnings

    f = np.atleast_1d(np.asarray(f, float))
    gd = np.zeros(f.shape)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # singular exactly at a zero on the unit circle (the centre of a notch)
        for b, a in sections:
            gd += signal.group_delay((b, a), w=f, fs=fs)[1]
    return gd / fs


def run_tv(x, b, a, *, init: str = "steady", reset=None) -> np.ndarray:
    """Direct-form-I biquad with per-sample coefficients: ``y[k] = b0 x[k] + b1 x[k−1] + b2 x[k−2] − a1 y[k−1] −
    a2 y[k−2]``, the coefficients of sample k (the compiled recursion :func:`imuvib.kernels.biquad_df1`).

    Parameters
    ----------
    x : ndarray, shape (N, m)
    b, a : ndarray, shape (N, 3)
        Coefficients per sample (``a[:, 0] = 1``).
    init : {"steady", "zero"}
        History before the first sample: the steady state of ``x[0]`` or zero.
    reset : ndarray of bool, shape (N,), optional
        Samples at which the history is re-initialised to the steady state of that sample's input (x-history =
        that input, y-history = it times the sample's DC gain).

    Returns
    -------
    ndarray, shape (N, m)
    """
    x = np.asarray(x, float)
    n = x.shape[0]
    b = np.asarray(b, float)
    a = np.asarray(a, float)
    rs = np.zeros(n, bool) if reset is None else np.asarray(reset, bool).copy()
    if init == "steady":
        rs[0] = True
    elif init != "zero":
        raise ValueError(f"init must be 'steady' or 'zero', got {init!r}")
    gain = np.ones(n)
    r = np.flatnonzero(rs)
    if r.size:
        gain[r] = dc_gain(b[r], a[r])
    return biquad_df1(x, b, a, reset=rs, gain=gain)


def run_blocks(x, starts, b, a, *, init: str = "steady", reset=None) -> np.ndarray:
    """Direct-form-I biquad whose coefficients change at block boundaries, the state carrying over.

    A single block is ``scipy.signal.lfilter`` from the initial state; several are :func:`run_tv` with each block's
    coefficients repeated over its samples.

    Parameters
    ----------
    x : ndarray, shape (N, m)
        Input, time along axis 0.
    starts : ndarray of int, shape (nb,)
        First sample of each block; ``starts[0] = 0``, increasing.
    b, a : ndarray, shape (nb, 3)
        Coefficients of each block (``a[:, 0] = 1``).
    init : {"steady", "zero"}
        Initial history: the steady state of the first sample (x-history = x[0], y-history = x[0]·DC gain), or zero.
    reset : ndarray of bool, shape (nb,), optional
        Blocks at whose start the history is re-initialised to the steady state of that block's first sample
        (PX4's reset when a notch jumps by more than its width).

    Returns
    -------
    ndarray, shape (N, m)
    """
    x = np.asarray(x, float)
    n = x.shape[0]
    starts = np.asarray(starts, int)
    b = np.asarray(b, float)
    a = np.asarray(a, float)
    if len(starts) == 1 and (reset is None or not np.any(reset)):
        if init == "steady":
            zi = signal.lfilter_zi(b[0], a[0])
            zi = zi.reshape(zi.shape + (1,) * (x.ndim - 1)) * x[0]
        elif init == "zero":
            zi = np.zeros((2,) + x.shape[1:])
        else:
            raise ValueError(f"init must be 'steady' or 'zero', got {init!r}")
        return signal.lfilter(b[0], a[0], x, axis=0, zi=zi)[0]
    lengths = np.diff(np.append(starts, n))
    rs = None
    if reset is not None:
        rs = np.zeros(n, bool)
        rs[starts[np.asarray(reset, bool)]] = True
    return run_tv(x, np.repeat(b, lengths, axis=0), np.repeat(a, lengths, axis=0), init=init, reset=rs)

"""Broadband noise density in flight against the static one (for VIO configurations)."""

from __future__ import annotations

import math

import numpy as np

from ..conventions import DISPLAY_UNITS
from .logs import _log_axes

#: Default band [Hz] of :func:`inflight_noise` as fractions of fs: above attitude motion, below the roll-off.
INFLIGHT_BAND = (0.08, 0.2)
#: Half-width [Hz] cut around every engine harmonic (and its aliases) when the log has an ``rpm`` column.
INFLIGHT_LINE_HALF_WIDTH = 1.5
#: Number of engine harmonics cut (the median of the PSD is robust to the weaker ones left).
INFLIGHT_HARMONICS = 4


def _broadband_density(x: np.ndarray, fs: float, band, rpm=None) -> float:
    """White-noise density N [x/√Hz] = √(S/2) from the median of the one-sided Welch PSD S over ``band``,
    without the bins near engine harmonics (median: robust to lines that remain)."""
    from scipy import signal

    nper = int(min(len(x), 2 ** round(math.log2(max(64, 4 * fs)))))
    f, s = signal.welch(x - np.mean(x), fs=fs, nperseg=nper)
    keep = (f >= band[0]) & (f <= band[1])
    if rpm is not None and np.any(np.asarray(rpm) > 0):
        f0 = np.asarray(rpm, float)
        f0 = f0[f0 > 0] / 60.0
        for h in range(1, INFLIGHT_HARMONICS + 1):
            for fr in np.unique(np.round(h * np.percentile(f0, [25, 50, 75]), 1)):
                a = abs(((fr + fs / 2) % fs) - fs / 2)  # alias into [0, fs/2]
                keep &= np.abs(f - a) > INFLIGHT_LINE_HALF_WIDTH
    if keep.sum() < 5:
        raise ValueError(f"fewer than 5 PSD bins in the band {band} Hz free of engine lines: give another band")
    return math.sqrt(float(np.median(s[keep])) / 2)


def inflight_noise(flight_log, static, *, band=None):
    """Broadband noise density of a flight against the static one, per axis (for VIO configurations).

    The flight's density is √(S/2) of the median Welch PSD over ``band`` (default 8–20 % of fs: above the
    attitude motion, below the on-chip filter's roll-off), leaving out the engine harmonics and their aliases
    when the log has an ``rpm`` column; the static one is measured the same way on a static log, or taken from a
    :func:`noise_table` (its N, or its bound).

    Parameters
    ----------
    flight_log : pandas.DataFrame
        The user's flight (SI units, ``attrs["fs"]``).
    static : pandas.DataFrame
        A static log of the same sensor, or its :func:`noise_table`.
    band : (float, float), optional
        Frequency band [Hz].

    Returns
    -------
    pandas.DataFrame
        Index axis; columns ``static_density``, ``flight_density`` (both [rad/s/√Hz] or [m/s²/√Hz]),
        ``factor`` (flight / static), ``band [Hz]``.
    """
    import pandas as pd

    axes, fs = _log_axes(flight_log)
    band = tuple(band) if band is not None else (INFLIGHT_BAND[0] * fs, INFLIGHT_BAND[1] * fs)
    rpm = flight_log["rpm"].to_numpy(float) if "rpm" in flight_log.columns else None
    table = static if isinstance(static, pd.DataFrame) and "N" in static.columns else None
    if table is None:
        s_axes, s_fs = _log_axes(static)
    rows = []
    for a in axes:
        fl = _broadband_density(flight_log[a].to_numpy(float), fs, band, rpm)
        if table is not None:
            n = table.loc[a, "N"] if np.isfinite(table.loc[a, "N"]) else table.loc[a, "N bound"]
            st = float(n) / DISPLAY_UNITS["gyro" if a.startswith("gyro") else "acc"]["random_walk"][1]
        else:
            srpm = static["rpm"].to_numpy(float) if "rpm" in static.columns else None
            st = _broadband_density(static[a].to_numpy(float), s_fs, band, srpm)
        rows.append({"axis": a, "static_density": st, "flight_density": fl, "factor": fl / st,
                     "band [Hz]": f"{band[0]:.3g}–{band[1]:.3g}"})
    return pd.DataFrame(rows).set_index("axis")


__all__ = ["INFLIGHT_BAND", "INFLIGHT_LINE_HALF_WIDTH", "INFLIGHT_HARMONICS", "inflight_noise"]

"""The white-noise density read from the power spectral density: the median of the PSD over a plateau band chosen
away from spectral lines and from the on-chip filter's roll-off (the cross-check of the Allan fit's N)."""

from __future__ import annotations

import math

import numpy as np
import scipy.stats

#: Width of a candidate plateau band, as a ratio of its edges.
PLATEAU_BAND_RATIO = 4.0
#: Highest frequency a plateau band may reach, as a fraction of fs (below the anti-alias / on-chip roll-off).
PLATEAU_MAX_FRACTION = 0.45
#: A PSD bin counts as part of a line when it exceeds the running median of its neighbourhood by this factor.
LINE_FACTOR = 3.0
#: Half-width, in bins, of the running median that lines are measured against, and of the cut around a line.
LINE_MEDIAN_BINS = 12
LINE_CUT_BINS = 2
#: Frequency resolution aimed at [Hz] (the Welch segment is the power of two nearest fs / this, at least 512 and at
#: most N / 8 samples).
PSD_RESOLUTION = 0.05


def welch_psd(x, fs: float):
    """One-sided Welch PSD (Hann, 50 % overlap) of ``x`` [units²/Hz] at ``fs`` [Hz]: (f [Hz], S, segments)."""
    from scipy import signal

    x = np.asarray(x, dtype=float)
    # at least 512 bins (a plateau band of 20+ bins fits below 0.45 fs at any rate), at least 8 segments
    nper = int(min(2 ** max(9, round(math.log2(fs / PSD_RESOLUTION))), 2 ** int(math.log2(max(64, len(x) // 8)))))
    f, s = signal.welch(x - x.mean(), fs=fs, nperseg=nper)
    return f, s, max(1, 2 * len(x) // nper - 1)


def line_mask(s: np.ndarray) -> np.ndarray:
    """Bins of a PSD that belong to spectral lines (above :data:`LINE_FACTOR` × the running median, ± a few bins)."""
    from scipy.ndimage import median_filter

    ref = median_filter(s, size=2 * LINE_MEDIAN_BINS + 1, mode="nearest")
    hot = s > LINE_FACTOR * ref
    out = hot.copy()
    for k in range(1, LINE_CUT_BINS + 1):
        out[k:] |= hot[:-k]
        out[:-k] |= hot[k:]
    return out


def band_density(f, s, segments, band, keep=None) -> float:
    """White-noise density √(S/2) [x/√Hz] from the median of the one-sided PSD ``s`` over ``band`` [Hz] (bins where
    ``keep`` is true), the median's bias for Welch averages of ``segments`` segments (χ² with about 2·segments
    degrees of freedom) removed."""
    sel = (f >= band[0]) & (f <= band[1])
    if keep is not None:
        sel &= keep
    if sel.sum() < 5:
        return float("nan")
    nu = 2.0 * segments
    med = float(np.median(s[sel])) / (scipy.stats.chi2.median(nu) / nu)
    return math.sqrt(med / 2)


def white_noise_density(x, fs: float):
    """White-noise density N [x/√Hz] of rate samples ``x`` from the PSD plateau, and its band.

    Candidate bands [a, 4a] are log-spaced from the lowest frequency the Welch resolution allows (20 bins) up to
    :data:`PLATEAU_MAX_FRACTION` · fs; lines (:func:`line_mask`) are left out; the band whose line-free log PSD has
    the smallest log–log slope in magnitude is the plateau (white noise: slope 0; flicker −1; the on-chip filter's
    roll-off steeply negative; quantization +2), and N = √(S/2) of the median PSD there (S = 2N² for white noise of
    density N).

    Parameters
    ----------
    x : array_like
        Rate samples, gap-free.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    (float, (float, float))
        N [units of x·√s = x/√Hz] and the band [Hz]; NaN and (NaN, NaN) when the record is too short.
    """
    f, s, segments = welch_psd(x, fs)
    keep = ~line_mask(s) & (f > 0)
    top = PLATEAU_MAX_FRACTION * fs
    low = 20 * f[1] if len(f) > 1 else top
    if low * PLATEAU_BAND_RATIO > top:
        return float("nan"), (float("nan"), float("nan"))
    best = None
    for a in np.geomspace(low, top / PLATEAU_BAND_RATIO, 16):
        band = (float(a), float(a * PLATEAU_BAND_RATIO))
        sel = keep & (f >= band[0]) & (f <= band[1])
        if sel.sum() < 8:
            continue
        slope = abs(np.polyfit(np.log(f[sel]), np.log(s[sel]), 1)[0])
        if best is None or slope < best[0]:
            best = (slope, band)
    if best is None:
        return float("nan"), (float("nan"), float("nan"))
    return band_density(f, s, segments, best[1], keep), best[1]


__all__ = ["PLATEAU_BAND_RATIO", "PLATEAU_MAX_FRACTION", "LINE_FACTOR", "PSD_RESOLUTION", "welch_psd", "line_mask",
           "band_density", "white_noise_density"]

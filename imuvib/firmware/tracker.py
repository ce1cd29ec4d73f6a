"""A causal spectrum-peak tracker: what drives the notches a firmware places from its own FFT (PX4 ``gyro_fft``,
ArduPilot ``FFT_*``, Betaflight's dynamic notch).

It is *not* a bit-exact port of any of the three (PX4: Q15 FFT, Quinn's estimator and a 7-point median; ArduPilot:
an energy-weighted peak; Betaflight: a 72-point SDFT): it takes the same decisions from the same kind of data — a
Hann-windowed FFT of the recent gyro, summed over the three axes, the ``count`` largest local maxima in
``[f_min, f_max]`` that stand ``snr_db`` above the band's median, refined to a fraction of a bin by a parabola
through the log-power — and holds each estimate until the next frame, as the firmwares do.
"""

from __future__ import annotations

import numpy as np

__all__ = ["track_peaks"]


def track_peaks(x, fs: float, *, f_min: float, f_max: float, count: int = 3, nperseg: int = 256,
                hop: int | None = None, snr_db: float = 10.0) -> np.ndarray:
    """Spectrum peaks of ``x`` known at each sample (from the last full frame before it).

    Parameters
    ----------
    x : ndarray, shape (N,) or (N, m)
        Signal (the m axes' power spectra are summed).
    fs : float
        Sample rate [Hz].
    f_min, f_max : float
        Search band [Hz].
    count : int
        Number of peaks, strongest first.
    nperseg : int
        Frame length [samples] (the firmwares' FFT length).
    hop : int, optional
        Frame step [samples], default ``nperseg // 4`` (75 % overlap, as PX4).
    snr_db : float
        A peak must exceed the band's median power by this much [dB].

    Returns
    -------
    ndarray, shape (N, count)
        Peak frequencies [Hz], NaN where no peak (before the first frame, or none above the threshold).

    Raises
    ------
    ValueError
        For a band outside (0, fs/2), ``count`` < 1 or a frame longer than the signal.
    """
    x = np.asarray(x, float)
    if x.ndim == 1:
        x = x[:, None]
    n = x.shape[0]
    if not 0 < f_min < f_max:
        raise ValueError(f"need 0 < f_min < f_max, got {f_min}, {f_max}")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    nperseg = int(min(nperseg, n))
    if nperseg < 16:
        raise ValueError(f"the signal ({n} samples) is too short to track peaks")
    hop = max(1, int(hop or nperseg // 4))
    ends = np.arange(nperseg, n + 1, hop)
    idx = ends[:, None] - nperseg + np.arange(nperseg)[None, :]
    win = np.hanning(nperseg)
    frames = x[idx] - x[idx].mean(axis=1, keepdims=True)  # (nf, L, m)
    P = np.sum(np.abs(np.fft.rfft(frames * win[None, :, None], axis=1)) ** 2, axis=2)  # (nf, nb)
    f = np.fft.rfftfreq(nperseg, 1.0 / fs)
    band = np.flatnonzero((f >= f_min) & (f <= min(f_max, fs / 2)))
    out_frames = np.full((len(ends), count), np.nan)
    if band.size >= 3:
        lo, hi = band[0], band[-1]
        Pb = P[:, lo:hi + 1]
        med = np.median(Pb, axis=1)
        logP = np.log(np.maximum(P, 1e-300))
        inner = np.arange(max(lo, 1), min(hi, P.shape[1] - 2) + 1)
        ismax = (P[:, inner] > P[:, inner - 1]) & (P[:, inner] >= P[:, inner + 1])
        strong = P[:, inner] > med[:, None] * 10 ** (snr_db / 10)
        cand = ismax & strong
        vals = np.where(cand, P[:, inner], -np.inf)
        order = np.argsort(-vals, axis=1)[:, :count]  # strongest first
        valid = np.isfinite(np.take_along_axis(vals, order, axis=1))
        ks = inner[order]
        rows = np.arange(len(ends))[:, None]
        y0, y1, y2 = logP[rows, ks - 1], logP[rows, ks], logP[rows, ks + 1]
        den = y0 - 2 * y1 + y2
        d = np.where(den != 0, 0.5 * (y0 - y2) / np.where(den != 0, den, 1), 0.0)
        got = (ks + np.clip(d, -0.5, 0.5)) * fs / nperseg
        out_frames[:, :ks.shape[1]] = np.where(valid, got, np.nan)
    out = np.full((n, count), np.nan)
    which = np.searchsorted(ends, np.arange(n), side="right") - 1  # last frame ending at or before each sample
    ok = which >= 0
    out[ok] = out_frames[which[ok]]
    return out

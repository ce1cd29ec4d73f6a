"""Vibration-aware accelerometer weighting (``Feedback(vibration=True)``, issue 29 item 3), and the synthetic
rotor-vibration overlay it is shown on.

What vibration does to the loop
-------------------------------
The loop forms its error from the un-normalised specific force (:class:`~imuvib.attitude.Feedback`,
``error="navigation"``), so zero-mean vibration enters it linearly: a motor line at ``f`` passes the
acceleration-to-attitude response ``H(s) = a k/(s² + a s + a k)`` with ``|H(j2πf)|² ≈ (a k)²/(2πf)⁴`` — nothing
at motor frequencies — while a broadband floor of density ``S`` [(m/s²)²/Hz] per axis leaves a tilt noise of
variance ``S/g² · B`` with the loop's noise bandwidth ``B = ω_n/(8ζ)`` [Hz] (``ω_n = √(a k)``, ``ζ = ½√(a/k)``).
Scaling the loop (its gain and its error filter's update, as the adaptive weight does) by ``w`` scales ``ω_n``, and
so ``B``, by ``w``; the complementary filter's optimal crossover goes as the inverse square root of the
measurement-noise density, hence the weight

``w = min(1, √(S_ref / S_eff))``, ``S_ref = g² θ_ref² / B``,

the floor at which the unweighted loop's tilt noise is :data:`VIB_TILT` (θ_ref), and ``S_eff = S + P |H(j2πf_0)|²
/ B`` adds what the line power ``P`` leaks through ``H``, taken at the band's lower edge ``f_0`` (the worst case
for any line in the band; at 20 Hz it is negligible, so in practice the floor sets the weight). While an accelerometer axis sits at
its rail (:func:`clip_mask`; clipping rectifies the vibration into a false tilt) the weight is 0, and for
:data:`VIB_CLIP_HOLD` s after. With ``vibration=True`` the scale-factor step is scaled by ``w²``: on BROAD with the
overlay the on-line scale-factor estimate, driven by a noisy error, otherwise costs more than the weight gains.

The levels are measured on the log itself (:func:`acc_vibration`): the spectrogram of each accelerometer axis
(:func:`imuvib.spectra.spectrogram`) above :data:`VIB_BAND` Hz, whose per-frame median bin divided by ln 2 is the
broadband floor (the median of a single-frame PSD bin is ln 2 times its mean; taken away from the bins whose
running mean stands well above a first estimate, and their window leakage), and the in-band power above that floor is the line power. The weight is causal: each sample uses the last frame
that has ended.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..conventions import ACC, G0

__all__ = ["VIB_BAND", "VIB_TILT", "VIB_CLIP_HOLD", "VIB_FRAME", "LINE_BINS", "CLIP_RUN", "CLIP_MIN", "clip_mask", "Vibration", "acc_vibration", "loop_bandwidth",
           "vibration_weight", "rotor_overlay"]

#: Lower edge [Hz] of the band the vibration is measured in (below it the motion itself dominates).
VIB_BAND = 20.0
#: Tilt noise θ_ref [rad] the unweighted loop may take from the broadband floor before the weight falls below 1
#: (chosen among 0.5, 1, 2 and 4° on the four BROAD trials with the rotor overlay at 0.5–4 g: chapter 5).
VIB_TILT = math.radians(0.5)
#: Pause [s] of the accelerometer after a clipped sample.
VIB_CLIP_HOLD = 0.25
#: Spectrogram frame length [s] (rounded to a power of two of samples).
VIB_FRAME = 0.9
#: Half width [bins] of a line in a Hann-windowed frame: its power is summed over ±LINE_BINS bins, and the floor
#: is taken outside ±2·LINE_BINS bins of every bin whose running mean over about LINE_FRAMES frames stands
#: LINE_FACTOR times above the first estimate of the floor.
LINE_BINS = 3
LINE_FRAMES = 10
LINE_FACTOR = 3.0
#: Clipping: consecutive samples at the rail, and the smallest rail [m/s²] (no accelerometer range is below 2 g).
CLIP_RUN = 3
CLIP_MIN = 2 * G0


@dataclass
class Vibration:
    """Accelerometer vibration per spectrogram frame (:func:`acc_vibration`).

    ``t_end`` frame end times [s from the first sample] ``(nt,)``; ``floor`` broadband floor density per axis
    [(m/s²)²/Hz] ``(nt, 3)``; ``line_power`` in-band power above the floor per axis [(m/s²)²] ``(nt, 3)``;
    ``rms`` in-band RMS per axis [m/s²] ``(nt, 3)``; ``f`` the frequencies [Hz] and ``S`` the PSD frames
    ``(nf, nt, 3)``; ``band`` the measured band [Hz]; ``fs`` [Hz].
    """

    t_end: np.ndarray
    floor: np.ndarray
    line_power: np.ndarray
    rms: np.ndarray
    f: np.ndarray
    S: np.ndarray
    band: tuple
    fs: float

    def line_peaks(self, n: int) -> np.ndarray:
        """The ``n`` strongest lines of the frame- and axis-averaged spectrum: ``(n, 2)`` rows of frequency [Hz]
        (the vertex of the log-PSD parabola through the peak bin and its neighbours) and sinusoid amplitude per
        axis [m/s²] (``√(2 P)`` of the power ``P`` above the floor within ±:data:`LINE_BINS` bins), strongest
        first."""
        from scipy.signal import find_peaks

        P = self.S.mean(axis=(1, 2))  # (nf,)
        floor = float(self.floor.mean())
        df = self.f[1] - self.f[0]
        inb = (self.f >= self.band[0]) & (self.f <= self.band[1])
        idx, _ = find_peaks(np.where(inb, P, 0.0), distance=2 * LINE_BINS + 1)
        idx = idx[np.argsort(P[idx])[::-1][:n]]
        out = []
        for i in idx:
            lo, hi = max(i - LINE_BINS, 0), min(i + LINE_BINS + 1, len(P))
            power = max(float(np.sum(P[lo:hi] - floor) * df), 0.0)
            y0, y1, y2 = np.log(P[max(i - 1, 0)]), np.log(P[i]), np.log(P[min(i + 1, len(P) - 1)])
            den = y0 - 2 * y1 + y2
            shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
            out.append((self.f[i] + shift * df, math.sqrt(2 * power)))
        return np.array(out).reshape(-1, 2)


def acc_vibration(acc, fs: float, *, band=(VIB_BAND, None), frame_s: float = VIB_FRAME) -> Vibration:
    """Broadband floor and line power of the accelerometer per spectrogram frame (see the module docstring).

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Specific force [m/s²].
    fs : float
        Sample rate [Hz].
    band : (float, float or None)
        Measured band [Hz]; None: up to the Nyquist frequency.
    frame_s : float
        Frame length [s] (75 % overlap).

    Returns
    -------
    Vibration

    Raises
    ------
    ValueError
        For a bad shape, a band outside (0, fs/2] or a log shorter than one frame.
    """
    from ..spectra import spectrogram

    acc = np.asarray(acc, float)
    if acc.ndim != 2 or acc.shape[1] != 3:
        raise ValueError(f"acc must have shape (N, 3), got {acc.shape}")
    hi = 0.5 * fs if band[1] is None else float(band[1])
    lo = float(band[0])
    if not 0 <= lo < hi <= 0.5 * fs:
        raise ValueError(f"vibration band must lie in [0, {0.5 * fs:g}] Hz with lo < hi, got {band!r}")
    nper = int(2 ** round(math.log2(max(16.0, frame_s * fs))))
    if len(acc) < nper:
        raise ValueError(f"the log ({len(acc)} samples) is shorter than one vibration frame ({nper} samples)")
    frames = [spectrogram(acc[:, j], fs, nperseg=nper, overlap=0.75) for j in range(3)]
    f, t = frames[0][0], frames[0][1]
    S = np.stack([fr[2] for fr in frames], axis=-1)  # (nf, nt, 3)
    inb = (f >= lo) & (f <= hi)
    df = f[1] - f[0]
    # the floor: the median bin / ln 2, first over the whole band, then, frame by frame, away from the bins whose
    # running (causal, exponential over LINE_FRAMES frames) mean stands LINE_FACTOR above that first estimate and
    # from their window leakage
    first = np.median(S[inb], axis=0) / math.log(2.0)  # (nt, 3)
    from scipy.signal import lfilter

    mean_f = S.mean(axis=2)  # (nf, nt)
    alpha = 1.0 / LINE_FRAMES
    start = np.full((mean_f.shape[0], 1), first[0].mean())  # from the floor: a noise bin alone never flags
    run, _ = lfilter([alpha], [1.0, alpha - 1.0], mean_f, axis=1, zi=(1 - alpha) * start)
    strong = (run > LINE_FACTOR * first.mean(axis=1)).astype(float)  # (nf, nt)
    kernel = np.ones(4 * LINE_BINS + 1)
    near = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, strong) > 0
    clean = inb[:, None] & ~near  # (nf, nt)
    masked = np.where(clean[:, :, None], S, np.nan)[inb]
    enough = clean.sum(axis=0) >= 8
    masked[:, ~enough] = 0.0  # (those frames keep the first estimate)
    floor = np.where(enough[:, None], np.nanmedian(masked, axis=0) / math.log(2.0), first)
    total = S[inb].sum(axis=0) * df
    line = np.maximum(total - floor * inb.sum() * df, 0.0)
    return Vibration(t_end=t + 0.5 * nper / fs, floor=floor, line_power=line, rms=np.sqrt(total), f=f, S=S,
                     band=(lo, hi), fs=float(fs))


def loop_bandwidth(gain: float, rise_time: float) -> float:
    """Noise bandwidth ``B = ω_n/(8ζ)`` [Hz] of the linearised loop ``a k/(s² + a s + a k)``, ``a = ln 9/T_r``:
    ``∫₀^∞ |H(j2πf)|² df`` (0 for ``k = 0``)."""
    from .feedback import LN9

    a = LN9 / rise_time
    if gain <= 0:
        return 0.0
    wn = math.sqrt(a * gain)
    zeta = 0.5 * math.sqrt(a / gain)
    return wn / (8.0 * zeta)


def clip_mask(acc) -> np.ndarray:
    """Causal clipping detection: True where an accelerometer axis has sat for :data:`CLIP_RUN` samples at one
    value that is the largest magnitude it has reached so far (a flat top at the rail), above :data:`CLIP_MIN`
    [m/s²]. A signal that merely rises to a new maximum is not flat and is not flagged.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Specific force [m/s²].

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    a = np.abs(np.asarray(acc, float))
    top = np.maximum.accumulate(a, axis=0)
    at = (a >= top * (1.0 - 1e-9)) & (top > CLIP_MIN)
    run = at.copy()
    for lag in range(1, CLIP_RUN):
        flat = np.zeros_like(at)
        flat[lag:] = at[:-lag] & (np.abs(a[lag:] - a[:-lag]) <= 1e-9 * a[lag:])
        run &= flat
    return run.any(axis=1)


def vibration_weight(acc, fs: float, g: float, gain: float, rise_time: float, *, tilt: float = VIB_TILT,
                     vib: Vibration | None = None) -> np.ndarray:
    """The accelerometer's weight per sample, ``min(1, √(S_ref/S_eff))``, 0 while clipping (module docstring).

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Specific force [m/s²].
    fs : float
        Sample rate [Hz].
    g : float
        Gravity [m/s²].
    gain, rise_time : float
        The loop's ``k`` [1/s] and ``T_r`` [s].
    tilt : float
        θ_ref [rad].
    vib : Vibration, optional
        :func:`acc_vibration` of ``acc`` (computed when omitted).

    Returns
    -------
    ndarray, shape (N,)
        In [0, 1]; causal (sample k uses the frames that ended at or before it; 1 before the first frame ends).
    """
    from .feedback import LN9

    acc = np.asarray(acc, float)
    n = len(acc)
    B = loop_bandwidth(gain, rise_time)
    w = np.ones(n)
    if B > 0 and n >= 16:
        try:
            vib = vib or acc_vibration(acc, fs)
        except ValueError:
            vib = None
        if vib is not None:
            floor = vib.floor.mean(axis=1)
            # what the lines leak through H: their power at the measured frequencies is not resolved per line here,
            # so the band's lowest frequency (the worst case) stands for all of them
            a = LN9 / rise_time
            w0 = 2 * math.pi * vib.band[0]
            h2 = (a * gain) ** 2 / ((a * gain - w0 ** 2) ** 2 + (a * w0) ** 2)
            s_eff = floor + vib.line_power.mean(axis=1) * h2 / B
            s_ref = g * g * tilt * tilt / B
            wf = np.minimum(1.0, np.sqrt(s_ref / np.maximum(s_eff, 1e-300)))
            t = np.arange(n) / fs
            k = np.searchsorted(vib.t_end, t, side="right") - 1  # last frame ended at or before t
            w = np.where(k >= 0, wf[np.clip(k, 0, None)], 1.0)
    clip = clip_mask(acc)
    if clip.any():  # paused from each clipped sample to VIB_CLIP_HOLD s after it (causal)
        idx = np.arange(n)
        last = np.maximum.accumulate(np.where(clip, idx, -(10 ** 12)))
        w = np.where(idx - last <= int(round(VIB_CLIP_HOLD * fs)), 0.0, w)
    return w


def rotor_overlay(log, level_g: float, *, f0: float = 80.0, orders=(1, 2, 3), amplitudes=(1.0, 0.5, 0.25),
                  line_share: float = 0.5, clip_g: float | None = None, start_s: float = 0.0, seed: int = 0):
    """A copy of ``log`` with synthetic rotor vibration added to its accelerometers (known lines + white noise).

    Per axis the added signal has the RMS ``level_g · g`` (g = 9.80665 m/s²): a share ``line_share`` of its power
    in the harmonics ``orders`` of ``f0`` [Hz] (relative amplitudes ``amplitudes``, random phases per axis, aliased
    where above the Nyquist frequency) and the rest as white Gaussian noise over the whole band, from ``start_s``
    [s after the first sample] on (the motors started after the initial alignment; 0: from the first sample, when
    the initial alignment averages the vibration too). With ``clip_g`` the accelerometers are then clipped at
    ``±clip_g · g`` (a sensor's range).

    Returns
    -------
    DataFrame
        The log with ``attrs['overlay']`` = ``{"level_g", "f0", "orders", "line_amplitude" (m/s², per order),
        "noise_density" ((m/s²)²/Hz, one-sided, per axis), "clip_g", "start_s"}``.
    """
    fs = float(log.attrs["fs"])
    n = len(log)
    rng = np.random.default_rng(seed)
    amp = np.asarray(amplitudes, float)
    total = (level_g * G0) ** 2
    scale = math.sqrt(line_share * total / (0.5 * np.sum(amp ** 2))) if line_share > 0 else 0.0
    sigma = math.sqrt((1.0 - line_share) * total)
    t = np.arange(n) / fs
    on = t >= start_s
    out = log.copy()
    for c in ACC:
        x = sigma * rng.standard_normal(n)
        for k, a in zip(orders, amp):
            x += scale * a * np.sin(2 * np.pi * k * f0 * t + rng.uniform(0, 2 * np.pi))
        x = np.where(on, x, 0.0)
        y = out[c].to_numpy(float) + x
        if clip_g is not None:
            y = np.clip(y, -clip_g * G0, clip_g * G0)
        out[c] = y
    out.attrs = dict(log.attrs)
    out.attrs["overlay"] = dict(level_g=float(level_g), f0=float(f0), orders=tuple(int(k) for k in orders),
                                line_amplitude=tuple(float(scale * a) for a in amp),
                                noise_density=2 * sigma ** 2 / fs, clip_g=clip_g, start_s=float(start_s))
    return out

"""Wavelet denoising with the semantics of MATLAB's ``wden`` (DWT branch), on top of PyWavelets.

The thesis filtered its signals with ``wden(x, 'minimaxi', 'h', 'one', 6, 'db8')``. This module reproduces what that
call does, step by step:

1. ``c = wavedec(x, level, wavelet)`` with MATLAB's default extension ``dwtmode('sym')`` (half-point symmetric),
   which is PyWavelets' ``mode="symmetric"``.
2. A threshold per detail level ``k = 1 … level`` (``k = 1`` is the finest):

   * ``"minimaxi"`` and ``"sqtwolog"``: one threshold from the *total number of coefficients* ``numel(C)`` (the
     approximation plus all detail levels, not the signal length), the same for every level;
   * ``"rigrsure"`` and ``"heursure"``: computed per level on the details divided by the level's noise scale
     ``s(k)`` (zero when ``s(k) < sqrt(eps)·max(d_k)``).

   The threshold is then multiplied by ``s(k)``: ``rescale="one"`` uses ``s = 1`` (an *absolute* threshold in the
   signal's units, so the result depends on whether the input is in rad/s, °/s or counts), ``"sln"`` uses the noise
   estimate of the finest level for all levels and ``"mln"`` one estimate per level; the estimate is
   ``median(|d|)/0.6745``.
3. Only detail coefficients are thresholded: hard keeps ``|c| > t`` (strictly), soft shrinks by ``t``. The level
   approximation is never touched.
4. ``waverec`` and keep the first ``N`` samples (MATLAB's ``wkeep`` convention for odd lengths).

The threshold rules follow MATLAB's ``thselect``. MATLAB's own code was read only for its semantics; this is an
independent implementation.
"""

from __future__ import annotations

import warnings

from dataclasses import dataclass

import numpy as np
import pywt

__all__ = ["RULES", "RESCALES", "MODES", "MAD_FACTOR", "thselect", "wnoisest", "WdenResult", "check_settings", "wden",
           "level_bands"]

RULES = ("minimaxi", "sqtwolog", "rigrsure", "heursure")
RESCALES = ("one", "sln", "mln")
MODES = ("hard", "soft")

#: MAD-to-sigma factor used by MATLAB's ``wnoisest`` (the 0.75 quantile of the standard normal, rounded).
MAD_FACTOR = 0.6745


def thselect(x, rule: str) -> float:
    """Threshold of MATLAB's ``thselect`` for the coefficients ``x`` (assumed to have unit noise variance).

    Parameters
    ----------
    x : array_like
        Coefficients; only their number matters for ``"minimaxi"`` and ``"sqtwolog"``.
    rule : {"minimaxi", "sqtwolog", "rigrsure", "heursure"}
        ``"minimaxi"``: 0 if n ≤ 32, else 0.3936 + 0.1829·log2(n). ``"sqtwolog"``: sqrt(2·ln n).
        ``"rigrsure"``: the threshold minimising Stein's unbiased risk estimate. ``"heursure"``: ``sqtwolog`` when
        the signal-to-noise ratio is small, else the smaller of the two.

    Returns
    -------
    float
        The threshold, in the units of ``x``.
    """
    x = np.ravel(np.asarray(x, dtype=float))
    n = x.size
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    if n == 0:
        raise ValueError("thselect needs at least one coefficient")
    if rule == "sqtwolog":
        return float(np.sqrt(2.0 * np.log(n)))
    if rule == "minimaxi":
        return 0.0 if n <= 32 else float(0.3936 + 0.1829 * np.log2(n))
    sx2 = np.sort(np.abs(x)) ** 2
    risks = (n - 2.0 * np.arange(1, n + 1) + np.cumsum(sx2) + np.arange(n - 1, -1, -1) * sx2) / n
    rthr = float(np.sqrt(sx2[np.argmin(risks)]))
    if rule == "rigrsure":
        return rthr
    hthr = float(np.sqrt(2.0 * np.log(n)))
    eta = (np.sum(x**2) - n) / n
    crit = np.log2(n) ** 1.5 / np.sqrt(n)
    return hthr if eta < crit else min(rthr, hthr)


def wnoisest(d) -> float:
    """Noise standard deviation from detail coefficients, ``median(|d|)/0.6745`` (MATLAB ``wnoisest``)."""
    return float(np.median(np.abs(np.asarray(d, dtype=float))) / MAD_FACTOR)


@dataclass(frozen=True)
class WdenResult:
    """Result of :func:`wden`.

    Attributes
    ----------
    x : ndarray
        The denoised signal, same length as the input.
    thresholds : ndarray
        The threshold applied to each detail level, finest first (``thresholds[0]`` is level 1), in signal units.
    scales : ndarray
        The rescaling factors ``s(k)`` (ones for ``"one"``).
    n_coeffs : int
        ``numel(C)``, the total number of wavelet coefficients.
    kept : ndarray
        Fraction of detail coefficients left non-zero per level, finest first.
    """

    x: np.ndarray
    thresholds: np.ndarray
    scales: np.ndarray
    n_coeffs: int
    kept: np.ndarray


def check_settings(wavelet: str, level: int, rule: str, mode: str, rescale: str) -> None:
    """Check ``wden`` settings (wavelet name, level, threshold rule, mode, rescaling).

    Raises
    ------
    ValueError
        Naming the setting that is not one of the accepted values.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    if mode not in MODES:
        raise ValueError(f"mode must be 'hard' or 'soft', got {mode!r}")
    if rescale not in RESCALES:
        raise ValueError(f"rescale must be one of {RESCALES}, got {rescale!r}")
    if wavelet not in pywt.wavelist(kind="discrete"):
        raise ValueError(f"wavelet {wavelet!r} is not a discrete PyWavelets wavelet")
    if int(level) != level or level < 1:
        raise ValueError(f"level must be a positive integer, got {level!r}")


def wden(x, *, wavelet: str = "db8", level: int = 6, rule: str = "minimaxi", mode: str = "hard",
         rescale: str = "one") -> WdenResult:
    """Denoise a 1-D signal like MATLAB ``wden(x, rule, mode[0], rescale, level, wavelet)``.

    Parameters
    ----------
    x : array_like, shape (N,)
        The signal, in any units (with ``rescale="one"`` the threshold is absolute in those units).
    wavelet : str
        PyWavelets name; ``"db8"`` is MATLAB's Daubechies 8.
    level : int
        Decomposition level; detail levels 1 … ``level`` are thresholded.
    rule, mode, rescale
        Threshold rule (see :func:`thselect`), ``"hard"``/``"soft"`` thresholding, and ``"one"``/``"sln"``/``"mln"``
        rescaling.

    Returns
    -------
    WdenResult
    """
    check_settings(wavelet, level, rule, mode, rescale)
    x = np.array(x, dtype=float)  # a writeable copy (pywt refuses read-only buffers, e.g. from pandas)
    if x.ndim != 1:
        raise ValueError(f"wden works on 1-D signals, got shape {x.shape}")
    if x.size < 2:
        raise ValueError("wden needs at least 2 samples")
    with warnings.catch_warnings():
        # a record shorter than the level's filter span: MATLAB's wavedec decomposes it without a word (every
        # coefficient then feels the boundary); PyWavelets warns, which a page must not show
        warnings.filterwarnings("ignore", message="Level value of .* is too high", category=UserWarning)
        coeffs = pywt.wavedec(x, wavelet, mode="symmetric", level=level)  # [cA_n, cD_n, ..., cD_1]
    details = coeffs[:0:-1]  # details[k-1] = cD_k, k = 1 finest
    if rescale == "one":
        scales = np.ones(level)
    elif rescale == "sln":
        scales = np.full(level, wnoisest(details[0]))
    else:
        scales = np.array([wnoisest(d) for d in details])
    n_all = int(sum(c.size for c in coeffs))
    thresholds = np.empty(level)
    kept = np.empty(level)
    out = []
    for k, d in enumerate(details):
        sk = scales[k]
        if rule in ("minimaxi", "sqtwolog"):
            thr_n = thselect(np.empty(n_all), rule)
        elif sk < np.sqrt(np.finfo(float).eps) * np.max(d):
            thr_n = 0.0
        else:
            thr_n = thselect(d / sk, rule)
        thr = thr_n * sk
        thresholds[k] = thr
        if mode == "hard":
            # compare in the normalised domain, so that the coefficient a SURE threshold was taken from is removed
            # exactly as |c| > t prescribes (t*s/s need not round-trip)
            dt = d * (np.abs(d / sk) > thr_n) if sk > 0 else d * (np.abs(d) > thr)
        else:
            dt = np.sign(d) * np.maximum(np.abs(d) - thr, 0.0)
        kept[k] = np.count_nonzero(dt) / d.size
        out.append(dt)
    xd = pywt.waverec([coeffs[0]] + out[::-1], wavelet, mode="symmetric")[: x.size]
    return WdenResult(x=xd, thresholds=thresholds, scales=scales, n_coeffs=n_all, kept=kept)


def level_bands(fs: float, level: int) -> list[tuple[str, float, float]]:
    """Nominal frequency band [Hz] of each DWT sub-band: ``D1`` = fs/4…fs/2, …, ``Dn``, then ``An`` = 0…fs/2^(n+1).

    The bands of real wavelets (db8) overlap; these are the ideal dyadic limits.
    """
    bands = [(f"D{k}", fs / 2 ** (k + 1), fs / 2**k) for k in range(1, level + 1)]
    bands.append((f"A{level}", 0.0, fs / 2 ** (level + 1)))
    return bands

"""Vibration-suppression filters: the thesis's Table 4.3 set and a tracking harmonic notch bank.

Every constructor returns a :class:`Filter` with the same interface:

* ``apply(x, axis=0, zero_phase=False)`` filters a ``(N,)`` or ``(N, m)`` signal along ``axis``. ``zero_phase=True``
  runs the filter forward and backward (non-causal, zero phase, squared magnitude); use it only for offline
  references.
* ``response(f)`` is the complex frequency response at frequencies ``f`` [Hz] of the *causal* filter,
  ``group_delay(f)`` its group delay ``−dφ/dω`` [s].
* ``order``, ``name``, ``fs`` [Hz], ``kind``, ``causal`` and a dictionary ``info`` with the design specification and
  what was achieved.

How the responses are obtained
------------------------------
* FIR, IIR, moving average, fixed notch: exactly, from the coefficients (``scipy.signal.freqz``/``freqz_sos`` and
  ``group_delay``).
* Wavelet denoising (:func:`wavelet_filter`) is non-linear and block-based: it has no transfer function. Its
  response is *measured*: a cosine probe of amplitude ``probe_amplitude`` (in signal units, because with
  ``rescale="one"`` the threshold is absolute) is denoised and the output's component at the probe frequency is
  fitted by least squares (edges excluded). It therefore depends on the probe amplitude. Its group delay is the
  numerical derivative of the measured phase.
* Tracking notch (:func:`harmonic_notch` with a time-varying ``f0``): time-varying, so no single transfer function;
  ``response``/``group_delay`` are those of the bank *frozen at a nominal fundamental* (the median of the track
  unless ``f0_nominal`` is given) — the linearisation around the operating point.

Start-up: FIR and IIR filters start from zero state (like MATLAB ``filter``, which the thesis used); the moving
average follows the thesis's definition (the first outputs average the samples received so far); the notch bank
starts in the steady state of the first sample (as flight-controller notches do), so it has no start-up transient.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd
from scipy import signal

from . import wavelet as _wv
from .kernels import biquad_df1
from .spectra import Harmonics, alias_frequency

__all__ = ["FAMILIES", "THESIS_EDGES", "THESIS_MA_ORDERS", "THESIS_FS", "THESIS_WAVELET", "Filter", "measure_lowpass",
           "firpmord", "fir_lowpass", "iir_lowpass", "moving_average", "wavelet_denoise", "measured_response",
           "wavelet_filter", "harmonic_notch", "cascade", "unit_dc_gain", "thesis_filters",
           "thesis_recommended", "flight_controller_filters", "VIBRATION_BAND", "vibration_band", "summary",
           "vibration_table", "band_nperseg"]


FAMILIES = ("ellip", "butter", "cheby1", "cheby2")
_ORD = {"ellip": signal.ellipord, "butter": signal.buttord, "cheby1": signal.cheb1ord, "cheby2": signal.cheb2ord}

#: Table 4.3 of the thesis: FIR/IIR pass/stop edges [Hz] and moving-average lengths at 320 Hz.
THESIS_EDGES = ((4.0, 10.0), (6.0, 14.0), (16.0, 24.0), (26.0, 34.0), (36.0, 44.0))
THESIS_MA_ORDERS = (10, 50, 100, 200, 300)
THESIS_FS = 320.0
THESIS_WAVELET = dict(wavelet="db8", level=6, rule="minimaxi", mode="hard", rescale="one")


# ------------------------------------------------------------------------------------------------- the Filter


def _as_signal(x, axis):
    x = np.asarray(x, dtype=float)
    if x.ndim not in (1, 2):
        raise ValueError(f"x must have shape (N,) or (N, m), got {x.shape}")
    if x.shape[axis] < 2:
        raise ValueError(f"x needs at least 2 samples along axis {axis}, got {x.shape}")
    return x


@dataclass(frozen=True, eq=False)
class Filter:
    """A designed filter (see the module docstring for the interface and how responses are obtained).

    Attributes
    ----------
    name : str
        Short label, e.g. ``"FIR#3"`` or ``"IIR ellip 16/24 Hz"``.
    fs : float
        Sample rate [Hz] the filter was designed for.
    order : int
        FIR: number of taps − 1; IIR: filter order; moving average: its length (the thesis's "order");
        wavelet: decomposition level; notch bank: 2 × the number of notches.
    kind : str
        ``"fir"``, ``"iir"``, ``"moving_average"``, ``"wavelet"`` or ``"notch"``.
    b : ndarray or None
        FIR taps (FIR and moving average).
    sos : ndarray or None
        Second-order sections (IIR; the nominal bank of a notch).
    causal : bool
        False for the block-based wavelet denoising.
    info : dict
        Design specification and achieved values (keys depend on the kind).
    """

    name: str
    fs: float
    order: int
    kind: str
    b: np.ndarray | None = None
    sos: np.ndarray | None = None
    causal: bool = True
    info: dict = field(default_factory=dict)
    apply_fn: Callable | None = field(default=None, repr=False)
    response_fn: Callable | None = field(default=None, repr=False)
    delay_fn: Callable | None = field(default=None, repr=False)

    # -- filtering
    def apply(self, x, axis: int = 0, zero_phase: bool = False) -> np.ndarray:
        """Filter ``x`` (shape ``(N,)`` or ``(N, m)``) along ``axis``; ``zero_phase`` runs forward and backward."""
        x = _as_signal(x, axis)
        if self.apply_fn is not None:
            return self.apply_fn(x, axis, zero_phase)
        if self.kind == "moving_average":
            y = _thesis_ma(x, self.order, axis)
            if zero_phase:
                y = np.flip(_thesis_ma(np.flip(y, axis), self.order, axis), axis)
            return y
        if self.sos is not None:
            return signal.sosfiltfilt(self.sos, x, axis=axis) if zero_phase else signal.sosfilt(self.sos, x, axis=axis)
        if zero_phase:
            return signal.filtfilt(self.b, [1.0], x, axis=axis)
        return signal.lfilter(self.b, [1.0], x, axis=axis)

    # -- frequency domain
    def response(self, f) -> np.ndarray:
        """Complex frequency response at frequencies ``f`` [Hz] (causal filter; see the module docstring)."""
        f = np.atleast_1d(np.asarray(f, dtype=float))
        if self.response_fn is not None:
            return self.response_fn(f)
        if self.sos is not None:
            return signal.freqz_sos(self.sos, worN=f, fs=self.fs)[1]
        return signal.freqz(self.b, [1.0], worN=f, fs=self.fs)[1]

    def group_delay(self, f) -> np.ndarray:
        """Group delay ``−dφ/dω`` [s] at frequencies ``f`` [Hz]."""
        f = np.atleast_1d(np.asarray(f, dtype=float))
        if self.delay_fn is not None:
            return self.delay_fn(f)
        if self.response_fn is None and self.sos is not None:
            gd = np.zeros_like(f)
            for sec in self.sos:
                gd += _gd(sec[:3], sec[3:], f, self.fs)
            return gd / self.fs
        if self.response_fn is None:
            if np.allclose(self.b, self.b[::-1], rtol=0, atol=1e-14 * np.max(np.abs(self.b))):
                # linear phase (symmetric taps): exactly half the length, also at stop-band nulls where the
                # numerical formula is singular
                return np.full(f.shape, (self.b.size - 1) / 2 / self.fs)
            return _gd(self.b, [1.0], f, self.fs) / self.fs
        # measured: central difference of the phase over ±0.05 Hz; NaN where the response vanishes
        fp, fm = f + 0.05, np.maximum(f - 0.05, 0.0)
        hp, hm = self.response(fp), self.response(fm)
        out = -np.angle(hp * np.conj(hm)) / (2 * np.pi * (fp - fm))
        out[(np.abs(hp) < 1e-6) | (np.abs(hm) < 1e-6)] = np.nan
        return out

    @property
    def dc_gain(self) -> float:
        """Gain at 0 Hz [1] of the causal filter (signed: the response at 0 Hz is real).

        Returns
        -------
        float
            ``H(0)``: 1 for a filter that passes a constant unchanged. An even-order elliptic low-pass designed for
            1 dB ripple has 0.891 (−1 dB); an equiripple FIR anything within its ripple. Integrated, a gyro filter's
            DC gain scales the attitude (and its drift) by the same factor.
        """
        return float(np.real(self.response(0.0)[0]))

    def with_unit_dc(self) -> "Filter":
        """The same filter scaled to unit gain at 0 Hz (see :func:`unit_dc_gain`)."""
        return unit_dc_gain(self)


def _gd(b, a, f, fs):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # singular at exact zeros on the unit circle (stop band)
        return signal.group_delay((b, a), w=f, fs=fs)[1]


# --------------------------------------------------------------------------------------------- low-pass designs


def _check_edges(fs, f_pass, f_stop, ripple_db, atten_db):
    fs = float(fs)
    if not np.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs must be a positive sample rate in Hz, got {fs}")
    if not f_pass > 0:
        raise ValueError(f"f_pass must be positive, got {f_pass} Hz")
    if not f_stop > f_pass:
        raise ValueError(f"f_stop ({f_stop} Hz) must be above f_pass ({f_pass} Hz)")
    if not f_stop < fs / 2:
        raise ValueError(f"band edges must lie below the Nyquist frequency fs/2 = {fs / 2} Hz, got f_stop = {f_stop}")
    if not ripple_db > 0:
        raise ValueError(f"ripple_db must be positive, got {ripple_db}")
    if not atten_db > 0:
        raise ValueError(f"atten_db must be positive, got {atten_db}")
    return fs


def measure_lowpass(response, fs, f_pass, f_stop, n: int = 4096) -> tuple[float, float]:
    """Achieved pass-band ripple (max/min gain, dB) and stop-band attenuation (−max gain, dB) of a low-pass.

    ``response`` is a callable ``f [Hz] -> H(f)``; both bands are sampled on ``n`` points including their edges.
    """
    hp = np.abs(response(np.linspace(0.0, f_pass, n)))
    hs = np.abs(response(np.linspace(f_stop, fs / 2, n)))
    ripple = 20 * np.log10(np.max(hp) / np.min(hp))
    atten = -20 * np.log10(np.max(hs))
    return float(ripple), float(atten)


def firpmord(fs, f_pass, f_stop, ripple_db=1.0, atten_db=80.0) -> int:
    """Order estimate of an equiripple low-pass (Herrmann–Rabiner–Chan formula, as MATLAB ``firpmord``)."""
    dp, ds = _devs(ripple_db, atten_db)
    l1, l2 = np.log10(dp), np.log10(ds)
    aa = np.array([[-4.278e-01, -4.761e-01, 0], [-5.941e-01, 7.114e-02, 0], [-2.660e-03, 5.309e-03, 0]])
    D = np.array([1, l1, l1 * l1]) @ aa @ np.array([1, l2, l2 * l2])
    fk = 11.01217 + 0.51244 * (l1 - l2)
    dfn = abs(f_stop - f_pass) / fs
    length = D / dfn - fk * dfn + 1
    return int(np.ceil(length) - 1)


def _devs(ripple_db, atten_db):
    g = 10 ** (ripple_db / 20)
    return (g - 1) / (g + 1), 10 ** (-atten_db / 20)


def fir_lowpass(fs, f_pass, f_stop, *, ripple_db: float = 1.0, atten_db: float = 80.0, max_order: int = 150,
                order: int | None = None, name: str | None = None) -> Filter:
    """Equiripple (Parks–McClellan) low-pass FIR of the smallest order meeting the specification.

    The search starts at the :func:`firpmord` estimate and steps the order down while the spec is still met, or up
    until it is met, never beyond ``max_order``. The design (``scipy.signal.remez``, weights ``[1, δp/δs]``, grid
    density 16 as fdatool) is then checked on a dense grid.

    Parameters
    ----------
    fs : float
        Sample rate [Hz].
    f_pass, f_stop : float
        Pass-band and stop-band edges [Hz], ``0 < f_pass < f_stop < fs/2``.
    ripple_db : float
        Allowed peak-to-peak pass-band ripple [dB] (fdatool's Apass, default 1 dB).
    atten_db : float
        Required stop-band attenuation [dB] (fdatool's Astop, default 80 dB).
    max_order : int
        Order cap (the thesis kept FIR orders ≤ 150 to bound the delay).
    order : int, optional
        Design at exactly this order instead (no search).

    Returns
    -------
    Filter
        ``info`` holds the spec, ``order_estimate`` (firpmord), ``ripple_achieved_db``, ``atten_achieved_db``,
        ``meets_spec`` and ``capped`` (True when the cap stopped the search before the spec was met; then the
        achieved values are what the capped filter reaches).
    """
    fs = _check_edges(fs, f_pass, f_stop, ripple_db, atten_db)
    if max_order < 2:
        raise ValueError(f"max_order must be at least 2, got {max_order}")
    dp, ds = _devs(ripple_db, atten_db)
    bands, weight = [0.0, f_pass, f_stop, fs / 2], [1.0, dp / ds]

    def design(n):
        h = signal.remez(n + 1, bands, [1.0, 0.0], weight=weight, fs=fs, maxiter=100)
        resp = lambda f: signal.freqz(h, [1.0], worN=f, fs=fs)[1]  # noqa: E731
        rip, att = measure_lowpass(resp, fs, f_pass, f_stop)
        return h, rip, att, (rip <= ripple_db * (1 + 1e-9)) and (att >= atten_db * (1 - 1e-9))

    estimate = firpmord(fs, f_pass, f_stop, ripple_db, atten_db)
    if order is not None:
        if order < 2:
            raise ValueError(f"order must be at least 2, got {order}")
        n = int(order)
        h, rip, att, ok = design(n)
        capped = False
    else:
        n = int(np.clip(estimate, 2, max_order))
        h, rip, att, ok = design(n)
        if ok:
            while n > 2:
                cand = design(n - 1)
                if not cand[3]:
                    break
                n -= 1
                h, rip, att, ok = cand
        else:
            while not ok and n < max_order:
                n += 1
                h, rip, att, ok = design(n)
        capped = not ok and n == max_order
    info = dict(f_pass=f_pass, f_stop=f_stop, ripple_db=ripple_db, atten_db=atten_db, max_order=max_order,
                order_estimate=estimate, ripple_achieved_db=rip, atten_achieved_db=att, meets_spec=bool(ok),
                capped=bool(capped), method="remez")
    return Filter(name=name or f"FIR {f_pass:g}/{f_stop:g} Hz", fs=fs, order=n, kind="fir", b=h, info=info)


def iir_lowpass(fs, f_pass, f_stop, *, ripple_db: float = 1.0, atten_db: float = 80.0, family: str = "ellip",
                order: int | None = None, name: str | None = None) -> Filter:
    """Minimum-order IIR low-pass in second-order sections.

    The order and natural frequency come from ``scipy.signal.{ellipord, buttord, cheb1ord, cheb2ord}`` (which match
    the pass band exactly for Butterworth and Chebyshev I, the stop band for Chebyshev II), the design from
    ``scipy.signal.iirfilter(..., output="sos")``.

    Parameters
    ----------
    fs, f_pass, f_stop, ripple_db, atten_db
        As :func:`fir_lowpass`.
    family : {"ellip", "butter", "cheby1", "cheby2"}
    order : int, optional
        Force this order (≥ 2) with the natural frequency from the minimum-order design.

    Returns
    -------
    Filter
        ``info`` has the spec, ``family``, ``wn`` [Hz], ``ripple_achieved_db``, ``atten_achieved_db``, ``meets_spec``.
    """
    fs = _check_edges(fs, f_pass, f_stop, ripple_db, atten_db)
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    n_min, wn = _ORD[family](f_pass, f_stop, ripple_db, atten_db, fs=fs)
    if order is not None and order < 2:
        raise ValueError(f"order must be at least 2, got {order}")
    n = int(order) if order is not None else int(n_min)
    sos = signal.iirfilter(n, wn, rp=ripple_db, rs=atten_db, btype="lowpass", ftype=family, fs=fs, output="sos")
    resp = lambda f: signal.freqz_sos(sos, worN=f, fs=fs)[1]  # noqa: E731
    rip, att = measure_lowpass(resp, fs, f_pass, f_stop)
    ok = (rip <= ripple_db * (1 + 1e-6) + 1e-9) and (att >= atten_db * (1 - 1e-6))
    info = dict(f_pass=f_pass, f_stop=f_stop, ripple_db=ripple_db, atten_db=atten_db, family=family,
                wn=float(np.atleast_1d(wn)[0]), order_minimum=int(n_min), ripple_achieved_db=rip,
                atten_achieved_db=att, meets_spec=bool(ok))
    return Filter(name=name or f"IIR {family} {f_pass:g}/{f_stop:g} Hz", fs=fs, order=n, kind="iir", sos=sos,
                  info=info)


# ------------------------------------------------------------------------------------------------ moving average


def _thesis_ma(x, n, axis):
    """Thesis ``mov_aver``: y[i] = mean(x[0..i]) for i < n, then the mean of the last n samples."""
    y = signal.lfilter(np.full(n, 1.0 / n), [1.0], x, axis=axis)
    m = min(n, x.shape[axis])
    shape = [1] * x.ndim
    shape[axis] = m
    head = [slice(None)] * x.ndim
    head[axis] = slice(0, m)
    y[tuple(head)] *= (n / np.arange(1, m + 1)).reshape(shape)
    return y


def moving_average(order: int, *, fs: float = 1.0, name: str | None = None) -> Filter:
    """The thesis's causal moving average of length ``order`` (its "filter order"), ``order ≥ 2``.

    ``y[i] = (x[i−order+1] + … + x[i]) / order``; the first ``order`` outputs average only the samples that have
    arrived, ``y[i] = mean(x[0..i])`` (the thesis's ``mov_aver``). In steady state it is the FIR
    ``h = ones(order)/order`` with group delay ``(order − 1)/2`` samples. ``fs`` [Hz] only sets the units of
    :meth:`Filter.response` and :meth:`Filter.group_delay` (cycles/sample and samples when left at 1).
    """
    if int(order) != order or order < 2:
        raise ValueError(f"moving-average order must be an integer >= 2 (the thesis's span), got {order}")
    order = int(order)
    fs = float(fs)
    if fs <= 0:
        raise ValueError(f"fs must be positive, got {fs}")
    return Filter(name=name or f"MA {order}", fs=fs, order=order, kind="moving_average",
                  b=np.full(order, 1.0 / order), info=dict(length=order))


# ------------------------------------------------------------------------------------------------------- wavelet


def wavelet_denoise(x, *, wavelet: str = "db8", level: int = 6, rule: str = "minimaxi", mode: str = "hard",
                    rescale: str = "one", axis: int = 0) -> np.ndarray:
    """MATLAB ``wden`` semantics on each column of ``x`` (see :mod:`imuvib.wavelet`); returns the denoised signal.

    With ``rescale="one"`` (the thesis's setting) the threshold is absolute, in the units of ``x``. The thresholds
    per level are available from :func:`imuvib.wavelet.wden`.
    """
    x = _as_signal(x, axis)
    xm = np.moveaxis(x, axis, 0)
    kw = dict(wavelet=wavelet, level=level, rule=rule, mode=mode, rescale=rescale)
    if xm.ndim == 1:
        y = _wv.wden(xm, **kw).x
    else:
        y = np.column_stack([_wv.wden(xm[:, j], **kw).x for j in range(xm.shape[1])])
    return np.moveaxis(y, 0, axis)


def measured_response(process: Callable, fs: float, f, *, amplitude: float = 1.0, n: int = 8192,
                      edge: float = 0.1) -> np.ndarray:
    """Complex response of a (possibly non-linear) system measured with cosine probes.

    For each frequency ``f_i`` the probe ``amplitude·cos(2π f_i t)`` (``n`` samples at ``fs``) goes through
    ``process`` (a callable on a 1-D array); the output, without the first and last ``edge`` fraction, is fitted by
    least squares with ``c·cos + s·sin``, and ``H = (c − j s)/amplitude``.
    """
    f = np.atleast_1d(np.asarray(f, dtype=float))
    t = np.arange(int(n)) / fs
    k0, k1 = int(edge * n), int((1 - edge) * n)
    out = np.empty(f.size, dtype=complex)
    for i, fi in enumerate(f):
        c, s = np.cos(2 * np.pi * fi * t), np.sin(2 * np.pi * fi * t)
        y = process(amplitude * c)
        A = np.column_stack([c[k0:k1], s[k0:k1]])
        coef = np.linalg.lstsq(A, y[k0:k1], rcond=1e-10)[0]
        out[i] = (coef[0] - 1j * coef[1]) / amplitude
    return out


def wavelet_filter(fs, *, wavelet: str = "db8", level: int = 6, rule: str = "minimaxi", mode: str = "hard",
                   rescale: str = "one", probe_amplitude: float = 1.0, probe_length: int = 8192,
                   name: str | None = None) -> Filter:
    """:func:`wavelet_denoise` as a :class:`Filter`; its response is *measured* (see :func:`measured_response`).

    The measured response is that of a cosine of ``probe_amplitude`` (signal units) in a record of ``probe_length``
    samples; with an absolute threshold it changes with the amplitude — a probe far above the threshold passes,
    one below it is removed in every thresholded band. ``causal`` is False (the transform works on the whole
    block), and ``zero_phase`` has no effect in :meth:`Filter.apply`.
    """
    fs = float(fs)
    if fs <= 0:
        raise ValueError(f"fs must be positive, got {fs}")
    kw = dict(wavelet=wavelet, level=level, rule=rule, mode=mode, rescale=rescale)
    _wv.check_settings(**kw)

    def apply_fn(x, axis, zero_phase):
        return wavelet_denoise(x, axis=axis, **kw)

    def response_fn(f):
        return measured_response(lambda p: _wv.wden(p, **kw).x, fs, f, amplitude=probe_amplitude, n=probe_length)

    info = dict(kw, probe_amplitude=probe_amplitude, probe_length=probe_length,
                bands=_wv.level_bands(fs, level))
    return Filter(name=name or f"Wavelet {wavelet}/{level} {rule}", fs=fs, order=int(level), kind="wavelet",
                  causal=False, info=info, apply_fn=apply_fn, response_fn=response_fn)


# ------------------------------------------------------------------------------------------------ harmonic notch


def _centres(f0, harmonics, fs, fold, f_min):
    """Notch centres (nb, K) [Hz] for fundamentals f0 (nb,), NaN where the notch is disabled."""
    f = np.outer(np.atleast_1d(f0), harmonics)
    if fold:
        c = alias_frequency(f, fs)
    else:
        c = np.where(f < fs / 2, f, np.nan)
    with np.errstate(invalid="ignore"):
        c = np.where((c >= f_min) & (c <= 0.499 * fs), c, np.nan)
    return c


def _bank_sos(f0, harmonics, bw, fs, fold, f_min):
    c = _centres([f0], harmonics, fs, fold, f_min)[0]
    c = c[np.isfinite(c)]
    if not c.size:
        return np.array([[1.0, 0, 0, 1.0, 0, 0]])
    b, a = _notch_coefficients(c, bw, fs)
    return np.hstack([b, a])


def _f0_per_sample(f0, n, fs, t0):
    if isinstance(f0, Harmonics):
        return f0.per_sample(n, t0)
    if isinstance(f0, tuple) and len(f0) == 2:
        tt, ff = (np.asarray(v, dtype=float) for v in f0)
        return np.interp(t0 + np.arange(n) / fs, tt, ff)
    arr = np.asarray(f0, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"a per-sample f0 track must have one value per sample ({n}), got shape {arr.shape}")
    return arr


def _notch_coefficients(fc, bw, fs):
    """``scipy.signal.iirnotch(fc, fc/bw, fs)`` for an array of centres ``fc`` [Hz] at once: ``(b, a)``, each
    ``fc.shape + (3,)``; a NaN centre (notch off) gives the identity ``b = a = (1, 0, 0)``.

    With ``Q = fc/bw`` the −3 dB width ``bw`` [Hz] is the same for every centre, so ``β = tan(π bw/fs)`` and the gain
    ``1/(1 + β)`` are shared; only ``cos(2π fc/fs)`` varies (the closed form of scipy's notch design)."""
    fc = np.asarray(fc, dtype=float)
    on = np.isfinite(fc)
    g = 1.0 / (1.0 + np.tan(np.pi * bw / fs))
    c = -2.0 * g * np.cos(2 * np.pi * np.where(on, fc, 0.0) / fs)
    b = np.stack([np.where(on, g, 1.0), np.where(on, c, 0.0), np.where(on, g, 0.0)], axis=-1)
    a = np.stack([np.ones_like(fc), np.where(on, c, 0.0), np.where(on, 2 * g - 1, 0.0)], axis=-1)
    return b, a


def _tv_notch(x, track, harmonics, bw, fs, fold, f_min, block):
    """Time-varying notch cascade along axis 0, coefficients updated every ``block`` samples (DF1 semantics)."""
    shape = x.shape
    y = np.array(x, dtype=float).reshape(shape[0], -1)
    n = y.shape[0]
    starts = np.arange(0, n, block)
    mids = np.minimum(starts + block // 2, n - 1)
    centres = _centres(track[mids], harmonics, fs, fold, f_min)  # (nb, K)
    for kk in range(len(harmonics)):
        b, a = _notch_coefficients(np.repeat(centres[:, kk], block)[:n], bw, fs)
        y = biquad_df1(y, b, a, reset=np.arange(n) == 0)  # from the steady state of the first sample
    return y.reshape(shape)


def harmonic_notch(fs, f0, *, harmonics=(1, 2, 3), bandwidth_hz: float = 8.0, fold: bool = True,
                   f_min: float = 10.0, update_hz: float = 64.0, t0: float = 0.0, f0_nominal: float | None = None,
                   name: str | None = None) -> Filter:
    """A bank of notches at the harmonics ``k·f0`` of a rotating source, following ``f0`` over time.

    Each notch is ``scipy.signal.iirnotch`` (the exact −3 dB-bandwidth, infinite-depth form PX4 uses) with a
    −3 dB width of ``bandwidth_hz`` at every harmonic. A harmonic above the Nyquist frequency is notched at its
    alias ``|k·f0 − m·fs|`` (``fold=True``) or dropped (``fold=False``). A notch whose centre falls below ``f_min``
    (where the motion is) or above 0.499·fs is switched off.

    A notch has unit gain at 0 Hz and at fs/2 whatever its centre, so a line within about ``bandwidth_hz/2`` of the
    Nyquist frequency (a harmonic sweeping through fs/2) is only partly removed while it is there.

    Parameters
    ----------
    fs : float
        Sample rate [Hz].
    f0 : float, array (N,), Harmonics or (t, f) tuple
        The fundamental [Hz]: a constant; one value per sample of the signal to be filtered; the result of
        :func:`imuvib.spectra.harmonics`; or times [s] and frequencies [Hz] to interpolate. Sample ``i`` of the
        filtered signal is taken to be at time ``t0 + i/fs``.
    harmonics : sequence of int
        Harmonic numbers to notch.
    bandwidth_hz : float
        −3 dB width of each notch [Hz].
    fold, f_min
        See above.
    update_hz : float
        Rate at which the notch centres follow a time-varying ``f0`` [Hz] (coefficients change between blocks of
        ``round(fs/update_hz)`` samples; the filter state carries over in direct form I).
    f0_nominal : float, optional
        Fundamental at which :meth:`Filter.response` and :meth:`Filter.group_delay` are evaluated for a
        time-varying ``f0``; default the median of the track.

    Returns
    -------
    Filter
        Causal; ``sos`` holds the bank at the nominal fundamental.
    """
    fs = float(fs)
    if fs <= 0:
        raise ValueError(f"fs must be positive, got {fs}")
    harmonics = tuple(int(k) for k in harmonics)
    if not harmonics or min(harmonics) < 1:
        raise ValueError(f"harmonics must be positive integers, got {harmonics}")
    if not 0 < bandwidth_hz < fs / 2:
        raise ValueError(f"bandwidth_hz must be in (0, fs/2), got {bandwidth_hz}")
    if f_min < 0:
        raise ValueError(f"f_min must be >= 0, got {f_min}")
    if update_hz <= 0:
        raise ValueError(f"update_hz must be positive, got {update_hz}")
    constant = np.ndim(f0) == 0 and not isinstance(f0, (Harmonics, tuple))
    if constant:
        nominal = float(f0)
    elif f0_nominal is not None:
        nominal = float(f0_nominal)
    elif isinstance(f0, Harmonics):
        nominal = float(np.median(f0.f0))
    elif isinstance(f0, tuple):
        nominal = float(np.median(f0[1]))
    else:
        nominal = float(np.median(f0))
    if not nominal > 0:
        raise ValueError(f"the fundamental must be positive, got {nominal} Hz")
    sos = _bank_sos(nominal, harmonics, bandwidth_hz, fs, fold, f_min)
    block = max(1, int(round(fs / update_hz)))

    def apply_fn(x, axis, zero_phase):
        xm = np.moveaxis(x, axis, 0)
        n = xm.shape[0]
        if constant:
            zi = signal.sosfilt_zi(sos)
            zi = zi.reshape(zi.shape + (1,) * (xm.ndim - 1)) * xm[0]
            y = signal.sosfilt(sos, xm, axis=0, zi=zi)[0]
            if zero_phase:
                r = y[::-1]
                zi2 = signal.sosfilt_zi(sos).reshape(zi.shape) * r[0]
                y = signal.sosfilt(sos, r, axis=0, zi=zi2)[0][::-1]
        else:
            track = _f0_per_sample(f0, n, fs, t0)
            y = _tv_notch(xm, track, harmonics, bandwidth_hz, fs, fold, f_min, block)
            if zero_phase:
                y = _tv_notch(y[::-1], track[::-1], harmonics, bandwidth_hz, fs, fold, f_min, block)[::-1]
        return np.moveaxis(y, 0, axis)

    info = dict(harmonics=harmonics, bandwidth_hz=bandwidth_hz, fold=fold, f_min=f_min, f0_nominal=nominal,
                tracking=not constant, update_hz=update_hz,
                centres_nominal=_centres([nominal], harmonics, fs, fold, f_min)[0])
    label = f"{nominal:.4g} Hz" if constant else "tracked"
    return Filter(name=name or f"Notch ×{','.join(map(str, harmonics))} {label}", fs=fs,
                  order=2 * int(np.sum(np.isfinite(info["centres_nominal"]))), kind="notch", sos=sos,
                  info=info, apply_fn=apply_fn)


def cascade(*filters: Filter, name: str | None = None) -> Filter:
    """Filters applied one after another (responses multiply, group delays add)."""
    if not filters:
        raise ValueError("cascade needs at least one filter")
    fs = filters[0].fs
    if any(abs(f.fs - fs) > 1e-9 * fs for f in filters):
        raise ValueError("all filters of a cascade must share the same fs")

    def apply_fn(x, axis, zero_phase):
        for flt in filters:
            x = flt.apply(x, axis=axis, zero_phase=zero_phase)
        return x

    def response_fn(f):
        h = np.ones(f.shape, dtype=complex)
        for flt in filters:
            h = h * flt.response(f)
        return h

    def delay_fn(f):
        return sum(flt.group_delay(f) for flt in filters)

    return Filter(name=name or " + ".join(f.name for f in filters), fs=fs, order=sum(f.order for f in filters),
                  kind="cascade", causal=all(f.causal for f in filters), info=dict(parts=[f.name for f in filters]),
                  apply_fn=apply_fn, response_fn=response_fn, delay_fn=delay_fn)


# ----------------------------------------------------------------------------------------------- the thesis set


def unit_dc_gain(flt: Filter) -> Filter:
    """``flt`` scaled to unit gain at 0 Hz, as anyone feeding an integrator needs it.

    FIR and moving-average taps are divided by their sum, an IIR's first second-order section by the DC gain of the
    cascade; the shape of the response (ripple, edges, delay) is unchanged and the whole magnitude moves by
    ``−20 log10 H(0)`` dB. The achieved stop-band attenuation in ``info`` is updated accordingly and ``meets_spec``
    re-checked; ``info["dc_gain_designed"]`` keeps the design's own DC gain. Filters without coefficients (wavelet,
    notch bank, cascade) already pass a constant unchanged and are returned as they are.

    Parameters
    ----------
    flt : Filter
        A designed filter.

    Returns
    -------
    Filter
        A new filter with ``dc_gain == 1`` (to rounding), or ``flt`` itself when there is nothing to scale.

    Raises
    ------
    TypeError
        If ``flt`` is not a :class:`Filter`.
    ValueError
        If the filter blocks 0 Hz (DC gain 0), so that no scaling can give it unit gain.
    """
    if not isinstance(flt, Filter):
        raise TypeError(f"flt must be a Filter, got {type(flt).__name__}")
    if flt.apply_fn is not None or (flt.b is None and flt.sos is None):
        return flt
    dc = flt.dc_gain
    if not np.isfinite(dc) or abs(dc) < 1e-12:
        raise ValueError(f"{flt.name} has DC gain {dc:g}: it cannot be scaled to unit gain at 0 Hz")
    info = dict(flt.info, dc_gain_designed=dc, unit_dc=True)
    if "atten_achieved_db" in info:
        info["atten_achieved_db"] = float(info["atten_achieved_db"] + 20 * np.log10(abs(dc)))
        info["meets_spec"] = bool(info.get("ripple_achieved_db", 0.0) <= info.get("ripple_db", np.inf) * (1 + 1e-6)
                                  and info["atten_achieved_db"] >= info.get("atten_db", -np.inf) * (1 - 1e-6))
    if flt.sos is not None:
        sos = np.array(flt.sos, dtype=float)
        sos[0, :3] /= dc
        return dataclasses.replace(flt, sos=sos, info=info)
    return dataclasses.replace(flt, b=np.asarray(flt.b, dtype=float) / dc, info=info)


def thesis_filters(fs: float, *, unit_dc: bool = True, iir_family: str = "ellip", max_order: int = 150,
                   ripple_db: float = 1.0, atten_db: float = 80.0,
                   wavelet_probe_amplitude: float = 1.0) -> dict[str, Filter]:
    """The 16 filters of the thesis's Table 4.3 at sample rate ``fs``, by name, in a stable order.

    ``FIR#1…#5``: :func:`fir_lowpass` on the pass/stop edges 4/10, 6/14, 16/24, 26/34, 36/44 Hz (1 dB / 80 dB,
    order ≤ ``max_order``); ``IIR#1…#5``: :func:`iir_lowpass` (``iir_family``; the thesis does not say which) on the
    same edges; ``MA#1…#5``: :func:`moving_average` of lengths 10, 50, 100, 200, 300 given at 320 Hz, scaled to
    ``fs`` (rounded, at least 2); ``Wavelet``: :func:`wavelet_filter` with ``wden(minimaxi, hard, one, 6, db8)``.

    Parameters
    ----------
    fs : float
        Sample rate [Hz].
    unit_dc : bool
        True (default): every low-pass is scaled to unit gain at 0 Hz (:func:`unit_dc_gain`) — what anyone feeding
        an integrator does, because a gyro filter's DC gain multiplies the integrated attitude. False: the filters
        as designed (an equiripple FIR has a DC gain anywhere within its ripple, an even-order elliptic IIR −1 dB),
        for the reproduction of the thesis.
    iir_family, max_order, ripple_db, atten_db
        Design options, see :func:`fir_lowpass` and :func:`iir_lowpass`.
    wavelet_probe_amplitude : float
        Probe amplitude of the wavelet's measured response (signal units).

    Returns
    -------
    dict of str to Filter
        ``FIR#1``…``FIR#5``, ``IIR#1``…``IIR#5``, ``MA#1``…``MA#5``, ``Wavelet``.
    """
    fs = float(fs)
    out: dict[str, Filter] = {}
    for i, (fp, fst) in enumerate(THESIS_EDGES, 1):
        out[f"FIR#{i}"] = fir_lowpass(fs, fp, fst, ripple_db=ripple_db, atten_db=atten_db, max_order=max_order,
                                      name=f"FIR#{i}")
    for i in range(1, len(THESIS_EDGES) + 1):
        out[f"IIR#{i}"] = _thesis_iir(fs, i, iir_family, ripple_db, atten_db)
    for i in range(1, len(THESIS_MA_ORDERS) + 1):
        out[f"MA#{i}"] = _thesis_ma_filter(fs, i)
    out["Wavelet"] = wavelet_filter(fs, probe_amplitude=wavelet_probe_amplitude, name="Wavelet", **THESIS_WAVELET)
    if unit_dc:
        out = {k: unit_dc_gain(v) for k, v in out.items()}
    return out


def _thesis_iir(fs, i, family="ellip", ripple_db=1.0, atten_db=80.0) -> Filter:
    fp, fst = THESIS_EDGES[i - 1]
    return iir_lowpass(fs, fp, fst, ripple_db=ripple_db, atten_db=atten_db, family=family, name=f"IIR#{i}")


def _thesis_ma_filter(fs, i) -> Filter:
    return moving_average(max(2, int(round(THESIS_MA_ORDERS[i - 1] * fs / THESIS_FS))), fs=fs, name=f"MA#{i}")


def thesis_recommended(fs: float, *, unit_dc: bool = True) -> tuple[Filter, Filter]:
    """The thesis's recommended pair at sample rate ``fs`` [Hz]: ``(IIR#3, MA#3)`` of :func:`thesis_filters`.

    The elliptic 16/24 Hz low-pass for the gyroscopes and the 100-sample (at 320 Hz) moving average for the
    accelerometers, designed alone, without the other fourteen.

    Parameters
    ----------
    fs : float
        Sample rate [Hz].
    unit_dc : bool
        Scale IIR#3 to unit gain at 0 Hz (default, as :func:`thesis_filters`); False gives its −1 dB as designed.

    Returns
    -------
    tuple of Filter
        ``(gyro filter, accelerometer filter)``.
    """
    gyro, acc = _thesis_iir(float(fs), 3), _thesis_ma_filter(float(fs), 3)
    return (unit_dc_gain(gyro), acc) if unit_dc else (gyro, acc)


def flight_controller_filters(fs, f0=None) -> dict[str, Filter]:
    """The modern alternatives the filter chapter sets against the thesis's low-passes, at ``fs`` [Hz], by name.

    ``"light low-pass"``: minimum-order Butterworth, 20 Hz pass band, 20 dB at 60 Hz — third order at 320 Hz, like
    the 20–40 Hz two-pole gyro low-passes of ArduPilot and PX4; at rates where those edges do not fit below the Nyquist
    frequency, the pass edge is at most 0.2 fs and the stop edge at most 0.45 fs. With the engine fundamental ``f0`` (a number, a per-sample track or
    :class:`~imuvib.spectra.Harmonics`) also ``"notch bank (tracked)"`` (:func:`harmonic_notch` on harmonics 1–3,
    8 Hz wide, none below 10 Hz), ``"notch bank, 4 Hz wide, down to 5 Hz"`` and ``"notch bank + light low-pass"``.
    """
    light = iir_lowpass(fs, min(20.0, 0.2 * fs), min(60.0, 0.45 * fs), atten_db=20.0, family="butter",
                        name="light low-pass")
    if f0 is None:
        return {"light low-pass": light}
    bank = harmonic_notch(fs, f0, harmonics=(1, 2, 3), bandwidth_hz=8.0, name="notch bank (tracked)")
    low = harmonic_notch(fs, f0, harmonics=(1, 2, 3), bandwidth_hz=4.0, f_min=5.0, name="notch bank, 4 Hz wide, down to 5 Hz")
    return {"notch bank (tracked)": bank, "notch bank, 4 Hz wide, down to 5 Hz": low, "light low-pass": light,
            "notch bank + light low-pass": cascade(bank, light)}


# ------------------------------------------------------------------------------------------------------ tables

#: The vibration band of the thesis's engine and motor harmonics [Hz] (chapter 2: 40–150 Hz).
VIBRATION_BAND = (40.0, 150.0)


def vibration_band(fs, band=VIBRATION_BAND) -> tuple[float, float]:
    """The vibration band [Hz] to measure residual vibration in at sample rate ``fs`` [Hz]: ``band`` clipped to the
    Nyquist frequency, its lower edge at most fs/4 — 40–150 Hz at 320 Hz and above, 40–100 Hz at 200 Hz,
    25–50 Hz at 100 Hz. Below the thesis's rate the harmonics alias, so what a low-rate log holds near Nyquist is
    the folded vibration. Edges that come from the rate are rounded down to 0.1 Hz (285.714 Hz → 40–142.8 Hz), so
    that they label tables and figures readably."""
    fs = float(fs)
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs}")
    lo = band[0] if band[0] <= fs / 4 else math.floor(fs / 4 * 10) / 10
    hi = band[1] if band[1] <= fs / 2 else math.floor(fs / 2 * 10) / 10
    return float(lo), float(hi)



def summary(filters, freqs=(2.0, 10.0), band=None) -> pd.DataFrame:
    """Table 4.3 with what each filter achieves: one row per filter.

    Parameters
    ----------
    filters : dict of str to Filter, or sequence of Filter
        The filters, by name.
    freqs : sequence of float
        Frequencies [Hz] of the group-delay and gain columns (the aircraft's motion: 2 and 10 Hz).
    band : tuple of float, optional
        Band [Hz] of the worst-case attenuation column; default the :func:`vibration_band` of each filter's rate
        (clipped to fs/2).

    Returns
    -------
    pandas.DataFrame
        Index ``filter``; columns ``kind``, ``causal``, ``order``, the design grid ``pass edge [Hz]`` and
        ``stop edge [Hz]`` (NaN where the design has none), ``DC gain`` [1] and ``gain 0 Hz [dB]``, ``delay F Hz
        [ms]`` and ``gain F Hz [dB]`` for every F in ``freqs``, the achieved ``ripple [dB]`` and ``atten [dB]``,
        ``meets spec`` and ``min atten LO–HI Hz [dB]``.
    """
    items = filters.items() if isinstance(filters, dict) else ((f.name, f) for f in filters)
    rows = []
    freqs_a = np.asarray(freqs, dtype=float)
    for key, flt in items:
        gd = flt.group_delay(freqs_a) * 1e3
        g = 20 * np.log10(np.abs(flt.response(freqs_a)))
        lo, hi = vibration_band(flt.fs) if band is None else (band[0], min(band[1], 0.5 * flt.fs))
        fb = np.linspace(lo, hi, 400)
        worst = -20 * np.log10(np.max(np.abs(flt.response(fb)))) if lo < hi else np.nan
        dc = flt.dc_gain
        row = dict(filter=key, kind=flt.kind, causal=flt.causal, order=flt.order,
                   **{"pass edge [Hz]": flt.info.get("f_pass", np.nan), "stop edge [Hz]": flt.info.get("f_stop", np.nan),
                      "DC gain": dc, "gain 0 Hz [dB]": 20 * np.log10(abs(dc))})
        for fi, d in zip(freqs_a, gd):
            row[f"delay {fi:g} Hz [ms]"] = d
        for fi, gi in zip(freqs_a, g):
            row[f"gain {fi:g} Hz [dB]"] = gi
        row["ripple [dB]"] = flt.info.get("ripple_achieved_db", np.nan)
        row["atten [dB]"] = flt.info.get("atten_achieved_db", np.nan)
        row["meets spec"] = flt.info.get("meets_spec", None)
        row[f"min atten {lo:g}–{hi:g} Hz [dB]"] = worst
        rows.append(row)
    return pd.DataFrame(rows).set_index("filter")


def band_nperseg(fs: float, f_lo: float, f_hi: float, n: int) -> int:
    """Welch segment length for the power in ``f_lo``–``f_hi`` [Hz] of ``n`` samples at ``fs`` [Hz]: the book's
    1024 (:func:`imuvib.spectra.psd`), or the power of two that puts two bins in the band when 1024 would not (the
    0.1–5 Hz motion band at 8 kHz needs 4096), at most ``n``."""
    return int(min(n, max(1024, 2 ** np.ceil(np.log2(2.0 * fs / (f_hi - f_lo))))))


def vibration_table(filters, x, fs, *, band=None, alias_band=(10.0, 30.0), motion_band=(0.1, 5.0),
                    freqs=(2.0, 10.0), skip_s: float = 2.0, zero_phase: bool = False, harmonics=None) -> pd.DataFrame:
    """Residual vibration and cost of each filter on a signal ``x`` (``(N,)`` or ``(N, m)``, summed over columns).

    Columns: residual power (filtered/raw) in the vibration ``band`` (default :func:`vibration_band` of ``fs``;
    clipped to fs/2; the column is named after the band, e.g. ``residual 40–150 Hz [dB]``), in the ``alias_band`` where folded harmonics
    land and in the ``motion_band`` (0 dB = motion kept) [dB], all from :func:`imuvib.spectra.psd` after dropping
    ``skip_s`` seconds at both ends (start-up transients); with ``harmonics`` (a :class:`~imuvib.spectra.Harmonics`
    or :class:`~imuvib.spectra.EngineLines` of ``x``) also the residual power in the tracked lines (:func:`imuvib.spectra.line_power`, whole record);
    and the group delay at ``freqs`` [ms].
    """
    from .spectra import band_power, line_power

    x = np.asarray(x, dtype=float)
    k = int(round(skip_s * fs))
    sl = slice(k, x.shape[0] - k) if x.shape[0] > 2 * k + 16 else slice(None)
    items = filters.items() if isinstance(filters, dict) else ((f.name, f) for f in filters)
    band = vibration_band(fs) if band is None else band
    hi = min(band[1], 0.5 * fs)

    n_used = len(x[sl])

    def bp(s, lo, up):
        return float(np.sum(band_power(s[sl], fs, lo, up, nperseg=band_nperseg(fs, lo, up, n_used))))

    raw = {b: bp(x, *b) for b in ((band[0], hi), alias_band, motion_band)}
    raw_lines = line_power(x, fs, harmonics) if harmonics is not None else None
    rows = []
    for key, flt in items:
        y = flt.apply(x, zero_phase=zero_phase)
        row = {"filter": key, "causal": flt.causal and not zero_phase}
        for label, b in ((f"{band[0]:g}–{hi:g} Hz", (band[0], hi)), (f"{alias_band[0]:g}–{alias_band[1]:g} Hz",
                          alias_band), (f"{motion_band[0]:g}–{motion_band[1]:g} Hz", motion_band)):
            with np.errstate(divide="ignore", invalid="ignore"):  # a channel that reads zero: no ratio (NaN)
                row[f"residual {label} [dB]"] = 10 * np.log10(bp(y, *b) / raw[b]) if raw[b] > 0 else np.nan
        if harmonics is not None:
            row["residual lines [dB]"] = 10 * np.log10(line_power(y, fs, harmonics) / raw_lines)
        d = np.zeros(len(freqs)) if zero_phase else flt.group_delay(np.asarray(freqs, dtype=float)) * 1e3
        for fi, di in zip(freqs, d):
            row[f"delay {fi:g} Hz [ms]"] = di
        rows.append(row)
    return pd.DataFrame(rows).set_index("filter")

"""Interactive filter tweaking: a plain function computing what the panel shows, and an ipywidgets panel around it.

:func:`tune` designs a filter from :class:`Settings`, filters a signal and returns everything the panel draws
(the response, the filtered signal, raw and filtered spectra, residual vibration power and delays) as a
:class:`TuneResult`; :func:`plot_tune` draws it. :func:`build_panel` wraps both in widgets: every change of a control
calls :func:`tune` and redraws. The panel is a :class:`TuningPanel` (an ``ipywidgets.VBox``) whose ``result`` holds
the last :class:`TuneResult`, so it can be driven and checked without a running kernel.

Run it live with ``jupyter lab notebooks/03_filter_design.ipynb``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import filters as flt
from . import spectra

__all__ = ["FAMILIES", "Settings", "TuneResult", "design", "tune", "plot_tune", "build_panel"]

#: Filter families offered by the panel.
FAMILIES = ("FIR", "IIR ellip", "IIR butter", "IIR cheby1", "IIR cheby2", "Moving average", "Wavelet",
            "Notch bank", "Notch bank + IIR")


@dataclass(frozen=True)
class Settings:
    """What the panel controls.

    Attributes
    ----------
    family : str
        One of :data:`FAMILIES`.
    f_pass, f_stop : float
        Low-pass edges [Hz] (FIR, IIR).
    order : int
        0 (default) for automatic: FIR the minimum order meeting the spec up to 150, IIR the minimum order, moving
        average length 100. Otherwise FIR: the maximum order; IIR: this order; moving average: its length.
    ripple_db, atten_db : float
        Low-pass specification [dB].
    wavelet, level, rule, mode, rescale
        Wavelet denoising (MATLAB ``wden``) settings.
    harmonics : tuple of int
        Harmonics notched by the notch bank.
    bandwidth_hz : float
        −3 dB width of each notch [Hz].
    band : (float, float) or None
        Vibration band for the residual power [Hz]; None: :func:`imuvib.filters.vibration_band` of the rate
        (40–150 Hz at 320 Hz and above).
    zero_phase : bool
        Run the filter forward and backward (offline only).
    """

    family: str = "IIR ellip"
    f_pass: float = 16.0
    f_stop: float = 24.0
    order: int = 0
    ripple_db: float = 1.0
    atten_db: float = 80.0
    wavelet: str = "db8"
    level: int = 6
    rule: str = "minimaxi"
    mode: str = "hard"
    rescale: str = "one"
    harmonics: tuple = (1, 2, 3)
    bandwidth_hz: float = 8.0
    band: tuple | None = None
    zero_phase: bool = False


@dataclass(frozen=True)
class TuneResult:
    """Everything the panel shows for one :class:`Settings`.

    ``f``/``H``: response frequencies [Hz] and complex response; ``t``/``x``/``y``: time [s], raw and filtered
    signal; ``f_psd``/``P_raw``/``P_filtered``: PSDs [unit²/Hz]; ``residual_db``: filtered/raw power in
    ``settings.band`` [dB]; ``low_band_db``: the same in 0.1–5 Hz (motion preservation, ideally 0 dB);
    ``delay_ms``: group delay at 2 and 10 Hz [ms].
    """

    settings: Settings
    filter: flt.Filter
    f: np.ndarray
    H: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    f_psd: np.ndarray
    P_raw: np.ndarray
    P_filtered: np.ndarray
    residual_db: float
    low_band_db: float
    delay_ms: dict = field(default_factory=dict)


def design(settings: Settings, fs: float, f0=None) -> flt.Filter:
    """The :class:`~imuvib.filters.Filter` described by ``settings`` at ``fs`` [Hz].

    ``f0`` (a number, a per-sample track or :class:`~imuvib.spectra.Harmonics`) is required by the notch families.
    """
    s = settings
    if s.family == "FIR":
        return flt.fir_lowpass(fs, s.f_pass, s.f_stop, ripple_db=s.ripple_db, atten_db=s.atten_db,
                               max_order=int(s.order) if s.order else 150)
    if s.family.startswith("IIR"):
        return flt.iir_lowpass(fs, s.f_pass, s.f_stop, ripple_db=s.ripple_db, atten_db=s.atten_db,
                               family=s.family.split()[1], order=int(s.order) if s.order else None)
    if s.family == "Moving average":
        return flt.moving_average(int(s.order) if s.order else 100, fs=fs)
    if s.family == "Wavelet":
        return flt.wavelet_filter(fs, wavelet=s.wavelet, level=int(s.level), rule=s.rule, mode=s.mode,
                                  rescale=s.rescale)
    if s.family.startswith("Notch"):
        if f0 is None:
            raise ValueError("the notch families need the fundamental f0 (a number, a track or Harmonics)")
        bank = flt.harmonic_notch(fs, f0, harmonics=tuple(s.harmonics), bandwidth_hz=s.bandwidth_hz)
        if s.family == "Notch bank + IIR":
            lp = flt.iir_lowpass(fs, s.f_pass, s.f_stop, ripple_db=s.ripple_db, atten_db=s.atten_db,
                                 family="ellip", order=int(s.order) if s.order else None)
            return flt.cascade(bank, lp)
        return bank
    raise ValueError(f"family must be one of {FAMILIES}, got {s.family!r}")


def tune(x, fs, settings: Settings | None = None, *, f0=None, t=None, n_freq: int = 512, **overrides) -> TuneResult:
    """Design, apply and evaluate one filter: what the interactive panel shows.

    Parameters
    ----------
    x : array_like, shape (N,)
        One signal (e.g. ``log["gyro_x"]``) [any unit].
    fs : float
        Sample rate [Hz].
    settings : Settings, optional
        Defaults to ``Settings()``; keyword ``overrides`` replace single fields.
    f0 : float, array (N,) or Harmonics, optional
        Fundamental for the notch families.
    t : array_like, optional
        Sample times [s] for the plot (default ``i/fs``).
    n_freq : int
        Number of response frequencies between 0 and fs/2 (fewer for the measured wavelet response).
    """
    s = replace(settings or Settings(), **overrides)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"tune takes one signal of shape (N,), got {x.shape}")
    fs = float(fs)
    t = np.arange(x.size) / fs if t is None else np.asarray(t, dtype=float)
    if s.band is None:
        s = replace(s, band=flt.vibration_band(fs))
    f_lo, f_hi = s.band[0], min(s.band[1], fs / 2)
    filt = design(s, fs, f0)
    nf = min(n_freq, 128) if filt.kind == "wavelet" else n_freq
    f = np.linspace(0.0, fs / 2, nf)
    H = filt.response(f)
    y = filt.apply(x, zero_phase=s.zero_phase)
    nperseg = flt.band_nperseg(fs, 0.1, 5.0, x.size)  # a bin in the 0.1–5 Hz motion band at any rate
    fp, Pr = spectra.psd(x, fs, nperseg=nperseg)
    _, Pf = spectra.psd(y, fs, nperseg=nperseg)
    sel = (fp >= f_lo) & (fp <= f_hi)
    low = (fp >= 0.1) & (fp <= 5.0)
    residual = 10 * np.log10(np.sum(Pf[sel]) / np.sum(Pr[sel]))
    low_db = 10 * np.log10(np.sum(Pf[low]) / np.sum(Pr[low]))
    d = filt.group_delay(np.array([2.0, 10.0])) * 1e3
    if s.zero_phase:
        d = np.zeros(2)
    return TuneResult(settings=s, filter=filt, f=f, H=H, t=t, x=x, y=y, f_psd=fp, P_raw=Pr, P_filtered=Pf,
                      residual_db=float(residual), low_band_db=float(low_db),
                      delay_ms={"2 Hz": float(d[0]), "10 Hz": float(d[1])})


def plot_tune(result: TuneResult, *, scale: float = 1.0, unit: str = "unit", window_s: float = 4.0, fig=None):
    """Draw a :class:`TuneResult`: response magnitude, a stretch of raw and filtered signal, both spectra."""
    from . import plots as ip

    r = result
    if fig is None:
        fig, axes = ip.subplots(3, 1, title=f"{r.filter.name}: residual {r.residual_db:.1f} dB in "
                                f"{r.settings.band[0]:g}–{r.settings.band[1]:g} Hz, delay "
                                f"{r.delay_ms['2 Hz']:.0f} ms at 2 Hz", height=7.5)
    else:
        fig.clear()
        axes = fig.subplots(3, 1)
    mag = 20 * np.log10(np.maximum(np.abs(r.H), 1e-8))
    ax = axes[0]
    ax.plot(r.f, mag, color=ip.COLORS["filtered"])
    if r.filter.kind in ("fir", "iir") or r.settings.family == "Notch bank + IIR":
        ax.axvline(r.settings.f_pass, color=ip.COLORS["limit"], ls="--", lw=0.8)
        ax.axvline(r.settings.f_stop, color=ip.COLORS["limit"], ls="--", lw=0.8)
        ax.axhline(-r.settings.atten_db, color=ip.COLORS["limit"], ls=":", lw=0.8)
    ax.axvspan(*r.settings.band, color="0.9", zorder=0)
    ax.set_ylim(max(mag.min(), -120) - 5, 5)
    ip.label(ax, "frequency [Hz]", "gain [dB]", "response" + (" (measured)" if r.filter.kind == "wavelet" else ""))
    ax = axes[1]
    mid = r.t[r.t.size // 2]
    sel = (r.t >= mid - window_s / 2) & (r.t <= mid + window_s / 2)
    ax.plot(r.t[sel], r.x[sel] * scale, color=ip.COLORS["raw"], lw=0.6, label="raw")
    ax.plot(r.t[sel], r.y[sel] * scale, color=ip.COLORS["filtered"], label="filtered")
    ip.label(ax, "time [s]", f"signal [{unit}]", "signal")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.35 * (hi - lo))  # a band above the traces for the legend, so it covers no data
    ax.legend(loc="upper center", ncols=2, frameon=False)
    ax = axes[2]
    ax.semilogy(r.f_psd, np.sqrt(r.P_raw) * scale, color=ip.COLORS["raw"], label="raw")
    ax.semilogy(r.f_psd, np.sqrt(r.P_filtered) * scale, color=ip.COLORS["filtered"], label="filtered")
    ax.axvspan(*r.settings.band, color="0.9", zorder=0)
    ip.label(ax, "frequency [Hz]", f"ASD [{unit}/√Hz]", "residual spectrum")
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi * (hi / lo) ** 0.3)  # same on the log axis
    ax.legend(loc="upper center", ncols=2, frameon=False)
    return fig


def build_panel(x, fs, *, f0=None, t=None, settings: Settings | None = None, scale: float = 1.0,
                unit: str = "unit", draw: bool = True):
    """An ipywidgets panel (family, edges, order/length, wavelet and level, notch harmonics) around :func:`tune`.

    Every change of a control calls :func:`tune` with the new :class:`Settings` and, if ``draw``, redraws
    :func:`plot_tune` in the panel's output area. Returns a :class:`TuningPanel`; its ``result`` is the last
    :class:`TuneResult` and ``controls`` maps setting names to widgets. Errors of a design (e.g. ``f_stop <= f_pass``)
    are shown in the panel instead of raising.
    """
    import ipywidgets as w

    s0 = settings or Settings()
    style = {"description_width": "110px"}
    controls = {
        "family": w.Dropdown(options=FAMILIES, value=s0.family, description="family", style=style),
        "f_pass": w.FloatSlider(value=s0.f_pass, min=1.0, max=0.45 * fs, step=0.5, description="f_pass [Hz]",
                                style=style),
        "f_stop": w.FloatSlider(value=s0.f_stop, min=2.0, max=0.49 * fs, step=0.5, description="f_stop [Hz]",
                                style=style),
        "order": w.IntSlider(value=s0.order, min=0, max=400, description="order / length", style=style),
        "wavelet": w.Dropdown(options=["db4", "db8", "sym8", "coif4", "haar"], value=s0.wavelet,
                              description="wavelet", style=style),
        "level": w.IntSlider(value=s0.level, min=1, max=10, description="level", style=style),
        "rule": w.Dropdown(options=["minimaxi", "sqtwolog", "rigrsure", "heursure"], value=s0.rule,
                           description="rule", style=style),
        "rescale": w.Dropdown(options=["one", "sln", "mln"], value=s0.rescale, description="rescaling",
                              style=style),
        "harmonics": w.SelectMultiple(options=[1, 2, 3, 4, 5, 6], value=tuple(s0.harmonics),
                                      description="notch harmonics", style=style, rows=6),
        "bandwidth_hz": w.FloatSlider(value=s0.bandwidth_hz, min=1.0, max=30.0, step=0.5,
                                      description="notch width [Hz]", style=style),
        "zero_phase": w.Checkbox(value=s0.zero_phase, description="zero phase (offline)"),
    }
    status = w.HTML()
    out = w.Output()
    panel = _panel_class()(controls, status, out)

    def settings_now():
        vals = {k: c.value for k, c in controls.items()}
        vals["harmonics"] = tuple(vals["harmonics"]) or (1,)
        return replace(s0, **vals)

    def update(_change=None):
        s = settings_now()
        try:
            res = tune(x, fs, s, f0=f0, t=t)
        except ValueError as err:
            status.value = f"<b style='color:#c00'>{err}</b>"
            return
        panel.result = res
        status.value = (f"<b>{res.filter.name}</b>: order {res.filter.order}, residual {res.residual_db:.1f} dB in "
                        f"{res.settings.band[0]:g}–{res.settings.band[1]:g} Hz, 0.1–5 Hz change {res.low_band_db:+.2f} dB, delay "
                        f"{res.delay_ms['2 Hz']:.1f} / {res.delay_ms['10 Hz']:.1f} ms at 2 / 10 Hz")
        if draw:
            import matplotlib.pyplot as plt
            from IPython.display import display

            with out:
                out.clear_output(wait=True)
                fig = plot_tune(res, scale=scale, unit=unit)
                display(fig)
                plt.close(fig)

    for c in controls.values():
        c.observe(update, names="value")
    panel.update = update
    update()
    return panel


_PANEL_CLASS = None


def _panel_class():
    global _PANEL_CLASS
    if _PANEL_CLASS is not None:
        return _PANEL_CLASS
    import ipywidgets as w

    class TuningPanel(w.VBox):
        """The interactive panel: controls, a status line and the plot output (see :func:`build_panel`)."""

        def __init__(self, controls, status, output):
            left = w.VBox([controls[k] for k in ("family", "f_pass", "f_stop", "order", "zero_phase")])
            mid = w.VBox([controls[k] for k in ("wavelet", "level", "rule", "rescale")])
            right = w.VBox([controls[k] for k in ("harmonics", "bandwidth_hz")])
            super().__init__([w.HBox([left, mid, right]), status, output])
            self.controls = controls
            self.status = status
            self.output = output
            self.result = None

    _PANEL_CLASS = TuningPanel
    return TuningPanel


def __getattr__(name):  # ipywidgets is imported only when the panel is used
    if name == "TuningPanel":
        return _panel_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

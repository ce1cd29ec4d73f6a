"""An interactive filter explorer that runs in the rendered book: no kernel, no server, no network.

The reader picks a data set and a filter family, moves the cutoff or order and the notch frequency and width, and
sees at once the magnitude and group delay, the filtered signal, the residual vibration spectrum and, as numbers,
the power left in the vibration band and the group delay at 2 and 10 Hz.

How it works
------------
The figure is a Bokeh document (bokeh is pinned in requirements.txt) whose controls drive client-side
``CustomJS`` callbacks; BokehJS itself is served from the book (``make assets`` copies it from the installed bokeh
package into ``_assets/vendor/bokeh/``, and :func:`html` points the page at it). Bokeh was chosen over Plotly
because its callbacks run arbitrary JavaScript on the controls' values: biquads and moving averages are computed
in the browser from their formulas, while Plotly's offline interactivity is precomputed frames only (and
``plotly.min.js`` alone is bigger than BokehJS with its widgets).

* Equiripple FIR (:func:`imuvib.filters.fir_lowpass`) and elliptic IIR (:func:`imuvib.filters.iir_lowpass`) designs
  need Parks–McClellan and elliptic-function solvers, so a grid of them is designed here in Python
  (:func:`design_grid`: pass/stop edges × orders) and the controls step through it, to the nearest grid point.
* Moving averages, notch banks and the firmware low-pass + notch chains are computed in the browser by
  :data:`ENGINE_JS`, from the formulas the package uses: the notch of :func:`imuvib.filters.harmonic_notch`
  (``scipy.signal.iirnotch``, PX4's ``NotchFilter``), the biquad low-pass of PX4 and ArduPilot
  (``LowPassFilter2p``, :func:`biquad_lowpass`) and Betaflight's PT1 (:func:`pt1_lowpass`); in Python these two
  are the firmware modules' own sections (:func:`imuvib.firmware.biquad.butter2`, :func:`imuvib.firmware.biquad.pt1`).
* The same engine evaluates every design: its response and group delay, the filtered excerpt, Welch spectra and
  the band power. :func:`evaluate` computes the same quantities with :mod:`imuvib.filters` and
  :mod:`imuvib.spectra`; the tests run the engine under node and require agreement to 1e-6.

Start-up follows the package: FIR and IIR grid designs start from zero state, the moving average averages the
samples received so far, notch banks and the firmware chains start in the steady state of the first sample (as
PX4 and ArduPilot reset their filters). The band power is taken after the first ``skip_s`` seconds.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import signal

from .. import data
from .. import filters as flt
from .. import spectra
from ..firmware import biquad as fwb
from ..plots import DEG

_HERE = Path(__file__).resolve().parent

__all__ = ["DATASETS", "FAMILIES", "SHORT", "GRID_EDGES", "FIR_ORDERS", "IIR_ORDERS", "BOKEH_FILES", "ENGINE_JS",
           "FIRMWARE_FAMILIES", "MIN_FS",
           "Excerpt", "State", "excerpt", "unusable", "excerpts", "design_grid", "biquad_lowpass", "pt1_lowpass",
           "reference_filter", "evaluate", "spec", "build", "html", "show", "overview", "plot_overview", "cheapest",
           "cheapest_sentence", "page_size"]

#: Bundled data sets the explorer offers besides the one the notebook names.
DATASETS = ("bellanca_varying", "bellanca_high_rpm", "rotip_vibration", "motor_pad")

#: Filter families: key (used by the engine) → label of the control.
FAMILIES = {
    "fir": "FIR, equiripple (precomputed grid)",
    "iir": "IIR, elliptic (precomputed grid)",
    "ma": "moving average",
    "notch": "notch bank",
    "chain_biquad": "firmware chain: notches + biquad low-pass (PX4, ArduPilot)",
    "chain_pt1": "firmware chain: notches + PT1 low-pass (Betaflight)",
}

#: The firmware low-pass + notch chains (chapter 07 offers only these).
FIRMWARE_FAMILIES = ("chain_biquad", "chain_pt1")

#: Short names of the families, for prose.
SHORT = {"fir": "equiripple FIR", "iir": "elliptic IIR", "ma": "moving average", "notch": "notch bank",
         "chain_biquad": "notches + biquad chain", "chain_pt1": "notches + PT1 chain"}

#: Pass/stop edges [Hz] of the FIR and IIR grids: the thesis's five (Table 4.3) and five between them.
GRID_EDGES = ((4.0, 10.0), (6.0, 14.0), (8.0, 16.0), (10.0, 18.0), (12.0, 20.0), (16.0, 24.0), (20.0, 28.0),
              (26.0, 34.0), (30.0, 38.0), (36.0, 44.0))
#: Orders of the FIR grid (taps − 1).
FIR_ORDERS = tuple(range(10, 151, 10))
#: Orders of the IIR grid.
IIR_ORDERS = tuple(range(2, 11))

#: BokehJS files the page loads (copied from the bokeh package by ``make assets``).
BOKEH_FILES = ("bokeh.min.js", "bokeh-widgets.min.js")

#: Which controls each family uses, and the range (start, end, step, default) of its order control.
_CONTROLS = {"fir": ("cutoff", "order"), "iir": ("cutoff", "order"), "ma": ("order",),
             "notch": ("f0", "width", "harmonics"), "chain_biquad": ("cutoff", "f0", "width", "harmonics"),
             "chain_pt1": ("cutoff", "f0", "width", "harmonics")}
_ORDER_RANGES = {"fir": (FIR_ORDERS[0], FIR_ORDERS[-1], 10, 110), "iir": (IIR_ORDERS[0], IIR_ORDERS[-1], 1, 7),
                 "ma": (2, 300, 1, 100)}
_ORDER_TITLES = {"fir": "FIR order (grid)", "iir": "IIR order (grid)", "ma": "moving-average length [samples]"}
NPERSEG = 256
NOTCH_FMIN = 10.0


def _cutoff_range(family: str) -> tuple[float, float | None]:
    """(start, end) [Hz] of the cutoff slider for ``family``: the grid's pass edges for FIR/IIR (a slider past the
    last edge would read a cutoff the design does not have), else 2 Hz to 0.45 fs (``None``: set per data set)."""
    if family in ("fir", "iir"):
        return GRID_EDGES[0][0], GRID_EDGES[-1][0]
    return 2.0, None
DELAY_FREQS = (2.0, 10.0)
#: Lowest sample rate [Hz] the explorer takes: below it the vibration band (:func:`imuvib.filters.vibration_band`,
#: lower edge fs/4) starts under the lowest notch centre the banks place (:data:`NOTCH_FMIN`).
MIN_FS = 4 * NOTCH_FMIN


@dataclass(frozen=True)
class Excerpt:
    """A few seconds of one channel of a log, as the explorer offers it.

    Attributes
    ----------
    name : str
        Label of the data set (its bundled name or the file name).
    channel : str
        Column of the log, e.g. ``"gyro_y"``.
    fs : float
        Sample rate [Hz].
    t0 : float
        Time of the first sample in the log [s].
    x : ndarray
        The samples, SI units (rad/s for a gyroscope, m/s² for an accelerometer).
    f0 : float
        Default notch fundamental [Hz]: the median of ``rpm``/60 over the excerpt, or the strongest line in the
        vibration band when the log has no ``rpm`` column.
    """

    name: str
    channel: str
    fs: float
    t0: float
    x: np.ndarray
    f0: float


@dataclass(frozen=True)
class State:
    """A position of the explorer's controls.

    ``family`` is a key of :data:`FAMILIES`; ``cutoff`` [Hz] (FIR/IIR: the pass edge, snapped to the grid; chains: the
    low-pass cutoff); ``order`` (FIR/IIR: snapped to the grid; moving average: its length); ``f0`` [Hz] notch
    fundamental, ``width`` [Hz] −3 dB width of each notch, ``harmonics`` how many harmonics are notched.
    """

    dataset: str
    family: str = "iir"
    cutoff: float = 16.0
    order: float = 7
    f0: float = 100.0
    width: float = 8.0
    harmonics: int = 3


def _unit(channel):
    """Display scale and unit of a channel (rad/s → °/s for gyroscopes)."""
    return (DEG, "°/s") if channel.startswith("gyro") else (1.0, "m/s²")


def excerpt(log, *, channel: str = "gyro_y", seconds: float = 8.0, name: str | None = None) -> Excerpt:
    """Cut ``seconds`` of ``channel`` out of a log for the explorer.

    Parameters
    ----------
    log : str, Path or DataFrame
        A bundled data set name or log file path (:func:`imuvib.data.load`), or a loaded log (``attrs["fs"]``).
    channel : str
        Column to take.
    seconds : float
        Length of the excerpt [s]; the whole log if it is shorter.
    name : str, optional
        Label; default :func:`imuvib.data.display_name` of ``log``.

    Returns
    -------
    Excerpt
        With an ``rpm`` column, the window (on a 1 s grid) where the fundamental ``rpm/60`` is steadiest relative
        to its median, among windows with a median above 10 Hz; otherwise the middle of the log.

    Raises
    ------
    TypeError
        If ``log`` is neither a name, a path nor a DataFrame.
    ValueError
        If ``channel`` is not a column of the log, or ``seconds`` is not positive.
    """
    if isinstance(log, (str, Path)):
        label, log = name or data.display_name(log), data.load(log)
    elif hasattr(log, "attrs") and hasattr(log, "columns"):
        label = name or str(log.attrs.get("source", "log"))
    else:
        raise TypeError(f"log must be a data set name, a path or a DataFrame, got {type(log).__name__}")
    if channel not in log.columns:
        raise ValueError(f"channel {channel!r} is not a column of {label} (columns: {', '.join(log.columns)})")
    if not seconds > 0:
        raise ValueError(f"seconds must be positive, got {seconds}")
    fs = float(log.attrs["fs"])
    n = min(len(log), int(round(seconds * fs)))
    starts = np.arange(0, len(log) - n + 1, max(1, int(round(fs))))
    start = int(starts[len(starts) // 2])
    f0 = math.nan
    if "rpm" in log.columns:
        f = log["rpm"].to_numpy(dtype=float) / 60.0
        med = np.array([np.median(f[s:s + n]) for s in starts])
        spread = np.array([np.std(f[s:s + n]) for s in starts]) / np.maximum(med, 1e-9)
        ok = np.flatnonzero(med > NOTCH_FMIN)
        if ok.size:
            i = ok[np.argmin(spread[ok])]
            start, f0 = int(starts[i]), float(med[i])
    x = log[channel].to_numpy(dtype=float)[start:start + n]
    if not np.isfinite(f0):
        lo, hi = flt.vibration_band(fs)
        fp, P = spectra.psd(x, fs, nperseg=min(NPERSEG, n))
        sel = (fp >= lo) & (fp <= hi)
        f0 = float(fp[sel][np.argmax(P[sel])]) if np.any(sel) else fs / 4
    return Excerpt(name=label, channel=channel, fs=fs, t0=float(log.index[start]), x=x, f0=round(f0, 1))


def excerpts(log, *, channel: str = "gyro_y", seconds: float = 8.0, others=DATASETS) -> dict[str, Excerpt]:
    """The data sets the explorer offers: :func:`excerpt` of ``log`` first, then of each bundled data set.

    Parameters
    ----------
    log : str, Path or DataFrame
        The log shown first (see :func:`excerpt`).
    channel : str
        Column taken from every log.
    seconds : float
        Length of each excerpt [s].
    others : sequence of str
        Bundled data set names offered besides ``log`` (default :data:`DATASETS`); a duplicate of ``log`` is
        dropped.

    Returns
    -------
    dict
        Label → :class:`Excerpt`, ``log`` first.
    """
    out = {}
    for item in (log, *others):
        ex = excerpt(item, channel=channel, seconds=seconds)
        out.setdefault(ex.name, ex)
    return out


def unusable(ex: Excerpt, *, skip_s: float = 2.0) -> str | None:
    """Why the explorer cannot show ``ex``, or None when it can.

    Parameters
    ----------
    ex : Excerpt
    skip_s : float
        Start-up left out of the spectra [s].

    Returns
    -------
    str or None
        The reason, with the numbers: a rate below :data:`MIN_FS`, or fewer samples than ``skip_s`` seconds plus
        one 256-sample Welch segment.
    """
    if ex.fs < MIN_FS:
        lo = flt.vibration_band(ex.fs)[0]
        return (f"its rate, {ex.fs:g} Hz, is below {MIN_FS:g} Hz: the vibration band would start at {lo:g} Hz, under "
                f"the lowest notch centre ({NOTCH_FMIN:g} Hz)")
    if ex.x.size < round(skip_s * ex.fs) + NPERSEG:
        return f"{ex.x.size} samples is too short (needs {skip_s:g} s + {NPERSEG} samples)"
    return None


def design_grid(fs, *, edges=GRID_EDGES, fir_orders=FIR_ORDERS, iir_orders=IIR_ORDERS) -> dict:
    """The precomputed FIR and IIR designs the explorer steps through, at ``fs`` [Hz].

    Every pass/stop pair of ``edges`` (those whose stop edge lies below 0.45 fs) is designed at every order:
    :func:`imuvib.filters.fir_lowpass` with ``order=`` (1 dB / 80 dB weights) and :func:`imuvib.filters.iir_lowpass`
    (elliptic) with ``order=``.

    Returns
    -------
    dict
        ``{"fir": …, "iir": …}``, each with ``f_pass``, ``f_stop`` [Hz], ``orders``, ``order_min`` (per edge: the
        smallest order meeting 1 dB / 80 dB — FIR searched up to 150, None when the cap binds — ) and ``designs``
        (``[edge][order]`` dicts with ``b`` (FIR taps) or ``sos``, ``meets_spec``, ``ripple_db``, ``atten_db``).
        JSON-serialisable.

    Raises
    ------
    ValueError
        If no edge pair fits below 0.45 fs.
    """
    fs = float(fs)
    edges = [(float(a), float(b)) for a, b in edges if b < 0.45 * fs]
    if not edges:
        raise ValueError(f"no grid edge pair has its stop edge below 0.45 fs = {0.45 * fs:g} Hz")
    out = {}
    for kind, orders in (("fir", fir_orders), ("iir", iir_orders)):
        designs, order_min = [], []
        for fp, fst in edges:
            row = []
            for n in orders:
                d = (flt.fir_lowpass(fs, fp, fst, order=n) if kind == "fir"
                     else flt.iir_lowpass(fs, fp, fst, family="ellip", order=n))
                coef = {"b": d.b.tolist()} if kind == "fir" else {"sos": d.sos.tolist()}
                row.append(dict(coef, meets_spec=d.info["meets_spec"], ripple_db=d.info["ripple_achieved_db"],
                                atten_db=d.info["atten_achieved_db"]))
            designs.append(row)
            best = flt.fir_lowpass(fs, fp, fst) if kind == "fir" else flt.iir_lowpass(fs, fp, fst)
            order_min.append(best.order if best.info["meets_spec"] else None)
        out[kind] = dict(f_pass=[e[0] for e in edges], f_stop=[e[1] for e in edges], orders=list(orders),
                         order_min=order_min, designs=designs)
    return out


def _steady_apply(sos):
    """``apply_fn`` of a :class:`~imuvib.filters.Filter` running ``sos`` from the steady state of the first sample."""

    def run(v):
        zi = signal.sosfilt_zi(sos)
        return signal.sosfilt(sos, v, axis=0, zi=zi.reshape(zi.shape + (1,) * (v.ndim - 1)) * v[0])[0]

    def apply_fn(x, axis, zero_phase):
        y = run(np.moveaxis(x, axis, 0))
        return np.moveaxis(run(y[::-1])[::-1] if zero_phase else y, 0, axis)

    return apply_fn


def _check_cutoff(fs, fc):
    fs, fc = float(fs), float(fc)
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs} Hz")
    if not 0 < fc < fs / 2:
        raise ValueError(f"cutoff must lie in (0, fs/2 = {fs / 2:g}) Hz, got {fc:g} Hz")
    return fs, fc


def _section(fs, fc, design, name, order, **info) -> flt.Filter:
    """One firmware section ``design(fs, fc) -> (b, a)`` (:mod:`imuvib.firmware.biquad`) as a steady-started Filter."""
    fs, fc = _check_cutoff(fs, fc)
    b, a = design(fs, fc)
    sos = np.concatenate([b, a])[None, :]
    return flt.Filter(name=f"{name} {fc:g} Hz", fs=fs, order=order, kind="iir", sos=sos, info=dict(fc=fc, **info),
                      apply_fn=_steady_apply(sos))


def biquad_lowpass(fs, fc) -> flt.Filter:
    """The two-pole low-pass of PX4 and ArduPilot (``LowPassFilter2p``), by the firmware module's formula
    :func:`imuvib.firmware.biquad.butter2` (equal to ``scipy.signal.butter(2, fc, fs=fs)``).

    Parameters
    ----------
    fs, fc : float
        Sample rate and cutoff [Hz], ``0 < fc < fs/2``.

    Returns
    -------
    Filter
        One second-order section, started in the steady state of the first sample (the firmware's ``reset(x)``).

    Raises
    ------
    ValueError
        If ``fs`` is not positive or ``fc`` is outside ``(0, fs/2)``.
    """
    return _section(fs, fc, fwb.butter2, "biquad LPF", 2)


def pt1_lowpass(fs, fc) -> flt.Filter:
    """Betaflight's first-order low-pass (``pt1FilterGain``), by the firmware module's formula
    :func:`imuvib.firmware.biquad.pt1`: ``y += k (x − y)``, ``k = ω/(ω + 1)``, ``ω = 2π fc/fs``.

    Parameters
    ----------
    fs, fc : float
        Sample rate and cutoff [Hz], ``0 < fc < fs/2``.

    Returns
    -------
    Filter
        ``b = (k, 0, 0)``, ``a = (1, k − 1, 0)`` as one section, started in the steady state of the first sample.

    Raises
    ------
    ValueError
        If ``fs`` is not positive or ``fc`` is outside ``(0, fs/2)``.
    """
    f = _section(fs, fc, fwb.pt1, "PT1", 1)
    f.info["k"] = float(f.sos[0, 0])
    return f


def _nearest(values, v):
    return int(np.argmin(np.abs(np.asarray(values, dtype=float) - v)))


def reference_filter(ex: Excerpt, state: State) -> flt.Filter:
    """The :mod:`imuvib.filters` design of a control ``state`` — what the page shows, designed by the package.

    Parameters
    ----------
    ex : Excerpt
        Gives the sample rate.
    state : State
        Position of the controls; FIR and IIR are designed at the grid point nearest to them (as the page snaps).

    Returns
    -------
    Filter
        FIR: :func:`imuvib.filters.fir_lowpass` (``order=``); IIR: :func:`imuvib.filters.iir_lowpass` (elliptic,
        ``order=``); moving average: :func:`imuvib.filters.moving_average`; notch bank:
        :func:`imuvib.filters.harmonic_notch` on harmonics ``1…state.harmonics``; chains: that bank cascaded with
        :func:`biquad_lowpass` or :func:`pt1_lowpass`.

    Raises
    ------
    ValueError
        If ``state.family`` is not a key of :data:`FAMILIES`.
    """
    fs, fam = ex.fs, state.family
    if fam not in FAMILIES:
        raise ValueError(f"family must be one of {', '.join(FAMILIES)}, got {fam!r}")
    if fam in ("fir", "iir"):
        edges = [e for e in GRID_EDGES if e[1] < 0.45 * fs]
        fp, fst = edges[_nearest([e[0] for e in edges], state.cutoff)]
        orders = FIR_ORDERS if fam == "fir" else IIR_ORDERS
        n = orders[_nearest(orders, state.order)]
        return (flt.fir_lowpass(fs, fp, fst, order=n) if fam == "fir"
                else flt.iir_lowpass(fs, fp, fst, family="ellip", order=n))
    if fam == "ma":
        return flt.moving_average(max(2, int(round(state.order))), fs=fs)
    bank = flt.harmonic_notch(fs, state.f0, harmonics=tuple(range(1, int(state.harmonics) + 1)),
                              bandwidth_hz=state.width, f_min=NOTCH_FMIN)
    if fam == "notch":
        return bank
    low = pt1_lowpass(fs, state.cutoff) if fam == "chain_pt1" else biquad_lowpass(fs, state.cutoff)
    return flt.cascade(bank, low)


def evaluate(ex: Excerpt, filt: flt.Filter, *, n_freq: int = 401, skip_s: float = 2.0) -> dict:
    """What the page shows for ``filt`` on ``ex``, computed by :mod:`imuvib.filters` and :mod:`imuvib.spectra`.

    Parameters
    ----------
    ex : Excerpt
    filt : Filter
        At the excerpt's rate.
    n_freq : int
        Points of the response, 0 … fs/2.
    skip_s : float
        Start-up left out of the spectra and band power [s].

    Returns
    -------
    dict
        ``f`` [Hz] (``n_freq`` points, 0 … fs/2), ``mag`` (``|H|``), ``gd`` [s]; ``y`` the filtered excerpt (SI);
        ``psd_f`` [Hz], ``psd_raw``, ``psd_filt`` [unit²/Hz] (Welch, 256-sample Hann segments, after ``skip_s``
        seconds); ``band`` [Hz] (:func:`imuvib.filters.vibration_band`), ``band_raw``, ``band_filt`` [unit²] and
        ``residual_db``; ``delays`` [s] and ``gains`` (``|H|``) at 2 and 10 Hz.
    """
    fs = ex.fs
    f = np.linspace(0.0, fs / 2, n_freq)
    y = filt.apply(ex.x)
    k = int(round(skip_s * fs))
    nper = min(NPERSEG, ex.x.size - k)
    psd_f, p_raw = spectra.psd(ex.x[k:], fs, nperseg=nper)
    p_filt = spectra.psd(y[k:], fs, nperseg=nper)[1]
    band = flt.vibration_band(fs)
    b_raw = spectra.band_power(ex.x[k:], fs, *band, nperseg=nper)
    b_filt = spectra.band_power(y[k:], fs, *band, nperseg=nper)
    return dict(f=f, mag=np.abs(filt.response(f)), gd=filt.group_delay(f), y=y, psd_f=psd_f, psd_raw=p_raw,
                psd_filt=p_filt, band=band, band_raw=b_raw, band_filt=b_filt,
                residual_db=10 * np.log10(b_filt / b_raw), delays=filt.group_delay(np.array(DELAY_FREQS)),
                gains=np.abs(filt.response(np.array(DELAY_FREQS))))


def _check_families(families) -> tuple[str, ...]:
    if isinstance(families, str):
        raise TypeError(f"families must be a sequence of family keys, got the string {families!r}")
    fams = tuple(families)
    bad = [f for f in fams if f not in FAMILIES]
    if not fams or bad:
        raise ValueError(f"families must be a non-empty subset of {', '.join(FAMILIES)}, got {fams}")
    return fams


def spec(sets: dict[str, Excerpt], *, skip_s: float = 2.0, n_freq: int = 401, families=tuple(FAMILIES)) -> dict:
    """Everything the page's JavaScript needs.

    Parameters
    ----------
    sets : dict
        Label → :class:`Excerpt`.
    skip_s : float
        Start-up left out of the spectra and band power [s].
    n_freq : int
        Points of the plotted response.
    families : sequence of str
        Keys of :data:`FAMILIES` the page offers (default all); the FIR/IIR grids are designed only when offered.

    Returns
    -------
    dict
        JSON-serialisable: the excerpts (samples in SI units, display scale and unit), one :func:`design_grid` per
        sample rate (when FIR or IIR is offered), the offered families' controls and the analysis settings
        (``nperseg``, ``skip_s`` [s], ``n_freq``, ``delay_freqs`` [Hz], ``notch_fmin`` [Hz]).

    Raises
    ------
    ValueError
        If ``sets`` is empty, an excerpt is :func:`unusable`, or ``families`` names an unknown family.
    TypeError
        If ``families`` is a string.
    """
    fams_on = _check_families(families)
    if not sets:
        raise ValueError("the explorer needs at least one excerpt")
    grids, datasets = {}, {}
    for key, ex in sets.items():
        why = unusable(ex, skip_s=skip_s)
        if why:
            raise ValueError(f"{key}: {why}")
        g = f"{ex.fs:g}"
        if g not in grids and {"fir", "iir"} & set(fams_on):
            grids[g] = design_grid(ex.fs)
        scale, unit = _unit(ex.channel)
        datasets[key] = dict(fs=ex.fs, t0=ex.t0, x=ex.x.tolist(), f0=ex.f0, channel=ex.channel, grid=g,
                             band=list(flt.vibration_band(ex.fs)), scale=scale, unit=unit)
    fams = {k: dict(label=v, controls=list(_CONTROLS[k]), order=list(_ORDER_RANGES.get(k, ())),
                    order_title=_ORDER_TITLES.get(k, ""), cutoff=list(_cutoff_range(k))) for k, v in FAMILIES.items()
            if k in fams_on}
    return dict(datasets=datasets, grids=grids, families=fams, nperseg=NPERSEG, skip_s=skip_s, n_freq=n_freq,
                delay_freqs=list(DELAY_FREQS), notch_fmin=NOTCH_FMIN)


def overview(ex: Excerpt, *, skip_s: float = 2.0) -> pd.DataFrame:
    """Residual vibration against delay for every setting the explorer offers on ``ex``, by the package
    (:func:`reference_filter` and :func:`evaluate`; ``skip_s`` [s] of start-up are left out).

    Rows: every FIR and IIR grid design, moving averages of 10–300 samples (step 10, at 320 Hz; scaled to the
    rate), the notch bank at the excerpt's fundamental (3 harmonics, 8 Hz wide) and both firmware chains with that
    bank and low-pass cutoffs of 10–100 Hz (step 10, below 0.45 fs).

    Returns
    -------
    DataFrame
        Columns ``family`` (a key of :data:`FAMILIES`), ``setting``, ``residual [dB]`` (band power filtered/raw in
        :func:`imuvib.filters.vibration_band`), ``delay 2 Hz [ms]``, ``delay 10 Hz [ms]``, ``gain 2 Hz [dB]``.
    """
    fs = ex.fs
    states = []
    for fam, orders in (("fir", FIR_ORDERS), ("iir", IIR_ORDERS)):
        states += [State(ex.name, fam, cutoff=fp, order=n) for fp, fst in GRID_EDGES if fst < 0.45 * fs
                   for n in orders]
    states += [State(ex.name, "ma", order=max(2, round(n * fs / flt.THESIS_FS))) for n in range(10, 301, 10)]
    states.append(State(ex.name, "notch", f0=ex.f0))
    states += [State(ex.name, fam, cutoff=fc, f0=ex.f0) for fam in ("chain_biquad", "chain_pt1")
               for fc in range(10, 101, 10) if fc < 0.45 * fs]
    rows = []
    for s in states:
        filt = reference_filter(ex, s)
        r = evaluate(ex, filt, n_freq=2, skip_s=skip_s)
        label = f"{filt.name}, order {filt.order}" if s.family in ("fir", "iir") else filt.name
        rows.append({"family": s.family, "setting": label, "residual [dB]": float(r["residual_db"]),
                     "delay 2 Hz [ms]": 1e3 * float(r["delays"][0]), "delay 10 Hz [ms]": 1e3 * float(r["delays"][1]),
                     "gain 2 Hz [dB]": 20 * float(np.log10(r["gains"][0]))})
    return pd.DataFrame(rows)


def plot_overview(ax, table: pd.DataFrame, *, target_db: float = -20.0, pass_db: float = 1.0):
    """Scatter an :func:`overview`: residual vibration [dB] against group delay at 2 Hz [ms] (log axis).

    Parameters
    ----------
    ax : matplotlib Axes
    table : DataFrame
        From :func:`overview`.
    target_db : float
        Residual [dB] drawn as a dashed line (the target of :func:`cheapest`).
    pass_db : float
        Settings whose gain at 2 Hz is off 0 dB by more than this [dB] (they do not pass the motion) are hollow.

    Returns
    -------
    matplotlib Axes
        One colour per family, the legend under the axes.
    """
    from .. import plots as ip

    for i, (fam, grp) in enumerate(table.groupby("family", sort=False)):
        ok = grp["gain 2 Hz [dB]"].abs() <= pass_db
        x = np.maximum(grp["delay 2 Hz [ms]"], 0.1)
        ax.scatter(x[ok], grp["residual [dB]"][ok], s=12, color=f"C{i}", label=SHORT[fam])
        ax.scatter(x[~ok], grp["residual [dB]"][~ok], s=12, facecolors="none", edgecolors=f"C{i}")
    ax.axhline(target_db, color=ip.COLORS["limit"], ls="--", lw=1)
    ax.set_xscale("log")
    ip.label(ax, "group delay at 2 Hz [ms]", "residual vibration in the band [dB]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3,
              title=f"hollow: gain at 2 Hz more than {pass_db:g} dB off 0 dB")
    return ax


def cheapest(table: pd.DataFrame, target_db: float = -20.0, pass_db: float = 1.0) -> pd.DataFrame:
    """Per family, the setting with the least delay that reaches a residual-vibration target and passes the motion.

    Parameters
    ----------
    table : DataFrame
        From :func:`overview`.
    target_db : float
        Largest residual vibration in the band [dB].
    pass_db : float
        Largest deviation of the gain at 2 Hz from 0 dB [dB] (low-order equiripple designs that fail their
        specification can attenuate everything, the motion included).

    Returns
    -------
    DataFrame
        Rows of ``table``, one per family that qualifies, sorted by the delay at 2 Hz.
    """
    ok = table[(table["residual [dB]"] <= target_db) & (table["gain 2 Hz [dB]"].abs() <= pass_db)]
    best = ok.loc[ok.groupby("family", sort=False)["delay 2 Hz [ms]"].idxmin()]
    return best.sort_values("delay 2 Hz [ms]").reset_index(drop=True)


def cheapest_sentence(table: pd.DataFrame, name: str, target_db: float = -20.0) -> str:
    """The prose under the overview figure, built from :func:`cheapest`.

    Parameters
    ----------
    table : DataFrame
        From :func:`overview`.
    name : str
        Data set label for the sentence.
    target_db : float
        Residual-vibration target [dB].

    Returns
    -------
    str
        Which family reaches ``target_db`` with the least delay at 2 Hz, what the other families need for it and
        which never reach it while passing the motion.
    """
    best = cheapest(table, target_db)
    missing = [SHORT[f] for f in FAMILIES if f in set(table["family"]) and f not in set(best["family"])]
    if best.empty:
        return f"On {name}, no setting the explorer offers leaves {target_db:g} dB or less in the band."
    first, rest = best.iloc[0], best.iloc[1:]
    text = (f"On {name}, the least delay that leaves {target_db:g} dB or less in the band is "
            f"{first['delay 2 Hz [ms]']:.1f} ms at 2 Hz, with the {SHORT[first['family']]} ({first['setting']}, "
            f"{first['residual [dB]']:.1f} dB)")
    if len(rest):
        text += "; the other families need " + ", ".join(
            f"{r['delay 2 Hz [ms]']:.1f} ms ({SHORT[r['family']]}, {r['setting']})" for _, r in rest.iterrows())
    text += "."
    if missing:
        text += f" Never reaching it while passing the motion: {', '.join(missing)}."
    return text


def page_size(fragment: str) -> float:
    """Size of the explorer's page content.

    Parameters
    ----------
    fragment : str
        From :func:`html`.

    Returns
    -------
    float
        Bytes of ``fragment`` plus the vendored BokehJS files it loads (as installed with the bokeh package) [MB].
    """
    import bokeh

    js = Path(bokeh.__file__).parent / "server" / "static" / "js"
    return (len(fragment.encode()) + sum((js / f).stat().st_size for f in BOKEH_FILES)) / 1e6


def _figures(first: Excerpt):
    from bokeh.models import BoxAnnotation, ColumnDataSource, Legend, Range1d
    from bokeh.plotting import figure

    scale, unit = _unit(first.channel)
    srcs = {k: ColumnDataSource(v, name=f"explorer-{k}") for k, v in dict(
        response=dict(f=[], mag_db=[], gd_ms=[]), signal=dict(t=[], raw=[], filt=[]),
        psd=dict(f=[], raw=[], filt=[])).items()}
    kw = dict(width=315, height=240, tools="pan,box_zoom,wheel_zoom,reset,save", toolbar_location="above")
    mag = figure(title="Magnitude", x_axis_label="frequency [Hz]", y_axis_label="gain [dB]",
                 y_range=Range1d(-120, 5), **kw)
    mag.line("f", "mag_db", source=srcs["response"], line_width=2)
    gd = figure(title="Group delay", x_axis_label="frequency [Hz]", y_axis_label="group delay [ms]",
                x_range=mag.x_range, **kw)
    gd.line("f", "gd_ms", source=srcs["response"], line_width=2)
    sig = figure(title="Signal", x_axis_label="time in the log [s]", y_axis_label=f"{first.channel} [{unit}]", **kw)
    lines = {"sig": (sig.line("t", "raw", source=srcs["signal"], color="#999999"),
                     sig.line("t", "filt", source=srcs["signal"], line_width=2))}
    psd = figure(title="Residual vibration spectrum", x_axis_label="frequency [Hz]",
                 y_axis_label=f"PSD [dB re ({unit})²/Hz]", **kw)
    band = BoxAnnotation(left=0, right=0, fill_alpha=0.08, fill_color="red", name="explorer-band")
    psd.add_layout(band)
    lines["psd"] = (psd.line("f", "raw", source=srcs["psd"], color="#999999"),
                    psd.line("f", "filt", source=srcs["psd"], line_width=2))
    for p, (raw, filt) in ((sig, lines["sig"]), (psd, lines["psd"])):
        # above the plot, in one row: a legend inside the axes sat on the data
        p.add_layout(Legend(items=[("raw", [raw]), ("filtered", [filt])], orientation="horizontal",
                            click_policy="hide", label_text_font_size="8pt", border_line_alpha=0,
                            margin=0, padding=2), "above")
    return (mag, gd, sig, psd), srcs, band


def build(sets: dict[str, Excerpt], *, state: State | None = None, skip_s: float = 2.0,
          families=tuple(FAMILIES)):
    """The explorer as a Bokeh document: controls, four plots and the numbers, driven by client-side callbacks.

    Parameters
    ----------
    sets : dict
        Label → :class:`Excerpt` (from :func:`excerpts`); the first is shown first.
    state : State, optional
        Initial position of the controls; default the first data set with the elliptic IIR 16/24 Hz of order 7
        (the thesis's recommended IIR#3) — or, when IIR is not offered, the first of ``families`` — and notches at
        the data set's fundamental.
    skip_s : float
        Start-up excluded from the spectra and the band power [s].
    families : sequence of str
        Keys of :data:`FAMILIES` the family control offers (default all), e.g. :data:`FIRMWARE_FAMILIES`.

    Returns
    -------
    bokeh.document.Document
        One root (the layout); its ``document_ready`` callback draws the initial state in the browser.

    Raises
    ------
    ValueError
        If ``state`` names a data set not in ``sets`` or a family not in ``families``.
    """
    from bokeh.document import Document
    from bokeh.events import DocumentReady
    from bokeh.layouts import column, gridplot, row
    from bokeh.models import CustomJS, Div, Select, Slider

    families = _check_families(families)
    page = spec(sets, skip_s=skip_s, families=families)
    first_key = next(iter(sets))
    first = sets[first_key]
    state = state or State(dataset=first_key, family="iir" if "iir" in families else families[0], f0=first.f0)
    if state.dataset not in sets or state.family not in families:
        raise ValueError(f"state names a data set or family the explorer does not offer: {state}")
    fs = sets[state.dataset].fs
    dataset = Select(title="data set", value=state.dataset, options=list(sets), name="explorer-dataset", width=215)
    family = Select(title="filter family", value=state.family, options=[(k, FAMILIES[k]) for k in families],
                    name="explorer-family", width=215)
    lo, hi, step, _ = _ORDER_RANGES.get(state.family, _ORDER_RANGES["iir"])
    sliders = dict(
        cutoff=Slider(title="cutoff / pass edge [Hz]", start=_cutoff_range(state.family)[0],
                      end=_cutoff_range(state.family)[1] or math.floor(0.45 * fs), step=1, value=state.cutoff),
        order=Slider(title=_ORDER_TITLES.get(state.family, "order"), start=lo, end=hi, step=step, value=state.order),
        f0=Slider(title="notch fundamental [Hz]", start=5, end=math.floor(fs / 2), step=0.5, value=state.f0),
        width=Slider(title="notch width (−3 dB) [Hz]", start=1, end=40, step=0.5, value=state.width),
        harmonics=Slider(title="harmonics notched", start=1, end=3, step=1, value=state.harmonics))
    for k, s in sliders.items():
        s.name, s.width, s.visible = f"explorer-{k}", 215, k in _CONTROLS[state.family]
    numbers = Div(text="(the numbers appear once the page's scripts have run)", name="explorer-numbers", width=660)
    plots, srcs, band = _figures(first)
    cb = CustomJS(args=dict(spec=json.dumps(page, separators=(",", ":")), dataset=dataset, family=family,
                            src_resp=srcs["response"], src_sig=srcs["signal"], src_psd=srcs["psd"], band_box=band,
                            numbers=numbers, **sliders), code=ENGINE_JS + "\n" + _CALLBACK_JS)
    for w in (dataset, family):
        w.js_on_change("value", cb)
    for s in sliders.values():
        s.js_on_change("value", cb)
    controls = row(column(dataset, family), column(sliders["cutoff"], sliders["order"]),
                   column(sliders["f0"], sliders["width"], sliders["harmonics"]))
    layout = column(controls, numbers, gridplot([list(plots[:2]), list(plots[2:])], toolbar_location="right"))
    doc = Document()
    doc.add_root(layout)
    doc.js_on_event(DocumentReady, cb)
    return doc


def html(sets: dict[str, Excerpt], *, state: State | None = None, js_root: str = "../_static/vendor/bokeh",
         skip_s: float = 2.0, families=tuple(FAMILIES)) -> str:
    """The explorer as an HTML fragment for a book page.

    Parameters
    ----------
    sets, state, skip_s, families
        As :func:`build`.
    js_root : str
        URL of the folder holding :data:`BOKEH_FILES`, relative to the page; the default is where Jupyter Book
        puts ``_assets/vendor/bokeh`` (filled by ``make assets``) for a page in ``notebooks/``.

    Returns
    -------
    str
        ``<script src>`` tags of the vendored BokehJS, the root ``<div>`` and the document's script
        (``bokeh.embed.components``): nothing is loaded from the network.
    """
    from bokeh.embed import components

    doc = build(sets, state=state, skip_s=skip_s, families=families)
    script, div = components(doc.roots[0])
    tags = "".join(f'<script type="text/javascript" src="{js_root}/{f}"></script>' for f in BOKEH_FILES)
    return f'<div class="imuvib-explorer">{tags}{div}{script}</div>'


def show(sets: dict[str, Excerpt], **kw):
    """:func:`html` as an ``IPython.display.HTML`` object, for a notebook cell.

    Parameters
    ----------
    sets : dict
        Label → :class:`Excerpt`.
    **kw
        Passed to :func:`html`.

    Returns
    -------
    IPython.display.HTML
    """
    from IPython.display import HTML

    return HTML(html(sets, **kw))


#: The in-browser engine (JavaScript, ``engine.js`` beside this module): designs of the biquad and moving-average
#: families, responses, group delays, filtering, Welch spectra, band power and the readout;
#: ``IMUVIB_EXPLORER.evaluate(spec, state)`` and ``IMUVIB_EXPLORER.readout(spec, state, result)`` are what the page
#: calls.
#:
#: :meta hide-value:
ENGINE_JS = (_HERE / "engine.js").read_text(encoding="utf-8")

#: The callback of every control (``callback.js``): read the controls, run the engine, update the plots and the
#: numbers.
_CALLBACK_JS = (_HERE / "callback.js").read_text(encoding="utf-8")


"""Noise analysis of a log: the Allan deviation of every inertial axis, the fitted terms and their table in the
thesis's display units."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..conventions import DISPLAY_UNITS
from .estimator import allan_deviation
from .fit import fit_noise_terms
from .intervals import BI_FACTOR
from .psd import white_noise_density
from .terms import _SHORT, TERMS

_AXES = ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z")
#: Fewest samples per axis :func:`analyse_log` accepts (a few clusters at the longest τ of a useful fit).
MIN_LOG_SAMPLES = 256


@dataclass(frozen=True)
class NoiseAnalysis:
    """Allan deviations and fitted noise terms of every inertial axis of a log.

    ``adev[axis]`` is the one-column :class:`AllanDeviation`, ``terms[axis]`` the :class:`NoiseTerms` (SI).
    """

    adev: dict
    terms: dict
    fs: float
    duration: float


def _log_axes(log) -> tuple[list, float]:
    """Inertial columns and sample rate of a log, with clear errors naming the column."""
    import pandas as pd

    from ..io import LogFormatError

    if not isinstance(log, pd.DataFrame):
        raise TypeError(f"expected a log (pandas.DataFrame from imuvib.io.load_log), got {type(log).__name__}")
    axes = [a for a in _AXES if a in log.columns]
    if not axes:
        raise LogFormatError(f"log has none of the columns {', '.join(_AXES)}")
    if "fs" not in log.attrs:
        raise LogFormatError("log.attrs has no 'fs' [Hz]")
    fs = float(log.attrs["fs"])
    if len(log) < MIN_LOG_SAMPLES:
        raise LogFormatError(f"log has {len(log)} samples: the noise fit needs at least {MIN_LOG_SAMPLES} (a few "
                             "clusters at the longest averaging time); record a longer static log")
    for a in axes:
        x = log[a].to_numpy(dtype=float)
        bad = ~np.isfinite(x)
        if bad.any():
            raise LogFormatError(f"column {a!r} has {int(bad.sum())} NaN/inf value(s), first at row "
                                 f"{int(np.argmax(bad))}: the Allan deviation needs gap-free data")
        if np.ptp(x) == 0:
            raise LogFormatError(f"column {a!r} is constant ({x[0]:g}): no noise to analyse (sensor not running, "
                                 "or a column of zeros)")
    return axes, fs


def analyse_log(log, taus=None, **fit_kw) -> NoiseAnalysis:
    """Allan deviation (all inertial axes at once) and :func:`fit_noise_terms` for each axis of a log, with the
    white-noise density of the PSD plateau beside each fit (:attr:`NoiseTerms.psd_density`,
    :func:`imuvib.noise.psd.white_noise_density`).

    Parameters
    ----------
    log : pandas.DataFrame
        A static log (:func:`imuvib.io.load_log`), SI units, ``attrs["fs"]`` [Hz].
    taus : optional
        τ grid, see :func:`allan_deviation`.
    **fit_kw
        Passed to :func:`fit_noise_terms` (``tau_min``, ``tau_max``, ``extra_terms``, ``confidence``).

    Returns
    -------
    NoiseAnalysis

    Raises
    ------
    TypeError
        ``log`` is not a DataFrame.
    imuvib.io.LogFormatError
        No inertial column, no ``fs``, too few samples, NaN/inf or a constant column (named).
    """
    axes, fs = _log_axes(log)
    log = longest_run(log)
    res = allan_deviation(log[axes].to_numpy(dtype=float), fs, taus)
    cols = {a: res.column(j) for j, a in enumerate(axes)}
    terms = {}
    for a, r in cols.items():
        density, band = white_noise_density(log[a].to_numpy(dtype=float), fs)
        terms[a] = dataclasses.replace(fit_noise_terms(r, **fit_kw), psd_density=density, psd_band=band)
    return NoiseAnalysis(adev=cols, terms=terms, fs=fs, duration=len(log) / fs)


def _analysis(log, analysis):
    if analysis is not None:
        return analysis
    if isinstance(log, NoiseAnalysis):
        return log
    return analyse_log(log)


def longest_run(log):
    """The log itself when it has no gap; else its longest contiguous run, with a warning that says so.

    A cluster of the Allan variance must not span a gap (the missing samples are not zero rate), so a log with
    gaps is analysed on its longest gap-free stretch (:func:`imuvib.schema.contiguous_runs`).
    """
    import warnings

    from ..schema import contiguous_runs

    runs = contiguous_runs(log)
    if len(runs) <= 1:
        return log
    best = max(runs, key=lambda r: r.stop - r.start)
    n = best.stop - best.start
    warnings.warn(f"{log.attrs.get('source') or 'log'}: {len(runs) - 1} gap(s): the Allan deviation uses the longest "
                  f"contiguous run, {n} of {len(log)} samples from t={float(log.index[best.start]):.6g} s "
                  "(no cluster spans a gap)", stacklevel=3)
    out = log.iloc[best]
    out.attrs = {**log.attrs, "gaps": []}
    return out


def to_display(axis: str, term: str, value):
    """SI → thesis display units for ``axis`` ("gyro_*" or "acc_*") and a term name.

    Parameters
    ----------
    axis : str
        Column name.
    term : str
        One of :data:`TERMS`.
    value : array_like
        Value(s) in SI units.

    Returns
    -------
    (ndarray, str)
        The value(s) in display units and the unit.
    """
    kind = "gyro" if axis.startswith("gyro") else "acc"
    unit, k = DISPLAY_UNITS[kind][term]
    return np.asarray(value) * k, unit


def noise_table(log, *, analysis: NoiseAnalysis | None = None):
    """One row per axis: the five terms, the floor and the goodness of fit, in the thesis's display units.

    Accelerometers: Q [m/s], N [m/s/√h], B [m/s/h], K [m/s/h/√h], R [m/s/h²]; gyroscopes: Q [°], N [°/√h],
    B [°/h], K [°/h/√h], R [°/h²] (column ``units`` lists them). Each term ``X`` has columns ``X``, ``X low``,
    ``X high`` and ``X bound``; an unresolved term has ``X`` = NaN, ``X low`` = 0 and ``X high`` = its model-free
    bound. Bias instability is given from the floor (the ADEV minimum over τ ≤ T/10, never at the last τ of the
    grid): ``floor``, ``floor low``, ``floor high``, ``τ floor [s]``, ``floor/0.664``, ``plateau``; the fitted
    ``B`` only when resolved. ``B (ADEV min)``, ``B (min/0.664)``, ``τ at min [s]`` are the same floor under
    their former names. The fit is described by ``window min [s]``, ``window max [s]``, ``chi2/dof``, ``p``
    and ``adequate``, the chosen model (``model``: the resolved and trading terms and the extra processes) and the
    pairs that trade off (``trade-offs``, e.g. ``K~R``); ``N (PSD)`` is the white-noise density of the PSD plateau
    ``PSD band [Hz]`` in the same unit as N.

    Parameters
    ----------
    log : pandas.DataFrame or NoiseAnalysis
        A static log, or an analysis already made.
    analysis : NoiseAnalysis, optional
        Reuse an analysis of ``log``.

    Returns
    -------
    pandas.DataFrame
        Indexed by axis.
    """
    import pandas as pd

    an = _analysis(log, analysis)
    rows = []
    for axis, nt in an.terms.items():
        row = {"axis": axis}
        units = []
        for term in TERMS:
            t = getattr(nt, term)
            s = _SHORT[term]
            (v, lo, hi, bd), unit = to_display(axis, term, [t.value, t.low, t.high, t.bound])
            row[s], row[f"{s} low"], row[f"{s} high"], row[f"{s} bound"] = float(v), float(lo), float(hi), float(bd)
            units.append(unit)
        (fv, fl, fh), _ = to_display(axis, "bias_instability", [nt.floor.value, nt.floor.low, nt.floor.high])
        row.update({"floor": float(fv), "floor low": float(fl), "floor high": float(fh),
                    "τ floor [s]": nt.floor.tau_range[0], "floor/0.664": float(fv) / BI_FACTOR,
                    "plateau": nt.plateau, "B (ADEV min)": float(fv), "B (min/0.664)": float(fv) / BI_FACTOR,
                    "τ at min [s]": nt.floor.tau_range[0], "window min [s]": nt.window[0],
                    "window max [s]": nt.window[1], "chi2/dof": nt.chi2 / nt.dof, "p": nt.p_value,
                    "adequate": nt.adequate, "N (PSD)": float(to_display(axis, "random_walk", nt.psd_density)[0]),
                    "PSD band [Hz]": nt.psd_band, "model": " + ".join(_SHORT.get(m, m) for m in nt.model) or "none",
                    "trade-offs": ", ".join(f"{_SHORT[n]}~{_SHORT.get(t.trade_off, t.trade_off)}"
                                            for n, t in nt if t.trade_off)})
        row["units"] = ", ".join(f"{_SHORT[t]} [{u}]" for t, u in zip(TERMS, units))
        rows.append(row)
    return pd.DataFrame(rows).set_index("axis")

__all__ = ["MIN_LOG_SAMPLES", "NoiseAnalysis", "analyse_log", "longest_run", "to_display", "noise_table"]

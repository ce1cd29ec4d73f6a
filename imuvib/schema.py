"""The log representation: a time-indexed :class:`pandas.DataFrame` in SI units, its checks and its error.

A **log** is a :class:`pandas.DataFrame`

* indexed by time ``t`` [s] (float64, strictly increasing);
* with the columns ``gyro_x gyro_y gyro_z`` (angular rate [rad/s]) and ``acc_x acc_y acc_z`` (specific force
  [m/s²]) in the body frame (x forward, y right, z down; at rest and level the specific force is (0, 0, −g));
* optionally ``mag_x mag_y mag_z`` [µT], ``temp`` [°C], ``rpm`` (engine speed [rev/min]), ``rpm_1`` … ``rpm_8``
  (per-motor speed [rev/min]), ``throttle`` [0–1] and a reference attitude ``ref_roll ref_pitch ref_yaw`` [rad]
  (the names and units are in :mod:`imuvib.conventions`);
* with ``df.attrs`` holding at least ``fs`` [Hz] (nominal or measured sample rate), ``sensor``, ``source`` and
  ``description``; further keys are kept (JSON-serialisable values).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from .conventions import ACC, COLUMNS, GYRO, MAG, NULLABLE, REF, REQUIRED, UNITS

__all__ = ["LogFormatError", "validate_log", "find_gaps", "contiguous_runs", "make_log", "jsonable", "fill_dropouts",
           "break_at_gaps", "GAP_FACTOR", "DROPOUT_MAX", "FILL_RULE"]

#: A step in time larger than this many nominal periods is reported as a gap.
GAP_FACTOR = 1.5
#: A step of at most this many missing samples is a dropout, filled (:func:`fill_dropouts`), not a gap.
DROPOUT_MAX = 3
#: How :func:`fill_dropouts` fills a dropout (recorded in ``attrs["filled"]``).
FILL_RULE = (f"a step of 1.5 to {DROPOUT_MAX + 0.5:g} sample periods (1 to {DROPOUT_MAX} samples missing) is filled "
             "with the missing samples, evenly spaced across the step, every column linearly interpolated between "
             "the samples on either side; longer steps are gaps")


class LogFormatError(ValueError):
    """A log file (or frame) does not follow the documented format; the message names file and line/column."""


def validate_log(df: pd.DataFrame, *, where: str = "log", line_of=None) -> pd.DataFrame:
    """Check a log frame against the documented schema; return it (with ``attrs['gaps']`` filled in).

    ``line_of(i)`` maps a row position to a file line number for error messages.
    """
    line_of = line_of or (lambda i: f"row {i}")
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise LogFormatError(f"{where}: missing column(s) {', '.join(missing)}")
    unknown = [c for c in df.columns if c not in UNITS]
    if unknown:
        raise LogFormatError(f"{where}: unknown column(s) {', '.join(map(str, unknown))}; allowed: {', '.join(COLUMNS)}")
    if len(df) == 0:
        raise LogFormatError(f"{where}: no samples")
    t = np.asarray(df.index, dtype=float)
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise LogFormatError(f"{where}: time is missing or not finite at {line_of(i)}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0]) + 1
        kind = "duplicated timestamp" if dt[i - 1] == 0 else "time goes backwards"
        raise LogFormatError(f"{where}: {kind} at {line_of(i)} (t={t[i]!r} after t={t[i - 1]!r})")
    masked = int((df.attrs.get("damage") or {}).get("values_masked", 0) or 0)
    for c in df.columns:
        if c in NULLABLE:
            continue
        v = df[c].to_numpy(dtype=float)
        # values beyond the sensor's range in a damaged log are NaN, and counted (imuvib.formats.sanity)
        bad = np.isinf(v) if masked else ~np.isfinite(v)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LogFormatError(f"{where}: column {c!r} has a missing or non-finite value at {line_of(i)}")
    fs = df.attrs.get("fs")
    if fs is None or not (isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 0):
        if len(t) < 2:
            raise LogFormatError(f"{where}: one sample and no 'fs' in attrs: cannot tell the sample rate")
        df.attrs["fs"] = float(1.0 / np.median(dt))
    for key in ("sensor", "source", "description"):
        df.attrs.setdefault(key, "")
    gaps = find_gaps(t, df.attrs["fs"])
    df.attrs["gaps"] = gaps
    if gaps:
        total = sum(b - a for a, b in gaps)
        warnings.warn(f"{where}: {len(gaps)} gap(s) in time, {total:.3g} s in all, the first from "
                      f"t={gaps[0][0]:.6g} s to t={gaps[0][1]:.6g} s (listed in attrs['gaps'])", stacklevel=3)
    return df


def find_gaps(t: np.ndarray, fs: float) -> list[list[float]]:
    """Intervals ``[t_before, t_after]`` [s] where consecutive samples are over 1.5 periods apart."""
    dt = np.diff(t)
    idx = np.flatnonzero(dt > GAP_FACTOR / fs)
    return [[float(t[i]), float(t[i + 1])] for i in idx]


def fill_dropouts(t, arrays, fs: float) -> tuple[np.ndarray, list[np.ndarray], dict]:
    """Fill the dropouts of a time base: steps of 1 to :data:`DROPOUT_MAX` missing samples (see :data:`FILL_RULE`).

    A flight controller whose loop overruns skips a frame now and then; cut at each such step, no analysis would
    have a run long enough for a spectrum. A few missing samples are therefore put back, linearly interpolated (a
    spectrum sees a short straight segment, not a phase jump), and only longer steps stay gaps.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s], strictly increasing.
    arrays : list of array_like
        Columns on ``t``, each of shape (N,) or (N, K) (NaN stays NaN where a neighbour is NaN).
    fs : float
        Nominal rate [Hz].

    Returns
    -------
    t_new : numpy.ndarray
        ``t`` with the filled sample times inserted.
    arrays_new : list of numpy.ndarray
        The columns on ``t_new`` (the original samples unchanged).
    filled : dict
        ``dropouts`` (steps filled), ``samples`` (samples added), ``max_missing`` (:data:`DROPOUT_MAX`) and
        ``rule`` (:data:`FILL_RULE`): the record for ``attrs["filled"]``.
    """
    t = np.asarray(t, float)
    arrays = [np.asarray(a, float) for a in arrays]
    info = {"dropouts": 0, "samples": 0, "max_missing": DROPOUT_MAX, "rule": FILL_RULE}
    if len(t) < 2:
        return t, arrays, info
    dt = np.diff(t)
    missing = np.rint(dt * fs).astype(np.int64) - 1
    sel = np.flatnonzero((dt > GAP_FACTOR / fs) & (missing >= 1) & (missing <= DROPOUT_MAX))
    if sel.size == 0:
        return t, arrays, info
    k = missing[sel]
    rep = np.repeat(sel, k)
    j = np.concatenate([np.arange(1, n + 1) for n in k])
    extra = t[rep] + j * dt[rep] / np.repeat(k + 1, k)
    t_new = np.sort(np.concatenate([t, extra]))
    out = []
    for a in arrays:
        flat = a.reshape(len(t), -1)
        cols = np.column_stack([np.interp(t_new, t, flat[:, c]) for c in range(flat.shape[1])])
        out.append(cols.reshape((len(t_new),) + a.shape[1:]))
    info.update(dropouts=int(sel.size), samples=int(k.sum()))
    return t_new, out, info


def break_at_gaps(t, values, gaps) -> tuple[np.ndarray, np.ndarray]:
    """A series ready to draw: a NaN row inserted in the middle of each gap, so a plotted line breaks there instead
    of bridging it.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time [s], increasing (e.g. a log's index, possibly thinned).
    values : array_like, shape (N,) or (N, K)
        The series.
    gaps : list of [float, float]
        Gap intervals [s] (``attrs["gaps"]``); those outside ``t`` are ignored.

    Returns
    -------
    (t, values) : numpy.ndarray
        With one more row per gap inside ``t``.
    """
    t = np.asarray(t, float)
    v = np.asarray(values, float)
    mids = sorted(0.5 * (a + b) for a, b in (gaps or []) if len(t) and t[0] < 0.5 * (a + b) < t[-1])
    if not mids:
        return t, v
    at = np.searchsorted(t, mids)
    return np.insert(t, at, mids), np.insert(v, at, np.nan, axis=0)


def contiguous_runs(log, *, min_samples: int = 1) -> list[slice]:
    """The contiguous runs of a log: row slices between its gaps (``attrs["gaps"]``, else found from the index).

    Parameters
    ----------
    log : pandas.DataFrame
        A log (index ``t`` [s], ``attrs["fs"]`` [Hz]).
    min_samples : int
        Leave out runs shorter than this.

    Returns
    -------
    list of slice
        Row-position slices, in time order, covering every sample of every run kept.
    """
    t = np.asarray(log.index, float)
    if len(t) == 0:
        return []
    fs = log.attrs.get("fs") or (1.0 / np.median(np.diff(t)) if len(t) > 1 else 1.0)
    gaps = log.attrs.get("gaps")
    if gaps is None:
        gaps = find_gaps(t, fs)
    after = np.searchsorted(t, [b for _, b in gaps]) if gaps else np.array([], int)
    edges = [0, *sorted(int(i) for i in after if 0 < i < len(t)), len(t)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:]) if b - a >= max(1, min_samples)]


def make_log(t, *, gyro, acc, fs: float, sensor: str, source: str, description: str, **columns) -> pd.DataFrame:
    """Build a log frame from arrays: ``gyro``, ``acc`` of shape (N, 3) in SI units; extra named columns."""
    data = {}
    gyro = np.asarray(gyro, float)
    acc = np.asarray(acc, float)
    for k, c in enumerate(GYRO):
        data[c] = gyro[:, k]
    for k, c in enumerate(ACC):
        data[c] = acc[:, k]
    for name, value in columns.items():
        value = np.asarray(value, float)
        if name in ("mag", "ref"):
            for k, c in enumerate(MAG if name == "mag" else REF):
                data[c] = value[:, k]
        else:
            data[name] = value
    df = pd.DataFrame(data, index=pd.Index(np.asarray(t, float), name="t"))
    df = df[[c for c in COLUMNS if c in df.columns]]
    df.attrs.update(fs=float(fs), sensor=sensor, source=source, description=description)
    return validate_log(df, where=source or "log")


def jsonable(obj):
    """``obj`` with numpy arrays and scalars turned into lists and Python numbers (for JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj

"""One log representation, and reading/writing it.

A **log** is a :class:`pandas.DataFrame`

* indexed by time ``t`` [s] (float64, strictly increasing);
* with the columns ``gyro_x gyro_y gyro_z`` (angular rate [rad/s]) and ``acc_x acc_y acc_z`` (specific force
  [m/s²]) in the body frame (x forward, y right, z down; at rest and level the specific force is (0, 0, −g));
* optionally ``mag_x mag_y mag_z`` [µT], ``temp`` [°C], ``rpm`` (engine or motor speed [rev/min], where known)
  and a reference attitude ``ref_roll ref_pitch ref_yaw`` [rad];
* with ``df.attrs`` holding at least ``fs`` [Hz] (nominal or measured sample rate), ``sensor``, ``source`` and
  ``description``; further keys are kept (JSON-serialisable values).

File formats read by :func:`load_log`:

(a) **the project's CSV** (written by :func:`save_log`)::

        # imuvib-log v1
        # attrs: {"fs": 320.0, "sensor": "ADIS16405", "source": "...", "description": "..."}
        t [s],gyro_x [rad/s],gyro_y [rad/s],gyro_z [rad/s],acc_x [m/s^2],acc_y [m/s^2],acc_z [m/s^2]
        0.0,0.0012,...

    Lines starting with ``#`` before the column names are metadata; ``# attrs:`` holds ``df.attrs`` as one JSON
    object. Each column name carries its unit in brackets, which must be the documented one. Values are written
    with Python's shortest round-trip representation, so :func:`load_log` returns exactly what was saved.

(b) **a CSV written by the ADIS16405 evaluation software** (ADISUSB): columns named after the output registers
    (``XGYRO_OUT``, ``XACCL_OUT``, ``XMAGN_OUT``, ``TEMP_OUT``, ``SUPPLY_OUT`` ...; matched by the substrings
    XGYRO, YACCL, ... in any case), optional free-text lines above them, no time column. Values are either
    scaled (°/s, g, mgauss, °C, V) or raw LSB counts (all integers, |acc| of order 300 LSB per g); counts are
    converted with the datasheet scale factors of :mod:`imuvib.adis16405`. The sample rate comes from ``fs=`` or
    from ``duration=`` (samples / duration, as the thesis had to do). The sensor axes are taken as the body axes.

(c) **the acquisition script's CSV** (first line ``# imuvib-adis16405-log``), read by
    :func:`imuvib.adis16405.read_acquisition_csv`.

Malformed input raises :class:`LogFormatError`, naming the file and the line or column. Rows are never dropped
silently; gaps in time (a step over 1.5 sample periods) are listed in ``attrs["gaps"]`` and reported by a warning.
"""

from __future__ import annotations

import io as _io
import json
import math
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from .adis16405 import LOG_MAGIC as ACQ_MAGIC

GYRO = ["gyro_x", "gyro_y", "gyro_z"]
ACC = ["acc_x", "acc_y", "acc_z"]
MAG = ["mag_x", "mag_y", "mag_z"]
REF = ["ref_roll", "ref_pitch", "ref_yaw"]
REQUIRED = GYRO + ACC
#: Every column a log may have, in canonical order, with its unit.
UNITS = {
    **{c: "rad/s" for c in GYRO},
    **{c: "m/s^2" for c in ACC},
    **{c: "uT" for c in MAG},
    "temp": "degC",
    "rpm": "1/min",
    **{c: "rad" for c in REF},
}
COLUMNS = list(UNITS)
#: Columns where a missing value (NaN) is allowed: a reference may drop out; a sensor sample may not.
NULLABLE = set(REF) | {"rpm"}
MAGIC = "# imuvib-log v1"
#: A step in time larger than this many nominal periods is reported as a gap.
GAP_FACTOR = 1.5


class LogFormatError(ValueError):
    """A log file (or frame) does not follow the documented format; the message names file and line/column."""


# --------------------------------------------------------------------------------------------- validation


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
    for c in df.columns:
        if c in NULLABLE:
            continue
        bad = ~np.isfinite(df[c].to_numpy(dtype=float))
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


# --------------------------------------------------------------------------------------------- writing


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def save_log(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as the project's CSV (format (a) of this module) and return the path.

    Values are written in their shortest exact representation, so ``load_log(save_log(df, p))`` gives back the
    same values and attrs. The output is deterministic (same frame → same bytes).
    """
    path = Path(path)
    validate_log(df.copy(), where=str(path))
    cols = [c for c in COLUMNS if c in df.columns]
    attrs = {k: v for k, v in df.attrs.items() if k != "gaps"}
    header = f"{MAGIC}\n# attrs: {json.dumps(_jsonable(attrs), sort_keys=True)}\n"
    names = ["t [s]"] + [f"{c} [{UNITS[c]}]" for c in cols]
    body = pd.DataFrame(df[cols].to_numpy(float), columns=names[1:])
    body.insert(0, names[0], np.asarray(df.index, float))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.part")
    with open(tmp, "w", newline="") as fh:
        fh.write(header)
        body.to_csv(fh, index=False, lineterminator="\n")
    tmp.replace(path)
    return path


# --------------------------------------------------------------------------------------------- reading


def load_log(path, *, fs: float | None = None, duration: float | None = None) -> pd.DataFrame:
    """Read a log file in any of the formats (a), (b), (c) of this module.

    Parameters
    ----------
    path : str or Path
        The file.
    fs : float, optional
        Sample rate [Hz] for files without a time column (the evaluation software's CSV); for the project's CSV
        it overrides nothing and must agree with the file, if given.
    duration : float, optional
        Recording duration [s] for files without a time column: ``fs = samples / duration``.

    Raises
    ------
    LogFormatError
        Naming the file and the line or column at fault.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log file")
    with open(path, newline="") as fh:
        first = fh.readline()
    if not first.strip():
        raise LogFormatError(f"{path}: empty file")
    if first.startswith(ACQ_MAGIC):
        from . import adis16405

        return adis16405.read_acquisition_csv(path)
    if first.startswith("# imuvib-log"):
        if first.strip() != MAGIC:
            raise LogFormatError(f"{path}, line 1: unsupported format version {first.strip()!r} (expected {MAGIC!r})")
        return _read_project_csv(path, fs=fs)
    return _read_eval_csv(path, fs=fs, duration=duration)


_NAME_UNIT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[([^\]]*)\]\s*$")


def _read_project_csv(path: Path, fs=None) -> pd.DataFrame:
    attrs: dict = {}
    with open(path, newline="") as fh:
        lineno = 0
        for raw in fh:
            lineno += 1
            if not raw.startswith("#"):
                break
            if raw.startswith("# attrs:"):
                try:
                    attrs = json.loads(raw[len("# attrs:"):])
                except json.JSONDecodeError as e:
                    raise LogFormatError(f"{path}, line {lineno}: attrs are not valid JSON ({e.msg})") from None
                if not isinstance(attrs, dict):
                    raise LogFormatError(f"{path}, line {lineno}: attrs must be a JSON object")
        else:
            raise LogFormatError(f"{path}: no column header after the metadata lines")
        header_line = lineno
        names = next(iter(pd.read_csv(_io.StringIO(raw), header=None, dtype=str).itertuples(index=False)))
    columns = []
    for k, name in enumerate(names, start=1):
        m = _NAME_UNIT.match(str(name))
        if not m:
            raise LogFormatError(f"{path}, line {header_line}, column {k}: {name!r} is not 'name [unit]'")
        col, unit = m.groups()
        want = "s" if k == 1 else UNITS.get(col)
        if k == 1 and col != "t":
            raise LogFormatError(f"{path}, line {header_line}: the first column must be 't [s]', found {name!r}")
        if k > 1 and col not in UNITS:
            raise LogFormatError(f"{path}, line {header_line}, column {k}: unknown column {col!r}; "
                                 f"allowed: {', '.join(COLUMNS)}")
        if unit != want:
            raise LogFormatError(f"{path}, line {header_line}, column {k}: unit of {col!r} is [{unit}], expected [{want}]")
        columns.append(col)
    if len(set(columns)) != len(columns):
        raise LogFormatError(f"{path}, line {header_line}: a column name appears twice")
    values = _read_numeric(path, header_line, columns)
    if len(values) == 0:
        raise LogFormatError(f"{path}: no samples after the header (line {header_line})")
    df = pd.DataFrame(values[:, 1:], columns=columns[1:], index=pd.Index(values[:, 0], name="t"))
    df = df[[c for c in COLUMNS if c in df.columns]]
    df.attrs.update(attrs)
    if fs is not None and not math.isclose(float(fs), float(attrs.get("fs", fs)), rel_tol=1e-9):
        raise LogFormatError(f"{path}: fs={fs} given but the file says fs={attrs['fs']}")
    df.attrs.setdefault("source", str(path))
    return validate_log(df, where=str(path), line_of=lambda i: f"line {header_line + 1 + i}")


def _read_numeric(path: Path, header_line: int, columns: list[str]) -> np.ndarray:
    """All data rows after ``header_line`` as float64; a clear error for ragged or non-numeric rows."""
    ncol = len(columns)
    try:
        arr = pd.read_csv(path, skiprows=header_line, header=None, dtype=np.float64, engine="c",
                          skip_blank_lines=False, na_filter=True, keep_default_na=False, na_values=[""]).to_numpy()
    except pd.errors.EmptyDataError:
        return np.empty((0, ncol))
    except (ValueError, pd.errors.ParserError):
        arr = None
    if arr is not None and arr.shape[1] == ncol and not np.isnan(arr).any():
        return arr
    # Slow path, when something is off: short rows (which pandas pads with NaN), long rows, non-numbers, blanks.
    with open(path, newline="") as fh:
        for lineno, raw in enumerate(fh, start=1):
            if lineno <= header_line:
                continue
            fields = raw.rstrip("\r\n").split(",")
            if len(fields) != ncol:
                raise LogFormatError(f"{path}, line {lineno}: {len(fields)} fields, expected {ncol} ({', '.join(columns)})")
            for name, f in zip(columns, fields):
                try:
                    float(f)
                except ValueError:
                    if f.strip() == "":
                        continue
                    raise LogFormatError(f"{path}, line {lineno}, column {name!r}: {f!r} is not a number") from None
    if arr is None or arr.shape[1] != ncol:  # pragma: no cover - the scan above names the line
        raise LogFormatError(f"{path}: could not parse the data rows")
    return arr  # only empty fields (NaN): the caller decides whether its column may be missing


# ---- (b) the ADIS16405 evaluation software

#: Register-name substrings of the evaluation software's columns, mapped to ours, in burst order.
_EVAL_COLUMNS = {
    "SUPPLY": "supply",
    "XGYRO": "gyro_x", "YGYRO": "gyro_y", "ZGYRO": "gyro_z",
    "XACCL": "acc_x", "YACCL": "acc_y", "ZACCL": "acc_z",
    "XMAGN": "mag_x", "YMAGN": "mag_y", "ZMAGN": "mag_z",
    "TEMP": "temp", "AUX": "aux",
}


def _match_eval_header(fields: list[str]) -> list[str | None] | None:
    out = []
    for f in fields:
        key = re.sub(r"[^A-Z]", "", f.upper())
        hit = next((v for k, v in _EVAL_COLUMNS.items() if key.startswith(k) or k in key), None)
        out.append(hit)
    return out if any(o in REQUIRED for o in out) else None


def _read_eval_csv(path: Path, fs=None, duration=None) -> pd.DataFrame:
    from . import adis16405 as adis

    header_line = 0
    mapping = None
    with open(path, newline="") as fh:
        for lineno, raw in enumerate(fh, start=1):
            fields = [f.strip() for f in raw.strip().split(",")]
            mapping = _match_eval_header(fields)
            if mapping is not None:
                header_line = lineno
                break
            if lineno == 1 and _is_numeric_row(fields):
                if len(fields) in (11, 12):  # "numeric data only": the burst order of the datasheet
                    mapping = list(_EVAL_COLUMNS.values())[: len(fields)]
                    header_line = 0
                break
            if lineno > 50:
                break
    if mapping is None:
        raise LogFormatError(f"{path}: not a recognised log: no '{MAGIC}' line and no column header naming the "
                             "ADIS16405 registers (XGYRO, XACCL, ...)")
    missing = [c for c in REQUIRED if c not in mapping]
    if missing:
        raise LogFormatError(f"{path}, line {header_line}: missing column(s) {', '.join(missing)}")
    values = _read_numeric(path, header_line, [m or f"column {k + 1}" for k, m in enumerate(mapping)])
    n = len(values)
    if n == 0:
        raise LogFormatError(f"{path}: no samples after the header (line {header_line})")
    for k, name in enumerate(mapping):
        if name is not None and np.isnan(values[:, k]).any():
            i = int(np.flatnonzero(np.isnan(values[:, k]))[0])
            raise LogFormatError(f"{path}, line {header_line + 1 + i}, column {name!r}: missing value")
    if fs is None and duration is None:
        raise LogFormatError(f"{path}: the file has no time column: pass fs= (Hz) or duration= (s)")
    if fs is None:
        if not duration > 0:
            raise ValueError(f"duration must be positive, got {duration}")
        fs = n / float(duration)
    if not fs > 0:
        raise ValueError(f"fs must be positive, got {fs}")
    col = {name: values[:, k] for k, name in enumerate(mapping) if name is not None}
    acc_raw = np.column_stack([col[c] for c in ACC])
    counts = bool(np.all(acc_raw == np.round(acc_raw)) and np.nanmax(np.abs(acc_raw)) > 20)
    if counts:
        gyro = np.column_stack([col[c] for c in GYRO]) * adis.GYRO_LSB
        acc = acc_raw * adis.ACC_LSB
        mag_scale = adis.MAG_LSB
        temp = col.get("temp")
        temp = None if temp is None else adis.TEMP_OFFSET + temp * adis.TEMP_LSB
    else:  # scaled by the evaluation software: °/s, g, mgauss, °C
        gyro = np.deg2rad(np.column_stack([col[c] for c in GYRO]))
        acc = acc_raw * 9.80665
        mag_scale = 0.1  # mgauss → µT
        temp = col.get("temp")
    extra = {}
    if all(c in col for c in MAG):
        extra["mag"] = np.column_stack([col[c] for c in MAG]) * mag_scale
    if temp is not None:
        extra["temp"] = temp
    df = make_log(np.arange(n) / fs, gyro=gyro, acc=acc, fs=fs, sensor="ADIS16405", source=str(path),
                  description=f"ADIS16405 evaluation-software CSV ({'raw LSB counts' if counts else 'scaled values'}); "
                              f"fs {'given' if duration is None else 'from samples/duration'}", **extra)
    df.attrs["units_in_file"] = "counts" if counts else "scaled"
    return df


def _is_numeric_row(fields: list[str]) -> bool:
    try:
        [float(f) for f in fields]
        return True
    except ValueError:
        return False

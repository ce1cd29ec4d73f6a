"""(b) A CSV written by the ADIS16405 evaluation software (ADISUSB).

Columns named after the output registers (``XGYRO_OUT``, ``XACCL_OUT``, ``XMAGN_OUT``, ``TEMP_OUT``, ``SUPPLY_OUT``
...; matched by the substrings XGYRO, YACCL, ... in any case), optional free-text lines above them, no time column.
Values are either scaled (°/s, g, mgauss, °C, V) or raw LSB counts (all integers, an accelerometer magnitude of order 300 LSB per g);
counts are converted with the data-sheet scale factors of :mod:`imuvib.datasheet`. The sample rate comes from
``fs=`` or from ``duration=`` (samples / duration, as the thesis had to do). The sensor axes are taken as the body
axes.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from .. import datasheet as ds
from ..conventions import ACC, G0, GYRO, MAG, REQUIRED
from ..schema import LogFormatError, make_log
from .csvrows import is_numeric_row, read_numeric

__all__ = ["FORMAT", "sniff", "read"]

FORMAT = "adis16405-eval-csv"


def sniff(path: Path, head: bytes) -> bool:
    """Whether one of the first 50 lines is a register-name header or a burst-order numeric row."""
    lines = head.decode("utf-8", errors="replace").splitlines()[:50]
    for k, raw in enumerate(lines):
        fields = [f.strip() for f in raw.strip().split(",")]
        if _match_eval_header(fields) is not None:
            return True
        if k == 0 and is_numeric_row(fields):
            return len(fields) in (11, 12)
    return False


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


def read(path: Path, *, fs: float | None = None, duration: float | None = None) -> pd.DataFrame:
    """Read an evaluation-software CSV; the rate comes from ``fs`` [Hz] or ``duration`` [s] (no time column)."""
    path = Path(path)

    header_line = 0
    mapping = None
    with open(path, newline="") as fh:
        for lineno, raw in enumerate(fh, start=1):
            fields = [f.strip() for f in raw.strip().split(",")]
            mapping = _match_eval_header(fields)
            if mapping is not None:
                header_line = lineno
                break
            if lineno == 1 and is_numeric_row(fields):
                if len(fields) in (11, 12):  # "numeric data only": the burst order of the datasheet
                    mapping = list(_EVAL_COLUMNS.values())[: len(fields)]
                    header_line = 0
                break
            if lineno > 50:
                break
    if mapping is None:
        raise LogFormatError(f"{path}: not a recognised log: no known format's signature and no column header "
                             "naming the ADIS16405 registers (XGYRO, XACCL, ...)")
    missing = [c for c in REQUIRED if c not in mapping]
    if missing:
        raise LogFormatError(f"{path}, line {header_line}: missing column(s) {', '.join(missing)}")
    values = read_numeric(path, header_line, [m or f"column {k + 1}" for k, m in enumerate(mapping)])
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
        gyro = np.column_stack([col[c] for c in GYRO]) * ds.GYRO_LSB
        acc = acc_raw * ds.ACC_LSB
        mag_scale = ds.MAG_LSB
        temp = col.get("temp")
        temp = None if temp is None else ds.TEMP_OFFSET + temp * ds.TEMP_LSB
    else:  # scaled by the evaluation software: °/s, g, mgauss, °C
        gyro = np.deg2rad(np.column_stack([col[c] for c in GYRO]))
        acc = acc_raw * G0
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
    df.attrs["format"] = FORMAT
    return df

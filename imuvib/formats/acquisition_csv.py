"""(c) The acquisition script's CSV (:mod:`imuvib.acquire`): raw ADIS16405 burst counts with bridge timestamps.

The first line is :data:`LOG_MAGIC`; ``# meta:`` holds the acquisition settings as JSON; the header row names
:data:`LOG_COLUMNS`. The writer lives with the hardware (:mod:`imuvib.acquire`); the format's facts and the
reader live here, with the other log readers.
"""

from __future__ import annotations

import io as _io
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..datasheet import BURST_WORDS, GYRO_LSB, counts_to_si
from ..schema import LogFormatError, validate_log

__all__ = ["FORMAT", "LOG_MAGIC", "LOG_VERSION", "LOG_COLUMNS", "sniff", "read", "read_acquisition_csv"]

FORMAT = "adis16405-acquisition-csv"
#: First line of an acquisition log written by :mod:`imuvib.acquire`.
LOG_MAGIC = "# imuvib-adis16405-log"
LOG_VERSION = 1
#: Data columns of an acquisition log (raw counts use the datasheet register names).
LOG_COLUMNS = ("seq", "drdy", "t_us", "t_dev_us", "t_host_s") + BURST_WORDS + ("nd", "ea", "flags")


def sniff(path: Path, head: bytes) -> bool:
    """Whether the file starts with :data:`LOG_MAGIC`."""
    return head.startswith(LOG_MAGIC.encode())


def _fail(path, line, msg):
    raise LogFormatError(f"{path}, line {line}: {msg}")


def read_acquisition_csv(path, *, keep_stale: bool = False, mounting=None):
    """Read a log written by ``python -m imuvib.acquire`` into an imuvib log.

    Parameters
    ----------
    path : str or Path
        CSV file whose first line starts with ``# imuvib-adis16405-log``.
    keep_stale : bool
        Keep samples whose ND flag was clear (a repeated, stale read). Dropped by default.
    mounting : (3, 3) array_like, optional
        Sensor-to-body rotation, ``v_body = mounting @ v_sensor``; default the identity (:data:`imuvib.datasheet.MOUNTING`).

    Returns
    -------
    pandas.DataFrame
        Index ``t`` [s]: device (bridge) data-ready timestamps, unwrapped, 0 at the first sample, strictly
        increasing. Columns ``gyro_x gyro_y gyro_z`` [rad/s], ``acc_x acc_y acc_z`` [m/s²],
        ``mag_x mag_y mag_z`` [µT], ``temp`` [°C]. ``attrs``: ``fs`` (measured: least-squares slope of
        timestamps against the data-ready counter), ``fs_nominal`` (from SMPL_PRD), ``sensor`` = "ADIS16405",
        ``source``, ``description``, counts ``n_samples``, ``n_lost`` (sequence gaps), ``n_missed_drdy``,
        ``n_stale``, ``n_error_flag``, ``meta`` (the acquisition settings), and ``gaps`` (intervals where samples
        are missing, from :func:`imuvib.schema.validate_log`, which also warns about them).

    Raises
    ------
    imuvib.schema.LogFormatError
        A ``ValueError`` naming the file and line, for a missing header, a malformed row or a log without samples.
        A truncated last line (the writer was killed mid-line) is dropped with a warning instead.
    """
    path = Path(path)
    meta, columns, header_line, body = _read_header(path)
    first = header_line + 1  # line number of the first data row
    body = _drop_truncated_line(path, body, first)
    values = _parse_rows(path, body, columns, first)
    col = {c: values[:, i] for i, c in enumerate(LOG_COLUMNS)}
    t_us = col["t_dev_us"]
    nonincr = np.flatnonzero(np.diff(t_us) <= 0)
    if nonincr.size:
        k = nonincr[0] + 1
        _fail(path, first + k, f"device time t_dev_us {t_us[k]:.0f} does not increase (previous {t_us[k - 1]:.0f})")
    counts = _sequence_counts(col)
    keep = np.ones(len(t_us), bool) if keep_stale else col["nd"].astype(bool)
    si = counts_to_si(np.column_stack([col[w] for w in BURST_WORDS])[keep],
                      gyro_lsb=float(meta.get("gyro_lsb", GYRO_LSB)), mounting=mounting)
    names = [f"{s}_{a}" for s in ("gyro", "acc", "mag") for a in "xyz"] + ["temp"]
    t = (t_us[keep] - (t_us[0] if len(t_us) else 0.0)) * 1e-6
    df = pd.DataFrame({k: si[k] for k in names}, index=pd.Index(t, name="t"))
    fs_nom = float(meta["fs_nominal"]) if meta.get("fs_nominal") is not None else float("nan")
    fs = counts.pop("fs")
    df.attrs.update({
        "fs": fs if np.isfinite(fs) else fs_nom,
        "fs_nominal": fs_nom,
        "sensor": "ADIS16405",
        "source": str(path),
        "description": (f"ADIS16405 serial acquisition ({meta.get('port', '?')}, started "
                        f"{meta.get('start_utc', '?')}, SMPL_PRD {meta.get('smpl_prd', '?')}, "
                        f"SENS_AVG {meta.get('sens_avg', '?')})"),
        "n_samples": int(len(df)),
        **counts,
        "mounting": (np.eye(3) if mounting is None else np.asarray(mounting, float)).tolist(),
        "meta": meta,
    })
    lines_of_rows = first + np.flatnonzero(keep)
    return validate_log(df, where=str(path), line_of=lambda i: f"line {lines_of_rows[i]}")


def _read_header(path: Path) -> tuple[dict, list[str], int, bytes]:
    """``(meta, column names, line number of the header row, the bytes after it)``."""
    meta, columns, header_line = {}, None, 0
    with open(path, "rb") as fh:
        while True:  # comment lines, then the header row
            raw = fh.readline()
            if not raw:
                break
            header_line += 1
            line = raw.decode("utf-8", errors="replace")
            if header_line == 1 and not line.startswith(LOG_MAGIC):
                _fail(path, 1, f"not an imuvib ADIS16405 acquisition log (first line must start with {LOG_MAGIC!r})")
            if not line.endswith("\n"):
                break
            if line.startswith("# meta:"):
                try:
                    meta = json.loads(line[len("# meta:"):])
                except json.JSONDecodeError as exc:
                    _fail(path, header_line, f"bad meta JSON: {exc}")
            elif not line.startswith("#"):
                columns = line.strip().split(",")
                break
        if header_line == 0:
            _fail(path, 1, "empty file")
        if columns is None:
            _fail(path, header_line, "header row missing (file truncated?)")
        body = fh.read()
    missing = [c for c in LOG_COLUMNS if c not in columns]
    if missing:
        _fail(path, header_line, f"header lacks columns {missing}")
    return meta, columns, header_line, body


def _drop_truncated_line(path: Path, body: bytes, first: int) -> bytes:
    """``body`` without a last line that has no newline (the writer was interrupted mid-line), with a warning."""
    cut = body.rfind(b"\n") + 1
    if cut < len(body):
        lineno = first + body.count(b"\n", 0, cut)
        warnings.warn(f"{path}, line {lineno}: dropped a truncated last line "
                      "(acquisition interrupted mid-write)", RuntimeWarning, stacklevel=3)
        body = body[:cut]
    return body


def _parse_rows(path: Path, body: bytes, columns: list[str], first: int) -> np.ndarray:
    """The data rows as floats in :data:`LOG_COLUMNS` order; an error naming the line for a malformed row."""
    if not body:
        return np.empty((0, len(LOG_COLUMNS)))

    def line_text(k):
        return body.split(b"\n")[k][:80].decode("utf-8", errors="replace")

    ncol = len(columns)
    try:
        df = pd.read_csv(_io.BytesIO(body), header=None, names=columns, dtype="float64",
                         skip_blank_lines=False, engine="c")
    except pd.errors.ParserError as exc:  # too many fields: "... Expected 20 fields in line 7, saw 21"
        m = re.search(r"line (\d+), saw (\d+)", str(exc))
        if not m:
            _fail(path, first, f"cannot parse rows: {exc}")
        k = int(m.group(1)) - 1
        _fail(path, first + k, f"expected {ncol} comma-separated fields, got {m.group(2)}: {line_text(k)!r}")
    except ValueError as exc:  # non-numeric field: find the line
        for k, row in enumerate(body.split(b"\n")):
            try:
                [float(x) for x in row.split(b",")]
            except ValueError:
                _fail(path, first + k, f"non-numeric field in {line_text(k)!r}")
        _fail(path, first, f"cannot parse rows: {exc}")
    values = df[list(LOG_COLUMNS)].to_numpy()
    nan_rows = np.flatnonzero(np.isnan(values).any(axis=1))
    if nan_rows.size:
        k = int(nan_rows[0])
        got = line_text(k)
        n = len(got.split(",")) if got else 0
        what = f"expected {ncol} comma-separated fields, got {n}" if n != ncol else "empty field"
        _fail(path, first + k, f"{what}: {got!r}")
    return values


def _sequence_counts(col: dict) -> dict:
    """Lost frames, missed data-ready edges, stale and flagged samples, and the rate fitted to the counters."""
    seq = col["seq"].astype(np.int64)
    drdy = col["drdy"].astype(np.int64)
    dseq = np.diff(seq) % (1 << 32)
    ddr = np.diff(drdy) % (1 << 32)
    ok = (dseq > 0) & (dseq < (1 << 31))
    # START resets seq and drdy to 0, so the first row's values count what was lost before it
    n_lost = int((dseq[ok] - 1).sum()) + (int(seq[0]) if len(seq) else 0)
    n_missed = int(np.clip(ddr[ok] - dseq[ok], 0, None).sum()) + (int(drdy[0] - seq[0]) if len(seq) else 0)
    return {"fs": _fit_rate(drdy, col["t_dev_us"] * 1e-6, ok), "n_lost": n_lost, "n_missed_drdy": n_missed,
            "n_stale": int((~col["nd"].astype(bool)).sum()), "n_error_flag": int(col["ea"].astype(bool).sum())}


def _fit_rate(drdy, t, ok) -> float:
    """Sample rate [Hz] = 1 / slope of t [s] against the data-ready counter (pooled over restart segments)."""
    if len(t) < 2:
        return float("nan")
    cuts = np.flatnonzero(~ok) + 1
    sxx = sxy = 0.0
    for x, y in zip(np.split(drdy, cuts), np.split(t, cuts)):
        if len(x) < 2:
            continue
        x = np.cumsum(np.concatenate([[0], np.diff(x) % (1 << 32)])).astype(float)
        xc, yc = x - x.mean(), y - y.mean()
        sxx += float(xc @ xc)
        sxy += float(xc @ yc)
    return sxx / sxy if sxy > 0 else float("nan")


def read(path: Path, **options) -> pd.DataFrame:
    """:func:`read_acquisition_csv`, with ``attrs['format']`` set."""
    df = read_acquisition_csv(path, **options)
    df.attrs["format"] = FORMAT
    return df

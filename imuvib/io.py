"""Reading and writing logs: one entry point for every file format.

A **log** is a :class:`pandas.DataFrame` indexed by time ``t`` [s], with ``gyro_x gyro_y gyro_z`` [rad/s] and
``acc_x acc_y acc_z`` [m/s²] in the body frame (x forward, y right, z down) and the optional columns of
:data:`imuvib.conventions.UNITS`; ``attrs`` hold at least ``fs`` [Hz], ``sensor``, ``source``, ``description``
and ``format``. The representation and its checks are in :mod:`imuvib.schema`.

File formats read by :func:`load_log` (one module each in :mod:`imuvib.formats`, recognised from the content):

(a) **the project's CSV** (written by :func:`save_log`), :mod:`imuvib.formats.project_csv`;
(b) **a CSV written by the ADIS16405 evaluation software**, :mod:`imuvib.formats.adis_eval_csv` (no time column:
    pass ``fs=`` or ``duration=``);
(c) **the acquisition script's CSV**, :mod:`imuvib.formats.acquisition_csv`;
(d) **the project's Parquet log** (written by :func:`save_log` for a ``.parquet`` path, and by the acquisition
    script with ``--format parquet``), :mod:`imuvib.formats.parquet`, readable in row groups.

Malformed input raises :class:`LogFormatError`, naming the file and the line or column. Rows are never dropped
silently; gaps in time (a step over 1.5 sample periods) are listed in ``attrs["gaps"]`` and reported by a warning.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import pandas as pd

from . import formats
from .conventions import ACC, COLUMNS, GYRO, MAG, NULLABLE, REF, REQUIRED, UNITS
from .formats.project_csv import MAGIC
from .schema import GAP_FACTOR, LogFormatError, find_gaps, make_log, validate_log

__all__ = ["load_log", "save_log", "LogFormatError", "validate_log", "find_gaps", "make_log",
           "GYRO", "ACC", "MAG", "REF", "REQUIRED", "UNITS", "COLUMNS", "NULLABLE", "MAGIC", "GAP_FACTOR"]


def save_log(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as the project's CSV, or as Parquet when ``path`` ends in ``.parquet``; return the path.

    CSV values are written in their shortest exact representation and Parquet stores the doubles themselves, so
    ``load_log(save_log(df, p))`` gives back the same values and attrs either way (Parquet keeps the attrs in the
    file's metadata). The output is deterministic (same frame → same bytes).

    Parameters
    ----------
    df : pandas.DataFrame
        A log (see :mod:`imuvib.schema`).
    path : str or Path
        The file to write (replaced atomically).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    LogFormatError
        If ``df`` is not a valid log.
    """
    if Path(path).suffix.lower() == ".parquet":
        return formats.parquet.write(df, path)
    return formats.project_csv.write(df, path)


def load_log(path, **options) -> pd.DataFrame:
    """Read a log file in any format of :mod:`imuvib.formats`, recognised from the file's content.

    Parameters
    ----------
    path : str or Path
        The file.
    **options
        Passed to the format's reader: e.g. ``fs`` [Hz] and ``duration`` [s] for files without a time column (the
        evaluation software's CSV; for the project's CSV ``fs``, if given, must agree with the file), ``keep_stale``
        and ``mounting`` for acquisition logs. An option the file's reader does not take raises TypeError.

    Returns
    -------
    pandas.DataFrame
        The log; ``attrs['format']`` names the format read.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    LogFormatError
        Naming the file and the line or column at fault, or saying that no format recognises the file.
    TypeError
        For an option the format's reader does not take.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such log file")
    with open(path, "rb") as fh:
        head = fh.read(formats.HEAD_BYTES)
    if not head.strip():
        raise LogFormatError(f"{path}: empty file")
    reader = formats.reader_for(path, head)
    if reader is None:
        known = ", ".join(m.FORMAT for m in formats.READERS)
        raise LogFormatError(f"{path}: not a recognised log: no format recognises its content (known: {known}); "
                             "a CSV of the ADIS16405 evaluation software needs a header naming the registers "
                             "(XGYRO, XACCL, ...)")
    options = {k: v for k, v in options.items() if v is not None}
    accepted = inspect.signature(reader.read).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in accepted.values()):
        unknown = [k for k in options if k not in accepted]
        if unknown:
            raise TypeError(f"load_log: option(s) {', '.join(unknown)} do not apply to {reader.FORMAT} files "
                            f"({path})")
    return reader.read(path, **options)

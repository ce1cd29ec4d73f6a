"""Reading the numeric rows of a CSV log fast, with an error naming the line when a row is off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..schema import LogFormatError

__all__ = ["read_numeric", "is_numeric_row"]


def read_numeric(path: Path, header_line: int, columns: list[str]) -> np.ndarray:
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
    with open(path, newline="", errors="replace") as fh:       # a damaged byte: named with its line below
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


def is_numeric_row(fields: list[str]) -> bool:
    """Whether every field of a CSV row parses as a number."""
    try:
        [float(f) for f in fields]
        return True
    except ValueError:
        return False

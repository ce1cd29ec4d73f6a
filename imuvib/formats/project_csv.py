"""(a) The project's own CSV log: exact round trip of values and attrs.

::

    # imuvib-log v1
    # attrs: {"fs": 320.0, "sensor": "ADIS16405", "source": "...", "description": "..."}
    t [s],gyro_x [rad/s],gyro_y [rad/s],gyro_z [rad/s],acc_x [m/s^2],acc_y [m/s^2],...
    0.0,0.0012,...

Lines starting with ``#`` before the column names are metadata; ``# attrs:`` holds ``df.attrs`` as one JSON
object. Each column name carries its unit in brackets, which must be the documented one
(:data:`imuvib.conventions.UNITS`). Values are written with Python's shortest round-trip representation, so
:func:`read` returns exactly what :func:`write` saved.
"""

from __future__ import annotations

import io as _io
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from ..conventions import COLUMNS, UNITS
from ..schema import LogFormatError, jsonable, validate_log
from .csvrows import read_numeric

__all__ = ["FORMAT", "MAGIC", "sniff", "read", "write", "format_column", "WRITE_CHUNK"]

FORMAT = "imuvib-csv"
MAGIC = "# imuvib-log v1"


def sniff(path: Path, head: bytes) -> bool:
    """Whether the file starts with the project's magic line (any version)."""
    return head.startswith(b"# imuvib-log")


def read(path: Path, *, fs: float | None = None) -> pd.DataFrame:
    """Read the project's CSV; ``fs`` [Hz], if given, must agree with the file's."""
    path = Path(path)
    with open(path, newline="", errors="replace") as fh:
        first = fh.readline().strip()
    if first != MAGIC:
        raise LogFormatError(f"{path}, line 1: unsupported format version {first!r} (expected {MAGIC!r})")
    df = _read(path, fs)
    df.attrs.setdefault("format", FORMAT)
    return df


_NAME_UNIT = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[([^\]]*)\]\s*$")


def _read(path: Path, fs=None) -> pd.DataFrame:
    attrs: dict = {}
    with open(path, newline="", errors="replace") as fh:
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
    values = read_numeric(path, header_line, columns)
    if len(values) == 0:
        raise LogFormatError(f"{path}: no samples after the header (line {header_line})")
    df = pd.DataFrame(values[:, 1:], columns=columns[1:], index=pd.Index(values[:, 0], name="t"))
    df = df[[c for c in COLUMNS if c in df.columns]]
    df.attrs.update(attrs)
    if fs is not None and not math.isclose(float(fs), float(attrs.get("fs", fs)), rel_tol=1e-9):
        raise LogFormatError(f"{path}: fs={fs} given but the file says fs={attrs['fs']}")
    df.attrs.setdefault("source", str(path))
    return validate_log(df, where=str(path), line_of=lambda i: f"line {header_line + 1 + i}")


def write(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as the project's CSV (format (a) of this module) and return the path.

    Values are written in their shortest exact representation (Python's ``repr``), so ``load_log(save_log(df, p))``
    gives back the same values and attrs; NaN is an empty field. The output is deterministic (same frame → same
    bytes), and the same bytes as ``pandas.DataFrame.to_csv`` writes for these columns. The numbers are formatted
    by :func:`format_column` in chunks of :data:`WRITE_CHUNK` rows.
    """
    path = Path(path)
    validate_log(df.copy(), where=str(path))
    cols = [c for c in COLUMNS if c in df.columns]
    attrs = {k: v for k, v in df.attrs.items() if k != "gaps"}
    header = f"{MAGIC}\n# attrs: {json.dumps(jsonable(attrs), sort_keys=True)}\n"
    names = ["t [s]"] + [f"{c} [{UNITS[c]}]" for c in cols]
    columns = [np.asarray(df.index, float)] + [df[c].to_numpy(float) for c in cols]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.part")
    from ..progress import progress

    with open(tmp, "wb") as fh:
        fh.write(header.encode())
        fh.write((",".join(names) + "\n").encode())
        total = -(-len(df) // WRITE_CHUNK)
        for buf in progress(_formatted_chunks(columns, len(df)), total=total, desc=f"save {path.name}",
                            unit="chunk"):
            fh.write(buf)
    tmp.replace(path)
    return path


#: Rows formatted at a time by :func:`write`.
WRITE_CHUNK = 1 << 18
# In [1e-4, 1e10) Arrow's shortest round-trip formatting (double-conversion) prints the same digits as Python's
# repr, in the same positional notation, except that it leaves out the ".0" of whole numbers. Outside that range
# the two choose the exponent notation differently, so those values (a few percent of an IMU log) go through repr.
_ARROW_LO, _ARROW_HI = 1e-4, 1e10


def format_column(x: np.ndarray):
    """Python's ``repr`` of every value of ``x`` (NaN as an empty string), as a ``pyarrow.StringArray``.

    Parameters
    ----------
    x : ndarray of float64, shape (n,)
        Values.

    Returns
    -------
    pyarrow.StringArray
        ``repr(float(v))`` per value, ``""`` for NaN.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    x = np.ascontiguousarray(x, dtype=np.float64)
    s = pa.array(x).cast(pa.string())
    a = np.abs(x)
    other = ~((a >= _ARROW_LO) & (a < _ARROW_HI))  # NaN is here too
    whole = (np.floor(x) == x) & ~other
    if whole.sum() > WHOLE_VECTOR_MIN:  # many whole numbers (a counter, a rounded RPM): append ".0" in Arrow
        s = pc.if_else(pa.array(whole), pc.binary_join_element_wise(s, ".0", ""), s)
        fix = other
    else:
        fix = other | whole
    if fix.any():
        vals = x[fix].tolist()
        s = pc.replace_with_mask(s, pa.array(fix), pa.array([repr(v) if v == v else "" for v in vals],
                                                             type=pa.string()))
    return s


#: Above this many whole numbers in a chunk of a column, their ".0" is appended by Arrow rather than by repr.
WHOLE_VECTOR_MIN = 4096


def _lines(columns: list[np.ndarray]) -> memoryview:
    """The CSV lines of the given columns (one row each), as one buffer."""
    import pyarrow.compute as pc

    cells = [format_column(c) for c in columns]
    cells[-1] = pc.binary_join_element_wise(cells[-1], "\n", "")
    lines = pc.binary_join_element_wise(*cells, ",")
    offsets = np.frombuffer(lines.buffers()[1], dtype=np.int32, count=len(lines) + 1, offset=lines.offset * 4)
    data = lines.buffers()[2]
    return memoryview(data)[int(offsets[0]):int(offsets[-1])]


def _formatted_chunks(columns: list[np.ndarray], n: int):
    """:func:`_lines` of successive :data:`WRITE_CHUNK`-row chunks, in order, two at a time in threads (Arrow
    formats without the GIL), at most four chunks in flight."""
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    starts = iter(range(0, n, WRITE_CHUNK))
    with ThreadPoolExecutor(2) as ex:
        pending: deque = deque()
        for s in starts:
            pending.append(ex.submit(_lines, [c[s:s + WRITE_CHUNK] for c in columns]))
            if len(pending) >= 4:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()

"""(d) The project's Parquet log: a binary, columnar log that can be read in chunks (day-long recordings).

One float64 column per log column (``t`` first, then the columns of :data:`imuvib.conventions.COLUMNS` present),
the attrs as one JSON object under the file's key-value metadata key :data:`ATTRS_KEY` (the same JSON as the CSV's
``# attrs:`` line), the format version under :data:`VERSION_KEY`. Values are stored as IEEE doubles, so
:func:`read` returns exactly what :func:`write` saved. Files are written in row groups of :data:`ROW_GROUP_ROWS`
rows; :func:`iter_chunks` reads them one row group at a time, so a log of any length streams in bounded memory.
:class:`Appender` writes a file row group by row group and keeps it readable after every append (the acquisition
script uses it: a crash loses only the rows not yet appended).
"""

from __future__ import annotations

import io as _io
import json
import math
import os
from pathlib import Path
from typing import Iterator

import numpy as np
import pandas as pd

from ..conventions import COLUMNS, UNITS
from ..schema import LogFormatError, jsonable, validate_log

__all__ = ["FORMAT", "ATTRS_KEY", "VERSION_KEY", "ROW_GROUP_ROWS", "sniff", "read", "write", "read_attrs",
           "num_rows", "num_row_groups", "column_names", "iter_chunks", "iter_columns", "Appender"]

FORMAT = "imuvib-parquet"
#: Key-value metadata key of the attrs (JSON object).
ATTRS_KEY = b"imuvib.attrs"
#: Key-value metadata key of the format version.
VERSION_KEY = b"imuvib.version"
VERSION = b"1"
#: Rows per row group of :func:`write` (1 M rows: ~56 MB of doubles for 7 columns, the unit of streaming).
ROW_GROUP_ROWS = 1 << 20

_MAGIC = b"PAR1"


def _pq():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as e:  # pragma: no cover - pyarrow is a pinned dependency
        raise ImportError("Parquet logs need pyarrow (pip install pyarrow)") from e
    return pa, pq


def sniff(path: Path, head: bytes) -> bool:
    """Whether the file starts with Parquet's magic bytes."""
    return head.startswith(_MAGIC)


def _open(path: Path):
    pa, pq = _pq()
    try:
        return pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as e:
        raise LogFormatError(f"{path}: not a readable Parquet file ({e})") from None


def _attrs_of(path: Path, pf) -> dict:
    meta = pf.schema_arrow.metadata or {}
    if ATTRS_KEY not in meta:
        raise LogFormatError(f"{path}: a Parquet file without imuvib attrs (metadata key {ATTRS_KEY.decode()!r}); "
                             "write it with imuvib.io.save_log")
    try:
        attrs = json.loads(meta[ATTRS_KEY])
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise LogFormatError(f"{path}: attrs in the file's metadata are not valid JSON ({e})") from None
    if not isinstance(attrs, dict):
        raise LogFormatError(f"{path}: attrs in the file's metadata must be a JSON object")
    return attrs


def _check_columns(path: Path, pf) -> list[str]:
    names = list(pf.schema_arrow.names)
    if not names or names[0] != "t":
        raise LogFormatError(f"{path}: the first column must be 't' (time [s]), found {names[:1]}")
    unknown = [c for c in names[1:] if c not in UNITS]
    if unknown:
        raise LogFormatError(f"{path}: unknown column(s) {', '.join(unknown)}; allowed: {', '.join(COLUMNS)}")
    for field in pf.schema_arrow:
        if str(field.type) != "double":
            raise LogFormatError(f"{path}: column {field.name!r} has type {field.type}, expected double")
    return names


def read_attrs(path) -> dict:
    """The attrs stored in a Parquet log (without reading the data).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    dict
        The attrs.

    Raises
    ------
    imuvib.schema.LogFormatError
        If the file is not a Parquet log of this project.
    """
    path = Path(path)
    return _attrs_of(path, _open(path))


def num_rows(path) -> int:
    """Number of samples in a Parquet log (from its footer)."""
    return int(_open(Path(path)).metadata.num_rows)


def num_row_groups(path) -> int:
    """Number of row groups (chunks of :func:`iter_chunks`) in a Parquet log."""
    return int(_open(Path(path)).metadata.num_row_groups)


def column_names(path) -> list[str]:
    """The log columns of a Parquet log (``t`` excluded)."""
    path = Path(path)
    return _check_columns(path, _open(path))[1:]


def iter_chunks(path, columns=None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield the log one row group at a time.

    Parameters
    ----------
    path : str or Path
        The file.
    columns : list of str, optional
        Log columns to read (default all).

    Yields
    ------
    t : ndarray, shape (n,)
        Times [s] of the row group.
    values : ndarray, shape (n, k)
        The columns, in the order asked, in their SI units.
    """
    for t, arrays in iter_columns(path, columns):
        vals = np.empty((len(t), len(arrays)))
        for j, c in enumerate(arrays):
            vals[:, j] = c
        yield t, vals


def iter_columns(path, columns=None) -> Iterator[tuple[np.ndarray, list[np.ndarray]]]:
    """Like :func:`iter_chunks`, but each row group's columns as separate arrays (no copy: read-only views of
    Arrow's buffers).

    Parameters
    ----------
    path : str or Path
        The file.
    columns : list of str, optional
        Log columns to read (default all).

    Yields
    ------
    t : ndarray, shape (n,)
        Times [s] of the row group.
    values : list of ndarray, shape (n,) each
        The columns, in the order asked.
    """
    path = Path(path)
    pf = _open(path)
    names = _check_columns(path, pf)
    cols = names[1:] if columns is None else list(columns)
    missing = [c for c in cols if c not in names[1:]]
    if missing:
        raise LogFormatError(f"{path}: no column(s) {', '.join(missing)} (has {', '.join(names[1:])})")
    for g in range(pf.metadata.num_row_groups):
        tab = pf.read_row_group(g, columns=["t"] + cols)
        arrays = [tab.column(j).to_numpy() for j in range(len(cols) + 1)]
        yield arrays[0], arrays[1:]


def read(path: Path, *, fs: float | None = None) -> pd.DataFrame:
    """Read a Parquet log; ``fs`` [Hz], if given, must agree with the file's."""
    path = Path(path)
    pf = _open(path)
    attrs = _attrs_of(path, pf)
    names = _check_columns(path, pf)
    from ..progress import progress

    parts = []
    for g in progress(range(pf.metadata.num_row_groups), desc=f"load {path.name}", unit="row group"):
        parts.append(pf.read_row_group(g))
    pa, _ = _pq()
    tab = pa.concat_tables(parts) if parts else pf.schema_arrow.empty_table()
    data = {c: tab.column(c).to_numpy() for c in names}
    t = data.pop("t")
    df = pd.DataFrame(data, index=pd.Index(t, name="t"))
    df = df[[c for c in COLUMNS if c in df.columns]]
    df.attrs.update(attrs)
    if fs is not None and not math.isclose(float(fs), float(attrs.get("fs", fs)), rel_tol=1e-9):
        raise LogFormatError(f"{path}: fs={fs} given but the file says fs={attrs['fs']}")
    df.attrs.setdefault("source", str(path))
    df.attrs["format"] = FORMAT  # the format read (load_log's contract)
    return validate_log(df, where=str(path), line_of=lambda i: f"row {i}")


def _schema(cols: list[str], attrs: dict):
    pa, _ = _pq()
    meta = {ATTRS_KEY: json.dumps(jsonable(attrs), sort_keys=True).encode(), VERSION_KEY: VERSION}
    return pa.schema([pa.field(c, pa.float64(), nullable=True) for c in ["t"] + cols], metadata=meta)


def _table(df: pd.DataFrame, cols: list[str], schema):
    pa, _ = _pq()
    arrays = [pa.array(np.asarray(df.index, dtype=float))] + [pa.array(df[c].to_numpy(float)) for c in cols]
    return pa.Table.from_arrays(arrays, schema=schema)


def _file_attrs(df: pd.DataFrame) -> dict:
    return {k: v for k, v in df.attrs.items() if k != "gaps"}


def write(df: pd.DataFrame, path, *, row_group_rows: int = ROW_GROUP_ROWS) -> Path:
    """Write ``df`` as a Parquet log and return the path (replaced atomically).

    Parameters
    ----------
    df : pandas.DataFrame
        A log (see :mod:`imuvib.schema`).
    path : str or Path
        The file to write.
    row_group_rows : int
        Rows per row group (the unit of :func:`iter_chunks`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    imuvib.schema.LogFormatError
        If ``df`` is not a valid log.
    """
    _, pq = _pq()
    path = Path(path)
    validate_log(df.copy(), where=str(path))
    cols = [c for c in COLUMNS if c in df.columns]
    schema = _schema(cols, _file_attrs(df))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.part")
    pq.write_table(_table(df, cols, schema), tmp, row_group_size=int(row_group_rows), compression="none",
                   write_statistics=False)
    tmp.replace(path)
    return path


# --------------------------------------------------------------------------------------------- appending


class Appender:
    """Write a Parquet log row group by row group; the file is a valid log after every :meth:`append`.

    Each append writes the new row group and then a new footer covering every row group so far, in one write
    call at the end of the data (the previous footer is overwritten only by the new, longer content), so a process
    that dies between appends leaves a complete file. :meth:`close` rewrites the footer once more with the final
    attrs.

    Parameters
    ----------
    path : str or Path
        The file (created or replaced).
    columns : list of str
        Log columns after ``t`` (names of :data:`imuvib.conventions.COLUMNS`).
    attrs : dict
        The attrs to store (may be replaced at :meth:`close`).
    """

    def __init__(self, path, columns, attrs: dict):
        pa, pq = _pq()
        self.path = Path(path)
        self.columns = [c for c in COLUMNS if c in columns]
        unknown = [c for c in columns if c not in UNITS]
        if unknown:
            raise ValueError(f"unknown column(s) {unknown}; allowed: {', '.join(COLUMNS)}")
        self._schema = _schema(self.columns, dict(attrs))
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        self._end = 0  # end of the data (row groups) in the file
        self._groups: list[bytes] = []  # serialized RowGroup structs (offsets already in file positions)
        self.rows = 0
        self._write_at(0, _MAGIC + self._footer())
        self._end = len(_MAGIC)

    def append(self, t, values, attrs: dict | None = None) -> None:
        """Append one row group: times ``t`` [s], shape (n,), and ``values``, shape (n, k), in column order;
        ``attrs``, if given, replace the stored ones from this footer on."""
        t = np.asarray(t, dtype=float)
        values = np.asarray(values, dtype=float).reshape(len(t), len(self.columns))
        if len(t) == 0:
            return
        pa, pq = _pq()
        arrays = [pa.array(t)] + [pa.array(np.ascontiguousarray(values[:, j])) for j in range(len(self.columns))]
        tab = pa.Table.from_arrays(arrays, schema=self._schema)
        buf = _io.BytesIO()
        with pq.ParquetWriter(buf, self._schema, compression="none", write_statistics=False,
                              write_page_index=False) as w:
            w.write_table(tab)
        raw = buf.getvalue()
        flen = int.from_bytes(raw[-8:-4], "little")
        body = raw[len(_MAGIC):len(raw) - 8 - flen]
        fmd = _thrift_read(raw[len(raw) - 8 - flen:len(raw) - 8])
        shift = self._end - len(_MAGIC)
        for rg in fmd[4][1][1]:
            _shift_row_group(rg, shift)
            self._groups.append(rg)
        self.rows += len(t)
        if attrs is not None:
            self._schema = _schema(self.columns, dict(attrs))
        self._write_at(self._end, body + self._footer())
        self._end += len(body)

    def close(self, attrs: dict | None = None) -> Path:
        """Write the final footer (with ``attrs`` if given) and close the file; return its path."""
        if self._fd is None:
            return self.path
        if attrs is not None:
            self._schema = _schema(self.columns, dict(attrs))
        self._write_at(self._end, self._footer())
        os.fsync(self._fd)
        os.close(self._fd)
        self._fd = None
        return self.path

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _write_at(self, pos: int, data: bytes) -> None:
        os.pwrite(self._fd, data, pos)
        os.ftruncate(self._fd, pos + len(data))

    def _footer(self) -> bytes:
        """Footer (FileMetaData + length + magic) for the row groups so far: an empty file's metadata from pyarrow
        with our row groups and row count put in."""
        _, pq = _pq()
        buf = _io.BytesIO()
        pq.ParquetWriter(buf, self._schema, compression="none").close()
        raw = buf.getvalue()
        flen = int.from_bytes(raw[-8:-4], "little")
        fmd = _thrift_read(raw[len(raw) - 8 - flen:len(raw) - 8])
        fmd[3] = (_I64, self.rows)
        fmd[4] = (_LIST, (_STRUCT, self._groups))
        enc = _thrift_write(fmd)
        return enc + len(enc).to_bytes(4, "little") + _MAGIC


# --------------------------------------------------------------------------------------------- thrift (compact)
# The Parquet footer is a Thrift compact-protocol struct. Appending a row group written by pyarrow into an existing
# file needs its file offsets moved, which pyarrow does not expose; this schema-free codec reads a struct into
# {field id: (type, value)} and writes it back unchanged except for the fields we set.

_BOOL_T, _BOOL_F, _BYTE, _I16, _I32, _I64, _DOUBLE, _BINARY, _LIST, _SET, _MAP, _STRUCT = range(1, 13)


def _varint(b: bytes, p: int) -> tuple[int, int]:
    shift = v = 0
    while True:
        c = b[p]
        p += 1
        v |= (c & 0x7F) << shift
        if not c & 0x80:
            return v, p
        shift += 7


def _unzig(v: int) -> int:
    return (v >> 1) ^ -(v & 1)


def _read_value(b: bytes, p: int, t: int):
    if t in (_BOOL_T, _BOOL_F):  # inside a struct the type carries the value; in a list, one byte
        return t == _BOOL_T, p
    if t == _BYTE:
        return b[p], p + 1
    if t in (_I16, _I32, _I64):
        v, p = _varint(b, p)
        return _unzig(v), p
    if t == _DOUBLE:
        return b[p:p + 8], p + 8
    if t == _BINARY:
        n, p = _varint(b, p)
        return b[p:p + n], p + n
    if t in (_LIST, _SET):
        h = b[p]
        p += 1
        n, et = h >> 4, h & 0x0F
        if n == 15:
            n, p = _varint(b, p)
        items = []
        for _ in range(n):
            if et in (_BOOL_T, _BOOL_F):
                items.append(b[p] == 1)
                p += 1
            else:
                v, p = _read_value(b, p, et)
                items.append(v)
        return (et, items), p
    if t == _MAP:
        n, p = _varint(b, p)
        if n == 0:
            return (0, 0, []), p
        kt, vt = b[p] >> 4, b[p] & 0x0F
        p += 1
        items = []
        for _ in range(n):
            k, p = _read_value(b, p, kt)
            v, p = _read_value(b, p, vt)
            items.append((k, v))
        return (kt, vt, items), p
    if t == _STRUCT:
        return _read_struct(b, p)
    raise ValueError(f"thrift type {t}")


def _read_struct(b: bytes, p: int):
    fields: dict = {}
    last = 0
    while True:
        h = b[p]
        p += 1
        if h == 0:
            return fields, p
        delta, t = h >> 4, h & 0x0F
        if delta:
            fid = last + delta
        else:
            v, p = _varint(b, p)
            fid = _unzig(v)
        v, p = _read_value(b, p, t)
        fields[fid] = (t, v)
        last = fid


def _thrift_read(b: bytes) -> dict:
    return _read_struct(b, 0)[0]


def _enc_varint(v: int) -> bytes:
    out = bytearray()
    while True:
        c = v & 0x7F
        v >>= 7
        if v:
            out.append(c | 0x80)
        else:
            out.append(c)
            return bytes(out)


def _zig(v: int) -> int:
    return (v << 1) ^ (v >> 63)


def _write_value(t: int, v) -> bytes:
    if t in (_BOOL_T, _BOOL_F):
        return b""
    if t == _BYTE:
        return bytes([v])
    if t in (_I16, _I32, _I64):
        return _enc_varint(_zig(v))
    if t == _DOUBLE:
        return bytes(v)
    if t == _BINARY:
        return _enc_varint(len(v)) + bytes(v)
    if t in (_LIST, _SET):
        et, items = v
        n = len(items)
        out = bytearray([(n << 4) | et] if n < 15 else [0xF0 | et])
        if n >= 15:
            out += _enc_varint(n)
        for it in items:
            if et in (_BOOL_T, _BOOL_F):
                out.append(1 if it else 2)
            else:
                out += _write_value(et, it)
        return bytes(out)
    if t == _MAP:
        kt, vt, items = v
        if not items:
            return b"\x00"
        out = bytearray(_enc_varint(len(items)))
        out.append((kt << 4) | vt)
        for k, val in items:
            out += _write_value(kt, k) + _write_value(vt, val)
        return bytes(out)
    if t == _STRUCT:
        return _thrift_write(v)
    raise ValueError(f"thrift type {t}")


def _thrift_write(fields: dict) -> bytes:
    out = bytearray()
    last = 0
    for fid in sorted(fields):
        t, v = fields[fid]
        if t in (_BOOL_T, _BOOL_F):
            t = _BOOL_T if v else _BOOL_F
        delta = fid - last
        if 0 < delta <= 15:
            out.append((delta << 4) | t)
        else:
            out.append(t)
            out += _enc_varint(_zig(fid))
        out += _write_value(t, v)
        last = fid
    out.append(0)
    return bytes(out)


def _shift_row_group(rg: dict, shift: int) -> None:
    """Move a RowGroup struct's file offsets by ``shift`` bytes (RowGroup.file_offset = 5; ColumnChunk.file_offset
    = 2, its ColumnMetaData (3): data_page_offset = 9, index_page_offset = 10, dictionary_page_offset = 11)."""
    if 5 in rg:
        rg[5] = (rg[5][0], rg[5][1] + shift)
    for cc in rg[1][1][1]:
        if 2 in cc:
            cc[2] = (cc[2][0], cc[2][1] + shift)
        md = cc[3][1]
        for k in (9, 10, 11):
            if k in md:
                md[k] = (md[k][0], md[k][1] + shift)

"""The record index of an ArduPilot DataFlash log, with resynchronisation after damage (no pymavlink).

A DataFlash log is a sequence of records ``A3 95 <type> <body>``; the ``FMT`` records (type 0x80, 89 bytes: type,
length, name, struct format, column names) give each type's length. :func:`index` walks the records in order
(a compiled loop): a record is taken when its head is ``A3 95``, its type has a valid ``FMT`` and the record after
it starts a valid head too. Where that fails (a damaged byte in a head, a type byte, an ``FMT``), the walk skips
to the next place where two valid records follow each other and counts the bytes skipped and the
resynchronisation; a record before the damage whose length ends at or before that place is kept. An ``FMT`` whose
format characters do not add up to its length is not taken (the records of that type are then skipped).

``pymavlink``'s ``DFReader`` stops indexing at the first record of an unknown type and prints "bad header" lines
to the console from compiled code; this index does neither.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numba
import numpy as np

__all__ = ["Format", "Index", "index", "FMT_TYPE", "FMT_LEN", "CHARS"]

FMT_TYPE = 0x80
FMT_LEN = 89
#: Format character -> (numpy dtype, multiplier applied on decoding or None); ArduPilot's ``LogStructure.h`` list
#: (the same as pymavlink's ``FORMAT_TO_STRUCT``). ``a`` is int16[32].
CHARS = {"a": (("<i2", (32,)), None), "b": ("i1", None), "B": ("u1", None), "g": ("<f2", None), "h": ("<i2", None),
         "H": ("<u2", None), "i": ("<i4", None), "I": ("<u4", None), "f": ("<f4", None), "n": ("S4", None),
         "N": ("S16", None), "Z": ("S64", None), "c": ("<i2", 0.01), "C": ("<u2", 0.01), "e": ("<i4", 0.01),
         "E": ("<u4", 0.01), "L": ("<i4", 1e-7), "d": ("<f8", None), "M": ("u1", None), "q": ("<i8", None),
         "Q": ("<u8", None)}
_SIZE = np.zeros(256, np.int64)
for _c, (_dt, _) in CHARS.items():
    _SIZE[ord(_c)] = np.dtype([("v",) + ((_dt,) if isinstance(_dt, str) else _dt)]).itemsize


@dataclasses.dataclass(frozen=True)
class Format:
    """One record type: ``type`` id, ``name``, ``len`` (bytes, head included), ``format`` characters, ``columns``,
    ``msg_mults`` (per column: multiplier or None)."""

    type: int
    name: str
    len: int
    format: str
    columns: list
    msg_mults: list


@dataclasses.dataclass
class Index:
    """The records found: ``formats`` {type: Format}, ``offsets`` {type: int64 array of record starts},
    ``bytes_skipped``, ``resyncs``, ``bad_fmt`` (FMT records not taken) and ``tail`` (bytes of a partial last
    record)."""

    formats: dict
    offsets: dict
    bytes_skipped: int
    resyncs: int
    bad_fmt: int
    tail: int


@numba.njit(cache=True, nogil=True)
def _valid_fmt(d, p, size):  # pragma: no cover - compiled
    """Whether the FMT record at ``p`` is self-consistent: its format characters add up to its length."""
    length = d[p + 4]
    if length < 3 or d[p + 3] == 0x80 and length != 89:
        return False
    total = 0
    for k in range(16):
        c = d[p + 9 + k]
        if c == 0:
            break
        s = size[c]
        if s == 0:
            return False
        total += s
    if total != length - 3:
        return False
    for k in range(4):                   # the name: printable ASCII, NUL-padded
        c = d[p + 5 + k]
        if c != 0 and (c < 32 or c > 126):
            return False
    return d[p + 5] != 0


@numba.njit(cache=True, nogil=True)
def _head_ok(d, p, n, lengths):  # pragma: no cover - compiled
    return p + 3 <= n and d[p] == 0xA3 and d[p + 1] == 0x95 and lengths[d[p + 2]] > 0 and p + lengths[d[p + 2]] <= n


@numba.njit(cache=True, nogil=True)
def _next_ok(d, e, n, lengths):  # pragma: no cover - compiled
    """Whether a valid head (or the end of the file, or a record cut by it) follows at ``e``."""
    return e + 3 > n or (d[e] == 0xA3 and d[e + 1] == 0x95 and lengths[d[e + 2]] > 0)


@numba.njit(cache=True, nogil=True)
def _walk(d, size):  # pragma: no cover - compiled
    n = d.shape[0]
    lengths = np.full(256, -1, np.int64)
    lengths[0x80] = 89
    starts = np.empty(n // 3 + 1, np.int64)
    m = 0
    pos = 0
    skipped = 0
    resyncs = 0
    bad_fmt = 0
    while pos + 3 <= n:
        ok = _head_ok(d, pos, n, lengths)
        if ok and d[pos + 2] == 0x80 and not _valid_fmt(d, pos, size):
            ok = False
            bad_fmt += 1
        if ok:
            end = pos + lengths[d[pos + 2]]
            before = -2
            if d[pos + 2] == 0x80:          # an FMT defines its type before the next record (often of that type)
                before = lengths[d[pos + 3]]
                lengths[d[pos + 3]] = d[pos + 4]
            if _next_ok(d, end, n, lengths):
                starts[m] = pos
                m += 1
                pos = end
                continue
            if before != -2:
                lengths[d[pos + 3]] = before
        # resynchronise: the next place where a valid record is followed by a valid record (or the end)
        q = pos + 1
        found = -1
        while q + 3 <= n:
            if _head_ok(d, q, n, lengths):
                e = q + lengths[d[q + 2]]
                if d[q + 2] == 0x80 and _valid_fmt(d, q, size):
                    before = lengths[d[q + 3]]
                    lengths[d[q + 3]] = d[q + 4]
                    good = _next_ok(d, e, n, lengths)
                    lengths[d[q + 3]] = before
                else:
                    good = _next_ok(d, e, n, lengths)
                if good:
                    found = q
                    break
            q += 1
        if found < 0:
            break
        if ok and found >= pos + lengths[d[pos + 2]]:   # the record before the damage fits before it: keep it
            if d[pos + 2] == 0x80:
                lengths[d[pos + 3]] = d[pos + 4]
            starts[m] = pos
            m += 1
            skipped += found - (pos + lengths[d[pos + 2]])
        else:
            skipped += found - pos
        resyncs += 1
        pos = found
    tail = n - pos if pos < n else 0
    return starts[:m], skipped, resyncs, bad_fmt, tail


def _text(b: bytes) -> str:
    return b.split(b"\x00", 1)[0].decode("ascii", "replace")


def index(data: np.ndarray) -> Index:
    """Index the records of a DataFlash log held in ``data`` (uint8 array of the whole file).

    Returns
    -------
    Index
        For every type with a valid ``FMT``, its format and the offsets of its records, in file order; what was
        skipped. A type defined twice keeps its last definition.
    """
    d = np.ascontiguousarray(data, dtype=np.uint8)
    starts, skipped, resyncs, bad_fmt, tail = _walk(d, _SIZE)
    types = d[starts + 2] if len(starts) else np.zeros(0, np.uint8)
    formats = {}
    for p in starts[types == FMT_TYPE]:
        raw = bytes(d[p + 3:p + FMT_LEN])
        ftype, length = raw[0], raw[1]
        fmt = _text(raw[6:22])
        cols = _text(raw[22:86])
        columns = cols.split(",") if cols else []
        name = _text(raw[2:6])
        if len(columns) != len(fmt) or ftype in formats or not all(c.isidentifier() for c in columns) \
                or not name.isalnum():
            bad_fmt += ftype not in formats     # a damaged definition (the first valid one of a type is kept)
            continue
        formats[ftype] = Format(int(ftype), name, int(length), fmt, columns,
                                [CHARS[c][1] for c in fmt])
    offsets = {}
    if len(starts):
        order = np.argsort(types, kind="stable")
        st, ty = starts[order], types[order]
        cut = np.flatnonzero(np.diff(ty.astype(np.int64))) + 1
        for block, tblock in zip(np.split(st, cut), np.split(ty, cut)):
            offsets[int(tblock[0])] = block
    return Index(formats, offsets, int(skipped), int(resyncs), int(bad_fmt), int(tail))


def read_index(path: Path) -> tuple[np.ndarray, Index]:
    """The file's bytes (a read-only memory map) and its :func:`index`."""
    data = np.memmap(path, dtype=np.uint8, mode="r") if Path(path).stat().st_size else np.zeros(0, np.uint8)
    return data, index(data)

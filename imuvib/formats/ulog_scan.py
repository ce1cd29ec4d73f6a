"""The message boundaries of a PX4 ULog, checked, and resynchronised after damage (before :mod:`pyulog` parses).

A ULog is a 16-byte header, then messages ``<size: uint16> <type: uint8> <payload: size bytes>`` (docs.px4.io,
"ULog File Format"). ``pyulog`` finds its way after a damaged message header only at the next *sync* message,
which many loggers never write: without one, a single flipped size byte loses the rest of the file. :func:`scan`
walks the messages and takes one when its type is a ULog type, the message after it starts a valid header too,
and, for a data message (``D``), its topic is subscribed (an ``A`` message) and its size is the one the topic's
format (its ``F`` message) gives. Where that fails it skips to the next place where two valid messages follow one
another, counting the bytes skipped and the resynchronisation. :func:`cleaned` gives the valid messages alone, as
a ULog that ``pyulog`` reads without losing its way.
"""

from __future__ import annotations

import dataclasses
import struct

import numba
import numpy as np

__all__ = ["Scan", "scan", "cleaned"]

#: The message types of the ULog format (B flag bits, F format, I/M info, P/Q parameters, A/R subscribe/remove,
#: D data, L/C logging, S sync, O dropout).
TYPES = frozenset(b"BFIMPQARDLCSO")
_PRIM = {"int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4, "int64_t": 8,
         "uint64_t": 8, "float": 4, "double": 8, "bool": 1, "char": 1}
_HEAD = struct.Struct("<HB")
_ID = struct.Struct("<H")
#: The largest message pyulog accepts as not corrupt.
_MAX_SIZE = 10000


@dataclasses.dataclass
class Scan:
    """What :func:`scan` found: ``spans`` ((start, end) byte ranges of the valid messages, in order),
    ``bytes_skipped``, ``resyncs`` and ``tail`` (bytes of a message cut by the end of the file)."""

    spans: list
    bytes_skipped: int
    resyncs: int
    tail: int


def _fields(text: str):
    """``(type, array length or 0, name)`` of each field of a format message's text ``name:type f;...``."""
    out = []
    for item in text.split(":", 1)[1].split(";"):
        if not item.strip():
            continue
        typ, name = item.strip().rsplit(" ", 1)
        n = 0
        if "[" in typ:
            typ, rest = typ.split("[", 1)
            n = int(rest.rstrip("]"))
        out.append((typ, n, name))
    return out


def _size(name: str, formats: dict, seen=()) -> int | None:
    """Bytes of one message of format ``name`` (None when a type is unknown)."""
    if name in _PRIM:
        return _PRIM[name]
    fields = formats.get(name)
    if fields is None or name in seen:
        return None
    total = 0
    for typ, n, _ in fields:
        s = _size(typ, formats, seen + (name,))
        if s is None:
            return None
        total += s * max(n, 1)
    return total


def _d_range(name: str, formats: dict):
    """The (smallest, largest) payload of a ``D`` message of topic ``name`` (msg_id included): trailing
    ``_padding`` fields may be left out by the logger."""
    full = _size(name, formats)
    if full is None:
        return None
    pad = 0
    for typ, n, fname in reversed(formats[name]):
        if not fname.startswith("_padding"):
            break
        pad += (_size(typ, formats) or 0) * max(n, 1)
    return 2 + full - pad, 2 + full


@numba.njit(cache=True, nogil=True)
def _chain(d, types):  # pragma: no cover - compiled
    """Walk the headers alone: (-1, tail) when every header is a plausible one, else (position of the first that
    is not, 0)."""
    n = d.shape[0]
    pos = 16
    while pos + 3 <= n:
        size = d[pos] | (d[pos + 1] << 8)
        if not types[d[pos + 2]] or size == 0 or size > _MAX_SIZE:
            return pos, 0
        if pos + 3 + size > n:
            return -1, n - pos
        pos += 3 + size
    return -1, n - pos if pos < n else 0


_TYPE_MASK = np.zeros(256, np.bool_)
_TYPE_MASK[list(TYPES)] = True


def scan(buf) -> Scan:
    """Walk the messages of a ULog held in ``buf`` (bytes or a memory map of the whole file).

    Returns
    -------
    Scan
        The spans of the messages to keep; a file with no damage has one span per message and nothing skipped.
    """
    n = len(buf)
    bad, tail = _chain(np.frombuffer(buf, np.uint8), _TYPE_MASK) if n > 16 else (-1, 0)
    if bad < 0:                         # every header in place (pyulog checks each data message's size)
        return Scan([(16, n - tail)] if n - tail > 16 else [], 0, 0, tail)
    formats: dict = {}
    sizes: dict = {}                    # msg_id -> (min, max) D payload
    spans = []
    skipped = resyncs = 0
    pos = 16

    def plausible(p):
        if p + 3 > n:
            return True                 # the end of the file (or a message cut by it)
        size, typ = _HEAD.unpack_from(buf, p)
        return typ in TYPES and 0 < size <= _MAX_SIZE

    def valid(p):
        """Whether the message at p is valid on its own (its end may be past the file's: a cut tail)."""
        size, typ = _HEAD.unpack_from(buf, p)
        if typ not in TYPES or size == 0 or size > _MAX_SIZE:
            return False
        if typ == 0x44 and p + 5 <= n and sizes:                                # D, once topics are known
            msg_id = _ID.unpack_from(buf, p + 3)[0]
            rng = sizes.get(msg_id)
            return rng is not None and (rng[0] is None or rng[0] <= size <= rng[1])
        return True

    keep_next = jump_to = -1            # a message taken although the one after it is damaged, and where next
    while pos + 3 <= n:
        size, typ = _HEAD.unpack_from(buf, pos)
        end = pos + 3 + size
        if pos == keep_next or valid(pos) and end <= n and plausible(end):
            if typ == 0x46:                                                     # F: a format
                try:
                    text = bytes(buf[pos + 3:end]).decode("ascii")
                    formats[text.split(":", 1)[0]] = _fields(text)
                except (UnicodeDecodeError, ValueError, IndexError):
                    pass
            elif typ == 0x41 and size > 3:                                      # A: a subscription
                msg_id = _ID.unpack_from(buf, pos + 4)[0]
                name = bytes(buf[pos + 6:end]).split(b"\x00", 1)[0].decode("ascii", "replace")
                sizes[msg_id] = _d_range(name, formats) or (None, None)   # (None: size not known, any taken)
            spans.append((pos, end))
            pos = jump_to if pos == keep_next else end
            continue
        if end > n and valid(pos):
            break                                                               # a message cut by the end
        q = pos + 1
        while q + 3 <= n:
            if valid(q):
                e = q + 3 + _HEAD.unpack_from(buf, q)[0]
                if e <= n and plausible(e) and (e + 3 > n or valid(e)):
                    break
            q += 1
        if valid(pos) and end <= min(q, n):   # the message before the damage ends before the next valid one
            keep_next, jump_to = pos, q
            skipped += min(q, n) - end
            resyncs += 1
            continue
        skipped += min(q, n) - pos
        resyncs += 1
        pos = q
    tail = n - pos if pos < n else 0
    return Scan(spans, skipped, resyncs, tail)


def cleaned(buf, result: Scan) -> bytes:
    """The file's header and its valid messages (``result.spans``) alone, as one ULog."""
    parts = [bytes(buf[:16])]
    # join the spans that follow one another into one copy each
    start, stop = None, None
    for a, b in result.spans:
        if start is None:
            start, stop = a, b
        elif a == stop:
            stop = b
        else:
            parts.append(bytes(buf[start:stop]))
            start, stop = a, b
    if start is not None:
        parts.append(bytes(buf[start:stop]))
    return b"".join(parts)

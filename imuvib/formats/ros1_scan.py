"""A ROS 1 bag read record by record from its start, for when its index is damaged (rosbags cannot open it).

A ROS 1 bag (format 2.0, wiki.ros.org/Bags/Format/2.0) is ``#ROSBAG V2.0\\n`` then records, each
``<header_len: uint32> <header: fields> <data_len: uint32> <data>``, a field being ``<len: uint32> name=value``;
the header's ``op`` field names the record: 0x03 bag header, 0x05 chunk (``compression`` none/bz2/lz4; its data
holds connection 0x07 and message 0x02 records), 0x04 index data, 0x06 chunk info, 0x07 connection (topic, and
``type`` in its data). ``rosbags`` needs the index at the end of the file (chunk infos, connections): damaged,
the whole bag is unreadable. :func:`scan` walks the records from the start instead; a record that does not parse
is skipped to the next chunk or connection record that does (a resynchronisation), and a chunk that does not
decompress, or whose records break, loses its own messages only.
"""

from __future__ import annotations

import bz2
import dataclasses
import struct

__all__ = ["Scan", "scan", "MAGIC"]

MAGIC = b"#ROSBAG V2.0\n"
_U32 = struct.Struct("<I")
_MAX_HEADER = 1 << 20


@dataclasses.dataclass
class Scan:
    """What :func:`scan` found: ``connections`` {id: (topic, type)}, ``messages`` {id: [raw message bytes, in
    file order]}, ``bytes_skipped``, ``resyncs`` and ``chunks_lost`` (chunks that did not decompress or parse)."""

    connections: dict
    messages: dict
    bytes_skipped: int
    resyncs: int
    chunks_lost: int


def _fields(buf, q: int, stop: int) -> dict | None:
    """The ``name=value`` fields in ``buf[q:stop]`` (None when they do not parse exactly)."""
    out = {}
    while q < stop:
        if q + 4 > stop:
            return None
        flen = _U32.unpack_from(buf, q)[0]
        q += 4
        if flen == 0 or q + flen > stop:
            return None
        item = bytes(buf[q:q + flen])
        eq = item.find(b"=")
        if eq <= 0:
            return None
        out[item[:eq]] = item[eq + 1:]
        q += flen
    return out


def _record(buf, p: int, end: int, cut: bool = False):
    """``(op, header fields, data start, data end)`` of the record at ``p``, or None (``cut``: a record whose
    data the end of the file cuts is given with its data end at ``end``)."""
    if p + 4 > end:
        return None
    hlen = _U32.unpack_from(buf, p)[0]
    stop = p + 4 + hlen
    if hlen > _MAX_HEADER or stop + 4 > end:
        return None
    fields = _fields(buf, p + 4, stop)
    if fields is None or len(fields.get(b"op", b"")) != 1:
        return None
    start = stop + 4
    dend = start + _U32.unpack_from(buf, stop)[0]
    if dend > end:
        if not cut:
            return None
        dend = end
    return fields[b"op"][0], fields, start, dend


def _decompress(fields: dict, data: bytes, partial: bool = False) -> bytes:
    kind = fields.get(b"compression", b"none")
    if kind == b"none":
        return data
    if kind == b"bz2":
        return bz2.BZ2Decompressor().decompress(data) if partial else bz2.decompress(data)
    if kind == b"lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"compression {kind!r}")


def _connection(fields: dict, buf, start: int, dend: int, out: dict) -> None:
    data = _fields(buf, start, dend) or {}
    try:
        cid = _U32.unpack(fields[b"conn"])[0]
        out[cid] = (fields.get(b"topic", data.get(b"topic", b"")).decode("utf-8", "replace"),
                    data.get(b"type", b"").decode("utf-8", "replace"))
    except (KeyError, struct.error):
        pass


def _resync(buf, pos: int, n: int) -> int:
    """The start of the next chunk or connection record after ``pos`` that parses (-1: none)."""
    k = pos
    while True:
        hits = [h for h in (buf.find(b"\x04\x00\x00\x00op=\x05", k), buf.find(b"\x04\x00\x00\x00op=\x07", k))
                if h >= 0]
        if not hits:
            return -1
        h = min(hits)
        for s in range(max(pos, h - 256), h):                  # the header starts a few fields before its op
            rec = _record(buf, s, n)
            if rec is not None and rec[0] in (5, 7):
                return s
        k = h + 1


def scan(buf) -> Scan:
    """Walk the records of a ROS 1 bag held in ``buf`` (bytes of the whole file)."""
    n = len(buf)
    conns: dict = {}
    msgs: dict = {}
    skipped = resyncs = lost = 0
    pos = len(MAGIC)
    while pos < n:
        rec = _record(buf, pos, n)
        partial = False
        if rec is None:
            rec = _record(buf, pos, n, cut=True)          # the last record, cut by the end of the file
            partial = rec is not None and rec[0] == 5 and _resync(buf, pos + 1, n) < 0
            rec = rec if partial else None
        if rec is None:
            nxt = _resync(buf, pos + 1, n)
            resyncs += 1
            skipped += (n if nxt < 0 else nxt) - pos
            if nxt < 0:
                break
            pos = nxt
            continue
        op, fields, start, dend = rec
        if op == 7:
            _connection(fields, buf, start, dend, conns)
        elif op == 5:
            try:
                raw = _decompress(fields, bytes(buf[start:dend]), partial)
            except Exception:  # noqa: BLE001 - bz2/lz4 raise OSError, ValueError, RuntimeError on bad data
                lost += 1
                skipped += dend - start
                pos = dend
                continue
            p, m = 0, len(raw)
            found = {}
            while p < m:
                inner = _record(raw, p, m)
                if inner is None:                               # the rest of this chunk is lost
                    lost += 1
                    break
                iop, ifields, istart, iend = inner
                if iop == 7:
                    _connection(ifields, raw, istart, iend, conns)
                elif iop == 2 and len(ifields.get(b"conn", b"")) == 4:
                    found.setdefault(_U32.unpack(ifields[b"conn"])[0], []).append(raw[istart:iend])
                p = iend
            for cid, items in found.items():
                msgs.setdefault(cid, []).extend(items)
        pos = dend
    return Scan(conns, msgs, skipped, resyncs, lost)

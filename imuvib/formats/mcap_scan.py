"""An MCAP file read record by record from its start, for when rosbags cannot read it (a damaged summary or
record).

MCAP (mcap.dev/spec) is the magic ``\\x89MCAP0\\r\\n``, then records ``<opcode: uint8> <length: uint64>
<content>``: 0x03 schema (id, name, encoding, data), 0x04 channel (id, schema id, topic, message encoding,
metadata), 0x05 message (channel id, sequence, log time, publish time, data), 0x06 chunk (start and end time,
uncompressed size and CRC, compression ``""``/``lz4``/``zstd``, then records), and index and summary records
after the data. :func:`scan` takes a record when its opcode is an MCAP one and its length fits, and the record
after it starts the same way; elsewhere it skips to the next place where two such records follow each other. A
chunk that does not decompress, or whose records break, loses its own messages only.
"""

from __future__ import annotations

import dataclasses
import struct

__all__ = ["Scan", "scan", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_OPCODES = frozenset(range(0x01, 0x10))
_MAX_RECORD = 1 << 31


@dataclasses.dataclass
class Scan:
    """What :func:`scan` found: ``schemas`` {id: name}, ``channels`` {id: (topic, schema id)}, ``messages``
    {channel id: [message data, in file order]}, ``bytes_skipped``, ``resyncs``, ``chunks_lost``."""

    schemas: dict
    channels: dict
    messages: dict
    bytes_skipped: int
    resyncs: int
    chunks_lost: int


def _string(buf, p: int) -> tuple[str, int]:
    n = _U32.unpack_from(buf, p)[0]
    return bytes(buf[p + 4:p + 4 + n]).decode("utf-8", "replace"), p + 4 + n


def _ok(buf, p: int, end: int) -> bool:
    """Whether a record header at ``p`` is an MCAP one whose content fits before ``end``."""
    if p + 9 > end:
        return False
    op, length = _HEAD.unpack_from(buf, p)
    return op in _OPCODES and length < _MAX_RECORD and p + 9 + length <= end


def _then_ok(buf, p: int, end: int) -> bool:
    """Whether a record at ``p`` fits and is followed by another one (or by the end, or the closing magic)."""
    if not _ok(buf, p, end):
        return False
    q = p + 9 + _HEAD.unpack_from(buf, p)[1]
    return q == end or bytes(buf[q:q + 8]) == MAGIC or _ok(buf, q, end)


def _records(buf, start: int, end: int, out: Scan, top: bool) -> bool:
    """Read the records of ``buf[start:end]`` into ``out``; False when they break (inside a chunk: the rest of
    the chunk is lost)."""
    p = start
    while p < end:
        if top and bytes(buf[p:p + 8]) == MAGIC:
            return True
        if not _then_ok(buf, p, end):
            if not top:
                return False
            q = p + 1
            while q + 9 <= end and not _then_ok(buf, q, end):
                q += 1
            out.resyncs += 1
            out.bytes_skipped += min(q, end) - p
            p = q
            continue
        op, length = _HEAD.unpack_from(buf, p)
        c, e = p + 9, p + 9 + length
        try:
            if op == 0x03:                                             # schema
                sid = _U16.unpack_from(buf, c)[0]
                name, _ = _string(buf, c + 2)
                out.schemas[sid] = name
            elif op == 0x04:                                           # channel
                cid, sid = _U16.unpack_from(buf, c)[0], _U16.unpack_from(buf, c + 2)[0]
                topic, _ = _string(buf, c + 4)
                out.channels[cid] = (topic, sid)
            elif op == 0x05:                                           # message
                cid = _U16.unpack_from(buf, c)[0]
                out.messages.setdefault(cid, []).append(bytes(buf[c + 22:e]))
            elif op == 0x06 and top:                                   # chunk
                kind, q = _string(buf, c + 28)
                size = struct.unpack_from("<Q", buf, q)[0]
                data = bytes(buf[q + 8:q + 8 + size])
                if kind == "lz4":
                    import lz4.frame

                    data = lz4.frame.decompress(data)
                elif kind == "zstd":
                    import zstandard

                    data = zstandard.ZstdDecompressor().decompress(data, max_output_size=1 << 31)
                elif kind:
                    raise ValueError(f"compression {kind!r}")
                if not _records(data, 0, len(data), out, False):
                    out.chunks_lost += 1
        except Exception:  # noqa: BLE001 - a broken schema/channel/chunk: counted, the next record read
            if op == 0x06:
                out.chunks_lost += 1
            elif not top:
                return False
        p = e
    return True


def scan(buf) -> Scan:
    """Walk the records of an MCAP file held in ``buf`` (bytes of the whole file)."""
    out = Scan({}, {}, {}, 0, 0, 0)
    _records(buf, len(MAGIC), len(buf), out, True)
    return out

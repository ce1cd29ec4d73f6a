"""Bridge protocol: the binary frames between the host and the ADIS16405 bridge, and a resynchronising parser.

A small microcontroller reads the ADIS16405 burst (DIN 0x3E00, 12 words) on every data-ready edge and forwards it in
a SAMPLE frame; the host sends commands in frames of the same layout. All fields are little-endian.

====== ====== =========== =======================================================================================
offset  size   field       meaning
====== ====== =========== =======================================================================================
0       2      sync        ``A5 5A``
2       1      ver         protocol version, 1
3       1      type        frame type (:class:`T`); each type has a fixed payload length (:data:`PAYLOAD_LEN`)
4       1      len         payload length in bytes
5       4      seq         SAMPLE: sample-frame counter since START (0, 1, 2, ...); a gap is a lost frame.
                           Commands: the host's request number; a reply carries the seq of its request.
9       4      t_us        bridge µs timer (free running, wraps every 71.6 min): data-ready edge for SAMPLE,
                           send time otherwise
13      2      flags       :class:`Flag` bits (bridge status)
15      len    payload     SAMPLE: ``drdy`` u32 (data-ready edges since START) + 12 raw burst words u16
15+len  2      crc         CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over ``ver .. payload``
====== ====== =========== =======================================================================================

A SAMPLE frame is 45 bytes: 36.9 kB/s at 819.2 Hz, 40 % of a 921600-baud UART (USB CDC ignores the baud rate).
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

import numpy as np

__all__ = ["SYNC", "VERSION", "HEADER", "CRC_SIZE", "OVERHEAD", "T", "Status", "Flag", "PAYLOAD_LEN",
           "SAMPLE_SIZE", "SAMPLE_DTYPE", "crc16", "Frame", "encode", "reg_payload", "ack_payload", "info_payload",
           "encode_samples", "Parser"]

SYNC = b"\xa5\x5a"
VERSION = 1
HEADER = struct.Struct("<2sBBBIIH")  #: sync, ver, type, len, seq, t_us, flags (15 bytes)
CRC_SIZE = 2
OVERHEAD = HEADER.size + CRC_SIZE  #: bytes of a frame besides its payload (17)


class T(IntEnum):
    """Frame types. Types ``0x0?`` go from the device to the host, types ``0x1?`` from the host to the device."""

    SAMPLE = 0x01  #: drdy u32 + 12 burst words u16
    REG_VALUE = 0x02  #: reply to READ_REG: addr u8, value u16
    ACK = 0x03  #: reply to WRITE_REG / START / STOP: command type u8, status u8 (:class:`Status`)
    INFO = 0x04  #: reply to GET_INFO: fw major u8, fw minor u8, timer Hz u32, SPI Hz u32, reserved u16
    READ_REG = 0x10  #: addr u8 (even, lower byte address)
    WRITE_REG = 0x11  #: addr u8, value u16; the bridge writes the upper byte first, then the lower byte
    START = 0x12  #: start streaming: reset seq and drdy to 0, one SAMPLE per data-ready edge
    STOP = 0x13  #: stop streaming (the ACK comes after the last SAMPLE)
    GET_INFO = 0x15


class Status(IntEnum):
    """ACK status codes."""

    OK = 0
    BAD_REGISTER = 1
    BUSY = 2
    UNKNOWN_COMMAND = 3


class Flag(IntFlag):
    """Bridge status bits in the frame header."""

    SPI_TIMEOUT = 0x01
    DR_OVERRUN = 0x02  #: a data-ready edge came while the previous burst was running
    TX_OVERFLOW = 0x04  #: frames were dropped because the bridge's transmit buffer was full
    SENSOR_RESET = 0x08
    ALL_WORDS_EQUAL = 0x10  #: every burst word equal: MISO floating or sensor unpowered


#: Fixed payload length of each frame type (anything else is rejected, which makes false syncs rare).
PAYLOAD_LEN = {T.SAMPLE: 28, T.REG_VALUE: 3, T.ACK: 2, T.INFO: 12, T.READ_REG: 1, T.WRITE_REG: 3, T.START: 0,
               T.STOP: 0, T.GET_INFO: 0}
SAMPLE_SIZE = OVERHEAD + PAYLOAD_LEN[T.SAMPLE]  #: 45 bytes

#: One SAMPLE frame as a numpy record (packed, 45 bytes).
SAMPLE_DTYPE = np.dtype([("sync", "<u2"), ("ver", "u1"), ("type", "u1"), ("len", "u1"), ("seq", "<u4"),
                         ("t_us", "<u4"), ("flags", "<u2"), ("drdy", "<u4"), ("words", "<u2", (12,)),
                         ("crc", "<u2")])
assert SAMPLE_DTYPE.itemsize == SAMPLE_SIZE

_REG = struct.Struct("<BH")
_ACK = struct.Struct("<BB")
_INFO = struct.Struct("<BBIIH")
# lookup table: (type, len) byte pair valid?  index = type * 256 + len
_VALID = bytearray(65536)
for _t, _n in PAYLOAD_LEN.items():
    _VALID[int(_t) * 256 + _n] = 1


def crc16(data) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection); ``crc16(b"123456789") == 0x29B1``."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """A parsed non-sample frame (SAMPLE frames come out as :data:`SAMPLE_DTYPE` records)."""

    type: int
    seq: int
    t_us: int
    flags: int
    payload: bytes

    def reg_value(self) -> tuple[int, int]:
        """``(addr, value)`` of a REG_VALUE (or WRITE_REG) frame."""
        return _REG.unpack(self.payload)

    def ack(self) -> tuple[int, int]:
        """``(command type, status)`` of an ACK frame."""
        return _ACK.unpack(self.payload)

    def info(self) -> dict:
        """Fields of an INFO frame."""
        major, minor, timer_hz, spi_hz, _ = _INFO.unpack(self.payload)
        return {"firmware": f"{major}.{minor}", "timer_hz": timer_hz, "spi_hz": spi_hz}


def encode(type: int, seq: int, t_us: int = 0, flags: int = 0, payload: bytes = b"") -> bytes:
    """One frame as bytes (header, payload, CRC)."""
    type = int(type)
    if PAYLOAD_LEN.get(type) != len(payload):
        raise ValueError(f"frame type 0x{type:02X} needs a {PAYLOAD_LEN.get(type)}-byte payload, got {len(payload)}")
    head = HEADER.pack(SYNC, VERSION, type, len(payload), seq & 0xFFFFFFFF, t_us & 0xFFFFFFFF, flags & 0xFFFF)
    body = head[2:] + payload
    return SYNC + body + crc16(body).to_bytes(2, "little")


def reg_payload(addr: int, value: int = 0) -> bytes:
    """Payload of REG_VALUE / WRITE_REG."""
    return _REG.pack(addr, value)


def ack_payload(command: int, status: int = Status.OK) -> bytes:
    return _ACK.pack(int(command), int(status))


def info_payload(firmware=(1, 0), timer_hz: int = 1_000_000, spi_hz: int = 1_000_000) -> bytes:
    return _INFO.pack(firmware[0], firmware[1], timer_hz, spi_hz, 0)


def encode_samples(seq, t_us, drdy, words, flags=0) -> bytes:
    """Many SAMPLE frames at once (arrays of length n; ``words`` shape (n, 12)) as one bytes object."""
    seq = np.asarray(seq)
    n = len(seq)
    rec = np.zeros(n, SAMPLE_DTYPE)
    rec["sync"] = 0x5AA5  # bytes A5 5A little-endian
    rec["ver"] = VERSION
    rec["type"] = T.SAMPLE
    rec["len"] = PAYLOAD_LEN[T.SAMPLE]
    rec["seq"] = seq.astype(np.int64) & 0xFFFFFFFF
    rec["t_us"] = np.asarray(t_us).astype(np.int64) & 0xFFFFFFFF
    rec["flags"] = flags
    rec["drdy"] = np.asarray(drdy).astype(np.int64) & 0xFFFFFFFF
    rec["words"] = words
    raw = rec.view(np.uint8).reshape(n, SAMPLE_SIZE)
    crc = np.fromiter((binascii.crc_hqx(r, 0xFFFF) for r in raw[:, 2:-2]), np.uint16, n)
    rec["crc"] = crc
    return rec.tobytes()


class Parser:
    """Incremental, resynchronising frame parser.

    :meth:`feed` any chunk of bytes (partial frames are kept for the next call). It looks for the sync word,
    checks version, type and length, then the CRC. On any failure it slides **one byte** and searches again, so a
    real frame starting inside rejected bytes is still found. It never raises on bad input.

    Counters (cumulative): ``bytes_in``, ``skipped_bytes`` (bytes not part of an accepted frame),
    ``bad_headers`` (sync found but version/type/length invalid), ``crc_errors``, ``samples``, ``frames`` (other
    types).
    """

    def __init__(self):
        self._buf = bytearray()
        self.bytes_in = 0
        self.skipped_bytes = 0
        self.bad_headers = 0
        self.crc_errors = 0
        self.samples = 0
        self.frames = 0

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buf)

    def counts(self) -> dict:
        return {k: getattr(self, k) for k in ("bytes_in", "skipped_bytes", "bad_headers", "crc_errors",
                                              "samples", "frames")}

    def feed(self, data) -> tuple[np.ndarray, list[Frame]]:
        """Parse ``data``; returns ``(samples, frames)``.

        ``samples`` is a :data:`SAMPLE_DTYPE` array of the SAMPLE frames in arrival order (CRC verified), ``frames``
        a list of the other frames.
        """
        buf = self._buf
        buf += data
        self.bytes_in += len(data)
        n = len(buf)
        pos = 0
        starts = []
        frames = []
        crc = binascii.crc_hqx
        find = buf.find
        valid = _VALID
        skipped = 0
        while True:
            i = find(SYNC, pos)
            if i < 0:
                # keep a trailing A5: it may be the first half of a sync word
                end = n - 1 if n > pos and buf[n - 1] == 0xA5 else n
                skipped += end - pos
                pos = end
                break
            skipped += i - pos
            if n - i < 5:
                pos = i
                break
            if buf[i + 2] != VERSION or not valid[(buf[i + 3] << 8) | buf[i + 4]]:
                self.bad_headers += 1
                skipped += 1
                pos = i + 1
                continue
            end = i + OVERHEAD + buf[i + 4]
            if end > n:
                pos = i
                break
            if crc(buf[i + 2:end - 2], 0xFFFF) != buf[end - 2] | (buf[end - 1] << 8):
                self.crc_errors += 1
                skipped += 1
                pos = i + 1
                continue
            if buf[i + 3] == T.SAMPLE:
                starts.append(i)
            else:
                h = HEADER.unpack_from(buf, i)
                frames.append(Frame(h[2], h[4], h[5], h[6], bytes(buf[i + HEADER.size:end - 2])))
            pos = end
        self.skipped_bytes += skipped
        if starts:
            raw = np.frombuffer(bytes(buf[starts[0]:starts[-1] + SAMPLE_SIZE]), np.uint8)
            idx = np.asarray(starts) - starts[0]
            if idx[-1] == (len(idx) - 1) * SAMPLE_SIZE:  # contiguous: a plain view
                samples = raw.view(SAMPLE_DTYPE).copy()
            else:
                samples = raw[idx[:, None] + np.arange(SAMPLE_SIZE)].reshape(-1).view(SAMPLE_DTYPE)
        else:
            samples = np.zeros(0, SAMPLE_DTYPE)
        self.samples += len(samples)
        self.frames += len(frames)
        del buf[:pos]
        return samples, frames

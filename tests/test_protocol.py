"""Bridge frames and the resynchronising parser (pure functions of bytes)."""

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from imuvib import protocol as P


def crc_ccitt_false(data: bytes) -> int:
    """Independent bitwise CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out)."""
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def frames(n, seq0=0, seed=0):
    rng = np.random.default_rng(seed)
    words = rng.integers(0, 65536, (n, 12))
    seq = seq0 + np.arange(n)
    return P.encode_samples(seq, 1000 + 1221 * seq, seq, words), words


def test_crc_check_value():
    assert P.crc16(b"123456789") == 0x29B1 == crc_ccitt_false(b"123456789")


def test_sample_frame_layout():
    data, words = frames(1)
    assert len(data) == 45 == P.SAMPLE_SIZE
    sync, ver, typ, ln, seq, t_us, flags = struct.unpack_from("<2sBBBIIH", data)
    assert (sync, ver, typ, ln, seq, t_us, flags) == (b"\xa5\x5a", 1, 1, 28, 0, 1000, 0)
    assert struct.unpack_from("<I12H", data, 15)[1:] == tuple(words[0])
    assert int.from_bytes(data[-2:], "little") == crc_ccitt_false(data[2:-2])


def test_encode_checks_payload_length():
    with pytest.raises(ValueError, match="payload"):
        P.encode(P.T.READ_REG, 1, payload=b"")
    f = P.encode(P.T.WRITE_REG, 7, 5, 0, P.reg_payload(0x36, 0x0001))
    s, fr = P.Parser().feed(f)
    assert len(s) == 0 and fr[0].type == P.T.WRITE_REG and fr[0].seq == 7 and fr[0].reg_value() == (0x36, 1)


def test_all_control_frames_roundtrip():
    msgs = [P.encode(P.T.INFO, 1, 2, 0, P.info_payload((1, 2), 1_000_000, 500_000)),
            P.encode(P.T.ACK, 2, 3, 0, P.ack_payload(P.T.START, P.Status.BUSY)),
            P.encode(P.T.REG_VALUE, 3, 4, 0, P.reg_payload(0x56, 0x4015)),
            P.encode(P.T.STOP, 4), P.encode(P.T.GET_INFO, 5), P.encode(P.T.START, 6)]
    _, fr = P.Parser().feed(b"".join(msgs))
    assert [f.seq for f in fr] == [1, 2, 3, 4, 5, 6]
    assert fr[0].info() == {"firmware": "1.2", "timer_hz": 1_000_000, "spi_hz": 500_000}
    assert fr[1].ack() == (P.T.START, P.Status.BUSY)
    assert fr[2].reg_value() == (0x56, 0x4015)


def test_clean_stream_and_byte_by_byte_feeding():
    data, words = frames(40)
    s, _ = P.Parser().feed(data)
    assert np.array_equal(s["words"], words) and np.array_equal(s["seq"], np.arange(40))
    p = P.Parser()
    got = np.concatenate([p.feed(data[i:i + 1])[0] for i in range(len(data))])
    assert np.array_equal(got["seq"], np.arange(40)) and p.skipped_bytes == 0 and p.pending == 0


def test_resync_after_garbage_and_corruption():
    data, _ = frames(10)
    data = bytearray(data)
    data[3 * 45 + 20] ^= 0x10  # corrupt frame 3 (payload)
    garbage = bytes([0xA5, 0x5A, 0x01, 0x01, 0x1C]) + b"\x00" * 7  # a false sync with a valid SAMPLE header
    stream = garbage + bytes(data[:6 * 45]) + b"\xa5\xa5\x5a" + bytes(data[6 * 45:])
    p = P.Parser()
    s, _ = p.feed(stream)
    assert s["seq"].tolist() == [0, 1, 2, 4, 5, 6, 7, 8, 9]
    assert p.skipped_bytes == len(garbage) + 45 + 3
    assert p.crc_errors >= 2  # the corrupted frame and the false sync


def test_trailing_sync_half_kept():
    data, _ = frames(2)
    p = P.Parser()
    s1, _ = p.feed(b"\x00\x11" + data[:1])  # ends with A5: may be the start of a sync word
    assert len(s1) == 0 and p.pending == 1 and p.skipped_bytes == 2
    s2, _ = p.feed(data[1:])
    assert len(s2) == 2


def _record_crc_ok(rec) -> bool:
    raw = rec.tobytes()
    return int.from_bytes(raw[-2:], "little") == crc_ccitt_false(raw[2:-2]) and raw[:2] == P.SYNC


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(st.binary(min_size=0, max_size=80),
                          st.integers(0, 2**32 - 1).map(lambda k: ("frame", k)),
                          st.tuples(st.just("cut"), st.integers(0, 2**32 - 1), st.integers(1, 44))),
                max_size=30),
       st.lists(st.integers(1, 97), min_size=1, max_size=10))
def test_parser_never_raises_never_emits_bad_crc(pieces, chunks):
    """Random bytes, whole frames and truncated frames, fed in random chunk sizes."""
    stream = bytearray()
    whole = []
    for p in pieces:
        if isinstance(p, bytes):
            stream += p
        elif p[0] == "frame":
            stream += frames(1, seq0=p[1])[0]
            whole.append(p[1])
        else:
            stream += frames(1, seq0=p[1])[0][:p[2]]
    parser = P.Parser()
    out, ctrl, pos, i = [], [], 0, 0
    while pos < len(stream):
        n = chunks[i % len(chunks)]
        s, fr = parser.feed(bytes(stream[pos:pos + n]))
        out.append(s)
        ctrl += fr
        pos += n
        i += 1
    s = np.concatenate(out) if out else np.zeros(0, P.SAMPLE_DTYPE)
    assert all(_record_crc_ok(r) for r in s)
    # every byte is accounted for: skipped, pending, or part of an accepted frame
    assert parser.bytes_in == len(stream) == parser.skipped_bytes + parser.pending + P.SAMPLE_SIZE * len(s) + \
        sum(P.OVERHEAD + len(f.payload) for f in ctrl)
    # every whole frame is recovered (a loss would need garbage forming a false frame with a matching CRC)
    assert set(whole) <= set(s["seq"].tolist())


@settings(max_examples=100, deadline=None)
@given(st.binary(min_size=0, max_size=2000))
def test_parser_random_bytes(data):
    p = P.Parser()
    s, fr = p.feed(data)
    assert all(_record_crc_ok(r) for r in s)
    assert p.skipped_bytes + p.pending + P.SAMPLE_SIZE * len(s) + sum(P.OVERHEAD + len(f.payload) for f in fr) \
        == len(data)

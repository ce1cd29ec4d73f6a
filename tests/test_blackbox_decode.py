"""imuvib's MIT blackbox decoder (imuvib.formats.blackbox_decode).

(a) the integer encodings on hand-computed byte strings and a hand-made log with P frames (predictors, skipped
frames, resynchronisation); (b) the three real Betaflight files of ../shared/data/flightlogs/blackbox, every field of
every frame against orangebox 0.4.0 (the GPL oracle, dev/CI only), skipped when the files or orangebox are absent;
(c) a truncated copy of a real file decodes up to the damage with a warning; garbage is a LogFormatError.
"""

from __future__ import annotations

import logging
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from imuvib import io
from imuvib.formats import blackbox_decode as bd
from imuvib.schema import LogFormatError

SHARED = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared"))
BLACKBOX = SHARED / "data" / "flightlogs" / "blackbox"
#: file -> logs in it (README of ../shared/data/flightlogs)
REAL = {"fcbb_LOG00037.BFL": 1, "fcbb_btfl_001.bbl": 2, "fcbb_btfl_002.bbl": 1}
_HEAD = b"H Product:Blackbox flight data recorder by Nicholas Sherlock\n"


# ---------------------------------------------------------------------------------------- (a) the integer encodings

@pytest.mark.parametrize("raw, value", [(b"\x00", 0), (b"\x7f", 127), (b"\x80\x01", 128), (b"\xe5\x8e\x26", 624485),
                                        (b"\xff\xff\xff\xff\x0f", 0xFFFFFFFF)])
def test_unsigned_variable_byte(raw, value):
    # 7 bits a byte, low group first: 0xe5 0x8e 0x26 = 0x65 + 0x0e·2^7 + 0x26·2^14 = 101 + 1792 + 622592
    assert bd.read_uvb(raw + b"\x99", 0) == (value, len(raw))


def test_unsigned_variable_byte_longer_than_five_bytes_is_zero_and_a_short_one_is_an_index_error():
    assert bd.read_uvb(b"\x80" * 5 + b"\x01", 0) == (0, 5)
    with pytest.raises(IndexError):
        bd.read_uvb(b"\x80\x80", 0)


@pytest.mark.parametrize("raw, value", [(b"\x00", 0), (b"\x01", -1), (b"\x02", 1), (b"\x03", -2),
                                        (b"\xe8\x07", 500), (b"\xfe\xff\xff\xff\x0f", 2**31 - 1),
                                        (b"\xff\xff\xff\xff\x0f", -2**31)])
def test_signed_variable_byte_is_zigzag(raw, value):
    # zig-zag: 0, -1, 1, -2, ... -> 0, 1, 2, 3, ...; 500 -> 1000 = 0x3e8 -> 0xe8 0x07
    assert bd.read_svb(raw, 0) == (value, len(raw))


@pytest.mark.parametrize("raw, value", [(b"\x05", -5), (b"\x00", 0), (b"\x80\x20", -4096), (b"\xff\x7f", 1),
                                        (b"\x80\x40", 8192)])
def test_negative_14_bit(raw, value):
    # minus the 14-bit sign extension: 0x80 0x20 = 0x1000 (bit 13 clear) -> -4096; 0xff 0x7f = 0x3fff -> -1 -> 1;
    # 0x80 0x40 = 0x2000 -> -8192 -> 8192
    assert bd.read_neg14(raw, 0) == (value, len(raw))


def test_tag2_3s32_every_size():
    # 00: 2-bit fields in the lead byte 0b00_01_10_11 -> 1, -2, -1
    assert bd.read_tag2_3s32(b"\x1b", 0) == ((1, -2, -1), 1)
    # 01: 4-bit: lead low nibble 0xf -> -1, then 0x78 -> 7, -8
    assert bd.read_tag2_3s32(b"\x4f\x78", 0) == ((-1, 7, -8), 2)
    # 10: 6-bit: 0x1f -> 31, 0x20 -> -32, 0x3f -> -1 (the top two bits of the later bytes ignored)
    assert bd.read_tag2_3s32(b"\x9f\xe0\x3f", 0) == ((31, -32, -1), 3)
    # 11: sizes in the lead's low bits, first field lowest: 0b11_10_01_00 -> 8, 16, 24 bit, little-endian
    assert bd.read_tag2_3s32(b"\xe4\xff\x34\x12\x00\x00\x80", 0) == ((-1, 0x1234, -(2**23)), 7)
    # 32-bit values are taken unsigned (as the reference decoders)
    raw = b"\xff" + b"\x01\x00\x00\x00" + b"\xff\xff\xff\xff" + b"\x00\x00\x00\x80"
    assert bd.read_tag2_3s32(raw, 0) == ((1, 0xFFFFFFFF, 0x80000000), 13)


def test_tag8_4s16_nibble_packing():
    # selector 0b11_10_01_00: field0 zero, field1 4-bit, field2 8-bit, field3 16-bit; nibbles high first:
    # -3 -> D; 0x5a -> 5 A (straddles); -2 = 0xfffe -> F F F E; stream D5 AF FF E0
    assert bd.read_tag8_4s16(b"\xe4\xd5\xaf\xff\xe0", 0) == ((0, -3, 0x5A, -2), 5)
    # aligned: selector 0b10_11_01_01: 4-bit 1, 4-bit -1 (one byte 0x1f), 16-bit 0x8000 big-endian, 8-bit 0x7f
    assert bd.read_tag8_4s16(b"\xb5\x1f\x80\x00\x7f", 0) == ((1, -1, -32768, 127), 5)


def test_tag8_4s16_fast_readers_equal_the_reference():
    # the per-selector compiled readers the frame decoders use give read_tag8_4s16's values and end position
    rng = np.random.default_rng(7)
    for raw in rng.integers(0, 256, (5000, 10), dtype=np.uint8):
        raw = raw.tobytes()
        assert bd._TAG8_4S16[raw[0]](raw, 1) == bd.read_tag8_4s16(raw, 0)
    with pytest.raises(IndexError):
        bd._TAG8_4S16[0xFF](b"\xff\x00\x00", 1)


def test_tag8_8svb_mask():
    # mask 0b101: fields 0 and 2 follow as signed variable bytes (3 -> -2, 4 -> 2), field 1 is 0
    assert bd.read_tag8_8svb(b"\x05\x03\x04", 0, 3) == ((-2, 0, 2), 3)
    # a group of one field is a plain signed variable byte
    assert bd.read_tag8_8svb(b"\x03", 0, 1) == ((-2,), 1)


def test_header_values_as_orangebox():
    assert bd.parse_header_value("158,2047") == [158, 2047]
    assert bd.parse_header_value("0x3f800000") == 0x3F800000
    assert bd.parse_header_value("1.5") == 1.5 and bd.parse_header_value(" 8 ") == 8
    assert bd.parse_header_value("Betaflight 4.2.0 (8f2d21460) STM32F745") == "Betaflight 4.2.0 (8f2d21460) STM32F745"
    assert bd.parse_header_value("1/16") == "1/16"


# ------------------------------------------------------------------------------------ a hand-made log with P frames

def _hand_log(frames: bytes) -> bytes:
    head = [b"Data version:2", b"I interval:32", b"P interval:1/2", b"minthrottle:1070", b"vbatref:400",
            b"motorOutput:100,2047",
            b"Field I name:loopIteration,time,a,b,motor[0],motor[1]",
            b"Field I signed:0,0,1,1,0,1",
            b"Field I predictor:0,0,0,0,11,5",
            b"Field I encoding:1,1,0,0,1,0",
            b"Field P predictor:6,2,1,3,1,1",
            b"Field P encoding:9,0,0,0,0,0"]
    return _HEAD + b"".join(b"H " + h + b"\n" for h in head) + frames


# I: iteration 0, time 1000, a 5 (svb 10), b 10 (svb 20), motor[0] 2 + minmotor 100, motor[1] -1 + motor[0] = 101
_I = b"I" + b"\x00" + b"\xe8\x07" + b"\x0a" + b"\x14" + b"\x02" + b"\x01"
# P1: iteration 0 + 1 + 1 skipped (P interval 1/2) = 2; time 2·1000 - 1000 + 500 = 1500; a 5 + 3; b avg(10, 10) + 1
_P1 = b"P" + b"\xe8\x07" + b"\x06" + b"\x02" + b"\x00" + b"\x00"
# P2: iteration 4; time 2·1500 - 1000 + 0; a 8 - 1; b avg(11, 10) = 10 (truncated) + 0
_P2 = b"P" + b"\x00" + b"\x01" + b"\x00" + b"\x00" + b"\x00"
_END = b"E\xffEnd of log\x00"


def test_hand_made_log_predictors_and_skipped_frames(tmp_path):
    p = tmp_path / "h.bbl"
    p.write_bytes(_hand_log(_I + _P1 + _P2 + _END))
    (lg,) = bd.parse(p)
    assert lg.field_names == ["loopIteration", "time", "a", "b", "motor[0]", "motor[1]"]
    assert lg.frames.tolist() == [[0, 1000, 5, 10, 102, 101], [2, 1500, 8, 11, 102, 101], [4, 2000, 7, 10, 102, 101]]
    assert bytes(lg.frame_types) == b"IPP" and lg.damaged is None and lg.stats["invalid"] == 0
    assert lg.headers["motorOutput"] == [100, 2047] and "Field I name" not in lg.headers
    assert lg.events == [("log_end", {}, 3)]


def test_a_frame_followed_by_a_bad_byte_is_dropped_and_the_stream_resynchronised(tmp_path):
    p = tmp_path / "c.bbl"
    p.write_bytes(_hand_log(_I + _P1 + b"\x01" + _P2 + _END))
    (lg,) = bd.parse(p)
    # P1 is dropped (the byte after it starts no frame); the scan from the byte after P1's 'P' finds P2, which is
    # predicted from the I frame alone (the kept history): time 2·1000 - 1000, a 5 - 1, b avg(10, 10)
    assert bytes(lg.frame_types) == b"IP" and lg.stats["invalid"] == 2
    assert lg.frames[1, 1:4].tolist() == [1000, 4, 10]


def test_events_are_read(tmp_path):
    ev = b"E\x00\x85\x01" + b"E\x0e\x80\x24\x10" + b"E\x1e\x03\x01" + b"E\x0f\x04"
    p = tmp_path / "e.bbl"
    p.write_bytes(_hand_log(ev + _I + _END))
    (lg,) = bd.parse(p)
    assert lg.events == [("sync_beep", {"time": 133}, 0), ("logging_resume", {"iteration": 4608, "time": 16}, 0),
                         ("flight_mode", {"new_flags": 3, "old_flags": 1}, 0), ("disarm", {"reason": 4}, 0),
                         ("log_end", {}, 1)]
    assert len(lg.frames) == 1 and lg.stats["invalid"] == 0


# ------------------------------------------------------------------------------------ (b) real files vs orangebox

def _real(name: str) -> Path:
    path = BLACKBOX / name
    if not path.exists():
        pytest.skip(f"{path} absent")
    return path


def _oracle(path: Path, index: int):
    ob = pytest.importorskip("orangebox")
    logging.getLogger("orangebox").setLevel(logging.ERROR)
    parser = ob.Parser.load(str(path), index)
    return parser, [(f.type.value, f.data) for f in parser.frames()]


def _ours_as_orangebox_rows(lg: bd.Log) -> list[tuple]:
    """Our frames laid out as orangebox's ``Frame.data``: main fields, the latest S frame ("" before the first),
    the latest G frame without its time ("" before the first)."""
    slow_blank = ("",) * len(lg.slow_names)
    gps_blank = ("",) * max(len(lg.gps_names) - 1, 0)
    rows = []
    for k in range(len(lg.frames)):
        slow = tuple(lg.slow[k].tolist()) if lg.slow_valid[k] else slow_blank
        gps = tuple(lg.gps[k, 1:].tolist()) if lg.gps_valid[k] else gps_blank
        rows.append(tuple(lg.frames[k].tolist()) + slow + gps)
    return rows


@pytest.mark.parametrize("name, index", [(n, k) for n, c in REAL.items() for k in range(1, c + 1)])
def test_every_field_of_every_frame_equals_orangebox(name, index):
    path = _real(name)
    logs = bd.parse(path)
    assert len(logs) == REAL[name]
    lg = logs[index - 1]
    parser, ob = _oracle(path, index)
    assert lg.headers == parser.headers
    assert lg.field_names + lg.slow_names + [n for n in lg.gps_names if n not in lg.field_names] == parser.field_names
    ours = _ours_as_orangebox_rows(lg)
    types = "".join(map(chr, lg.frame_types))
    skip_ob = skip_ours = 0
    if name == "fcbb_btfl_002.bbl":
        # The log's data begins with a logging-resume event (E 0x0e: iteration 4608, time 17433272 µs) and then its
        # first I frame. orangebox reads the event as a header line (up to the next 0x0a byte), so it starts
        # mid-stream: 14 P frames predicted from nothing (iterations 1..208, times -131..-89 µs) until its first I
        # frame (iteration 4864); we read the 16 frames from iteration 4608 on. From there the two agree.
        assert lg.events[0] == ("logging_resume", {"iteration": 4608, "time": 17433272}, 0)
        assert lg.frames[0, :2].tolist() == [4608, 17433272] and types[0] == "I"
        skip_ob = next(k for k, (t, _) in enumerate(ob) if t == "I")
        assert skip_ob == 14 and all(t == "P" and d[1] < 0 for t, d in ob[:skip_ob])
        skip_ours = types.index("I", 1)
        assert skip_ours == 16 and lg.frames[skip_ours, 0] == ob[skip_ob][1][0] == 4864
        # The S frame among the bytes orangebox skipped is lost to it too: its slow fields are "" until the next S
        # frame (4081 frames on); ours hold that first S frame's values. The main fields agree throughout.
        n_main, n_slow = len(lg.field_names), len(lg.slow_names)
        blank = [k for k, (_, d) in enumerate(ob[skip_ob:]) if d[n_main] == ""]
        assert len(blank) == 4081 and blank == list(range(4081))
        first_slow = lg.slow[1:skip_ours + 4081]       # after our first frame: one S frame
        assert lg.slow_valid[1:skip_ours + 4081].all() and (first_slow == first_slow[0]).all()
        for k in blank:
            t, d = ob[skip_ob + k]
            ob[skip_ob + k] = (t, d[:n_main] + ours[skip_ours + k][n_main:n_main + n_slow] + d[n_main + n_slow:])
    assert len(ours) - skip_ours == len(ob) - skip_ob
    assert types[skip_ours:] == "".join(t for t, _ in ob[skip_ob:])
    bad = [k for k, (a, (_, b)) in enumerate(zip(ours[skip_ours:], ob[skip_ob:])) if a != tuple(b)]
    assert not bad, f"{len(bad)} frames differ, the first at {bad[0]}"


@pytest.mark.parametrize("seed", range(4))
def test_corrupted_copies_keep_and_resynchronise_as_orangebox(tmp_path, seed):
    # bytes overwritten at random in the frames of a real log (a test-time copy): the frames kept, their history and
    # the resynchronisation after each bad frame give orangebox's frames, value for value
    path = _real("fcbb_LOG00037.BFL")
    data = bytearray(path.read_bytes())
    first = data.find(b"\nI") + 1
    rng = np.random.default_rng(seed)
    for _ in range(20):
        data[int(rng.integers(first + 10, len(data) - 20))] = int(rng.integers(0, 256))
    bad = tmp_path / f"bad{seed}.bfl"
    bad.write_bytes(bytes(data))
    try:
        _, ob = _oracle(bad, 1)
    except Exception as e:      # orangebox fails on some corruptions (an exception from its decoders)
        pytest.skip(f"orangebox cannot read this copy ({type(e).__name__})")
    lg = bd.parse(bad)[0]
    n_main = len(lg.field_names)
    assert len(lg.frames) == len(ob) and len(ob) > 16000
    assert lg.frames.tolist() == [list(d[:n_main]) for _, d in ob]


# ---------------------------------------------------------------------------------------- (c) damage and garbage

def test_a_truncated_real_file_decodes_up_to_the_damage_with_a_warning(tmp_path):
    path = _real("fcbb_LOG00037.BFL")
    full = bd.parse(path)[0]
    data = path.read_bytes()
    cut = tmp_path / "cut.bfl"
    cut.write_bytes(data[:len(data) // 2 + 7])           # a test-time copy, cut inside a frame
    (lg,) = bd.parse(cut)
    assert lg.damaged and 0.4 * len(full.frames) < len(lg.frames) < 0.6 * len(full.frames)
    assert np.array_equal(lg.frames, full.frames[:len(lg.frames)])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        log = io.load_log(cut, stream="log1/gyroADC")
    assert len(log) == len(lg.frames)
    assert any("damaged after" in str(x.message) and "cut.bfl" in str(x.message) for x in w)


def test_garbage_is_a_format_error_naming_the_file(tmp_path):
    rng = np.random.default_rng(1)
    junk = tmp_path / "junk.bbl"
    junk.write_bytes(rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(LogFormatError, match="junk.bbl"):
        bd.parse(junk)
    with pytest.raises(LogFormatError, match="junk.bbl"):
        io.load_log(junk)
    headless = tmp_path / "headless.bbl"
    headless.write_bytes(_HEAD + rng.integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(LogFormatError, match=r"headless\.bbl: log 1: .*header"):
        io.load_log(headless)
    bad_enc = tmp_path / "enc.bbl"
    bad_enc.write_bytes(_hand_log(_I + _END).replace(b"Field P encoding:9,", b"Field P encoding:10,"))
    with pytest.raises(LogFormatError, match=r"enc\.bbl: log 1: field encoding 10"):
        bd.parse(bad_enc)
    one = tmp_path / "one.bbl"
    one.write_bytes(_hand_log(_I + _END))
    with pytest.raises(LogFormatError, match=r"one\.bbl: has 1 log\(s\), not a log 2"):
        bd.parse(one, 2)

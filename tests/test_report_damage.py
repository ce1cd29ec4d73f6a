"""A damaged log through the report (issue 25's "report on a damaged log", issue 23's "no chapter fails on a log
load_log accepts"): a PX4 ULog and an ArduPilot DataFlash log written per the formats' specifications
(tests/flightlog_writers.py) with known signals,
damaged by hand where the damage must land (values beyond any sensor's range, a corrupted timestamp) and by one of
tests/fuzzing.py's kinds (a zeroed 4 KiB block: records lost, a resynchronisation). ``load_log`` keeps the masked
values NaN; every chapter runs on it in this process without an exception or a Python warning of its own; the first
page gives the damage sentence ``scan`` gives, a note on how the chapters filled the masked values, and the
undamaged log's duration."""

from __future__ import annotations

import re
import struct
import warnings

import numpy as np
import pytest

import flightlog_writers as fw
import fuzzing
from imuvib import data, report, summary
from imuvib.formats import sanity
from imuvib.io import load_log
from imuvib.schema import LogFormatError
from test_report_chapters import check_pages, run_chapters

#: records whose accelerometer x gets 1e30 m/s² (the first one, and a run of three)
MASKED = (0, 400, 401, 402, 900)
#: the record whose gyro x gets 1e30 rad/s
MASKED_GYRO = 700
#: the record whose timestamp is corrupted (1.5e13 s: the issue's "15996785876466.0 s long")
CORRUPT_TIME = 1200
HUGE_US = 15_000_000_000_000_000_000


def _ulog_records(data: bytes) -> tuple[dict, int]:
    """Byte offsets of the ULog data messages by msg_id, and the offset of the first data message (walking the
    messages per the ULog specification: 16-byte file header, then uint16 size, uint8 type, payload)."""
    pos, offsets, first = 16, {}, None
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        if kind == ord("D"):
            first = pos if first is None else first
            offsets.setdefault(struct.unpack_from("<H", data, pos + 3)[0], []).append(pos)
        pos += 3 + size
    return offsets, first


def _dataflash_records(data: bytes) -> tuple[dict, int]:
    """Byte offsets of the DataFlash records by name, and the offset of the first record that is not a FMT
    (walking the records per ArduPilot's LogStructure.h: 0xA3 0x95, type, body; FMT (type 128, 89 bytes) gives each
    type's name and length)."""
    pos, lengths, names, offsets, first = 0, {128: 89}, {}, {}, None
    while pos + 3 <= len(data):
        assert data[pos:pos + 2] == b"\xa3\x95", pos
        kind = data[pos + 2]
        if kind == 128:
            t, length, name = struct.unpack_from("<BB4s", data, pos + 3)
            lengths[t], names[t] = length, name.rstrip(b"\0").decode()
        else:
            first = pos if first is None else first
            offsets.setdefault(names[kind], []).append(pos)
        pos += lengths[kind]
    return offsets, first


def _ulog(tmp_path):
    """A PX4 ULog (sensor_combined at 250 Hz, 6 s; its one gap left out) and where to damage it: (clean file,
    offset of the first data message, [(offset, bytes)] of the values to mask, [(offset, bytes)] of the time to
    corrupt)."""
    clean = fw.write_ulog(tmp_path / "clean.ulg", fs=250.0, seconds=6.0, gap=None)
    offsets, first = _ulog_records(clean.read_bytes())
    sc = offsets[0]                                     # sensor_combined is the first topic added
    # payload: msg_id (2), timestamp (8), gyro (12), integral_dt (4), accelerometer timestamp_relative (4)
    mask = [(sc[k] + 3 + 2 + 28, struct.pack("<f", 1e30)) for k in MASKED]
    mask.append((sc[MASKED_GYRO] + 3 + 2 + 8, struct.pack("<f", 1e30)))
    return clean, first, sc, mask, [(sc[CORRUPT_TIME] + 3 + 2, struct.pack("<Q", HUGE_US))]


def _dataflash(tmp_path):
    """An ArduPilot DataFlash log (GYR/ACC at 400 Hz, 6 s), as :func:`_ulog`."""
    clean = fw.write_dataflash(tmp_path / "clean.bin", seconds=6.0, bursts=0, raw_fs=400.0)
    offsets, first = _dataflash_records(clean.read_bytes())
    acc, gyr = offsets["ACC"], offsets["GYR"]
    # ACC and GYR bodies: TimeUS (8), I (1), SampleUS (8), three floats
    mask = [(acc[k] + 3 + 17, struct.pack("<f", 1e30)) for k in MASKED]
    mask.append((gyr[MASKED_GYRO] + 3 + 17, struct.pack("<f", 1e30)))
    time = [(gyr[CORRUPT_TIME] + 3, struct.pack("<Q", HUGE_US)), (gyr[CORRUPT_TIME] + 3 + 9, struct.pack("<Q", HUGE_US))]
    return clean, first, gyr + acc, mask, time


FORMATS = {"ulog": _ulog, "dataflash": _dataflash}


def _damaged(tmp_path, fmt="ulog"):
    """The clean log and its damaged copy: a zeroed 4 KiB block (tests/fuzzing.py, seeded) that misses the records
    set by hand, values beyond any sensor's range in :data:`MASKED` and :data:`MASKED_GYRO`, a corrupted timestamp at
    :data:`CORRUPT_TIME`."""
    clean, first, records, mask, time = FORMATS[fmt](tmp_path)
    raw = clean.read_bytes()
    b = bytearray(fuzzing.damage(raw, "zero4k", np.random.default_rng(5), protect=first))
    zeroed = [i for i in range(len(raw)) if b[i] != raw[i]]
    assert zeroed and all(not zeroed[0] - 64 <= o <= zeroed[-1] + 64 for o, _ in mask + time), \
        "the zeroed block must miss the records set by hand"
    for o, value in mask + time:
        b[o:o + len(value)] = value
    path = tmp_path / ("damaged" + clean.suffix)
    path.write_bytes(bytes(b))
    return clean, path


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_a_damaged_log_goes_through_every_chapter_and_its_first_page_says_what_was_lost(tmp_path, fmt):
    clean, path = _damaged(tmp_path, fmt)
    ref = _quiet(load_log, clean)
    log = _quiet(load_log, path)
    dmg = log.attrs["damage"]
    # the masked values NaN: those set (DataFlash: ACC put on GYR's time base, each between two ACC samples, so a
    # masked ACC sample makes the one or two gyro-time samples beside it NaN), and counted
    n_acc = int(np.isnan(log["acc_x"]).sum())
    assert n_acc == len(MASKED) if fmt == "ulog" else len(MASKED) <= n_acc <= 2 * len(MASKED)
    assert np.isnan(log["gyro_x"]).sum() == 1
    n = n_acc + 1
    assert dmg["values_masked"] == n and dmg["records_dropped"] >= 1 and dmg["resyncs"] >= 1
    assert dmg["bytes_skipped"] >= 4000                  # the zeroed block (4096 bytes, less any tail it covered)
    # load_log keeps the NaN where the values were masked: a user sees them
    assert not np.isnan(log["acc_y"]).any() and sanity.masked_values(log) == n

    # every chapter, in this process: no exception, no warning of its own, no path on a page
    runs, skipped, notes = run_chapters(path)
    check_pages(runs, skipped, notes, tmp_path)
    assert not skipped and set(runs) == {c.notebook for c in report.CHAPTERS if c.kind == "motion"}

    # the first page: the damage sentence scan gives, the fill note, no absurd duration
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # the first page reads the NaN frame without a warning
        facts, table, all_notes = report.first_page({"motion": path}, {path: log},
                                                    {k: r.glued for k, r in runs.items()}, skipped, notes)
    f = facts["motion"]
    sentence = sanity.summary(dmg)[1]
    assert f["damage"].lower() == sentence.lower() and f"{n} values beyond" in f["damage"]
    span = ref.index[-1] - ref.index[0]
    fs = ref.attrs["fs"]
    assert abs(f["duration"] - (span + 1 / fs)) < 1.5 / fs          # the corrupted timestamp stretched nothing
    assert f["samples"] <= len(ref)
    fill = [x for x in all_notes if "set to NaN" in x and "linear interpolation" in x]
    assert len(fill) == 1 and f"{n} gyro/accelerometer values of {path.name}" in fill[0]
    page = summary.intro_page(facts, table, all_notes, list(runs))
    assert sentence.split(":")[0] in page.lower()
    assert not re.findall(r"(?<!to )\bnan\b", page, flags=re.I), "a NaN number on the first page"
    assert "1.5e13" not in page and "15000000000000" not in page


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_the_chapters_fill_masked_values_by_linear_interpolation(tmp_path, fmt):
    clean, path = _damaged(tmp_path, fmt)
    raw, ref = _quiet(load_log, path), _quiet(load_log, clean)
    one = _quiet(data.load, path)                  # what every chapter analyses
    n = int(np.isnan(raw["acc_x"]).sum()) + int(np.isnan(raw["gyro_x"]).sum())
    assert n > len(MASKED) and sanity.masked_values(raw) == n           # the reader's frame is left as it was
    assert sanity.masked_values(one) == 0 and one.attrs["masked_filled"]["values"] == n
    assert one.attrs["masked_filled"]["rule"] == sanity.MASK_FILL_RULE
    at = np.flatnonzero(np.isnan(raw["acc_x"].to_numpy()))
    # truth: the written signal has acc_x = 0 throughout, so any interpolation between valid samples gives 0; the
    # first record has no valid sample before it and takes the next one's value
    assert np.all(one["acc_x"].to_numpy()[at] == 0.0)
    # the undamaged columns are untouched; the samples not masked are the reader's
    keep = ~np.isnan(raw["acc_x"].to_numpy())
    np.testing.assert_array_equal(one["acc_x"].to_numpy()[keep], raw["acc_x"].to_numpy()[keep])
    np.testing.assert_array_equal(one["acc_y"].to_numpy(), raw["acc_y"].to_numpy())
    # the gyro is the written one wherever the clean log has a sample, the masked one too, within what linear
    # interpolation costs (here and at a lost record, filled by the dropout rule): a 0.5 rad/s 2 Hz sine, linear
    # over two periods of 250 Hz or more, is off by at most 0.5·(2π·2)²·(2/250)²/8 = 6.3e-4 rad/s
    common = one.index.intersection(ref.index)
    assert len(common) > 0.9 * len(ref)
    np.testing.assert_allclose(one.loc[common, "gyro_x"], ref.loc[common, "gyro_x"], atol=1e-3)
    assert len(ref) - len(one) <= 4096 // 36 + 2   # at most the records the 4 KiB touch (36 bytes the smallest here)


def test_interpolation_in_time_and_a_column_masked_throughout():
    from imuvib.schema import make_log

    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6])     # a gap between 0.2 and 0.5 s
    acc = np.column_stack([np.zeros(5), np.ones(5), -fw.G0 * np.ones(5)])
    log = _quiet(make_log, t, gyro=np.zeros((5, 3)), acc=acc, fs=10.0, sensor="s", source="s", description="d")
    log["acc_x"] = [np.nan, 1.0, np.nan, 4.0, np.nan]          # as sanity.finish masks a damaged log's values
    out = sanity.fill_masked(log)
    # linear in time between the valid neighbours (1 at 0.1 s, 4 at 0.5 s: 1.75 at 0.2 s); the nearest at the ends
    np.testing.assert_allclose(out["acc_x"].to_numpy(), [1.0, 1.0, 1.75, 4.0, 4.0])
    assert out.attrs["masked_filled"]["values"] == 3 and np.isnan(log["acc_x"]).sum() == 3
    assert sanity.fill_masked(out) is out                     # nothing masked: the frame itself
    log["gyro_z"] = np.nan
    with pytest.raises(LogFormatError, match="gyro_z"):
        sanity.fill_masked(log, where="x.ulg")


def test_advise_fills_masked_values_by_the_same_rule_and_says_so(tmp_path, capsys):
    # a masked gyro value made recommend() raise ("the log's gyro holds NaN"): advise exited 2 on a damaged log
    from imuvib.advise import cli

    _, path = _damaged(tmp_path, "dataflash")
    assert _quiet(cli.main, ["--log", str(path)]) == 0
    out = capsys.readouterr().out
    n = sanity.masked_values(_quiet(load_log, path))
    assert f"note: {n} gyro/accelerometer values lay beyond" in out and sanity.MASK_FILL_RULE in out


def test_scan_analyses_the_damaged_log_and_words_its_damage_as_the_first_page_does(tmp_path):
    # a masked value made the scan's spectra raise ("x contains NaN or inf"): an error row instead of the log's
    from imuvib import scan

    clean, path = _damaged(tmp_path, "ulog")
    row, row0 = _quiet(scan.summarize, path), _quiet(scan.summarize, clean)
    log = _quiet(load_log, path)
    assert row["error"] == "" and row0["error"] == ""
    assert row["damage"].lower() == summary.log_facts(log, path.name)["damage"].lower()
    assert row["damage_values_masked"] == sanity.masked_values(log) and "filled for the analysis" in row["warnings"]
    # the levels of the filled log are the clean log's, within what the damage removed (the 2 Hz rotation's RMS)
    assert row["vib_control_gyro_x_mean"] == pytest.approx(row0["vib_control_gyro_x_mean"], rel=0.05)

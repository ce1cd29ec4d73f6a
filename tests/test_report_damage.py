"""A damaged log through the report (issue 25's "report on a damaged log", issue 23's "no chapter fails on a log
load_log accepts"): a ULog written per the format's specification (tests/flightlog_writers.py) with known signals,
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

FS = 250.0
#: sensor_combined records whose accelerometer x gets 1e30 m/s² (the first one, and a run of three)
MASKED = (0, 400, 401, 402, 900)
#: the record whose timestamp is corrupted (1.5e13 s: the issue's "15996785876466.0 s long")
CORRUPT_TIME = 1200


def _records(data: bytes, msg_id: int) -> tuple[list[int], int]:
    """Byte offsets of the ULog data messages of ``msg_id``, and the offset of the first data message (walking the
    messages per the ULog specification: 16-byte file header, then uint16 size, uint8 type, payload)."""
    pos, offsets, first = 16, [], None
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        if kind == ord("D"):
            first = pos if first is None else first
            if struct.unpack_from("<H", data, pos + 3)[0] == msg_id:
                offsets.append(pos)
        pos += 3 + size
    return offsets, first


def _damaged(tmp_path):
    clean = fw.write_ulog(tmp_path / "clean.ulg", fs=FS, seconds=6.0)
    raw = clean.read_bytes()
    offsets, first = _records(raw, 0)                    # sensor_combined is the first topic added
    b = bytearray(fuzzing.damage(raw, "zero4k", np.random.default_rng(5), protect=first))
    zeroed = [i for i in range(len(raw)) if b[i] != raw[i]]
    touched = {k for k, o in enumerate(offsets) if zeroed and zeroed[0] - 64 <= o <= zeroed[-1]}
    assert touched and not touched & {*MASKED, CORRUPT_TIME}, "the zeroed block must miss the records set by hand"
    for k in MASKED:    # payload: msg_id (2), timestamp (8), gyro (12), integral_dt (4), acc timestamp_relative (4)
        o = offsets[k] + 3 + 2 + 28
        b[o:o + 4] = struct.pack("<f", 1e30)
    o = offsets[CORRUPT_TIME] + 3 + 2
    b[o:o + 8] = struct.pack("<Q", 15_000_000_000_000_000_000)
    path = tmp_path / "damaged.ulg"
    path.write_bytes(bytes(b))
    return clean, path


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def test_a_damaged_log_goes_through_every_chapter_and_its_first_page_says_what_was_lost(tmp_path):
    clean, path = _damaged(tmp_path)
    ref = _quiet(load_log, clean)
    log = _quiet(load_log, path)
    dmg = log.attrs["damage"]
    assert dmg["values_masked"] == len(MASKED) and dmg["records_dropped"] >= 1 and dmg["resyncs"] >= 1
    assert dmg["bytes_skipped"] >= 4000                  # the zeroed block (4096 bytes, less any tail it covered)
    # load_log keeps the NaN where the values were masked: a user sees them
    assert np.isnan(log["acc_x"]).sum() == len(MASKED) and not np.isnan(log["acc_y"]).any()
    assert sanity.masked_values(log) == len(MASKED)

    # every chapter, in this process: no exception, no warning of its own, no path on a page
    runs, skipped, notes = run_chapters(path)
    check_pages(runs, skipped, notes, tmp_path)
    assert not skipped and set(runs) == {c.notebook for c in report.CHAPTERS if c.kind == "motion"}

    # the first page: the damage sentence scan gives, the fill note, no absurd duration
    facts, table, all_notes = report.first_page({"motion": path}, {path: log},
                                                {k: r.glued for k, r in runs.items()}, skipped, notes)
    f = facts["motion"]
    sentence = sanity.summary(dmg)[1]
    assert f["damage"].lower() == sentence.lower() and f"{len(MASKED)} values beyond" in f["damage"]
    span = ref.index[-1] - ref.index[0]
    assert abs(f["duration"] - (span + 1 / FS)) < 1.5 / FS          # the corrupted timestamp stretched nothing
    assert f["samples"] <= len(ref)
    fill = [n for n in all_notes if "set to NaN" in n and "linear interpolation" in n]
    assert len(fill) == 1 and f"{len(MASKED)} gyro/accelerometer values of damaged.ulg" in fill[0]
    page = summary.intro_page(facts, table, all_notes, list(runs))
    assert sentence.split(":")[0] in page.lower()
    assert not re.findall(r"(?<!to )\bnan\b", page, flags=re.I), "a NaN number on the first page"
    assert "1.5e13" not in page and "15000000000000" not in page


def test_the_chapters_fill_masked_values_by_linear_interpolation(tmp_path):
    clean, path = _damaged(tmp_path)
    raw, ref = _quiet(load_log, path), _quiet(load_log, clean)
    one = _quiet(data.load, path)                  # what every chapter analyses
    assert sanity.masked_values(one) == 0 and one.attrs["masked_filled"]["values"] == len(MASKED)
    assert one.attrs["masked_filled"]["rule"] == sanity.MASK_FILL_RULE
    assert np.isnan(raw["acc_x"]).sum() == len(MASKED)           # the reader's frame is left as it was
    at = np.flatnonzero(np.isnan(raw["acc_x"].to_numpy()))
    # truth: the written signal has acc_x = 0 throughout, so any interpolation between valid samples gives 0; the
    # first record has no valid sample before it and takes the next one's value
    assert np.all(one["acc_x"].to_numpy()[at] == 0.0)
    # the undamaged columns are untouched; the samples not masked are the reader's
    keep = ~np.isnan(raw["acc_x"].to_numpy())
    np.testing.assert_array_equal(one["acc_x"].to_numpy()[keep], raw["acc_x"].to_numpy()[keep])
    np.testing.assert_array_equal(one["gyro_x"].to_numpy(), raw["gyro_x"].to_numpy())
    t = one.index.to_numpy()
    gx, _ = fw.signal(t - 1.0, 6000.0)        # the written 2 Hz gyro signal (the ULog's clock starts at 1 s)
    assert np.max(np.abs(one["gyro_x"].to_numpy() - gx[:, 0])) < 1e-6
    assert len(ref) - len(one) < 80               # the zeroed block lost ~4 KiB of records (54 bytes each), no more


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

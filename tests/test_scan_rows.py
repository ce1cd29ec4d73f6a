"""imuvib scan's row rules (issue 23 item 8): a row for every file with a log suffix (an error row when it is empty
or junk), none for a file that is a log by neither suffix nor content, a row per flight of a multi-flight blackbox
file, and clipping counted against the range the log states (else reported as unknown). Truth: the files written."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import scan as S  # noqa: E402

#: gyro_x samples written at 2000 °/s (the Betaflight gyro's full scale) and at 500 °/s (beyond the ADIS16405's
#: ±300 °/s, within the ±2000 °/s the log states)
AT_LIMIT, BEYOND_ADIS = 5, 40


_SIGNAL = fw.signal


def _signal_with_peaks(t, rpm):
    g, a = _SIGNAL(t, rpm)
    g[100:100 + AT_LIMIT, 0] = math.radians(2000.0)
    g[200:200 + BEYOND_ADIS, 0] = math.radians(500.0)
    return g, a


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("rows")
    orig = fw.signal
    fw.signal = _signal_with_peaks
    try:
        one = fw.write_blackbox(d / "one.bbl", fs=500.0, seconds=2.0).read_bytes()
        fw.signal = orig
        two = fw.write_blackbox(d / "x.bbl", fs=500.0, seconds=3.0).read_bytes()
    finally:
        fw.signal = orig
    (d / "x.bbl").unlink()
    (d / "one.bbl").unlink()
    (d / "flights.bbl").write_bytes(one + two + two)                          # three flights in one file
    fw.write_ulog(d / "px4.ulg", gap=None)
    for name in ("empty.ulg", "empty.bin", "empty.bag", "empty.bbl", "empty.csv"):
        (d / name).write_bytes(b"")
    (d / "junk.bin").write_bytes(np.random.default_rng(0).bytes(5000))
    (d / "README.md").write_text("Logs, notes, and more: see below, please.\n\n| a | b |\n")
    (d / "setup.yaml").write_text("comment: VI-Sensor IMU (ADIS16448), XGYRO, YGYRO, ZGYRO\nrate: 200\n")
    (d / "notes").write_text("time,gyro,acc\n1,2,3\n")                       # delimited text without a log suffix
    (d / "copy_of_flight").write_bytes(one)                                   # a log by content, no suffix
    return d


def test_row_rules(folder):
    found = sorted(str(p.relative_to(folder)) for p in S.find_logs(folder))
    assert found == ["copy_of_flight", "empty.bag", "empty.bbl", "empty.bin", "empty.csv", "empty.ulg",
                     "flights.bbl", "junk.bin", "px4.ulg"]
    rows = [r for p in S.find_logs(folder) for r in S.summarize_file(p, folder)]
    by = {(r["path"], r["flight"]): r for r in rows}
    for name in ("empty.ulg", "empty.bin", "empty.bag", "empty.bbl", "empty.csv", "junk.bin"):
        assert by[(name, "")]["verdict"] == "error" and by[(name, "")]["error"], name
    flights = [r for r in rows if r["path"] == "flights.bbl"]
    assert [r["flight"] for r in flights] == ["log1", "log2", "log3"]
    assert [r["n_samples"] for r in flights] == [1000, 1500, 1500]
    assert all(r["verdict"] != "error" for r in flights)


def test_clipping_against_the_stated_range(folder):
    first = S.summarize(folder / "flights.bbl", folder, stream="log1/gyroADC", flight="log1")
    # counted against ±2000 °/s (Betaflight's full scale), not the ADIS16405's ±300 °/s: only the samples at 2000
    assert first["clip_gyro"] == AT_LIMIT
    assert "2000" in first["clip_range_gyro"]
    assert first["clip_acc"] == 0 and "±16 g" in first["clip_range_acc"]         # acc_1G 2048: ±16 g
    other = S.summarize(folder / "flights.bbl", folder, stream="log2/gyroADC", flight="log2")
    assert other["clip_gyro"] == 0
    px4 = S.summarize(folder / "px4.ulg", folder)                              # PX4 states no range
    assert math.isnan(px4["clip_gyro"]) and px4["clip_range_gyro"] == "unknown"
    assert "clipping of the gyro not counted" in px4["warnings"]
    assert "clipped" not in px4["verdict"]


def test_scan_writes_a_row_and_json_per_flight(folder, tmp_path):
    table = S.scan(folder, tmp_path / "s.parquet", jobs=1)
    assert len(table) == 11                                                     # 9 files, 3 flights in one
    assert (tmp_path / "s" / "flights.bbl#log3.json").exists()
    assert not (table["path"] == "README.md").any()


def test_px4_clipping_is_the_firmware_count(tmp_path):
    """A ULog with vehicle_imu_status counters that grow by known amounts: the scan row gives the increase, summed
    over the axes, for the stream's IMU (instance 0 for sensor_combined), not a count against any assumed range."""
    import struct

    w = fw.ULogWriter()
    w.format(fw.SENSOR_COMBINED)
    w.format("vehicle_imu_status:uint64_t timestamp;uint32_t[3] accel_clipping;uint32_t[3] gyro_clipping;")
    sc, st0, st1 = w.add("sensor_combined"), w.add("vehicle_imu_status", 0), w.add("vehicle_imu_status", 1)
    t = 1.0 + np.arange(1000) / 250.0
    g, a = fw.signal(t - 1.0, 6000.0)
    rows = [(t[k], sc, struct.pack("<Q3fIi3fI", int(round(t[k] * 1e6)), *g[k], 4000, 0, *a[k], 4000))
            for k in range(len(t))]
    for j, tk in enumerate(1.0 + np.arange(0, 4.0, 0.1)):
        acc0 = (5 + j, 5 + 2 * j, 5 + 3 * j)                # grows by 39, 78, 117 over the 40 messages
        rows.append((tk, st0, struct.pack("<Q6I", int(tk * 1e6), *acc0, 7, 7, 7 + j)))
        rows.append((tk, st1, struct.pack("<Q6I", int(tk * 1e6), 1000 * j, 0, 0, 0, 0, 0)))
    for _, mid, payload in sorted(rows, key=lambda r: r[0]):
        w.data(mid, payload)
    p = tmp_path / "clip.ulg"
    p.write_bytes(w.bytes())
    row = S.summarize(p, tmp_path)
    assert row["clip_acc"] == 39 + 78 + 117 and row["clip_gyro"] == 39
    assert "PX4" in row["clip_range_acc"]

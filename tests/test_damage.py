"""Damaged logs: every reader gives data (with a warning and ``attrs["damage"]``) or a LogFormatError, never another
exception; the data keep the sanity rules; a damaged byte costs only the records it touches.

Truth: logs written here with the formats' own writers (tests/flightlog_writers.py: struct per the format
specifications, rosbags' writers) with known record counts and signals, damaged by tests/fuzzing.py (seeded)."""

from __future__ import annotations

import collections
import shutil
import struct
import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402
import fuzzing  # noqa: E402

from imuvib import io  # noqa: E402
from imuvib.formats import sanity  # noqa: E402
from imuvib.schema import LogFormatError, make_log  # noqa: E402

SHARED = Path(fuzzing.os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared"))
FLIGHTLOGS = SHARED / "data" / "flightlogs"


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def _fixture(kind: str, tmp: Path) -> Path:
    if kind == "ulog":
        return fw.write_ulog(tmp / "a.ulg", seconds=1.5, gap=None)
    if kind == "dataflash":
        return fw.write_dataflash(tmp / "a.bin", seconds=2.0, bursts=1)
    if kind == "ros1":
        return fw.write_ros(tmp / "a.bag", "ros1", seconds=1.0)
    if kind == "mcap":
        src = next(fw.write_ros(tmp / "m", "ros2-mcap", seconds=1.0).glob("*.mcap"))
        return Path(shutil.copy(src, tmp / "plain.mcap"))
    if kind == "ros2-sqlite":
        return next(fw.write_ros(tmp / "s", "ros2", seconds=1.0).glob("*.db3"))
    if kind == "blackbox":
        return fw.write_blackbox(tmp / "a.bbl", seconds=0.5)
    if kind in ("project-csv", "parquet"):
        t = np.arange(1000) / 200.0
        gyro, acc = fw.signal(t, 6000.0)
        log = make_log(t, gyro=gyro, acc=acc, fs=200.0, sensor="s", source="x", description="d")
        return io.save_log(log, tmp / ("a.imuvib.csv" if kind == "project-csv" else "a.parquet"))
    if kind == "euroc":
        t = 1_403_636_579_758_555_392 + np.arange(1000) * 5_000_000
        gyro, acc = fw.signal((t - t[0]) * 1e-9, 6000.0)
        p = tmp / "data.csv"
        p.write_text("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                     "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n"
                     + "".join(f"{k}," + ",".join(f"{v:.6f}" for v in (*g, *a)) + "\n"
                               for k, g, a in zip(t, gyro, acc)))
        return p
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["ulog", "dataflash", "ros1", "mcap", "ros2-sqlite", "blackbox", "project-csv",
                                  "parquet", "euroc"])
def test_fuzz_only_data_or_format_error(kind, tmp_path):
    # 100 seeded damaged copies of each kind of damage in turn: a LogFormatError or a log that keeps the rules
    p = _fixture(kind, tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    if kind == "ros2-sqlite":                   # the bag is its directory: damage the database, load the directory
        ref = _quiet(io.load_log, p.parent)
        data, rng, counts = p.read_bytes(), np.random.default_rng(7), collections.Counter()
        for k in range(100):
            p.write_bytes(fuzzing.damage(data, fuzzing.KINDS[k % 5], rng, protect=100))
            res, detail = fuzzing.outcome(p.parent, ref)
            counts[res] += 1
            assert res in ("data", "format"), f"{fuzzing.KINDS[k % 5]}: {res}: {detail}"
        p.write_bytes(data)
    else:
        counts = fuzzing.fuzz(p, out, 100, seed=zlib.crc32(kind.encode()))
        bad = {r: counts.examples.get(r) for r in ("other", "insane") if counts[r]}
        assert not bad, f"{kind}: {dict(counts)}: {bad}"
    # a text log's bad byte is an error naming its line; the project's Parquet checks a CRC of every page
    if kind not in ("project-csv", "euroc", "parquet"):
        assert counts["data"] >= 20, dict(counts)    # much of the damage leaves a readable log


def _zero_tail(src: Path, n: int, dst: Path) -> Path:
    """A copy of ``src`` at ``dst`` whose last ``n`` bytes are zeros (where a bag's index or summary is)."""
    data = bytearray(src.read_bytes())
    data[-n:] = bytes(n)
    dst.write_bytes(bytes(data))
    return dst


def _records(log_path, stream=None):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        log = io.load_log(log_path, stream=stream)
    return log, [str(x.message) for x in w]


def _dataflash_10k(path: Path) -> tuple[Path, list]:
    """10 000 IMU records at 100 Hz (known values), and the byte offset of each."""
    w = fw.DataFlashWriter()
    w.fmt(130, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
    starts = []
    for k in range(10_000):
        starts.append(len(w.out))
        w.rec("IMU", 1_000_000 + k * 10_000, 0, 0.01 * (k % 7), 0.0, 0.0, 0.0, 0.0, -fw.G0)
    path.write_bytes(bytes(w.out))
    return path, starts


def test_dataflash_one_flipped_byte_costs_at_most_its_record(tmp_path):
    p, starts = _dataflash_10k(tmp_path / "k.bin")
    data = p.read_bytes()
    rng = np.random.default_rng(3)
    q = tmp_path / "d.bin"
    heads = [starts[int(i)] + int(j) for i, j in zip(rng.integers(1, 10_000, 15), rng.integers(0, 3, 15))]
    bodies = [int(x) for x in rng.integers(starts[1], len(data), 15)]
    for pos in heads + bodies:
        b = bytearray(data)
        b[pos] ^= 1 << int(rng.integers(0, 8))
        q.write_bytes(bytes(b))
        log, _ = _records(q)
        # the record holding the byte may be lost (a head or time byte) or keep a wrong value; no other one
        assert len(log) >= 9_999, (pos, len(log), log.attrs["damage"])
        t = np.asarray(log.index)
        assert np.all(np.diff(t) > 0) and t[-1] - t[0] <= 99.99 + 1e-6


def test_dataflash_two_hundred_flipped_bytes_lose_little(tmp_path):
    # the issue: 200 flipped bytes lost up to 96 % of a log (pymavlink stopped at the first unknown type)
    p, starts = _dataflash_10k(tmp_path / "k.bin")
    data = bytearray(p.read_bytes())
    rng = np.random.default_rng(11)
    for pos in rng.integers(200, len(data), 200):
        data[pos] ^= 0xFF
    q = tmp_path / "d.bin"
    q.write_bytes(bytes(data))
    log, warns = _records(q)
    assert len(log) >= 10_000 - 2 * 200          # at most the records the 200 bytes touch (and a neighbour each)
    d = log.attrs["damage"]
    assert d["records"] >= len(log) and d["resyncs"] > 0 and any("damaged" in w for w in warns)
    assert not any(w.count("damaged") > 1 for w in warns)


def _ulog_10k(path: Path) -> Path:
    w = fw.ULogWriter()
    w.format(fw.SENSOR_COMBINED)
    sc = w.add("sensor_combined")
    for k in range(10_000):
        w.data(sc, struct.pack("<Q3fIi3fI", 1_000_000 + k * 4000, 0.01 * (k % 7), 0, 0, 4000, 0, 0, 0, -fw.G0,
                               4000))
    path.write_bytes(w.bytes())
    return path


def test_ulog_one_flipped_byte_in_the_data_costs_at_most_its_record(tmp_path):
    p = _ulog_10k(tmp_path / "k.ulg")
    data = p.read_bytes()
    rng = np.random.default_rng(5)
    q = tmp_path / "d.ulg"
    lost = []
    for pos in rng.integers(len(data) - 10_000 * 49, len(data), 40):    # 49 bytes a data message
        b = bytearray(data)
        b[int(pos)] ^= 1 << int(rng.integers(0, 8))
        q.write_bytes(bytes(b))
        try:
            log, _ = _records(q)
        except LogFormatError:
            lost.append(10_000)
            continue
        t = np.asarray(log.index)
        assert np.all(np.diff(t) > 0) and t[-1] - t[0] <= 39.996 + 1e-6
        assert np.isfinite(log[["acc_x", "acc_y", "acc_z"]].to_numpy()).sum() >= 3 * len(log) - 3
        lost.append(10_000 - len(log))
    # a flip in a message's header loses that message (the scan resynchronises at the next one); in its data, a
    # value or a timestamp out of line
    assert max(lost) <= 1, lost


def test_blackbox_bad_header_of_one_flight_loses_that_flight_only(tmp_path):
    one = fw.write_blackbox(tmp_path / "one.bbl", seconds=0.3).read_bytes()
    good = io.load_log(tmp_path / "one.bbl")
    bad = bytearray(one)
    k = bad.index(b"Field I encoding:")
    bad[k:k + 5] = b"\xff\xfe\x00\x01\x02"                  # the first flight's frame definitions are unreadable
    p = tmp_path / "three.bbl"
    p.write_bytes(bytes(bad) + one + one)
    streams = _quiet(io.list_streams, p)
    assert streams["stream"].tolist() == ["log2/gyroADC", "log3/gyroADC"]
    log = _quiet(io.load_log, p, stream="log3/gyroADC")
    assert len(log) == len(good)
    np.testing.assert_array_equal(log["gyro_x"].to_numpy(), good["gyro_x"].to_numpy())


def test_ros1_bad_chunk_loses_that_chunk_only(tmp_path):
    from rosbags.rosbag1 import Writer

    p = tmp_path / "c.bag"
    store = __import__("rosbags.typesys", fromlist=["get_typestore"]).get_typestore(
        __import__("rosbags.typesys", fromlist=["Stores"]).Stores.ROS1_NOETIC)
    Imu = store.types["sensor_msgs/msg/Imu"]
    H, T, V, Q = (store.types[n] for n in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time",
                                           "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Quaternion"))
    n = 600
    w = Writer(p)
    w.set_compression(Writer.CompressionFormat.BZ2)
    w.chunk_threshold = 20_000                                   # several chunks
    with w:
        c = w.add_connection("/imu", Imu.__msgtype__, typestore=store)
        for k in range(n):
            ns = 1_000_000_000 + k * 10_000_000
            msg = Imu(header=H(seq=k, stamp=T(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="imu"),
                      orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=np.zeros(9),
                      angular_velocity=V(x=0.1, y=0.0, z=0.0), angular_velocity_covariance=np.zeros(9),
                      linear_acceleration=V(x=0.0, y=0.0, z=fw.G0), linear_acceleration_covariance=np.zeros(9))
            w.write(c, ns, store.serialize_ros1(msg, Imu.__msgtype__))
    data = bytearray(p.read_bytes())
    chunks = [m.start() for m in __import__("re").finditer(b"BZh91AY&SY", bytes(data))]
    assert len(chunks) >= 3
    data[chunks[1] + 40] ^= 0xFF                                 # inside the second chunk's compressed stream
    q = tmp_path / "d.bag"
    q.write_bytes(bytes(data))
    log, warns = _records(q)
    d = log.attrs["damage"]
    assert 0 < d["records_dropped"] < n / 2 and len(log) == n - d["records_dropped"]
    assert len(log) >= n - n // (len(chunks) - 1) - 1


@pytest.mark.parametrize("kind", ["ulog", "dataflash", "ros1", "blackbox"])
def test_cut_at_half_loads_with_a_warning(kind, tmp_path):
    p = _fixture(kind, tmp_path)
    stream = "IMU[0]" if kind == "dataflash" else None     # (its one batch-sampler burst is all in one place)
    full = _quiet(io.load_log, p, stream=stream)
    data = p.read_bytes()
    q = tmp_path / ("half" + p.suffix)
    q.write_bytes(data[:len(data) // 2])
    try:
        log, warns = _records(q, stream)
    except LogFormatError as e:             # a ROS 1 bag's index is at its end: cut, it is unreadable, and says so
        assert kind == "ros1" and str(q) in str(e)
        return
    assert warns and 0.2 * len(full) < len(log) < len(full)


@pytest.mark.parametrize("kind", ["ulog", "dataflash", "blackbox"])
def test_twenty_flipped_bytes_cost_under_ten_percent(kind, tmp_path):
    p = fw.write_ulog(tmp_path / "a.ulg", gap=None) if kind == "ulog" else _fixture(kind, tmp_path)
    full = _quiet(io.load_log, p)
    data = bytearray(p.read_bytes())
    rng = np.random.default_rng(2)
    for pos in rng.integers(len(data) // 10, len(data), 20):
        data[pos] ^= 1 << int(rng.integers(0, 8))
    q = tmp_path / ("f" + p.suffix)
    q.write_bytes(bytes(data))
    log = _quiet(io.load_log, q)
    assert len(log) >= 0.9 * len(full)


def test_masked_values_load_save_and_are_counted(tmp_path):
    p, starts = _dataflash_10k(tmp_path / "k.bin")
    data = bytearray(p.read_bytes())
    # record 500's AccX (after TimeUS 8, I 1, three gyro floats 12): 1e30 m/s², no accelerometer reads that
    data[starts[500] + 3 + 21:starts[500] + 3 + 25] = struct.pack("<f", 1e30)
    p.write_bytes(bytes(data))
    log, warns = _records(p)
    assert len(log) == 10_000 and np.isnan(log["acc_x"].iloc[500]) and log.attrs["damage"]["values_masked"] == 1
    assert any("beyond the sensor's range" in w for w in warns)
    back = _quiet(io.load_log, io.save_log(log, tmp_path / "k.imuvib.csv"))
    assert np.isnan(back["acc_x"].iloc[500]) and back.attrs["damage"]["values_masked"] == 1


def test_time_rule_closed_cases():
    t = np.arange(1000) / 100.0
    cases = {
        "clean": (t, 1000),
        "last stamp corrupted far ahead": (np.r_[t, 1.5e13], 1000),
        "first stamp corrupted far back": (np.r_[-1e6, t], 1000),
        "one stamp far ahead inside": (np.r_[t[:500], 1e9, t[500:]], 1000),
        "a block from earlier copied in": (np.r_[t[:300], t[100:150], t[300:]], 1000),
        "a block from later copied in": (np.r_[t[:300], t[600:650], t[300:]], 1000),
        "a real gap the data agree with": (np.r_[t[:500], t[500:] + 2.0], 1000),
        "a zeroed block": (np.r_[t[:300], np.zeros(40), t[300:]], 1000),
    }
    for name, (x, n) in cases.items():
        keep = sanity.time_keep(x)
        assert keep.sum() == n, name
        assert np.all(np.diff(x[keep]) > 0), name
        assert x[keep][-1] - x[keep][0] <= 11.99 + 1e-9, name


def test_summary_sentence():
    counts, s = sanity.summary(None)
    assert s == "no damage found" and counts["records_dropped"] == 0
    counts, s = sanity.summary({"records_dropped": 600, "records": 1000, "bytes_skipped": 4096, "resyncs": 3})
    assert s.startswith("most of the records are damaged") and "600 of 1000" in s and "4096 bytes" in s
    counts, s = sanity.summary({"records_dropped": 1, "records": 1000, "values_masked": 2})
    assert s.startswith("the log is damaged") and counts["values_masked"] == 2


def test_limits():
    lim = sanity.limits({}, "px4-ulog")
    assert lim.gyro == pytest.approx(2 * np.deg2rad(4000)) and lim.acc == pytest.approx(60 * fw.G0)
    assert sanity.limits({"acc_1G": 2048}, "betaflight-blackbox").acc == pytest.approx(16 * fw.G0)


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="../shared/data/flightlogs not present")
@pytest.mark.parametrize("rel", ["ulog/pyulog_sample_log_small.ulg", "dataflash/dronekit_log171.bin",
                                 "rosbag/imu_tools_sparkfun_razor.bag"])
def test_fuzz_real_logs(rel, tmp_path):
    # the real files damaged the same way, a few copies each (python tests/fuzzing.py N runs them all, N each)
    counts = fuzzing.fuzz(FLIGHTLOGS / rel, tmp_path, 4, seed=zlib.crc32(rel.encode()))
    bad = {r: counts.examples.get(r) for r in ("other", "insane") if counts[r]}
    assert not bad, f"{rel}: {dict(counts)}: {bad}"


def test_scan_row_carries_the_damage_counts(tmp_path):
    from imuvib import scan

    p, starts = _dataflash_10k(tmp_path / "k.bin")
    data = bytearray(p.read_bytes())
    for k in (100, 2000, 7000):                       # three records' heads broken: those three are lost
        data[starts[k]] ^= 0xFF
    p.write_bytes(bytes(data))
    row = scan.summarize(p)
    # each lost record is a one-sample dropout, filled by the stated rule (schema.FILL_RULE) and counted as such
    assert row["error"] == "" and row["n_samples"] == 10_000 and row["n_filled"] == 3
    assert row["damage_records"] >= 9_997 and row["damage_resyncs"] == 3 and row["damage_bytes_skipped"] == 3 * 36  # 3 + 8 + 1 + 24 bytes a record
    assert row["damage"].startswith("the log is damaged")


@pytest.mark.parametrize("kind", ["ulog", "dataflash", "ros1", "blackbox"])
def test_damaged_log_prints_nothing_and_gives_each_warning_once(kind, tmp_path, capfd):
    # pymavlink printed "bad header 0x.." lines from compiled code (past Python's sys.stderr) while a damaged .bin
    # loaded; nothing reaches the console now, and no warning repeats within one load
    p = _fixture(kind, tmp_path)
    data = fuzzing.damage(p.read_bytes(), "random50", np.random.default_rng(1), protect=400)
    q = tmp_path / ("d" + p.suffix)
    q.write_bytes(data)
    capfd.readouterr()
    try:
        _, warns = _records(q)
    except LogFormatError:
        warns = []
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert len(warns) == len(set(warns)), warns


def test_ros1_damaged_index_is_read_record_by_record(tmp_path):
    # the index (connections, chunk infos) is at the end of a ROS 1 bag: rosbags cannot open a bag whose index is
    # damaged or cut off; its chunks are then read one by one from the start
    p = _fixture("ros1", tmp_path)
    full = _quiet(io.load_log, p)
    q = _zero_tail(p, 300, tmp_path / "z.bag")
    log, warns = _records(q)
    assert any("read one by one" in w for w in warns)
    np.testing.assert_array_equal(log.index.to_numpy(), full.index.to_numpy())
    np.testing.assert_array_equal(log["gyro_x"].to_numpy(), full["gyro_x"].to_numpy())
    assert io.list_streams(q)["samples"].tolist() == [len(full)]


def test_parquet_damaged_row_group_loses_itself_only(tmp_path):
    from imuvib.formats import parquet as P

    t = np.arange(3000) / 100.0
    gyro, acc = fw.signal(t, 600.0)
    log = make_log(t, gyro=gyro, acc=acc, fs=100.0, sensor="s", source="x", description="d")
    p = P.write(log, tmp_path / "g.parquet", row_group_rows=1000)
    data = bytearray(p.read_bytes())
    meta = __import__("pyarrow.parquet", fromlist=["ParquetFile"]).ParquetFile(p).metadata
    col = meta.row_group(1).column(1)                          # gyro_x of the second row group
    data[col.data_page_offset + col.total_compressed_size - 100] ^= 0x10
    q = tmp_path / "d.parquet"
    q.write_bytes(bytes(data))
    back, warns = _records(q)
    assert len(back) == 2000 and back.attrs["damage"]["records_dropped"] == 1000
    np.testing.assert_array_equal(back.index.to_numpy(), np.r_[t[:1000], t[2000:]])
    assert any("row groups are damaged" in w for w in warns)


def test_mcap_damaged_summary_is_read_record_by_record(tmp_path):
    # a plain MCAP whose summary and end magic are damaged: rosbags cannot open it; its records are read in order
    p = _fixture("mcap", tmp_path)
    full = _quiet(io.load_log, p)
    q = _zero_tail(p, 400, tmp_path / "z.mcap")
    log, warns = _records(q)
    assert any("read one by one" in w for w in warns)
    np.testing.assert_array_equal(log.index.to_numpy(), full.index.to_numpy())
    np.testing.assert_array_equal(log["acc_y"].to_numpy(), full["acc_y"].to_numpy())


@pytest.mark.parametrize("rel", ["dataflash/amc_backend_log_80k.bin", "dataflash/dronekit_log171.bin",
                                 "dataflash/uob_2023-07-06_10-12-18.bin", None])
def test_dataflash_index_matches_pymavlink_on_undamaged_logs(rel, tmp_path):
    # the oracle: pymavlink's DFReader indexes an undamaged log; ours finds the same records of every type
    from pymavlink import DFReader

    from imuvib.formats import dataflash_index

    if rel is None:
        p = fw.write_dataflash(tmp_path / "a.bin", raw_fs=200.0)
    else:
        if not FLIGHTLOGS.is_dir():
            pytest.skip("../shared/data/flightlogs not present")
        p = FLIGHTLOGS / rel
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = DFReader.DFReader_binary(str(p), zero_time_base=False)
    size = p.stat().st_size                      # (pymavlink also lists a last record the end of the file cuts)
    theirs = {t: [x for x in o if x + r.formats[t].len <= size] for t, o in enumerate(r.offsets) if o}
    theirs = {t: o for t, o in theirs.items() if o}
    _, idx = dataflash_index.read_index(p)
    assert {t: o.tolist() for t, o in idx.offsets.items()} == theirs
    for t, fmt in idx.formats.items():
        if t in r.formats:
            assert (fmt.name, fmt.len, fmt.format, fmt.columns) == (r.formats[t].name, r.formats[t].len,
                                                                    r.formats[t].format, r.formats[t].columns)


def test_time_rule_keeps_a_logging_pause():
    # 60 s, a 100 s pause, 30 s more: a pause shorter than three times the rest is a gap, not damage
    t = np.r_[np.arange(6000) / 100.0, 160.0 + np.arange(3000) / 100.0]
    assert sanity.time_keep(t).all()
    # the same 30 s after a jump of 1000 s (a corrupted time base): left out
    t2 = np.r_[np.arange(6000) / 100.0, 1060.0 + np.arange(3000) / 100.0]
    assert sanity.time_keep(t2).sum() == 6000

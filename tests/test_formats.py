"""Flight-log readers on files written here with known signals (tests/flightlog_writers.py): units, axes, rate,
streams, RPM/throttle columns, gaps, bad input. Truth = the signal written (closed forms), not the reader."""

from __future__ import annotations

import shutil
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import formats, io  # noqa: E402
from imuvib.formats.streams import hold_onto  # noqa: E402
from imuvib.schema import contiguous_runs  # noqa: E402


def _amplitude(t, x, f):
    """Least-squares amplitude of a sine at f [Hz] in x(t)."""
    A = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    c = np.linalg.lstsq(A, x, rcond=None)[0]
    return float(np.hypot(c[0], c[1]))


def _peak_hz(x, fs):
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / fs)[np.argmax(spec)])


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


# ------------------------------------------------------------------------------------------------ PX4 ULog

def test_ulog_streams_default_is_the_raw_fifo(tmp_path):
    p = fw.write_ulog(tmp_path / "f.ulg", fifo_fs=1000.0)
    st = _quiet(io.list_streams, p)
    assert list(st.columns) == ["stream", "kind", "rate_hz", "samples", "duration_s", "default"]
    row = st.set_index("stream")
    assert row.loc["sensor_gyro_fifo[0]", "rate_hz"] == pytest.approx(1000.0, rel=1e-6)
    assert row.loc["sensor_gyro_fifo[0]", "samples"] == 4000           # 125 messages x 32 samples
    assert row.loc["sensor_combined[0]", "rate_hz"] == pytest.approx(250.0, rel=1e-6)
    assert st.loc[st["default"], "stream"].tolist() == ["sensor_gyro_fifo[0]"]
    log = _quiet(io.load_log, p)
    assert log.attrs["stream"] == "sensor_gyro_fifo[0]" and log.attrs["kind"] == "raw"
    assert log.attrs["format"] == "px4-ulog"
    t = np.asarray(log.index) - 1.0
    assert np.median(np.diff(t)) == pytest.approx(1e-3, rel=1e-6)
    # the unrolled FIFO: 2 Hz rate about x [rad/s] (1e-3 rad/s per count), motor line at 6000 rpm = 100 Hz on y
    assert _amplitude(t, log["gyro_x"].to_numpy(), fw.ROT_HZ) == pytest.approx(fw.ROT_AMP, rel=2e-3)
    # each sample at its own time: the values match the signal written at those times (to the 1e-3 count)
    expected, _ = fw.signal(t, 6000.0)
    assert t[0] == pytest.approx(0.0, abs=1e-6)
    assert np.max(np.abs(log["gyro_x"].to_numpy() - expected[:, 0])) <= 0.5e-3 + 1e-6
    assert _peak_hz(log["acc_y"].to_numpy(), 1000.0) == pytest.approx(100.0, abs=0.5)
    assert log["acc_z"].mean() == pytest.approx(-fw.G0, abs=0.01)


def test_ulog_sensor_combined_units_rpm_throttle_gap(tmp_path):
    p = fw.write_ulog(tmp_path / "s.ulg", gap=(1.0, 1.2))
    with pytest.warns(UserWarning, match="gap"):
        log = io.load_log(p, stream="sensor_combined[0]")
    assert log.attrs["fs"] == pytest.approx(250.0, rel=1e-6)
    assert len(log.attrs["gaps"]) == 1
    a, b = log.attrs["gaps"][0]
    assert a == pytest.approx(1.0 + 1.0 - 1 / 250, abs=1e-5) and b == pytest.approx(1.0 + 1.2, abs=1e-5)
    for k in range(4):
        assert np.nanmax(np.abs(log[f"rpm_{k + 1}"] - (6000 + 100 * k))) == 0
    assert np.allclose(log["throttle"], 0.4, atol=1e-6)
    t = np.asarray(log.index) - 1.0
    assert _amplitude(t, log["gyro_x"].to_numpy(), fw.ROT_HZ) == pytest.approx(fw.ROT_AMP, rel=1e-5)
    assert log.attrs["params"]["IMU_GYRO_RATEMAX"] == 400.0
    assert log.attrs["frame"]["rotation"] == np.eye(3).tolist()


def test_ulog_without_esc_has_no_rpm(tmp_path):
    log = _quiet(io.load_log, fw.write_ulog(tmp_path / "n.ulg", esc=False))
    assert not [c for c in log.columns if c.startswith("rpm")]


def test_ulog_truncated_warns_and_keeps_data(tmp_path):
    p = fw.write_ulog(tmp_path / "t.ulg", truncate_at=0.6, gap=None)
    with pytest.warns(UserWarning, match="ends inside a message"):
        log = io.load_log(p)
    assert 0 < len(log) < 1000


def test_ulog_damaged_header_is_a_format_error(tmp_path):
    p = fw.write_ulog(tmp_path / "h.ulg", truncate_at=0.0003)
    with pytest.raises(io.LogFormatError, match=r"h\.ulg"):
        io.load_log(p)


# ------------------------------------------------------------------------------------------ ArduPilot DataFlash

def test_dataflash_batch_bursts_are_segments(tmp_path):
    p = fw.write_dataflash(tmp_path / "b.bin")
    st = io.list_streams(p).set_index("stream")
    assert st.loc["ISBH/gyro[0]", "kind"] == "raw" and bool(st.loc["ISBH/gyro[0]", "default"])
    assert st.loc["IMU[0]", "kind"] == "filtered" and st.loc["IMU[0]", "rate_hz"] == pytest.approx(50.0)
    with pytest.warns(UserWarning, match="2 gap"):
        log = io.load_log(p)
    assert log.attrs["format"] == "ardupilot-dataflash" and log.attrs["stream"] == "ISBH/gyro[0]"
    assert log.attrs["fs"] == pytest.approx(2000.0)
    assert len(log) == 3 * 1024
    runs = contiguous_runs(log)
    assert [r.stop - r.start for r in runs] == [1024, 1024, 1024]
    starts = [float(log.index[r.start]) for r in runs]
    assert np.allclose(starts, [2.5, 3.5, 4.5], atol=1e-6)                 # SampleUS of each burst
    t = np.asarray(log.index, float)
    expected, _ = fw.signal(t - 2.0, 6000.0)
    assert np.max(np.abs(log["gyro_x"] - np.round(expected[:, 0] * 1000) / 1000)) < 1e-12   # raw / mul
    for k in range(4):
        assert np.nanmax(np.abs(log[f"rpm_{k + 1}"] - (6000 + 100 * k))) == 0
    assert np.allclose(log["throttle"], 0.35, atol=1e-6)
    assert "companion" in log.attrs and log.attrs["params"]["INS_LOG_BAT_OPT"] == 0


def test_dataflash_post_filter_batch_is_filtered(tmp_path):
    st = io.list_streams(fw.write_dataflash(tmp_path / "f.bin", bat_opt=2)).set_index("stream")
    assert st.loc["ISBH/gyro[0]", "kind"] == "filtered"
    assert bool(st.loc["ISBH/gyro[0]", "default"])       # no raw stream: the highest rate of all


def test_dataflash_imu_stream_units(tmp_path):
    log = io.load_log(fw.write_dataflash(tmp_path / "i.bin"), stream="IMU[0]")
    assert log.attrs["kind"] == "filtered" and log.attrs["fs"] == pytest.approx(50.0)
    t = np.asarray(log.index) - 2.0
    assert _amplitude(t, log["gyro_x"].to_numpy(), fw.ROT_HZ) == pytest.approx(fw.ROT_AMP, rel=1e-5)
    assert log["acc_z"].mean() == pytest.approx(-fw.G0, abs=1e-5)


def test_dataflash_raw_gyr_acc_stream(tmp_path):
    p = fw.write_dataflash(tmp_path / "r.bin", raw_fs=1000.0, bursts=0, rpm=3000.0)
    st = io.list_streams(p).set_index("stream")
    assert st.loc["GYR[0]", "kind"] == "raw" and bool(st.loc["GYR[0]", "default"])
    with pytest.warns(UserWarning, match="cut at the ends"):          # the last gyro sample has no ACC after it
        log = io.load_log(p)
    assert log.attrs["stream"] == "GYR[0]" and log.attrs["fs"] == pytest.approx(1000.0)
    t = np.asarray(log.index) - 2.0
    gyro, acc = fw.signal(t, 3000.0)
    assert np.allclose(log["gyro_x"], gyro[:, 0], atol=1e-6)
    # ACC is logged half a sample later and interpolated onto the gyro times: a 50 Hz line, linear interpolation
    assert np.max(np.abs(log["acc_y"] - acc[:, 1])) < fw.VIB_AMP * (2 * np.pi * 50 / 1000) ** 2 / 8 * 1.05


def test_dataflash_truncated_says_how_much(tmp_path):
    p = fw.write_dataflash(tmp_path / "t.bin", truncate_bytes=300)
    with pytest.warns(UserWarning, match=r"bytes after the last complete record are lost"):
        log = io.load_log(p, stream="IMU[0]")
    assert len(log) > 150


def test_dataflash_unknown_stream_lists_streams(tmp_path):
    with pytest.raises(io.LogFormatError, match=r"IMU\[0\]"):
        io.load_log(fw.write_dataflash(tmp_path / "u.bin"), stream="IMU[7]")


# ----------------------------------------------------------------------------------------- ROS 1 / ROS 2 / MCAP

@pytest.mark.parametrize("kind, fmt", [("ros1", "ros1-bag"), ("ros2", "ros2-bag"), ("ros2-mcap", "ros2-bag")])
def test_ros_bags_flu_to_frd(tmp_path, kind, fmt):
    p = fw.write_ros(tmp_path / ("b.bag" if kind == "ros1" else "b"), kind)
    log = io.load_log(p)
    assert log.attrs["format"] == fmt and log.attrs["stream"] == "/imu/data"
    assert log.attrs["fs"] == pytest.approx(100.0, rel=1e-9)
    t = np.asarray(log.index)
    assert t[0] == 0 and log.attrs["t0_unix_s"] == pytest.approx(1.7e9)
    gyro, acc = fw.signal(t, fw.ROS_RPM)
    assert np.allclose(log[["gyro_x", "gyro_y", "gyro_z"]], gyro, atol=1e-12)
    assert np.allclose(log[["acc_x", "acc_y", "acc_z"]], acc, atol=1e-12)       # FLU +g up -> FRD -g
    assert log.attrs["frame"]["rotation"] == np.diag([1.0, -1.0, -1.0]).tolist()


def test_plain_mcap_and_misnamed_files(tmp_path):
    d = fw.write_ros(tmp_path / "m", "ros2-mcap")
    plain = tmp_path / "x" / "rec.dat"
    plain.parent.mkdir()
    shutil.copy(next(d.glob("*.mcap")), plain)
    log = io.load_log(plain)
    assert log.attrs["format"] == "mcap" and len(log) == 300
    bag = fw.write_ros(tmp_path / "r.bag", "ros1")
    other = tmp_path / "r.log"
    shutil.copy(bag, other)
    assert io.load_log(other).attrs["format"] == "ros1-bag"       # recognised from the content


def test_ros_several_topics_need_stream(tmp_path):
    p = fw.write_ros(tmp_path / "two.bag", "ros1", topics=("/imu/a", "/imu/b"))
    with pytest.raises(io.LogFormatError, match="several IMU topics"):
        io.load_log(p)
    assert io.load_log(p, stream="/imu/b").attrs["stream"] == "/imu/b"
    assert sorted(io.list_streams(p)["stream"]) == ["/imu/a", "/imu/b"]


def test_ros_bag_without_imu(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    String = store.types["std_msgs/msg/String"]
    p = tmp_path / "s.bag"
    with Writer(p) as w:
        c = w.add_connection("/chatter", String.__msgtype__, typestore=store)
        w.write(c, 1, store.serialize_ros1(String(data="hi"), String.__msgtype__))
    with pytest.raises(io.LogFormatError, match=r"no sensor_msgs/Imu topic.*/chatter"):
        io.load_log(p)


def test_ros_stamps_out_of_order_are_sorted_with_a_warning(tmp_path):
    p = fw.write_ros(tmp_path / "o.bag", "ros1", shuffle_stamps=True)
    with pytest.warns(UserWarning, match="go back in time"):
        log = io.load_log(p)
    assert np.all(np.diff(log.index) > 0) and len(log) == 300


# ------------------------------------------------------------------------------------------------ CSV readers

def _euroc(path, n=400, shuffle=False):
    t_ns = 1403715273262142976 + np.arange(n, dtype=np.int64) * 5_000_000
    if shuffle:
        t_ns[[5, 6]] = t_ns[[6, 5]]
    gyro, acc = fw.signal((t_ns - t_ns[0]) * 1e-9, 3000.0)
    with open(path, "w") as fh:
        fh.write("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                 "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n")
        for k in range(n):
            fh.write(f"{t_ns[k]}," + ",".join(repr(float(v)) for v in (*gyro[k], *acc[k])) + "\n")
    return path, gyro, acc


def test_euroc_sensor_frame_and_to_body(tmp_path):
    p, gyro, acc = _euroc(tmp_path / "data.csv")
    log = io.load_log(p)
    assert log.attrs["format"] == "euroc-csv" and "sensor frame" in log.attrs["frame"]["logged"]
    assert log.attrs["fs"] == pytest.approx(200.0, rel=1e-9)
    assert np.asarray(log.index)[1] == pytest.approx(0.005, abs=1e-12)
    assert np.allclose(log[["gyro_x", "gyro_y", "gyro_z"]], gyro)
    R = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rot = io.load_log(p, to_body=R)
    assert np.allclose(rot[["acc_x", "acc_y", "acc_z"]], acc @ R.T)
    assert rot.attrs["frame"]["to_body"] == R.tolist()
    with pytest.raises(ValueError, match="rotation"):
        io.load_log(p, to_body=np.diag([1.0, 1.0, -1.0]))


def test_csv_out_of_order_ns_is_an_error_naming_the_line(tmp_path):
    p, _, _ = _euroc(tmp_path / "o.csv", shuffle=True)
    with pytest.raises(io.LogFormatError, match=r"line 8: time goes backwards"):
        io.load_log(p)


def test_generic_csv_needs_a_mapping_and_converts_units(tmp_path):
    t = np.arange(300) / 100.0
    gyro, acc = fw.signal(t, 1200.0)
    df = pd.DataFrame({"ms": (t * 1000).round(6), **{f"rate {a} [deg/s]": np.degrees(gyro[:, k])
                                                       for k, a in enumerate("XYZ")},
                       **{f"accel {a}": acc[:, k] / fw.G0 for k, a in enumerate("XYZ")}})
    p = tmp_path / "logger.csv"
    df.to_csv(p, index=False)
    with pytest.raises(io.LogFormatError, match=r"columns found: 'ms', 'rate X \[deg/s\]'.*columns=\{\"gyro_x\""):
        io.load_log(p)
    cols = {**{f"gyro_{a.lower()}": f"rate {a} [deg/s]" for a in "XYZ"},
            **{f"acc_{a.lower()}": f"accel {a}" for a in "XYZ"}}
    with pytest.raises(io.LogFormatError, match=r"no \[unit\].*units="):
        io.load_log(p, columns=cols, time_column="ms", time_unit="ms")
    log = io.load_log(p, columns=cols, time_column="ms", time_unit="ms", units={"acc": "g"})
    assert log.attrs["format"] == "csv" and log.attrs["fs"] == pytest.approx(100.0, rel=1e-6)
    assert np.allclose(log[["gyro_x", "gyro_y", "gyro_z"]], gyro, atol=1e-12)
    assert np.allclose(log[["acc_x", "acc_y", "acc_z"]], acc, atol=1e-12)


# ------------------------------------------------------------------------------------------------------ blackbox

def test_blackbox_units_axes_and_erpm(tmp_path):
    p = fw.write_blackbox(tmp_path / "f.bbl", erpm_hundreds=(100, 110, 120, 130), poles=14)
    log = io.load_log(p)
    assert log.attrs["format"] == "betaflight-blackbox" and log.attrs["stream"] == "log1/gyroADC"
    assert log.attrs["kind"] == "filtered" and log.attrs["fs"] == pytest.approx(1000.0)
    t = np.asarray(log.index) - 1.0
    gyro, acc = fw.signal(t, 0.0)
    # integer °/s in the log: within half a degree per second of the FRD signal after FLU -> FRD
    assert np.max(np.abs(log[["gyro_x", "gyro_y", "gyro_z"]].to_numpy() - gyro)) <= np.radians(0.5) + 1e-12
    assert np.allclose(log[["acc_x", "acc_y", "acc_z"]], acc, atol=fw.G0 / 2048)
    # eRPM/100 in the log; mechanical rpm = eRPM / (poles / 2)
    for k, e in enumerate((100, 110, 120, 130)):
        assert np.allclose(log[f"rpm_{k + 1}"], e * 100 / 7)
    assert np.allclose(log["throttle"], 0.5)
    assert log.attrs["params"]["gyro_lowpass_hz"] == 200


def test_blackbox_reads_without_orangebox(tmp_path, monkeypatch):
    """imuvib's own decoder: a blackbox log reads with orangebox (GPL, the test oracle) unavailable."""
    monkeypatch.setitem(sys.modules, "orangebox", None)
    p = fw.write_blackbox(tmp_path / "x.bbl", seconds=0.5)
    log = io.load_log(p)
    assert log.attrs["format"] == "betaflight-blackbox" and len(log) == 500


def test_blackbox_missing_header_is_a_format_error(tmp_path):
    p = tmp_path / "h.bbl"
    p.write_bytes(b"H Product:Blackbox flight data recorder by Nicholas Sherlock\n")
    with pytest.raises(io.LogFormatError, match="header"):
        io.load_log(p)


# --------------------------------------------------------------------------- holding, runs, rate checks, round trip

def test_hold_onto_never_crosses_a_gap():
    t = np.r_[np.arange(0, 1, 0.01), np.arange(2, 3, 0.01)]          # 100 Hz with a 1 s gap
    held = hold_onto(t, [0.5, 2.5], [10.0, 20.0], max_age=np.inf)
    assert np.isnan(held[t < 0.5]).all() and (held[(t >= 0.5) & (t < 1)] == 10).all()
    assert np.isnan(held[(t >= 2) & (t < 2.5)]).all()                  # the value from before the gap is not used
    assert (held[t >= 2.5] == 20).all()
    stale = hold_onto(np.arange(0, 1, 0.01), [0.0, 0.1, 0.2], [1.0, 2.0, 3.0])
    assert np.isnan(stale[np.arange(0, 1, 0.01) > 0.2 + 0.25 + 1e-9]).all()   # 2.5 source periods at most


def test_contiguous_runs_from_gaps():
    t = np.r_[np.arange(10) * 0.1, 5 + np.arange(5) * 0.1]
    df = pd.DataFrame({"x": np.zeros(15)}, index=pd.Index(t, name="t"))
    df.attrs["fs"] = 10.0
    assert contiguous_runs(df) == [slice(0, 10), slice(10, 15)]
    assert contiguous_runs(df, min_samples=6) == [slice(0, 10)]


def test_check_rate_motor_line_folds():
    fs, rpm = 200.0, 9000.0                         # 150 Hz motor line above the 100 Hz Nyquist -> 50 Hz
    t = np.arange(400) / fs
    gyro, acc = fw.signal(t, 0.0)
    log = io.make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="", source="x", description="",
                      rpm_1=np.full(len(t), rpm))
    log.attrs["format"] = "px4-ulog"
    msgs = io.check_rate(log)
    assert any("folds to 50.0 Hz" in m for m in msgs)
    assert any("SDLOG_PROFILE" in m for m in msgs)
    fast = io.make_log(np.arange(2000) / 1000.0, gyro=np.zeros((2000, 3)), acc=np.zeros((2000, 3)), fs=1000.0,
                       sensor="", source="x", description="", rpm_1=np.full(2000, rpm))
    assert io.check_rate(fast) == []


def test_check_rate_irregular_and_gaps():
    rng = np.random.default_rng(1)
    t = np.cumsum(0.01 * (1 + 0.2 * rng.uniform(-1, 1, 500)))
    t = np.r_[t, t[-1] + 1 + t]
    log = _quiet(io.make_log, t, gyro=np.zeros((1000, 3)), acc=np.zeros((1000, 3)), fs=100.0, sensor="",
                 source="x", description="")
    msgs = io.check_rate(log)
    assert any("irregular sampling" in m for m in msgs) and any("1 gap(s)" in m for m in msgs)
    with pytest.raises(TypeError):
        io.check_rate(np.zeros(3))


def test_new_attrs_survive_save_and_load(tmp_path):
    log = _quiet(io.load_log, fw.write_ulog(tmp_path / "r.ulg"), stream="sensor_combined[0]")
    back = _quiet(io.load_log, io.save_log(log, tmp_path / "r.csv"))
    for key in ("params", "frame", "jitter", "stream", "kind", "format", "gaps", "dropouts"):
        assert back.attrs[key] == log.attrs[key], key
    assert list(back.columns) == list(log.columns)
    assert np.array_equal(back["rpm_2"].to_numpy(), log["rpm_2"].to_numpy(), equal_nan=True)


def test_registry_order():
    names = [m.FORMAT for m in formats.READERS]
    assert names[-1] == "csv"                              # any delimited text: only after every specific format
    assert names.index("euroc-csv") < names.index("adis16405-eval-csv")
    for fmt in ("px4-ulog", "ardupilot-dataflash", "ros1-bag", "ros2-bag", "mcap", "betaflight-blackbox"):
        assert fmt in names

"""The 15 real flight/IMU logs of ../shared/data/flightlogs: every one loads, and what the readers report agrees
with the facts its README lists (independent truth: the README's values come from the field's parsers and the
files' sources). Skipped when ../shared is absent."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from imuvib import io
from imuvib.schema import contiguous_runs

SHARED = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared"))
FLIGHTLOGS = SHARED / "data" / "flightlogs"
pytestmark = pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="../shared/data/flightlogs not present")

#: file -> (format, default stream, rate [Hz], samples or None, duration [s] or None)
FACTS = {
    "ulog/pyulog_sample.ulg": ("px4-ulog", "sensor_combined[0]", 250.0, None, 69.0),
    "ulog/pyulog_sample_log_small.ulg": ("px4-ulog", "sensor_combined[0]", 204.6, None, 6.5),
    "ulog/frrs_ekf_failure.ulg": ("px4-ulog", "sensor_combined[0]", 200.0, None, 79.6),
    "ulog/frrs_battery_brownout.ulg": ("px4-ulog", "sensor_combined[0]", 221.7, None, 76.1),
    "dataflash/dronekit_log171.bin": ("ardupilot-dataflash", "IMU[0]", 50.0, None, 242.6),
    "dataflash/amc_backend_log_80k.bin": ("ardupilot-dataflash", "ISBH/gyro[0]", 2000.3, 18 * 32, None),
    "dataflash/uob_2023-07-06_10-12-18.bin": ("ardupilot-dataflash", "ISBH/gyro[0]", 1975.0, None, None),
    "rosbag/imu_tools_ardrone_imu.bag": ("ros1-bag", "/ardrone/imu", 50.0, 4308, 92.4),
    "rosbag/imu_tools_sparkfun_razor.bag": ("ros1-bag", "/imu/data_raw", 69.0, 2144, 31.0),
    "rosbag/robot_localization_test2.bag": ("ros1-bag", "/imu/data", 50.0, 3061, 61.2),
    "blackbox/fcbb_LOG00037.BFL": ("betaflight-blackbox", "log1/debug", 1000.0, None, 17.0),
    "blackbox/fcbb_btfl_001.bbl": ("betaflight-blackbox", "log2/gyroADC", 500.0, None, 50.0),
    # the README's 151.3 s "incl. a 17.5 s jump" is orangebox's reading: it skips the log's first bytes (a logging
    # resume event) and yields 14 frames from nothing at t < 0; the log is 17.433 .. 151.272 s (blackbox_decode)
    "blackbox/fcbb_btfl_002.bbl": ("betaflight-blackbox", "log1/gyroADC", 500.0, 66640, 133.84),
    "csv/euroc_V1_01_easy_imu0.csv": ("euroc-csv", "euroc_V1_01_easy_imu0.csv", 200.0, 29120, 145.6),
}
INSTINCT = "csv/instinct_vn310_static_imu.csv"
INSTINCT_COLUMNS = {**{f"gyro_{a.lower()}": f"IMU::UncompGyro::{a} [rad/s]" for a in "XYZ"},
                    **{f"acc_{a.lower()}": f"IMU::UncompAccel::{a} [m/s^2]" for a in "XYZ"}}


def _load(rel, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        log = io.load_log(FLIGHTLOGS / rel, **kw)
    return log, [str(x.message) for x in w]


@pytest.mark.parametrize("rel", sorted(FACTS))
def test_real_log_loads_with_the_readme_facts(rel):
    fmt, stream, rate, samples, duration = FACTS[rel]
    log, _ = _load(rel)
    a = log.attrs
    assert (a["format"], a["stream"]) == (fmt, stream)
    assert a["fs"] == pytest.approx(rate, rel=2e-3)
    if samples is not None:     # the README counts messages; the reader adds the dropouts it fills
        assert len(log) == samples + a.get("filled", {}).get("samples", 0)
    t = np.asarray(log.index)
    if duration is not None:
        assert t[-1] - t[0] == pytest.approx(duration, abs=0.6)
    # at rest or hovering, the mean specific force points down in the body frame (z down): about -g
    if not rel.startswith(("csv/euroc", "rosbag/imu_tools_sparkfun")):
        assert -12.0 < log["acc_z"].mean() < -6.0
    for key in ("fs", "sensor", "source", "description", "format", "stream", "kind", "params", "gaps", "jitter",
                "frame"):
        assert key in a, key
    assert isinstance(io.check_rate(log), list)


def test_instinct_csv_needs_the_mapping_and_then_loads():
    with pytest.raises(io.LogFormatError, match="IMU::UncompGyro::X"):
        io.load_log(FLIGHTLOGS / INSTINCT)
    log, _ = _load(INSTINCT, columns=INSTINCT_COLUMNS, time_column="Time::TimeStartup [ns]")
    assert len(log) == 690 and log.attrs["fs"] == pytest.approx(20.0, rel=1e-6)
    assert np.asarray(log.index)[-1] - np.asarray(log.index)[0] == pytest.approx(34.45, abs=0.06)
    assert log[["gyro_x", "gyro_y", "gyro_z"]].std().max() < 0.001          # at rest (README)


def test_ulog_facts():
    small = io.list_streams(FLIGHTLOGS / "ulog/pyulog_sample_log_small.ulg").set_index("stream")
    assert small.loc["vehicle_angular_velocity[0]", "kind"] == "filtered"
    assert small.loc["vehicle_angular_velocity[0]", "rate_hz"] == pytest.approx(404, rel=0.02)
    log, _ = _load("ulog/pyulog_sample_log_small.ulg")
    p = log.attrs["params"]
    assert (p["IMU_GYRO_CUTOFF"], p["IMU_GYRO_RATEMAX"], p["SDLOG_PROFILE"]) == (40, 400, 11)
    assert max(b - a for a, b in log.attrs["gaps"]) == pytest.approx(0.161, abs=0.002)
    ekf, _ = _load("ulog/frrs_ekf_failure.ulg")
    assert [ekf[f"rpm_{k}"].max() for k in range(1, 5)] == [17485, 16242, 14400, 16028]
    long_gaps = [g for g in ekf.attrs["gaps"] if g[1] - g[0] > 0.05]
    assert len(long_gaps) == 2 and all(abs(g[0] - (long_gaps[0][0])) < 1 for g in long_gaps)
    sample, _ = _load("ulog/pyulog_sample.ulg")
    assert len([g for g in sample.attrs["gaps"] if 0.02 < g[1] - g[0] < 0.07]) == 6
    brown, _ = _load("ulog/frrs_battery_brownout.ulg")
    assert brown.attrs["gyro_fft"]["rate_hz"] == pytest.approx(15.9, rel=0.02)
    assert brown.attrs["params"]["IMU_GYRO_FFT_EN"] == 1


def test_dataflash_facts():
    old, _ = _load("dataflash/dronekit_log171.bin")
    assert io.list_streams(FLIGHTLOGS / "dataflash/dronekit_log171.bin")["stream"].tolist() == \
        ["IMU[0]", "IMU[1]", "IMU[2]"]
    big = max(old.attrs["gaps"], key=lambda g: g[1] - g[0])
    assert big[1] - big[0] == pytest.approx(2.02, abs=0.03) and big[0] == pytest.approx(72.6, abs=0.5)
    assert old.attrs["params"]["INS_GYRO_FILTER"] == 20
    amc, warns = _load("dataflash/amc_backend_log_80k.bin")
    assert len(amc.attrs["params"]) == 1077 and amc.attrs["params"]["INS_LOG_BAT_OPT"] == 4
    assert any("incomplete" in w for w in warns)
    uob, _ = _load("dataflash/uob_2023-07-06_10-12-18.bin")
    assert uob.attrs["kind"] == "filtered"                        # INS_LOG_BAT_OPT 2: post-filter samples
    runs = contiguous_runs(uob)
    assert len(runs) == 77 and sum(r.stop - r.start == 1024 for r in runs) == 76
    # README: the mean spectrum of the post-filter gyro-x batches peaks near 125 Hz
    x = [uob["gyro_x"].to_numpy()[r] for r in runs if r.stop - r.start == 1024]
    spec = np.mean([np.abs(np.fft.rfft((s - s.mean()) * np.hanning(1024))) ** 2 for s in x], axis=0)
    f = np.fft.rfftfreq(1024, 1 / uob.attrs["fs"])
    band = f > 20
    assert f[band][np.argmax(spec[band])] == pytest.approx(125, abs=10)


def test_blackbox_facts():
    st = io.list_streams(FLIGHTLOGS / "blackbox/fcbb_btfl_001.bbl")
    assert st["stream"].tolist() == ["log1/gyroADC", "log2/gyroADC"] and st["samples"].iloc[0] == 98
    # fcbb_btfl_002 starts with a logging-resume event (iteration 4608, 17.433272 s) and its first I frame: no
    # jump, no time going back (orangebox's reading of it had both: see tests/test_blackbox_decode.py)
    b2, warns = _load("blackbox/fcbb_btfl_002.bbl")
    assert b2.index[0] == pytest.approx(17.433272) and b2.index[-1] == pytest.approx(151.271525)
    assert not b2.attrs["gaps"] and not any("repeats or goes back" in w for w in warns)
    bf, _ = _load("blackbox/fcbb_LOG00037.BFL")
    assert bf.attrs["kind"] == "raw" and bf.attrs["params"]["debug_mode"] == 6
    assert bf.attrs["params"]["gyro_lowpass_hz"] == 200
    filt, _ = _load("blackbox/fcbb_LOG00037.BFL", stream="log1/gyroADC")
    # the pre-filter gyro is the noisier of the two (the filters remove vibration)
    assert bf["gyro_x"].diff().std() > filt["gyro_x"].diff().std()


@pytest.mark.parametrize("rel", ["ulog/pyulog_sample.ulg", "blackbox/fcbb_btfl_001.bbl",
                                 "rosbag/imu_tools_sparkfun_razor.bag", "rosbag/robot_localization_test2.bag",
                                 "rosbag/imu_tools_ardrone_imu.bag"])
def test_gyro_and_accelerometer_agree_on_the_body_axes(rel):
    # independent truth from the log's own physics: the tilt the gyros integrate (roll from x, pitch from y) must
    # follow the tilt the accelerometers see of gravity (x forward, y right, z down: φ = atan2(−f_y, −f_z),
    # θ = atan2(f_x, √(f_y² + f_z²))) in the 0.1–1 Hz band, where these logs move slowly enough. A mirrored or
    # swapped axis in a reader's frame conversion makes a correlation negative (Betaflight's x/y were assumed)
    from scipy import signal

    log, _ = _load(rel)
    fs = log.attrs["fs"]
    f = log[["acc_x", "acc_y", "acc_z"]].to_numpy()
    g = log[["gyro_x", "gyro_y", "gyro_z"]].to_numpy()
    assert np.median(f[:, 2]) < -5.0  # z down: gravity's reaction reads −g on z at rest and in hover
    sos = signal.butter(2, [0.1, 1.0], btype="band", fs=fs, output="sos")
    tilt_acc = [np.arctan2(-f[:, 1], -f[:, 2]), np.arctan2(f[:, 0], np.hypot(f[:, 1], f[:, 2]))]
    tilt_gyro = [np.cumsum(g[:, 0]) / fs, np.cumsum(g[:, 1]) / fs]
    for name, a, b in zip(("roll", "pitch"), tilt_acc, tilt_gyro):
        r = np.corrcoef(signal.sosfiltfilt(sos, a), signal.sosfiltfilt(sos, b))[0, 1]
        assert r > 0.3, f"{rel}: {name} from the gyro and from the accelerometer correlate at {r:+.2f}"

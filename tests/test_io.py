"""imuvib.io: the log format, its round trip and its errors on real malformed files."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

from imuvib import adis16405 as adis
from imuvib.io import LogFormatError, load_log, make_log, save_log

HEADER = "t [s],gyro_x [rad/s],gyro_y [rad/s],gyro_z [rad/s],acc_x [m/s^2],acc_y [m/s^2],acc_z [m/s^2]"


def _log(n=500, fs=200.0, seed=0, **extra):
    rng = np.random.default_rng(seed)
    return make_log(np.arange(n) / fs, gyro=rng.normal(0, 0.01, (n, 3)), acc=rng.normal([0, 0, -9.81], 0.05, (n, 3)),
                    fs=fs, sensor="test", source="unit test", description="random", **extra)


def _write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _project_csv(rows, header=HEADER, attrs='{"fs": 100.0}'):
    return "# imuvib-log v1\n# attrs: " + attrs + "\n" + header + "\n" + "\n".join(rows) + "\n"


GOOD = [f"{k / 100},0.001,0.002,0.003,0.1,0.2,-9.8" for k in range(5)]


def test_round_trip_exact(tmp_path):
    rng = np.random.default_rng(1)
    n = 1000
    ref = rng.normal(0, 1, (n, 3))
    ref[10:20, 0] = np.nan  # a reference may drop out
    log = _log(n, extra=None) if False else _log(n)
    log = make_log(log.index, gyro=log[["gyro_x", "gyro_y", "gyro_z"]], acc=log[["acc_x", "acc_y", "acc_z"]],
                   ref=ref, temp=rng.normal(25, 1, n), rpm=rng.uniform(0, 7000, n), fs=200.0, sensor="s",
                   source="src", description="multi\nline, with \"quotes\"")
    log.attrs["truth"] = {"gyro_x": {"random_walk": 1e-4 / 3, "bias": -0.1}}
    back = load_log(save_log(log, tmp_path / "a.csv"))
    pd.testing.assert_frame_equal(back, log, check_exact=True)
    assert back.index.name == "t"
    for key in ("fs", "sensor", "description", "truth"):
        assert back.attrs[key] == log.attrs[key]


def test_save_is_deterministic(tmp_path):
    log = _log()
    a = save_log(log, tmp_path / "a.csv").read_bytes()
    b = save_log(log, tmp_path / "b.csv").read_bytes()
    assert a == b


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    (_project_csv(GOOD, header=HEADER.replace(",acc_z [m/s^2]", ""), ), r"missing column.*acc_z|fields"),
    (_project_csv([r + ",1" for r in GOOD], header=HEADER + ",wind [m/s]"), r"line 3, column 8: unknown column 'wind'"),
    (_project_csv(GOOD[:2] + ["0.02,0.001,abc,0.003,0.1,0.2,-9.8"] + GOOD[3:]), r"line 6, column 'gyro_y': 'abc' is not a number"),
    (_project_csv(GOOD[:3] + ["0.01,0.001,0.002,0.003,0.1,0.2,-9.8"]), r"time goes backwards at line 7"),
    (_project_csv(GOOD[:3] + ["0.02,0.001,0.002,0.003,0.1,0.2,-9.8"]), r"duplicated timestamp at line 7"),
    (_project_csv(GOOD[:2] + ["0.02,0.001,0.002"]), r"line 6: 3 fields, expected 7"),
    (_project_csv(GOOD[:2] + ["0.02,0.001,,0.003,0.1,0.2,-9.8"]), r"'gyro_y' has a missing .* at line 6"),
    (_project_csv(GOOD, header=HEADER.replace("gyro_x [rad/s]", "gyro_x [deg/s]")), r"unit of 'gyro_x' is \[deg/s\], expected \[rad/s\]"),
    (_project_csv(GOOD, attrs="{fs: 100"), r"line 2: attrs are not valid JSON"),
    (_project_csv([]), r"no samples"),
    ("# imuvib-log v9\n", r"line 1: unsupported format version"),
    ("hello,world\n1,2\n", r"not a recognised log"),
])
def test_malformed_files_name_file_and_line(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(LogFormatError, match=match) as err:
        load_log(p)
    if text:
        assert str(p) in str(err.value)


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        load_log(tmp_path / "nope.csv")


def test_gaps_are_reported_not_hidden(tmp_path):
    rows = [f"{t},0.001,0.002,0.003,0.1,0.2,-9.8" for t in (0.0, 0.01, 0.02, 0.03, 0.08, 0.09, 0.10)]
    p = _write(tmp_path, _project_csv(rows))
    with pytest.warns(UserWarning, match=r"1 gap\(s\).*t=0.03 s to t=0.08"):
        log = load_log(p)
    assert len(log) == 7  # nothing dropped
    assert log.attrs["gaps"] == [[0.03, 0.08]]


def _eval_csv(values, header):
    return header + "\n" + "\n".join(",".join(str(v) for v in row) for row in values) + "\n"


EVAL_HEADER = ("SUPPLY_OUT,XGYRO_OUT,YGYRO_OUT,ZGYRO_OUT,XACCL_OUT,YACCL_OUT,ZACCL_OUT,"
               "XMAGN_OUT,YMAGN_OUT,ZMAGN_OUT,TEMP_OUT,AUX_ADC")


def test_eval_software_counts_with_duration(tmp_path):
    rows = [[2000, 10, -20, 3, 1, -2, -300, 100, 50, -400, 12, 0]] * 40
    p = _write(tmp_path, "ADIS16405 Evaluation Software datalog\nSample rate: unknown\n" + _eval_csv(rows, EVAL_HEADER))
    log = load_log(p, duration=0.5)
    assert log.attrs["fs"] == pytest.approx(80.0)
    assert log.attrs["units_in_file"] == "counts"
    # datasheet scales: 0.05 °/s, 3.33 mg, 0.5 mgauss (0.05 µT), 0.14 °C with 0 LSB = 25 °C
    assert log["gyro_x"].iloc[0] == pytest.approx(np.deg2rad(10 * 0.05))
    assert log["acc_z"].iloc[0] == pytest.approx(-300 * 3.33e-3 * 9.80665)
    assert log["mag_z"].iloc[0] == pytest.approx(-400 * 0.05)
    assert log["temp"].iloc[0] == pytest.approx(25 + 12 * 0.14)
    assert np.allclose(np.diff(log.index), 1 / 80.0)


def test_eval_software_scaled_values_with_fs(tmp_path):
    header = "XGYRO (deg/s),YGYRO (deg/s),ZGYRO (deg/s),XACCL (g),YACCL (g),ZACCL (g),TEMP (C)"
    rows = [[0.5, -1.0, 0.25, 0.01, -0.02, -1.0, 26.3]] * 10
    log = load_log(_write(tmp_path, _eval_csv(rows, header)), fs=231.5859)
    assert log.attrs["units_in_file"] == "scaled"
    assert log["gyro_y"].iloc[0] == pytest.approx(np.deg2rad(-1.0))
    assert log["acc_z"].iloc[0] == pytest.approx(-9.80665)
    assert log["temp"].iloc[0] == 26.3
    assert log.attrs["fs"] == 231.5859


def test_eval_numeric_only_uses_burst_order(tmp_path):
    rows = [[2000, 1, 2, 3, 4, 5, -300, 0, 0, 0, 0, 0]] * 5
    log = load_log(_write(tmp_path, "\n".join(",".join(map(str, r)) for r in rows) + "\n"), fs=100)
    assert log["gyro_z"].iloc[0] == pytest.approx(adis.GYRO_LSB * 3)
    assert log["acc_y"].iloc[0] == pytest.approx(adis.ACC_LSB * 5)


def test_eval_without_rate_asks_for_it(tmp_path):
    p = _write(tmp_path, _eval_csv([[2000, 1, 2, 3, 4, 5, -300, 0, 0, 0, 0, 0]], EVAL_HEADER))
    with pytest.raises(LogFormatError, match="no time column: pass fs= .* or duration="):
        load_log(p)


def test_eval_bad_value_names_line(tmp_path):
    rows = [[2000, 1, 2, 3, 4, 5, -300, 0, 0, 0, 0, 0]] * 3
    text = _eval_csv(rows, EVAL_HEADER).replace("2000,1,2,3", "2000,1,x,3", 1)
    with pytest.raises(LogFormatError, match=r"line 2, column 'gyro_y': 'x' is not a number"):
        load_log(_write(tmp_path, text), fs=100)


def test_make_log_rejects_nan_sensor_values():
    gyro = np.zeros((5, 3))
    gyro[2, 1] = np.nan
    with pytest.raises(LogFormatError, match="'gyro_y' has a missing or non-finite value at row 2"):
        make_log(np.arange(5.0), gyro=gyro, acc=np.zeros((5, 3)), fs=1, sensor="", source="", description="")

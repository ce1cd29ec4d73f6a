"""Chapter 00's flight-log facts and sentences, on logs with known motor speed and filter settings."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import flightlog_writers as fw  # noqa: E402

from imuvib import io  # noqa: E402
from imuvib.chapters import data as chapter  # noqa: E402


def _log(fs, rpm=None, params=None):
    t = np.arange(int(2 * fs)) / fs
    gyro, acc = fw.signal(t, 0.0)
    extra = {} if rpm is None else {"rpm_1": np.full(len(t), rpm)}
    log = io.make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="", source="x", description="", **extra)
    log.attrs.update(stream="s", params=params or {})
    return log


def test_motor_line_in_place_and_folded():
    assert chapter.vibration_facts(_log(1000.0, rpm=9000.0))["motor_alias_hz"] == pytest.approx(150.0)
    s = chapter.vibration_sentence("A", _log(1000.0, rpm=9000.0))
    assert "150 Hz" in s and "appears in place" in s
    folded = chapter.vibration_sentence("B", _log(200.0, rpm=9000.0))     # |150 - 200| = 50 Hz
    assert "folded to 50.0 Hz" in folded and "up to 100 Hz" in folded


def test_firmware_band_sentence():
    params = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 80.0, "INS_HNTCH_HMNCS": 3}     # 80 and 160 Hz
    inside = chapter.vibration_sentence("C", _log(400.0, params=params))
    assert "80-160 Hz" in inside and "inside the logged band" in inside
    above = chapter.vibration_sentence("D", _log(200.0, params=params))
    assert "160 Hz at 40 Hz" in above                                         # 200 - 160
    assert "names no motor speed" in chapter.vibration_sentence("E", _log(200.0))
    engine = _log(200.0)
    engine["rpm"] = 3000.0                                                            # one engine: 50 Hz
    engine.attrs.pop("stream")
    assert chapter.vibration_sentence("F", engine).startswith("F is logged at 200 Hz")
    assert "turn at 50 Hz" in chapter.vibration_sentence("F", engine)


def test_survey_and_family_logs(tmp_path, monkeypatch):
    good = fw.write_ulog(tmp_path / "a.ulg")
    bad = tmp_path / "b.bin"
    bad.write_bytes(b"\xa3\x95\x80" + b"\x00" * 10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = chapter.survey({"a": good, "b": bad, "c": tmp_path / "missing.ulg"})
    assert table.loc["a", "format"] == "px4-ulog" and table.loc["a", "rate_hz"] == 250.0
    assert table.loc["a", "rpm/throttle"] == "rpm_1, rpm_2, rpm_3, rpm_4, throttle"
    assert table.loc["a", "gaps"] == 1 and table.loc["a", "params"] == 2
    assert table.loc["b", "format"].startswith("not read") and table.loc["c", "format"].startswith("not read")
    monkeypatch.setenv("IMUVIB_SHARED", str(tmp_path / "nowhere"))
    assert chapter.flightlog_dir() is None and chapter.family_logs() == {}
    assert "not on this machine" in chapter.absent_note()
    (tmp_path / "sh" / "data" / "flightlogs" / "ulog").mkdir(parents=True)
    fw.write_ulog(tmp_path / "sh" / "data" / "flightlogs" / chapter.FAMILIES["PX4 ULog"])
    monkeypatch.setenv("IMUVIB_SHARED", str(tmp_path / "sh"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fams = chapter.family_logs()
    assert list(fams) == ["PX4 ULog"]
    fig = chapter.plot_family_spectra(fams)
    assert fig.axes[0].get_ylabel() == "°/s/√Hz" and "Hz" in fig.axes[-1].get_xlabel()


def test_selected_streams_of_a_file(tmp_path):
    p = fw.write_ulog(tmp_path / "f.ulg", fifo_fs=1000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st = chapter.selected_streams(str(p))
    assert st.loc[st["default"], "stream"].item() == "sensor_gyro_fifo[0]"

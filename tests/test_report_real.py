"""Every real file of ../shared/data/flightlogs (and the static ADIS16405 run, as a report's static log) through the
chapters a report runs, in this process: no exception, no Python warning of a chapter's own, no folder path on a
page, a first page whose verdict table has a row per chapter. Skipped without ../shared. Lean: every file runs the
data and spectra chapters in full and its first page; one file per format family runs every chapter (on its first
15 s, saved with its metadata, so the chapters' rules still see a ULog as a ULog); two full ``imuvib report`` runs
are in test_report.py."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from imuvib import inprocess, report, summary
from imuvib.data import LOAD_OPTIONS_ENV
from imuvib.io import save_log
from imuvib.schema import make_log

from test_report_chapters import check_pages

SHARED = Path(os.environ["IMUVIB_SHARED"]) if "IMUVIB_SHARED" in os.environ else next(
    (p / "shared" for p in Path(__file__).resolve().parents[1:4] if (p / "shared" / "data").exists()),
    Path(__file__).resolve().parents[2] / "shared")
FLIGHTLOGS = SHARED / "data" / "flightlogs"
STATIC = SHARED / "data" / "adis16405-static" / "adis16405_static_run1_counts.npz"
SUFFIXES = (".ulg", ".bin", ".bag", ".bbl", ".bfl", ".csv")
pytestmark = pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="../shared/data/flightlogs not present")

#: The VectorNav CSV is of no known layout: a report reads it with a load-options file of this content.
VN310 = {"columns": {"gyro_x": "IMU::UncompGyro::X [rad/s]", "gyro_y": "IMU::UncompGyro::Y [rad/s]",
                     "gyro_z": "IMU::UncompGyro::Z [rad/s]", "acc_x": "IMU::UncompAccel::X [m/s^2]",
                     "acc_y": "IMU::UncompAccel::Y [m/s^2]", "acc_z": "IMU::UncompAccel::Z [m/s^2]"},
         "time_column": "Time::TimeStartup [ns]", "time_unit": "ns"}  # "Time [s]" is empty in the first rows
OPTIONS = {"instinct_vn310_static_imu.csv": VN310}
#: One file per family through every chapter.
EVERY_CHAPTER = ("fcbb_btfl_001.bbl", "dronekit_log171.bin", "imu_tools_sparkfun_razor.bag",
                 "pyulog_sample_log_small.ulg", "instinct_vn310_static_imu.csv")


def real_files():
    if not FLIGHTLOGS.is_dir():
        return []
    return sorted(p for p in FLIGHTLOGS.rglob("*") if p.is_file() and p.suffix.lower() in SUFFIXES)


def _run(path, notebooks, monkeypatch, options=None):
    frames, notes = report.read_logs({"motion": path}, options)
    skipped = []
    chapters = report.applicable({"motion": path}, skipped=skipped, frames=frames)
    monkeypatch.setenv(LOAD_OPTIONS_ENV, json.dumps({str(path.resolve()): options or {}}))
    runs = {ch.notebook: inprocess.execute(ch.notebook, {ch.param: str(log)}) for ch, log in chapters
            if ch.notebook in notebooks}
    return frames, notes, skipped, runs


@pytest.mark.parametrize("path", real_files(), ids=lambda p: p.name)
def test_real_file_through_the_data_and_spectra_chapters_and_its_first_page(path, monkeypatch):
    frames, notes, skipped, runs = _run(path, ("00_data", "02_vibration_spectra"), monkeypatch,
                                        OPTIONS.get(path.name))
    check_pages(runs, skipped, notes, FLIGHTLOGS)
    facts, table, page_notes = report.first_page({"motion": path}, frames, {k: r.glued for k, r in runs.items()},
                                                 skipped, notes)
    assert set(table.index) >= {"The data", "Vibration spectra"}
    assert facts["motion"]["format"] != "–" and facts["motion"]["fs"] > 0
    page = summary.intro_page(facts, table, page_notes, list(runs))
    assert str(FLIGHTLOGS) not in page and "Warning:" not in page
    why = dict(line.split(" left out: ", 1) for line in skipped).get("07_flight_controller_filters")
    if report.firmware_of(frames[path]) is None:  # a robot's or a CSV log: no firmware chapter
        assert why is not None and "not a flight controller's log" in why
    else:  # a flight controller's log: the chapter runs unless the log is too short or too slow for it
        assert why == report.fc_check(frames[path])


@pytest.mark.parametrize("name", EVERY_CHAPTER)
def test_one_real_file_per_family_through_every_chapter(name, tmp_path, monkeypatch):
    src = next((p for p in real_files() if p.name == name), None)
    if src is None:
        pytest.skip(f"{name} not in the shared folder")
    frames, notes = report.read_logs({"motion": src}, OPTIONS.get(name))
    log = frames[src]
    part = log.loc[: log.index[0] + 15.0].copy()
    part.attrs = dict(log.attrs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reader's notes were collected above
        path = save_log(part, tmp_path / (Path(name).stem + ".parquet"))
    frames2, notes2, skipped, runs = _run(path, {c.notebook for c in report.CHAPTERS}, monkeypatch)
    check_pages(runs, skipped, notes + notes2, tmp_path)
    ran = set(runs) | {line.split(" left out: ")[0] for line in skipped}
    assert ran == {c.notebook for c in report.CHAPTERS if c.kind == "motion"}
    _, table, _ = report.first_page({"motion": path}, frames2, {k: r.glued for k, r in runs.items()}, skipped, notes2)
    assert not table["finding"].eq("see the chapter").any(), table


@pytest.mark.skipif(not STATIC.exists(), reason="the real ADIS16405 static run is not present")
def test_the_real_static_adis16405_run_through_the_noise_chapter(tmp_path, monkeypatch):
    d = np.load(STATIC)
    n = 60_000  # the first 10 minutes of the 2.78 h run at 100 Hz: the chapter's Allan analysis on real data
    x = d["counts"][:n].astype(float) * d["scale"].astype(float)
    fs = float(d["fs_hz"])
    gyro, acc = np.deg2rad(x[:, :3]), x[:, 3:] * 9.80665  # as stored: acc_z ≈ −1 g at rest, the log convention
    log = make_log(np.arange(n) / fs, gyro=gyro, acc=acc, fs=fs, sensor="ADIS16405", source="imudata",
                   description="real static run")
    path = save_log(log, tmp_path / "adis16405_static.parquet")
    frames, notes = report.read_logs({"static": path})
    chapters = report.applicable({"static": path}, frames=frames)
    assert [c.notebook for c, _ in chapters] == ["01_noise_analysis"]
    run = inprocess.execute("01_noise_analysis", {"log": str(path)})
    check_pages({"01_noise_analysis": run}, [], notes, tmp_path)
    facts, table, _ = report.first_page({"static": path}, frames, {"01_noise_analysis": run.glued}, [], notes)
    assert table.loc["Noise", "finding"] not in ("", "see the chapter")
    assert "level" in facts["static"]["mounting"]

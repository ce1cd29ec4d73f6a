"""Every chapter a report runs, on logs the project never saw: generated at 5 Hz–8 kHz (with and without per-motor
RPM, throttle, a reference attitude, gaps and bursts, in the formats' own layouts), executed in this process
(imuvib.inprocess) through the chapters' report cells; a chapter either renders — no exception, no Python warning,
every glued name its prose cites present, no folder path on its page — or is left out with one sentence saying why
and what log would allow it."""

from __future__ import annotations

import numpy as np
import pytest

import flightlog_writers as fw
from imuvib import inprocess, report, summary
from imuvib.io import load_log, save_log
from imuvib.schema import make_log

G0 = 9.80665


def _frame(fs, seconds, *, rpm=False, throttle=False, ref=False, gap=None, seed=0):
    """A log at ``fs`` [Hz]: a 2 s rest, then a slow roll swing (0.2 Hz, 20°) and noise; with ``rpm`` four motors
    at 3000–4500 rev/min ramping, their line on acc_y; ``gap`` = (t0, t1) [s] removed."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(fs * seconds))) / fs
    if gap:
        t = t[(t < gap[0]) | (t >= gap[1])]
    moving = t > 2.0
    roll = np.where(moving, np.deg2rad(20) * np.sin(2 * np.pi * 0.2 * (t - 2.0)), 0.0)
    droll = np.where(moving, np.deg2rad(20) * 2 * np.pi * 0.2 * np.cos(2 * np.pi * 0.2 * (t - 2.0)), 0.0)
    gyro = rng.normal(0, 2e-3, (len(t), 3))
    gyro[:, 0] += droll
    acc = rng.normal(0, 0.05, (len(t), 3))
    acc[:, 1] += -G0 * np.sin(roll)
    acc[:, 2] += -G0 * np.cos(roll)
    cols = {}
    if rpm:
        base = np.where(moving, 3000 + 1500 * np.clip((t - 2.0) / max(seconds - 2.0, 1e-9), 0, 1), 0.0)
        for k in range(4):
            cols[f"rpm_{k + 1}"] = base * (1 + 0.01 * k)
        acc[:, 1] += 1.5 * np.sin(2 * np.pi * np.cumsum(base / 60.0) / fs)
    if throttle:
        cols["throttle"] = np.where(moving, 0.45, 0.0)
    if ref:
        cols["ref"] = np.column_stack([roll, np.zeros_like(t), np.zeros_like(t)])
    return make_log(t, gyro=gyro, acc=acc, fs=fs, sensor="generated", source="test", description="generated", **cols)


# (id, how the file is made); every rate of the issue, with and without each optional part
CASES = {
    "5Hz-2s": lambda d: save_log(_frame(5.0, 2.0), d / "slow5.csv"),
    "9.6Hz-ref": lambda d: save_log(_frame(9.6, 30.0, ref=True), d / "px4_9p6.csv"),
    "20Hz-throttle-gap": lambda d: save_log(_frame(20.0, 20.0, throttle=True, gap=(8.0, 9.0)), d / "robot20.csv"),
    "30Hz-rpm": lambda d: save_log(_frame(30.0, 12.0, rpm=True), d / "rpm30.csv"),
    "50Hz-ref-rpm": lambda d: save_log(_frame(50.0, 12.0, rpm=True, ref=True), d / "ref50.csv"),
    "250Hz-ulog": lambda d: fw.write_ulog(d / "quad250.ulg", fs=250.0, seconds=6.0),
    "1000Hz-blackbox": lambda d: fw.write_blackbox(d / "bf1000.bbl", fs=1000.0, seconds=2.1),
    "2000Hz-dataflash-bursts": lambda d: fw.write_dataflash(d / "ap_batch.bin", imu_fs=50.0, seconds=4.0,
                                                            batch_rate=2000.0, bursts=3),
    "2000Hz-throttle-ref": lambda d: save_log(_frame(2000.0, 5.0, throttle=True, ref=True), d / "t2000.csv"),
    "8000Hz-rpm-gap": lambda d: save_log(_frame(8000.0, 2.5, rpm=True, gap=(1.5, 1.6)), d / "fast8000.csv"),
}


def run_chapters(path, *, firmware=None, kind="motion", only=None):
    """Run every chapter a report would run on ``path`` (or those of them in ``only``) in this process; return
    (page runs, skipped lines, the reader's notes)."""
    skipped = []
    frames, notes = report.read_logs({kind: path})
    chapters = report.applicable({kind: path}, skipped=skipped, frames=frames, firmware=firmware)
    runs = {}
    for ch, log in chapters:
        if only is not None and ch.notebook not in only:
            continue
        params = {ch.param: str(log)}
        if ch.firmware and firmware:
            params["firmware"] = firmware
        runs[ch.notebook] = inprocess.execute(ch.notebook, params)
    return runs, skipped, notes


def check_pages(runs, skipped, notes, folder):
    """The rules every page and every left-out chapter follow. The only Python warnings a chapter may raise are
    the reader's, which the report has collected into its notes (``notes``) before any chapter ran (and which its
    kernels send there too, :func:`imuvib.summary.install_warning_log`)."""
    for name, run in runs.items():
        own = [w for w in run.warnings if summary.plain(w) not in notes]
        assert not own, f"{name}: Python warnings of the chapter itself: {own}"
        assert not run.missing, f"{name}: glued names the prose cites but no cell glued: {run.missing}"
        page = "\n".join(run.text) + "\n".join(str(v) for v in run.glued.values() if isinstance(v, str))
        assert str(folder) not in page, f"{name}: the log's folder on the page"
        assert "Traceback" not in page
    for line in skipped:
        stem, why = line.split(" left out: ", 1)
        assert stem in {c.notebook for c in report.CHAPTERS} and why.strip()
        assert why.count(". ") == 0, f"one sentence: {why!r}"  # one sentence, saying why and what would allow it
        assert any(w in why for w in ("above", "needs", "or more", "give --firmware", "are needed")), why


@pytest.mark.parametrize("case", list(CASES))
def test_every_chapter_renders_or_says_why(tmp_path, case):
    path = CASES[case](tmp_path)
    runs, skipped, notes = run_chapters(path)
    check_pages(runs, skipped, notes, tmp_path)
    ran = set(runs) | {line.split(" left out: ")[0] for line in skipped}
    assert ran == {c.notebook for c in report.CHAPTERS if c.kind == "motion"}  # every chapter accounted for
    assert "00_data" in runs and "02_vibration_spectra" in runs  # these two apply to every log
    fs = load_log(path).attrs["fs"]
    if fs <= 31.25:  # 15 Hz (the trackers' floor) is beyond 0.48·fs: no firmware filter to judge
        assert "07_flight_controller_filters" not in runs
    table = summary.verdicts({k: r.glued for k, r in runs.items()},
                             dict(line.split(" left out: ", 1) for line in skipped))
    assert table["finding"].str.len().min() > 0 and not table["finding"].eq("see the chapter").any()


def test_a_csv_log_gets_the_firmware_chapter_only_when_a_firmware_is_named(tmp_path):
    path = save_log(_frame(500.0, 6.0, rpm=True), tmp_path / "strapped_on.csv")
    runs, skipped, notes = run_chapters(path, only={"07_flight_controller_filters"})
    assert "07_flight_controller_filters" not in runs
    assert any("not a flight controller's log" in s and "--firmware" in s for s in skipped)
    runs, skipped, notes = run_chapters(path, firmware="betaflight", only={"07_flight_controller_filters"})
    assert runs["07_flight_controller_filters"].glued["one_firmware"] == "Betaflight"
    check_pages(runs, skipped, notes, tmp_path)


def test_a_log_from_no_flight_controller_without_rpm_and_params_renders(tmp_path):
    # the strapped-on IMU of the issue: a quadrotor's vibration, no firmware parameters, no RPM; with --firmware the
    # flight-controller chapter must find its lines from the spectrum alone
    log = _frame(400.0, 8.0, throttle=False)
    t = log.index.to_numpy()
    log["gyro_y"] += 0.2 * np.sin(2 * np.pi * 120.0 * t)
    path = save_log(log, tmp_path / "strapped_quad.csv")
    runs, skipped, notes = run_chapters(path, firmware="px4", only={"07_flight_controller_filters"})
    check_pages(runs, skipped, notes, tmp_path)
    run = runs["07_flight_controller_filters"]
    found = run.namespace["ch"].line_table(run.namespace["rec"])["line [Hz]"].to_numpy()
    assert len(found) == 1 and abs(found[0] - 120.0) < 1.0  # the one line put in, found from the spectrum alone

"""python -m imuvib report: re-running the book on a user's log file."""

import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest

import imuvib.data as data
from imuvib import report
from imuvib.io import load_log, make_log, save_log


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "imuvib", "report", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=900)


def _short(name, seconds, path):
    log = data.load(name)
    part = log.loc[: log.index[0] + seconds].copy()
    part.attrs = dict(log.attrs)
    return save_log(part, path)


def test_report_on_a_saved_bundled_log_with_reference(tmp_path):
    # a bundled data set saved to CSV goes through the same path as a user's file; a static log too
    log_file = save_log(data.load("rotip_vibration"), tmp_path / "rotip.csv")
    static = _short("static", 600.0, tmp_path / "static_10min.csv")
    out = tmp_path / "rep"
    proc = _cli("--log", str(log_file), "--static", str(static), "--out", str(out), "--timeout", "600")
    assert proc.returncode == 0, proc.stderr[-3000:]
    html = out / "_build" / "html"
    assert (html / "index.html").exists()
    applied = report.applicable({"motion": log_file, "static": static})
    ran = [ch.notebook for ch, _ in applied]
    assert "01_noise_analysis" in ran and "03_filter_design" in ran
    for (ch, path), name in zip(applied, ran):
        nb = json.loads((out / "notebooks" / f"{name}.ipynb").read_text())
        assert nb["metadata"]["papermill"]["parameters"]["log"] == str(Path(path).resolve())
        assert (html / "notebooks" / f"{name}.html").exists()
        assert f"[{ran.index(name) + 1}/{len(ran)}] {name}" in proc.stdout  # progress per notebook
        # the sections on the bundled data are left out, and the report says so where they were
        tags = [c["metadata"].get("tags", []) for c in nb["cells"]]
        assert not any(report.BUNDLED_TAG in t for t in tags)
        src = nbformat.read(report.book_root() / "notebooks" / f"{name}.ipynb", as_version=4)
        if any(report.BUNDLED_TAG in c.metadata.get("tags", []) for c in src.cells):
            assert "on the bundled data sets (the thesis reproduction), are left out" in \
                (html / "notebooks" / f"{name}.html").read_text()
    assert str(log_file.name) in (html / "intro.html").read_text()  # index.html redirects to it


def test_report_on_a_log_without_reference(tmp_path):
    log_file = save_log(data.load("bellanca_high_rpm"), tmp_path / "bellanca.csv")
    assert "ref_roll" not in load_log(log_file).columns
    out = tmp_path / "rep"
    proc = _cli("--log", str(log_file), "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    executed = sorted(p.stem for p in (out / "notebooks").glob("*.ipynb"))
    assert executed == [ch.notebook for ch, _ in report.applicable({"motion": log_file})]
    # the filter chapter ran on this log, not on its default data set
    page = (out / "_build" / "html" / "notebooks" / "03_filter_design.html").read_text()
    assert "bellanca.csv" in page


def test_broken_log_fails_clearly_and_writes_nothing(tmp_path):
    bad = tmp_path / "broken.csv"
    text = save_log(data.load("bellanca_high_rpm"), tmp_path / "ok.csv").read_text().splitlines()
    text[50] = text[50].replace(",", ",oops", 1)
    bad.write_text("\n".join(text) + "\n")
    out = tmp_path / "rep"
    proc = _cli("--log", str(bad), "--out", str(out))
    assert proc.returncode == 2
    assert "broken.csv, line 51" in proc.stderr and "is not a number" in proc.stderr
    assert not out.exists()


def test_failing_cell_names_notebook_and_cell(tmp_path):
    # a static log far too short for an Allan analysis: the noise chapter must fail, and say where
    rng = np.random.default_rng(0)
    n = 10  # fewer samples than an Allan analysis needs (16)
    log = make_log(np.arange(n) / 100.0, gyro=rng.normal(0, 1e-3, (n, 3)), acc=rng.normal([0, 0, -9.8], 0.01, (n, 3)),
                   fs=100.0, sensor="test", source="test", description="too short")
    f = save_log(log, tmp_path / "tiny_static.csv")
    out = tmp_path / "rep"
    proc = _cli("--static", str(f), "--out", str(out))
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "notebooks/01_noise_analysis.ipynb: cell" in proc.stderr
    assert (out / "notebooks" / "01_noise_analysis.ipynb").exists()  # the partial notebook, for inspection
    assert not (out / "_build" / "html").exists()  # nothing half-done presented as a result


def test_needs_a_log():
    proc = _cli()
    assert proc.returncode == 2 and "--log" in proc.stderr


def test_report_on_the_acquisition_scripts_output(tmp_path):
    # the RC model at high RPM replayed through the emulated sensor and recorded by the acquisition script (8 s in
    # real time), then reported on as recorded: the acquisition CSV, with its own metadata and no reference
    import os

    from imuvib import acquire, emulator

    src = data.load("bellanca_high_rpm")
    out = tmp_path / "adis_run.csv"
    with open(os.devnull, "w") as quiet, emulator.pty_emulator(source=src, seed=5) as (port, _):
        summary = acquire.record(port, out, duration=8.0, progress=quiet)
    assert summary["status"] == "complete" and summary["samples"] > 0.9 * 8.0 * src.attrs["fs"]
    rep = tmp_path / "rep"
    proc = _cli("--log", str(out), "--out", str(rep))
    assert proc.returncode == 0, proc.stderr[-3000:]
    ran = sorted(p.stem for p in (rep / "notebooks").glob("*.ipynb"))
    # an acquisition CSV is no flight controller's log: no firmware chapter without --firmware
    assert ran == ["00_data", "02_vibration_spectra", "03_filter_design", "04_filter_performance", "05_feedback_tuning"]
    page = (rep / "_build" / "html" / "notebooks" / "04_filter_performance.html").read_text()
    assert "adis_run.csv" in page and "gravity at rest" in page  # no reference in a recording: scored at rest only


def test_chapters_that_need_a_higher_rate_are_left_out_and_said(tmp_path):
    # at 50 Hz the 44 Hz stop edge of FIR/IIR#5 is above Nyquist: chapters 03 and 04 cannot design their filters
    rng = np.random.default_rng(1)
    n = 3000
    log = make_log(np.arange(n) / 50.0, gyro=rng.normal(0, 1e-3, (n, 3)), acc=rng.normal([0, 0, -9.8], 0.01, (n, 3)),
                   fs=50.0, sensor="test", source="test", description="50 Hz")
    f = save_log(log, tmp_path / "slow.csv")
    skipped = []
    ran = [ch.notebook for ch, _ in report.applicable({"motion": f}, skipped=skipped)]
    assert ran == ["00_data", "02_vibration_spectra", "05_feedback_tuning"]
    assert len(skipped) == 3 and "03_filter_design left out: it needs a sample rate above 88 Hz" in skipped[0]
    assert "07_flight_controller_filters left out: slow.csv is not a flight controller's log" in skipped[2]
    # the chapters that apply run on it; the spectra chapter says why it looks for no motor line (its 30 Hz search
    # floor is above the 25 Hz Nyquist frequency) instead of failing
    out = report.run({"motion": f}, tmp_path / "rep", build=False, echo=lambda *a, **k: None)
    assert sorted(p.stem for p in out.glob("*.ipynb")) == ran
    page = (out / "02_vibration_spectra.ipynb").read_text()
    assert "No engine line is looked for in this log" in page and "Nyquist frequency (25 Hz)" in page


def test_a_log_too_short_for_the_flight_controller_chapter_leaves_it_out_and_says_why(tmp_path):
    from imuvib import advise

    rng = np.random.default_rng(2)
    n = 600  # 0.3 s at 2 kHz: fewer than 1024 samples and shorter than 2 s
    log = make_log(np.arange(n) / 2000.0, gyro=rng.normal(0, 1e-3, (n, 3)), acc=rng.normal([0, 0, -9.8], 0.01, (n, 3)),
                   fs=2000.0, sensor="test", source="test", description="0.3 s")
    assert "too short (600 samples, 0.30 s)" in advise.too_short(log)
    assert advise.too_short(make_log(np.arange(1100) / 2000.0, gyro=np.zeros((1100, 3)) + 1e-3,
                                     acc=np.zeros((1100, 3)) + [0, 0, -9.8], fs=2000.0, sensor="t", source="t",
                                     description="0.55 s")) is None
    skipped = []
    ran = [ch.notebook for ch, _ in report.applicable({"motion": save_log(log, tmp_path / "short.csv")},
                                                     skipped=skipped, firmware="px4")]
    assert "07_flight_controller_filters" not in ran
    assert skipped == ["07_flight_controller_filters left out: the log is too short (600 samples, 0.30 s) to find "
                       "its motor lines: 2 s or 1024 samples are needed"]
    rec = advise.recommend(log, firmware="px4")  # issue 24: no advice, and the reason, instead of an error
    assert rec.params == {} and "too short" in rec.refused



FLIGHTLOGS = Path(os.environ.get("IMUVIB_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / \
    "flightlogs"


@pytest.mark.skipif(not FLIGHTLOGS.is_dir(), reason="../shared/data/flightlogs not present")
@pytest.mark.parametrize("rel, fmt, fc", [("ulog/frrs_ekf_failure.ulg", "px4-ulog", True),
                                          ("csv/euroc_V1_01_easy_imu0.csv", "euroc-csv", False)])
def test_report_on_a_real_log_speaks_of_it(tmp_path, rel, fmt, fc):
    # one full report per family: a binary flight-controller log and a CSV (the other real files run through every
    # chapter in process, tests/test_report_real.py)
    out = tmp_path / "rep"
    proc = _cli("--log", str(FLIGHTLOGS / rel), "--out", str(out), "--timeout", "900")
    assert proc.returncode == 0, proc.stderr[-3000:]
    html = out / "_build" / "html"
    intro = (html / "intro.html").read_text()
    assert Path(rel).name in intro and fmt in intro
    assert "What each chapter found" in intro and "Notes on this log" in intro and "judged by" in intro
    executed = sorted(p.stem for p in (out / "notebooks").glob("*.ipynb"))
    assert "00_data" in executed and "02_vibration_spectra" in executed
    assert ("07_flight_controller_filters" in executed) == fc  # a CSV gets no firmware chapter without --firmware
    assert Path(rel).name in (html / "notebooks" / "00_data.html").read_text()
    for page in [html / "intro.html", *(html / "notebooks").glob("*.html")]:
        text = page.read_text()
        for word in ("Warning:", "Traceback", str(FLIGHTLOGS), str(Path.home()), "site-packages",
                     'log = "rotip_vibration"', 'log = "bellanca_varying"', 'log = "flight"',
                     "every chapter of this book runs on simulated logs"):
            assert word not in text, f"{page.name}: {word!r} on the page"


def test_links_to_chapters_the_report_leaves_out_become_their_titles():
    """A {doc} link to a chapter the report does not build would fail its build ("unknown document"): it becomes the
    chapter's title; links to chapters the report holds stay links."""
    import nbformat

    from imuvib.report import report_notebook

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell(
        "See {doc}`06_acquisition`, {doc}`../notebooks/04_filter_performance` and {doc}`01_noise_analysis`.")])
    out = report_notebook(nb, full=True, present={"01_noise_analysis"}).cells[0].source
    assert "{doc}`01_noise_analysis`" in out and "{doc}`06_acquisition`" not in out and "04_filter" not in out
    for stem in ("06_acquisition", "04_filter_performance"):
        title = nbformat.read(Path(__file__).parents[1] / "notebooks" / f"{stem}.ipynb", as_version=4).cells[0].source
        assert f"“{title.splitlines()[0][2:]}”" in out

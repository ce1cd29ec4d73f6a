"""The report's first page (imuvib.summary): the log's facts, the verdict table, the notes in plain words."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from imuvib import summary
from imuvib.schema import make_log

G0 = 9.80665


def _log(f, n=500, fs=100.0, **attrs):
    rng = np.random.default_rng(0)
    acc = np.asarray(f, float) + rng.normal(0, 0.05, (n, 3))
    log = make_log(np.arange(n) / fs, gyro=rng.normal(0, 1e-3, (n, 3)), acc=acc, fs=fs, sensor="t", source="t",
                   description="t")
    log.attrs.update(attrs)
    return log


@pytest.mark.parametrize("f, angle", [((0, 0, -G0), 0.0), ((0, 0, G0), 180.0), ((0, -G0, 0), 90.0),
                                      ((G0 * np.sin(0.5), 0, -G0 * np.cos(0.5)), np.degrees(0.5))])
def test_mounting_is_the_angle_of_the_specific_force_from_body_minus_z(f, angle):
    facts = summary.log_facts(_log(f), "x.csv")
    assert f"{angle:.0f}° from body −z" in facts["mounting"]
    level = angle <= summary.MOUNTING_LIMIT_DEG
    assert ("(level)" in facts["mounting"]) == level
    assert bool(facts["notes"]) == (not level)  # a mounting that is not level gets a note naming to_body
    if not level:
        assert "to_body" in facts["notes"][0] and "--to-body" in facts["notes"][0]


def test_facts_name_format_gaps_frame_and_damage():
    log = _log((0, 0, -G0), format="px4-ulog", stream="sensor_combined[0]",
               gaps=[(1.0, 1.5), (2.0, 2.25)], damage={"bytes_skipped": 12, "records_dropped": 0, "resyncs": 2},
               frame={"logged": "EuRoC IMU sensor frame S as logged (not rotated)", "body": "body FRD"})
    facts = summary.log_facts(log, "x.ulg")
    assert facts["format"] == "px4-ulog" and facts["stream"] == "sensor_combined[0]"
    assert facts["gaps"] == "2 (0.75 s in all)"
    # the sentence scan's rows give (imuvib.formats.sanity.summary); zero counts are not news
    assert facts["damage"] == "The log is damaged: 12 bytes could not be read as records (2 resynchronisation(s))"
    assert facts["samples"] == 500 and facts["fs"] == 100.0 and facts["duration"] == pytest.approx(5.0)
    assert any("sensor's frame" in n for n in facts["notes"])
    assert summary.log_facts(_log((0, 0, -G0)), "y.csv")["damage"] == ""


def test_plain_words_without_paths_or_warning_classes():
    text = ("/home/u/src/imuvib/imuvib/io.py:88: UserWarning: /data/flights/2024/run.ulg: 3 gap(s) in time\n"
            "  warnings.warn(msg)")
    assert summary.plain(text) == "run.ulg: 3 gap(s) in time"
    assert summary.strip_paths("see https://docs.px4.io/main/en/ and C:\\logs\\a.bin") == \
        "see https://docs.px4.io/main/en/ and a.bin"
    assert summary.strip_paths("a table\n  /tmp/x/y.csv  5") == "a table\n  y.csv  5"  # layout kept


def test_warnings_go_to_the_notes_file(tmp_path):
    target = tmp_path / "w" / "02.txt"
    with warnings.catch_warnings():
        summary.install_warning_log(target)
        warnings.warn("/tmp/abc/log.bin: 2 records dropped", UserWarning)
    assert target.read_text().strip() == "log.bin: 2 records dropped"


def test_verdict_table_rows_and_left_out_chapters():
    glued = {"02_vibration_spectra": {"one_detect_text": "engine lines stand out in 80 % of the frames", "one_thr": 8.0},
             "05_feedback_tuning": {"one_rms_nofb": 1.5, "one_rms_th": float("nan"), "one_rms_rec": 0.4,
                                    "one_rms_vqf": 0.5, "one_ref_kind_text": "gravity at rest (12.0 s)"},
             "04_filter_performance": {"one_ref_kind_text": "nothing (no rest, no reference)"}}
    table = summary.verdicts(glued, {"03_filter_design": "it needs a sample rate above 88 Hz (x.csv: 50 Hz)"})
    assert list(table.index) == ["Vibration spectra", "Filter design", "Filter performance",
                                 "Drift-correction feedback"]  # book order
    assert table.loc["Vibration spectra", "finding"].startswith("Engine lines stand out")
    assert "8 dB" in table.loc["Vibration spectra", "judged by"]
    assert table.loc["Filter design", "finding"] == "left out: it needs a sample rate above 88 Hz (x.csv: 50 Hz)"
    assert table.loc["Filter performance", "finding"].startswith("Not scored")
    fb = table.loc["Drift-correction feedback"]
    assert "no feedback 1.50°" in fb["finding"] and "thesis loop –" in fb["finding"]  # NaN shown as –
    assert "gravity at rest" in fb["judged by"]
    page = summary.intro_page({"motion": summary.log_facts(_log((0, 0, -G0)), "x.csv")}, table,
                              ["a note", "a note", "/tmp/q/x.csv: another"], ["00_data"])
    assert page.count("- a note") == 1 and "- x.csv: another" in page and "/tmp/" not in page
    assert "```{admonition} Notes on this log" in page and "| Filter design | left out:" in page

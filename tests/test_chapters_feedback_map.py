"""Chapter 05's one-log tuning map on a log without a reference (issue 23 item 5): scored only where it is an
error — roll and pitch against gravity where the log rests — never the deliberate motion or yaw. Truth: the
simulated hand-turned IMU of tests/test_report_attitude.py (closed-form attitude, exact rates and specific force)
with a known gyro bias; the loop run by :func:`imuvib.attitude.mechanize` and scored here against the closed form."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from test_report_attitude import G0, hand_turned  # noqa: E402

from imuvib import attitude as att  # noqa: E402
from imuvib.attitude.scoring import still_mask  # noqa: E402
from imuvib.chapters import feedback_tuning as ft  # noqa: E402
from imuvib.conventions import ACC, GYRO  # noqa: E402
from imuvib.schema import make_log  # noqa: E402


def _biased():
    log, roll = hand_turned(noise=0.5)
    log["gyro_x"] += np.where(log.index.to_numpy() > 3.0, np.deg2rad(0.2), 0.0)  # 0.2 °/s after the alignment
    return log, roll


def test_the_map_scores_roll_and_pitch_at_rest_only():
    log, roll = _biased()
    tab, span = ft.one_log_map(log, 60.0)
    assert span == pytest.approx(log.index[-1] - log.index[0]) and tab.attrs["scored"] == "rest"
    # each point is the loop's roll/pitch RMS over the rest samples against the closed-form attitude (pitch 0)
    rest = still_mask(log[list(GYRO)].to_numpy(), log[list(ACC)].to_numpy(), float(log.attrs["fs"]))
    for k, tr in [(0.7, 20.0), (tab.attrs["best"]["gain"], tab.attrs["best"]["rise_time"])]:
        out = att.mechanize(log, feedback=att.Feedback(k, tr), heading_rad=att.initial_heading(log))
        d = np.concatenate([(out["roll"].to_numpy() - roll)[rest], out["pitch"].to_numpy()[rest]])
        assert np.rad2deg(tab.loc[(k, tr), "rms"]) == pytest.approx(np.rad2deg(np.sqrt(np.mean(d ** 2))), abs=0.05)
    # the deliberate 30° roll and 90° turn are not error: held at the initial alignment they would be (> 10°)
    held = att.tune_feedback(log, gains=[0.7], rise_times=[20.0], reference="initial")
    assert np.rad2deg(held["rms"].min()) > 10.0 and np.rad2deg(tab["rms"].max()) < 2.0
    facts = ft.one_log_map_facts(tab, span)
    assert "at rest" in facts["one_map_text"] and f"{facts['one_best_rms']:.2f}°" in facts["one_map_text"]
    assert ft.one_log_map_figure(tab, "hand.csv", span) is not None


def test_a_log_that_never_rests_gets_one_sentence_and_no_map():
    rng = np.random.default_rng(4)
    t = np.arange(int(12 * 200.0)) / 200.0
    gyro = np.column_stack([0.5 * np.sin(2 * np.pi * 0.5 * t), rng.normal(0, 0.05, t.size), np.full(t.size, 0.3)])
    acc = rng.normal([0, 0, -G0], 2.0, (t.size, 3))
    log = make_log(t, gyro=gyro, acc=acc, fs=200.0, sensor="sim", source="test", description="no rest")
    tab, span = ft.one_log_map(log, 60.0)
    assert tab is None and ft.one_log_map_figure(tab, "x.csv", span) is None
    text = ft.one_log_map_facts(tab, span)["one_map_text"]
    assert text.startswith("No tuning map is drawn") and text.count(". ") == 0 and text.endswith(".")


def test_with_its_own_reference_the_map_scores_every_sample_against_it():
    log, roll = hand_turned(ref=True)
    log["gyro_x"] += np.where(log.index.to_numpy() > 3.0, np.deg2rad(0.2), 0.0)
    tab, span = ft.one_log_map(log, 60.0)
    assert tab.attrs["scored"] == "log"
    out = att.mechanize(log, feedback=att.Feedback(0.7, 20.0), heading_rad=att.initial_heading(log))
    d = np.concatenate([out["roll"].to_numpy() - roll, out["pitch"].to_numpy()])  # every sample, pitch 0
    assert np.rad2deg(tab.loc[(0.7, 20.0), "rms"]) == pytest.approx(np.rad2deg(np.sqrt(np.mean(d ** 2))), abs=0.02)
    assert "against the log's reference attitude" in ft.one_log_map_facts(tab, span)["one_map_text"]
